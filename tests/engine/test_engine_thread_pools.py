"""The CPU backend's sorts stay single-level whatever OpenMP state the process is in (issue 13, the sort stall).

numba's "omp" threading layer shares the engine's libgomp and switches nested parallelism on for
the whole process when it starts; Thrust's OpenMP sort then opened nested thread teams on every
build (4-100x slower sort phase on two cores). These checks are deterministic: they count the
OpenMP teams libgomp reports (OMP_DISPLAY_AFFINITY prints one line per thread and team level)
instead of timing anything, in a child process so the state of this one does not matter.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

CHILD_PRELUDE = textwrap.dedent("""
    import ctypes, re
    import numpy as np
    import engine
    def libgomp():
        paths = {l.split()[-1] for l in open("/proc/self/maps") if re.search(r"/libgomp[^/]*\\.so", l)}
        assert len(paths) == 1, f"expected one libgomp in the process, found {sorted(paths)}"
        return ctypes.CDLL(paths.pop())
    rng = np.random.default_rng(7)
    volume = engine.Volume((rng.random((48, 48, 48)) > 0.6).astype(np.uint8) * 200, (1, 1, 1), (0, 0, 0),
                           brick_size=8, backend="cpu")
    table = np.zeros((256, 4), np.float32); table[100:, :] = 0.5
    tf = engine.TransferFunction(table, (0, 255))
""")


def _run_child(body: str) -> str:
    """Runs CHILD_PRELUDE + body in a fresh interpreter with libgomp's affinity display on; stdout + stderr."""
    env = {**os.environ, "OMP_DISPLAY_AFFINITY": "TRUE", "OMP_AFFINITY_FORMAT": "omp-team-level=%L"}
    done = subprocess.run(
        [sys.executable, "-c", CHILD_PRELUDE + textwrap.dedent(body)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


def _levels(output: str) -> set[int]:
    """The OpenMP team levels libgomp reported."""
    return {int(line.split("=")[1]) for line in output.splitlines() if line.startswith("omp-team-level=")}


def test_build_and_bare_sort_open_no_nested_team_with_nesting_on():
    """With nesting switched on process-wide, a range build and the bare-sort ceiling still run one team level,
    and the process's setting is restored afterwards."""
    output = _run_child("""
        gomp = libgomp()
        gomp.omp_set_max_active_levels(8)
        for _ in range(3):
            engine.build_lbvh(volume, tf, mode="range", cache=False)
        from engine.ceilings import sort_pairs_ms
        sort_pairs_ms("cpu", 1 << 14, repeats=2)
        print("max-active-levels after:", gomp.omp_get_max_active_levels())
    """)
    assert _levels(output) == {1}, output
    assert "max-active-levels after: 8" in output


def test_numba_generation_then_build_opens_no_nested_team():
    """The real trigger: an n-body volume generated in the same process by numba (whatever its threading layer),
    then range builds: no nested OpenMP team."""
    output = _run_child("""
        from datasets_gen import nbody
        import numba
        nbody.generate(16, seed=0)
        print("numba layer:", numba.threading_layer(), "levels:", libgomp().omp_get_max_active_levels())
        for _ in range(3):
            engine.build_lbvh(volume, tf, mode="range", cache=False)
    """)
    assert "numba layer:" in output
    assert _levels(output) <= {1}, output


ISOLATION_SUITE = """
name = "isolation"
[timing]
warmup = 0
min_repeats = 1
max_repeats = 1
[axes]
dataset = ["nbody"]
size = [16]
builder = ["lbvh"]
image = [[8, 8]]
"""


def test_runner_generates_volumes_outside_the_measuring_process(tmp_path):
    """A run over an empty dataset cache generates the volume in a child process: numba's parallel pool never
    starts in the process that measures, and libgomp keeps its single-level default there."""
    output = _run_child(f"""
        import os, sys
        os.environ["BVHBENCH_CACHE"] = {str(tmp_path / "cache")!r}
        from harness.run.runner import run_suite
        from harness.run.suite import parse_suite
        suite = parse_suite({ISOLATION_SUITE!r})
        summary = run_suite(suite, {str(tmp_path / "out")!r}, progress=False, log=print, backends=["cpu"])
        assert summary.measured == 1, summary
        pool = "numba.np.ufunc.parallel" in sys.modules and sys.modules["numba.np.ufunc.parallel"]._is_initialized
        print("numba pool started here:", bool(pool), "levels:", libgomp().omp_get_max_active_levels())
    """)
    assert "generating nbody 16^3 uint8 (seed 0) in a child process" in output
    assert "numba pool started here: False levels: 1" in output
