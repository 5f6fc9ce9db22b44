"""Stress suite (harness.accuracy.stress): every case gives a defined result or a clear error, BVH images
equal naive bit for bit, and naive stays close to the float64 reference; the stability table is data.

The suite runs in a fresh interpreter (one for the default cases, one per slow case): a crash in
the engine then fails its tests instead of the test session, and the process's peak memory is its
own. OMP_WAIT_POLICY=passive is set there unless the caller chose one: on a loaded machine the
OpenMP spin-wait otherwise costs about 0.2 s per render call (images do not depend on it).
"""

import json
import os
import subprocess
import sys

import pytest

from harness.accuracy import stress as stress_suite
from harness.accuracy.stress import StressResult, case_names, stability_markdown, stability_table, write_stability_table
from tests.helpers import REPO_ROOT as ROOT


# Cases that fail today for a documented engine limitation; strict, so a fix makes them pass loudly.
KNOWN_FAILURES: dict[str, str] = {}


def _run_suite(tmp_path, names, slow=False):
    out = tmp_path / "stress.json"
    env = dict(os.environ)
    env.setdefault("OMP_WAIT_POLICY", "passive")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, "-m", "harness.accuracy.stress", "--json", str(out)] + (["--slow"] if slow else [])
    for n in names:
        cmd += ["--case", n]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=3600)
    assert out.is_file(), f"stress suite crashed (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    data = json.loads(out.read_text())
    return {r["case"]: (r, data["details"].get(r["case"], {})) for r in data["rows"]}


@pytest.fixture(scope="module")
def default_results(tmp_path_factory):
    """The default (fast) cases, run once for this module."""
    return _run_suite(tmp_path_factory.mktemp("stress"), case_names())


def _param(name):
    marks = [pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[name])] if name in KNOWN_FAILURES else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", [_param(n) for n in case_names()])
def test_stress_case(default_results, name):
    row, details = default_results[name]
    assert row["passed"], (
        f"{name}: {row['result']}\nexpected: {row['expectation']}\nfailures: {details.get('failures')}"
    )


SLOW = [n for n in case_names(include_slow=True) if n not in case_names()]


@pytest.mark.slow
@pytest.mark.parametrize("name", [_param(n) for n in SLOW])
def test_slow_stress_case(tmp_path, name):
    row, details = _run_suite(tmp_path, [name], slow=True)[name]
    assert row["passed"], f"{name}: {row['result']}\nexpected: {row['expectation']}"


def test_every_case_is_registered_with_a_fast_variant():
    """The issue's list is covered; each slow case has a fast sibling in the default run."""
    fast = case_names()
    wanted = [
        "axis-aligned",
        "brick face planes",
        "edges and corners",
        "grazing",
        "camera inside the volume",
        "non-empty brick",
        "miss",
        "1e6",
        "1:100",
        "1e-3 and 1e3",
        "1x1x1",
        "1x1xN",
        "7x9x13",
        "8k+1",
        "each corner",
        "all empty",
        "all full",
        "single table entry",
        "domain bounds",
        "step 1e-3",
        "NaN/Inf",
        "image (memory)",
        "10^6 samples",
    ]
    for w in wanted:
        assert any(w in n for n in fast), w
    assert len(SLOW) == 2 and any("4096" in n for n in SLOW) and any("2^24" in n for n in SLOW)


def test_known_failures_are_cases():
    assert set(KNOWN_FAILURES) <= set(case_names(include_slow=True))


def test_crash_becomes_a_failed_row(monkeypatch):
    def boom():
        raise RuntimeError("kaput")

    monkeypatch.setitem(stress_suite.CASES, "boom", stress_suite.Case("boom", boom))
    r = stress_suite.run_case("boom")
    assert not r.passed and "RuntimeError: kaput" in r.result
    with pytest.raises(ValueError, match="unknown stress case"):
        stress_suite.run_case("no such case")


def test_stability_table_files(tmp_path):
    results = [
        StressResult("a | b", "defined", "ok", True, {"x": float("inf"), "n": 3}),
        StressResult("c", "error", "crashed", False, {}),
    ]
    write_stability_table(results, tmp_path / "t.json", tmp_path / "t.md")
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["rows"] == stability_table(results)
    assert data["details"]["a | b"] == {"x": "inf", "n": 3}
    md = (tmp_path / "t.md").read_text()
    assert md == stability_markdown(results)
    assert md.splitlines()[0] == "| case | expectation | result | passed |"
    assert "a \\| b" in md and "**no**" in md
