"""`bvhbench compare`: each configuration is judged on its time against its scene's naive control in the same
run, so a machine twice as slow flags nothing and a builder 1.3x slower beyond that is caught; identical work
counters say "same work", moved counters "work changed"; too few repeats say "can't tell". Synthetic repeats
are drawn with fixed seeds from a noise model of a shared machine: a per-scene drift shared by the scene's
configurations (they are measured interleaved), log-normal jitter and occasional stalls."""

from __future__ import annotations

import numpy as np
import pytest

from harness.cli import main as cli_main
from harness.run.compare import (
    CANT_TELL,
    CONTROL,
    FASTER,
    RAW,
    SAME,
    SAME_WORK,
    SLOWER,
    WORK_CHANGED,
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
ROTATIONS = [(0, 0, 0), (30, 45, 0), (60, 90, 0), (90, 135, 0)]  # one scene each
CONFIGS = [(b, r) for r in ROTATIONS for b in BUILDERS]  # 32: 4 scenes of 8, naive first


def counters(i: int, shape: dict | None = None) -> dict:
    """Work counters of configuration i (fixed per configuration); shape: {counter: factor} scales some."""
    values = {
        "samples": 1000 * (i + 1),
        "fetches": 300 * (i + 1),
        "box_tests": 600 * (i + 1),
        "leaves_visited": 40 * (i + 1),
        "skips": 0,
        "nodes": 2 * i + 1,
        "leaves": i + 1,
    }
    for name, factor in (shape or {}).items():
        values[name] = int(values[name] * factor)
    return values


def noisy_run(
    seed: int,
    run_id: str,
    repeats: int = 10,
    machine: float = 1.0,
    slow: dict | None = None,
    shapes: dict | None = None,
):
    """32 configurations in 4 scenes; each median is fixed per configuration. The machine factor and a
    per-scene drift (x0.8 to x1.25) fall on every configuration of a scene alike; the repeats jitter (2-8 %
    log-normal, a 1-in-15 stall of 2-5x). slow: {config index: factor} multiplies those repeats on top;
    shapes: {config index: {counter: factor}} changes their work counters."""
    rng = np.random.default_rng(seed)
    drifts = {rotation: machine * np.exp(rng.uniform(-0.22, 0.22)) for rotation in ROTATIONS}
    out = []
    for i, ((builder, mode), rotation) in enumerate(CONFIGS):
        base = 5.0 + 7.0 * i
        sigma = 0.02 + 0.06 * (i % 4) / 3
        values = base * drifts[rotation] * np.exp(rng.normal(0.0, sigma, repeats))
        stalls = rng.random(repeats) < 1 / 15
        values[stalls] *= rng.uniform(2.0, 5.0, stalls.sum())
        values *= (slow or {}).get(i, 1.0)
        work = counters(i, (shapes or {}).get(i))
        per_repeat = {name: [value] * repeats for name, value in work.items()}
        out.append(rows_of(config(builder, mode, rotation), list(values), run_id=run_id, **per_repeat))
    return frame(*out)


def keys_of(run, indices) -> list:
    """The configuration keys of CONFIGS[indices] in a noisy_run frame."""
    return list(run["config_key"].drop_duplicates().iloc[list(indices)])


def judged(table):
    """The rows of a comparison that are not controls."""
    return table[table["label"] != CONTROL]


def test_machine_twice_as_slow_flags_only_the_builder_slower_beyond_it():
    a = noisy_run(1, "a")
    b = noisy_run(2, "b", machine=2.0, slow={5: 1.3})
    table = compare_results(a, b).set_index("config_key")
    (slowed,) = keys_of(b, [5])
    assert table.loc[slowed, "label"] == SLOWER
    assert table.loc[slowed, "ratio"] == pytest.approx(1.3, rel=0.1)
    others = judged(table).drop(index=slowed)
    assert set(others["label"]) == {SAME}, others[others["label"] != SAME][["ratio", "p_value"]]
    assert (table["raw_ratio"] > 1.2).all()  # every raw time moved with the machine
    assert (table["label"] == CONTROL).sum() == len(ROTATIONS)
    text = format_comparison(table.reset_index(), "frame_ms", "A", "B")
    drift = text.splitlines()[1]
    assert drift.startswith("drift: the control moved x") and "the machine, not the code" in drift
    assert 1.6 < float(drift.split()[4][1:]) < 2.5


def test_identical_work_and_noisy_times_flag_nothing():
    for seed in range(6):
        machine = (0.5, 1.0, 2.0)[seed % 3]
        table = compare_results(noisy_run(100 + seed, "a"), noisy_run(200 + seed, "b", machine=machine))
        assert len(table) == len(CONFIGS)
        assert set(judged(table)["label"]) == {SAME}, table[~table["label"].isin([SAME, CONTROL])]
        assert set(table["work"]) == {SAME_WORK} and set(table["moved"]) == {""}


def test_false_labels_between_identical_runs_are_rare_under_drift():
    """Over 40 pairs of identical runs (1,120 judged configurations) with per-scene drift up to x1.25 and a
    machine x0.5 to x2, at most 0.5 % get a label."""
    labelled = 0
    for s in range(40):
        table = compare_results(noisy_run(100 + s, "a"), noisy_run(500 + s, "b", machine=0.5 + 1.5 * (s % 2)))
        labelled += int(judged(table)["label"].isin([FASTER, SLOWER]).sum())
    assert labelled <= 6


def test_a_shape_change_that_alters_counters_says_work_changed():
    a = noisy_run(1, "a")
    b = noisy_run(2, "b", shapes={6: {"box_tests": 0.5, "nodes": 0.25}})
    table = compare_results(a, b).set_index("config_key")
    (shaped,) = keys_of(b, [6])
    assert table.loc[shaped, "work"] == WORK_CHANGED
    assert table.loc[shaped, "moved"] == "box_tests x0.5; nodes x0.2308"
    assert set(table.drop(index=shaped)["work"]) == {SAME_WORK}
    assert table.loc[shaped, "label"] == SAME  # the time did not move: the work did
    assert "work: 31 same, 1 changed" in summary_line(table)


def test_too_few_repeats_say_cant_tell():
    table = compare_results(noisy_run(1, "a", repeats=2), noisy_run(2, "b", repeats=2, slow={3: 2.0}))
    assert set(judged(table)["label"]) == {CANT_TELL}
    text = format_comparison(table, "frame_ms", "A", "B")
    assert "can't tell (n=2)" in text and "28 with too few repeats" in text.splitlines()[0]
    assert verdict([1.0, 1.1, 1.2], [2.0, 2.1, 2.2, 2.3]).label == CANT_TELL  # best p 2/35 > 0.01


def test_both_criteria_are_needed():
    steady = np.array([10.0, 10.01, 9.99, 10.0, 10.02, 9.98, 10.0, 10.01])
    assert verdict(steady, steady * 1.03).label == SAME  # significant but under the factor
    assert verdict(steady, steady * 1.03).p_value < 0.01
    wide = np.array([5.0, 20.0, 6.0, 18.0, 7.0, 16.0])
    assert verdict(wide, wide * 1.2).label == SAME  # past the factor but not significant
    assert verdict(steady, steady * 1.2).label == SLOWER
    assert verdict(steady, steady / 1.2).label == FASTER
    assert smallest_p(3, 3) == pytest.approx(0.1) and smallest_p(8, 8) < 0.01
    with pytest.raises(ValueError):
        verdict(steady, steady, factor=1.0)


def test_a_load_burst_in_some_rounds_falls_on_the_control_alike():
    """B's machine was twice as slow for rounds 5-9 of every scene: raw medians of the configurations that
    went on repeating moved, those against the control of the same round did not."""
    steady = np.array([1.0, 1.01, 0.99, 1.0, 1.02, 0.98, 1.0, 1.01, 0.99, 1.0])
    burst = steady * np.where(np.arange(10) >= 5, 2.0, 1.0)
    naive, lbvh = config("naive", None), config("lbvh", "range")
    a = frame(rows_of(naive, list(100 * steady), run_id="a"), rows_of(lbvh, list(20 * steady), run_id="a"))
    b = frame(rows_of(naive, list(100 * burst), run_id="b"), rows_of(lbvh, list(20 * burst), run_id="b"))
    row = compare_results(a, b).set_index("builder").loc["lbvh"]
    assert row["raw_ratio"] > 1.4 and row["label"] == SAME and row["ratio"] == pytest.approx(1.0, abs=0.02)
    short = frame(rows_of(naive, list(100 * burst[:6]), run_id="b"), rows_of(lbvh, list(20 * burst), run_id="b"))
    row = compare_results(a, short).set_index("builder").loc["lbvh"]  # the control stopped after round 5
    assert row["b_judged"] == 6 and row["label"] == SAME


def test_a_scene_without_control_is_judged_on_raw_times():
    a, b = noisy_run(1, "a"), noisy_run(2, "b", slow={1: 10.0})
    naive = set(keys_of(a, [0]))
    table = compare_results(a[~a["config_key"].isin(naive)], b).set_index("config_key")
    first_scene = keys_of(b, range(1, len(BUILDERS)))
    assert set(table.loc[first_scene, "basis"]) == {RAW}
    assert table.loc[keys_of(b, [1])[0], "label"] == SLOWER
    assert "7 judged on raw times" in summary_line(table)
    resumed = a.copy()  # the control measured by another run (a resumed one): not a control of these builders
    resumed.loc[resumed["config_key"].isin(naive), "run_id"] = "a-resumed"
    table = compare_results(resumed, b).set_index("config_key")
    assert set(table.loc[first_scene, "basis"]) == {RAW}


def test_old_counter_names_still_compare():
    """A store written before the box-test counter had one name (`nodes_visited`) compares as the same work."""
    a = noisy_run(1, "a").rename(columns={"box_tests": "nodes_visited"})
    table = compare_results(a, noisy_run(2, "b"))
    assert set(table["work"]) == {SAME_WORK}


def test_rows_sorted_by_ratio_and_summary_line_first():
    table = compare_results(noisy_run(1, "a"), noisy_run(2, "b", slow={3: 2.0}))
    ratios = judged(table)["ratio"]
    assert list(ratios) == sorted(ratios, reverse=True) and list(table["label"][-len(ROTATIONS) :]) == [CONTROL] * 4
    assert table.iloc[0]["label"] == SLOWER and table.iloc[0]["ratio"] > 1.8  # the 2x slowdown leads
    first = format_comparison(table, "frame_ms", "A", "B").splitlines()[0]
    assert first == summary_line(table)
    assert first.startswith("SLOWER: 1, FASTER: 0, SAME: 27, can't tell: 0, CONTROL: 4 of 32 configurations")


def test_cli_fail_on_regression_follows_the_verdicts_against_the_control(tmp_path, capsys):
    a, b, slower_machine = tmp_path / "a", tmp_path / "b", tmp_path / "slower-machine"
    ResultsStore(a).append(noisy_run(1, "a").to_dict("records"))
    ResultsStore(b).append(noisy_run(2, "b", machine=1.5, slow={5: 1.5}).to_dict("records"))
    ResultsStore(slower_machine).append(noisy_run(3, "c", machine=1.5).to_dict("records"))
    assert cli_main(["compare", str(a), str(b)]) == 0
    assert cli_main(["compare", str(a), str(b), "--fail-on-regression"]) == 1
    assert "SLOWER (--fail-on-regression)" in capsys.readouterr().err
    assert cli_main(["compare", str(a), str(slower_machine), "--fail-on-regression"]) == 0
    assert "the machine, not the code" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        cli_main(["compare", str(a), str(b), "--factor", "0.9"])
    assert exc.value.code == 2
