"""The stress-case registry: a case is a zero-argument function returning a `StressResult`,
registered with `@case(name)`; `run_suite` runs them and the stability table is written from the results."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class StressResult:
    """Outcome of one stress case: what was expected, what happened, and the measurements."""

    case: str
    expectation: str
    result: str
    passed: bool
    details: dict = field(default_factory=dict)

    def row(self) -> dict:
        """The stability-table row (case, expectation, result, passed)."""
        return {"case": self.case, "expectation": self.expectation, "result": self.result, "passed": self.passed}


@dataclass(frozen=True)
class Case:
    """A registered stress case; ``slow`` ones are left out of the default run."""

    name: str
    run: Callable[[], StressResult]
    slow: bool = False


CASES: dict[str, Case] = {}


def case(name: str, slow: bool = False):
    """Decorator: registers a zero-argument function returning a StressResult under ``name``."""

    def wrap(fn):
        if name in CASES:
            raise ValueError(f"stress case {name!r} is registered twice")
        CASES[name] = Case(name, fn, slow)
        return fn

    return wrap


def fast_and_slow(run: Callable[[str, int], StressResult], fast: tuple[str, int], slow: tuple[str, int]) -> None:
    """Registers one check at two sizes: `run(name, size)` as the case `fast` = (name, size) of the default
    run and as the `slow` one, left out of it."""
    for (name, size), is_slow in ((fast, False), (slow, True)):
        case(name, slow=is_slow)(lambda name=name, size=size: run(name, size))


def case_names(include_slow: bool = False) -> list[str]:
    """Names of the registered cases, in registration order."""
    return [c.name for c in CASES.values() if include_slow or not c.slow]


def run_case(name: str) -> StressResult:
    """Runs one case; an unexpected exception becomes a failed result that names it."""
    if name not in CASES:
        raise ValueError(f"unknown stress case {name!r}; known: {', '.join(CASES)}")
    try:
        return CASES[name].run()
    except Exception as err:  # a crash is a result of the suite, recorded, not raised
        return StressResult(
            name,
            "defined result or clear error",
            f"crashed: {type(err).__name__}: {err}",
            False,
            {"exception": repr(err)},
        )


def run_suite(include_slow: bool = False, names=None) -> list[StressResult]:
    """Runs the named cases (default: every registered one, slow ones only if asked)."""
    return [run_case(n) for n in (names or case_names(include_slow))]


def stability_table(results) -> list[dict]:
    """Rows (case, expectation, result, passed) of results."""
    return [r.row() for r in results]


def write_stability_table(results, json_path, md_path=None) -> None:
    """Writes the stability table (and every case's details) as JSON, and as Markdown if asked."""
    json_path = Path(json_path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"rows": stability_table(results), "details": {r.case: r.details for r in results}}
    json_path.write_text(json.dumps(_jsonable(payload), indent=1, allow_nan=True) + "\n")
    if md_path is not None:
        Path(md_path).write_text(stability_markdown(results))


def stability_markdown(results) -> str:
    """The stability table as a Markdown table."""
    lines = ["| case | expectation | result | passed |", "|---|---|---|---|"]
    for r in results:
        cells = [r.case, r.expectation, r.result, "yes" if r.passed else "**no**"]
        lines.append("| " + " | ".join(c.replace("|", "\\|").replace("\n", " ") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else str(v)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value
