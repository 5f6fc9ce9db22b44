"""The CPU backend's SSE2 per-sample arithmetic (engine/include/bvh/core/host_simd.h) equals the shared
scalar code that CUDA runs, bit for bit: host_simd_check.cpp is compiled with the engine's host
flags and run (floors, cells, interpolation, table blends, compositing)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.host_check import build_and_run

SOURCE = Path(__file__).with_name("host_simd_check.cpp")


def test_host_simd_equals_shared_code(tmp_path):
    run = build_and_run(SOURCE, tmp_path)
    out = run.stdout.strip()
    if out == "no-simd":
        pytest.skip("this host compiler has no SSE2: the shared code runs on the CPU too")
    assert run.returncode == 0 and out.startswith("ok "), out + run.stderr
    assert int(out.split()[1]) > 1_000_000
