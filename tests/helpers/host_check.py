"""Builds and runs a C++ check program against the engine's headers with the engine's host flags
(the host-SIMD and cell-map checks under tests/engine)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import nvidia.cu13 as cu13
import pytest

REPO = Path(__file__).resolve().parents[2]
HOST_FLAGS = ["-O2", "-std=c++17", "-ffp-contract=off", "-fno-fast-math"]  # as CMakeLists.txt's BVH_HOST_FLAGS


def _cccl_include() -> Path:
    """Thrust/libcu++ headers from PyPI's nvidia-cuda-cccl (a test extra), as the engine's CMake finds them."""
    return Path(list(cu13.__path__)[0]) / "include" / "cccl"


def _compiler() -> str:
    found = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if not found:
        pytest.skip("no C++ compiler on PATH")
    return found


def build_and_run(source: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    """Compiles `source` with the engine's include folder and host flags, runs it, returns the run;
    the build must succeed."""
    exe = tmp_path / source.stem
    cmd = [
        _compiler(),
        *HOST_FLAGS,
        f"-I{REPO / 'engine' / 'include'}",
        "-isystem",
        str(_cccl_include()),
        str(source),
        "-o",
        str(exe),
    ]
    build = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-4000:]
    return subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)


def check_counts(source: Path, tmp_path: Path, fields: int) -> list[int]:
    """Builds and runs a check program that prints "ok <n1> <n2> ..." on success (or its first
    failure, exiting 1); asserts that it passed and returns the first `fields` numbers."""
    run = build_and_run(source, tmp_path)
    out = run.stdout.strip()
    assert run.returncode == 0 and out.startswith("ok "), out + run.stderr
    return [int(v) for v in out.split()[1 : 1 + fields]]
