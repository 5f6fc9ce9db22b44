"""The path-choice benchmark's model fit and held-out choice (benchmarks.path_choice), on
synthetic rows whose times follow known weights: no renders, nothing timed."""

import numpy as np
import pytest

from benchmarks import path_choice as bpc

TRUE = {2: (0.6, 1.5, 0.0, 0.0), 8: (0.9, 10.0, 0.3, 0.0)}


def synthetic_rows(seed=3, empty=1.0):
    """Rows of two datasets whose forced tree times are exactly the TRUE weights' prediction, and
    whose naive times price a position in an empty brick at `empty` interpolated samples."""
    rng = np.random.default_rng(seed)
    rows = []
    for dataset in ("nbody", "aneurism"):
        for _k in range(12):
            for width in (2, 8):
                naive_samples = int(rng.integers(10**6, 10**7))
                samples = int(naive_samples * rng.uniform(0.02, 1.0))
                fetches = int(rng.uniform(0.05, 2.0) * samples / (1 if width == 2 else 8))
                tests = fetches if width == 2 else int(fetches * rng.uniform(3, 8))
                leaves = int(fetches * rng.uniform(0.02, 0.2))
                w = TRUE[width]
                naive_ms = bpc.naive_units(naive_samples, samples, empty) * 1e-6
                tree_units = w[0] * samples + w[1] * fetches + w[2] * tests + w[3] * leaves
                tree_ms = tree_units * 1e-6
                probe = {
                    "naive_samples": naive_samples // 256,
                    "samples": samples // 256,
                    "fetches": fetches // 256,
                    "box_tests": tests // 256,
                    "leaves": leaves // 256,
                    "rays": 4096,
                }
                rows.append(
                    {
                        "dataset": dataset,
                        "width": width,
                        "naive_samples": naive_samples,
                        "samples": samples,
                        "fetches": fetches,
                        "box_tests": tests,
                        "leaves": leaves,
                        "naive_ms": naive_ms,
                        "tree_ms": tree_ms,
                        "auto_ms": min(naive_ms, tree_ms) * 1.01,
                        "probe_ms": min(naive_ms, tree_ms) * 0.01,
                        "probe": probe,
                    }
                )
    return rows


def test_fit_recovers_the_weights_that_made_the_times():
    fit = bpc.fit_weights(synthetic_rows())
    for cls, width in (("binary", 2), ("wide", 8)):
        got = fit["classes"][cls]
        want = TRUE[width]
        assert [got[k] for k in ("sample_tree", "fetch", "test", "leaf")] == pytest.approx(want, abs=1e-6)
        assert got["median_abs_rel_error"] < 1e-9
        assert set(fit["held_out"]) == {"nbody", "aneurism"}


def test_fit_finds_the_weight_of_an_empty_naive_position():
    fit = bpc.fit_weights(synthetic_rows(empty=0.3))
    assert fit["naive_empty"] == pytest.approx(0.3)
    got = fit["classes"]["binary"]
    assert [got[k] for k in ("sample_tree", "fetch", "test", "leaf")] == pytest.approx(TRUE[2], abs=1e-6)


@pytest.mark.parametrize("empty", [1.0, 0.3])
def test_held_out_choice_takes_the_cheaper_path(empty):
    rows = synthetic_rows(empty=empty)
    fit = bpc.fit_weights(rows)
    table = bpc.refit_choice(rows, fit)
    assert len(table) == len(rows)
    for r, t in zip(rows, table):
        assert (
            t["path"] == ("naive" if r["tree_ms"] > r["naive_ms"] * 1.0001 else "tree")
            or abs(r["tree_ms"] - r["naive_ms"]) < 0.02 * r["naive_ms"]
        )
        assert t["auto_over_best"] == pytest.approx(1.01, rel=0.03)


def test_rows_without_a_probe_are_not_judged():
    rows = synthetic_rows()
    for r in rows[::2]:
        r["probe"] = None
    assert len(bpc.refit_choice(rows, bpc.fit_weights(rows))) == len(rows) // 2
