"""The CPU backend's SSE2 per-sample arithmetic (engine/include/bvh/host_simd.h) equals the shared
scalar code that CUDA runs, bit for bit: host_simd_check.cpp is compiled with the engine's host
flags and run (floors, cells, interpolation, table blends, compositing)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SOURCE = Path(__file__).with_name("host_simd_check.cpp")
HOST_FLAGS = ["-O2", "-std=c++17", "-ffp-contract=off", "-fno-fast-math"]  # as CMakeLists.txt's BVH_HOST_FLAGS


def _cccl_include() -> Path:
    """Thrust/libcu++ headers from PyPI's nvidia-cuda-cccl (a test extra), as the engine's CMake finds them."""
    import nvidia.cu13 as cu13

    return Path(list(cu13.__path__)[0]) / "include" / "cccl"


def _compiler() -> str:
    found = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if not found:
        pytest.skip("no C++ compiler on PATH")
    return found


def test_host_simd_equals_shared_code(tmp_path):
    exe = tmp_path / "host_simd_check"
    cmd = [
        _compiler(),
        *HOST_FLAGS,
        f"-I{REPO / 'engine' / 'include'}",
        "-isystem",
        str(_cccl_include()),
        str(SOURCE),
        "-o",
        str(exe),
    ]
    build = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-4000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    out = run.stdout.strip()
    if out == "no-simd":
        pytest.skip("this host compiler has no SSE2: the shared code runs on the CPU too")
    assert run.returncode == 0 and out.startswith("ok "), out + run.stderr
    assert int(out.split()[1]) > 1_000_000
