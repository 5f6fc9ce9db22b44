"""Loads the compiled engine module of a backend (`_core_cpu` always, `_core_cuda` when built)."""

from __future__ import annotations

import functools
import importlib
import os

# The cpu backend runs many short OpenMP regions per call; OpenMP's default active waiting
# costs ~0.2 s per call on a loaded machine. Passive waiting unless the caller chose a policy
# (must be set before the OpenMP runtime loads with the extension module).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

BACKENDS = ("cpu", "cuda")  # every backend the engine has, built here or not (available_backends: usable ones)


@functools.cache
def _import(backend: str):
    return importlib.import_module(f"engine._core_{backend}")


def core(backend: str):
    """Return the extension module of `backend`, with a clear error when it cannot run here."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: expected one of {BACKENDS}")
    try:
        module = _import(backend)
    except ImportError as err:
        if backend == "cuda":
            raise RuntimeError(
                "the cuda backend was not built (no nvcc at install time); "
                "reinstall with nvcc on PATH or use backend='cpu'"
            ) from err
        raise
    if module.device_count() < 1:
        raise RuntimeError(f"the {backend} backend is built but no device is present")
    return module


def available_backends() -> list[str]:
    """Backends that are built and have a device on this machine."""
    found = []
    for name in BACKENDS:
        try:
            core(name)
        except (RuntimeError, ImportError):
            continue
        found.append(name)
    return found


def device_info(backend: str) -> dict:
    """Name of the device and thread count of a backend."""
    module = core(backend)
    return {"backend": backend, "device": module.device_name(), "threads": module.thread_count()}


def set_thread_count(backend: str, n: int) -> None:
    """Sets the OpenMP threads of later cpu-backend calls from this Python thread (no-op for cuda)."""
    core(backend).set_thread_count(int(n))
