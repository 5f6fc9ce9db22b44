"""`bvhbench compare`: FASTER/SLOWER only when the ratio passes the factor and a Mann-Whitney U test is
significant; identical runs give SAME everywhere, an injected 1.5x slowdown is caught (synthetic repeats drawn
with fixed seeds from a noise model of this machine: log-normal jitter plus occasional stalls)."""

from __future__ import annotations

import numpy as np
import pytest

from harness.cli import main as cli_main
from harness.run.compare import (
    FASTER,
    SAME,
    SLOWER,
    compare_results,
    format_comparison,
    smallest_p,
    summary_line,
    verdict,
)
from harness.run.results_store import ResultsStore
from tests.helpers.rows import config, frame, rows_of

BUILDERS = [
    ("naive", None),
    ("lbvh", "range"),
    ("lbvh", "vote"),
    ("lbvh", "paper"),
    ("embree", "range"),
    ("obvhs-fastest", "range"),
    ("obvhs-fastest", "vote"),
    ("embree", "vote"),
]
ROTATIONS = [(0, 0, 0), (30, 45, 0), (60, 90, 0), (90, 135, 0)]


def noisy_run(seed: int, run_id: str, repeats: int = 10, slow: dict | None = None):
    """32 configurations; each median is fixed per configuration, the repeats jitter (2-8 % log-normal, a 1-in-15
    stall of 2-5x, and a per-run drift of up to 2 %); slow: {config index: factor} multiplies those repeats."""
    rng = np.random.default_rng(seed)
    drift = 1.0 + rng.uniform(-0.02, 0.02)
    out = []
    for i, ((builder, mode), rotation) in enumerate((b, r) for b in BUILDERS for r in ROTATIONS):
        base = 5.0 + 7.0 * i
        sigma = 0.02 + 0.06 * (i % 4) / 3
        values = base * drift * np.exp(rng.normal(0.0, sigma, repeats))
        stalls = rng.random(repeats) < 1 / 15
        values[stalls] *= rng.uniform(2.0, 5.0, stalls.sum())
        values *= (slow or {}).get(i, 1.0)
        out.append(rows_of(config(builder, mode, rotation), list(values), run_id=run_id))
    return frame(*out)


def test_identical_runs_give_no_faster_or_slower():
    for seed in range(6):
        table = compare_results(noisy_run(100 + seed, "a"), noisy_run(200 + seed, "b"))
        assert len(table) == 32
        assert set(table["label"]) == {SAME}, table[table["label"] != SAME][["ratio", "p_value"]]


def test_false_labels_between_identical_runs_are_rare_under_drift():
    """Over 40 pairs of identical runs (1,280 comparisons) with drift, at most 0.5 % get a label: the price of
    alpha 0.01 on a drifting machine, against 20 of 32 under the old overlapping-IQR rule."""
    labelled = sum(
        int((compare_results(noisy_run(100 + s, "a"), noisy_run(500 + s, "b"))["label"] != SAME).sum())
        for s in range(40)
    )
    assert labelled <= 6


def test_an_injected_slowdown_is_caught_and_nothing_else():
    a, b = noisy_run(1, "a"), noisy_run(2, "b", slow={5: 1.5, 17: 1.5})
    injected = set(b["config_key"].drop_duplicates().iloc[[5, 17]])
    table = compare_results(a, b).set_index("config_key")
    assert (table.loc[list(injected), "label"] == SLOWER).all()
    others = table.drop(index=list(injected))
    assert (others["label"] != SAME).sum() <= 1  # the false-label rate above: here one 0.90x at p 0.005
    faster = compare_results(b, a).set_index("config_key")  # the other way round the slowdown is a speed-up
    assert (faster.loc[list(injected), "label"] == FASTER).all()


def test_both_criteria_are_needed():
    steady = np.array([10.0, 10.01, 9.99, 10.0, 10.02, 9.98, 10.0, 10.01])
    assert verdict(steady, steady * 1.03).label == SAME  # significant but under the factor
    assert verdict(steady, steady * 1.03).p_value < 0.01
    wide = np.array([5.0, 20.0, 6.0, 18.0, 7.0, 16.0])
    assert verdict(wide, wide * 1.2).label == SAME  # past the factor but not significant
    assert verdict(steady, steady * 1.2).label == SLOWER
    assert verdict(steady, steady / 1.2).label == FASTER
    assert verdict(steady[:3], steady[:3] * 2).label == SAME  # 3 against 3 repeats cannot reach p < 0.01
    assert smallest_p(3, 3) == pytest.approx(0.1) and smallest_p(8, 8) < 0.01
    with pytest.raises(ValueError):
        verdict(steady, steady, factor=1.0)


def test_rows_sorted_by_ratio_and_summary_line_first():
    table = compare_results(noisy_run(1, "a"), noisy_run(2, "b", slow={3: 2.0}))
    assert list(table["ratio"]) == sorted(table["ratio"], reverse=True)
    assert table.iloc[0]["label"] == SLOWER and table.iloc[0]["ratio"] > 1.8  # the 2x slowdown leads
    text = format_comparison(table, "frame_ms", "A", "B")
    first = text.splitlines()[0]
    counts = table["label"].value_counts()
    assert first == summary_line(table)
    assert first.startswith(
        f"SLOWER: {counts[SLOWER]}, FASTER: {counts.get(FASTER, 0)}, SAME: {counts[SAME]} of 32 configurations"
    )
    few = compare_results(noisy_run(1, "a", repeats=3), noisy_run(2, "b", repeats=3, slow={3: 2.0}))
    assert set(few["label"]) == {SAME} and "32 with too few repeats" in summary_line(few)


def test_cli_fail_on_regression_exits_non_zero(tmp_path, capsys):
    a, b, same = tmp_path / "a", tmp_path / "b", tmp_path / "same"
    ResultsStore(a).append(noisy_run(1, "a").to_dict("records"))
    ResultsStore(b).append(noisy_run(2, "b", slow={9: 1.5}).to_dict("records"))
    ResultsStore(same).append(noisy_run(3, "c").to_dict("records"))
    assert cli_main(["compare", str(a), str(b)]) == 0
    assert cli_main(["compare", str(a), str(b), "--fail-on-regression"]) == 1
    assert "SLOWER (--fail-on-regression)" in capsys.readouterr().err
    assert cli_main(["compare", str(a), str(same), "--fail-on-regression"]) == 0
    with pytest.raises(SystemExit) as exc:
        cli_main(["compare", str(a), str(b), "--factor", "0.9"])
    assert exc.value.code == 2
