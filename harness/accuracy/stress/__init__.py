"""Adversarial stress suite of the engine's renderers and its stability table.

Every case builds a scene that is hard for ray/box arithmetic or for float32 precision (rays in
brick face planes and through corners, grazing rays, far origins, extreme spacing, tiny steps,
degenerate dimensions, ...) and checks, on the CPU backend:

1. no crash: the engine either renders or raises a clear error (ValueError naming the problem);
2. accelerated == naive bit for bit: the LBVH in modes ``vote`` and ``range`` (brick size 8
   unless the case says otherwise; early termination off, and at 0.99 where the case says so);
3. naive close to float64, two ways: (a) the naive image (step 0.5, early termination off)
   against ``harness.accuracy.reference_renderer`` on the engine's own sample grid (``rule="engine"``),
   which differs only by the engine's float32 rounding: max abs <= ``TOL_GRID`` = 1e-4 unless
   the case states otherwise; (b) the naive image at step ``CONVERGED_STEP`` = 1/16 against
   the fine reference (midpoint rule, step ``STRESS_REF_STEP`` = 1/32): max abs <= ``TOL_REF``
   = 0.02 for smooth scenes, ``TOL_REF_HARD`` = 0.06 for scenes with hard edges (the engine's
   left-point sum is first order: its error reaches about dt * tau_max there).

A case is a function returning a ``StressResult`` (case, expectation, result, passed,
details); ``run_suite`` runs them and ``write_stability_table`` writes the table (case,
expectation, result, passed) as JSON and Markdown for the report. ``python -m
harness.accuracy.stress --json PATH`` runs the suite in its own process.

The sample-position cases mirror the engine's formula (engine/include/bvh/core/ray.h
``sample_offset``, marcher.h ``march_range``) in numpy float32: s_k = float(double(k) *
double(dt)), p = e + s_k * d, each product and sum rounded to float32 (the engine is built
with floating-point contraction off, so there is no FMA).

Modules: ``registry`` (cases, results, the stability table), ``check`` (the common check and its
tolerances), ``cases_geometry``, ``cases_volume``, ``cases_precision`` (with ``float32_model``, the
numpy float32 model of the engine's sample positions), ``cases_limits`` (with ``rss``, the memory
measurement in a fresh interpreter), ``cases_preintegration`` (pre-integrated classification: BVH ==
naive with it on, and its error beside point samples') and ``__main__`` (the command line). Importing the package
registers every case, in that order.
"""

# registers the cases, in the stability table's order
from harness.accuracy.stress import cases_geometry, cases_volume, cases_precision, cases_limits, cases_preintegration  # noqa: F401, I001, E501
from harness.accuracy.stress.registry import (
    CASES,
    Case,
    StressResult,
    case,
    case_names,
    run_case,
    run_suite,
    stability_markdown,
    stability_table,
    write_stability_table,
)

__all__ = [
    "CASES",
    "Case",
    "StressResult",
    "case",
    "case_names",
    "run_case",
    "run_suite",
    "stability_markdown",
    "stability_table",
    "write_stability_table",
]
