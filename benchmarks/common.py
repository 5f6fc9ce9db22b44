"""What every benchmark shares: the median/IQR of repeats, the machine record, the JSON envelope (the format is
described in the package docstring, `benchmarks/__init__.py`), the render benchmarks' common options and their
per-ray counter columns."""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
from pathlib import Path

import numpy as np

import engine
from harness.run.machine_info import commit_info, machine_info

FORMAT = 1  # the envelope's version; files written before it have no "format" key


def median(values) -> float:
    """The median of `values` as a float, NaN for none."""
    values = list(values)
    return float(statistics.median(values)) if values else float("nan")


def median_iqr(values) -> tuple[float, float]:
    """(median, interquartile range) of `values` as floats, (NaN, NaN) for none."""
    values = list(values)
    if not values:
        return float("nan"), float("nan")
    q1, q3 = np.percentile(values, [25, 75])
    return median(values), float(q3 - q1)


def machine_record(backend: str | None = None) -> dict:
    """The machine a benchmark ran on: the results store's machine fields (host, CPU, threads, GPU, driver,
    machine_id), the platform string and, for `backend`, the engine's `device_info` (backend, device,
    threads), the keys the engine benchmarks wrote before the envelope."""
    record = {**machine_info(), "platform": platform.platform(), "python": sys.version.split()[0]}
    if backend is not None:
        record.update(engine.device_info(backend))
    return record


def envelope(bench: str, payload: dict, backend: str | None = None, argv: list[str] | None = None) -> dict:
    """The JSON envelope of one benchmark run: `bench`, `format`, `command`, `machine`, `commit`, `dirty`,
    then the benchmark's own keys (`payload`, which must not reuse those names)."""
    clash = sorted(set(payload) & {"bench", "format", "command", "machine", "commit", "dirty"})
    if clash:
        raise ValueError(f"payload keys {clash} are the envelope's")
    return {
        "bench": bench,
        "format": FORMAT,
        "command": " ".join(sys.argv if argv is None else argv),
        "machine": machine_record(backend),
        **commit_info(),
        **payload,
    }


def write_json(path, bench: str, payload: dict, backend: str | None = None, indent: int = 2) -> Path:
    """Writes `envelope(bench, payload, backend)` to `path` (parents created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(envelope(bench, payload, backend), indent=indent, default=_jsonable) + "\n")
    return path


def _jsonable(value):
    """numpy scalars and arrays, paths and other objects as JSON values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


# The header of the per-ray counter columns in the benchmarks' tables (per_ray_cells writes the cells).
PER_RAY_HEADER = f"{'fetch/ray':>9} {'tests/ray':>9} {'leaves/ray':>10} {'samples/ray':>11}"


def per_ray_cells(per_ray: dict) -> str:
    """A render's per-ray counters (node fetches, box tests, leaves, samples) as cells under PER_RAY_HEADER."""
    pr = per_ray
    return f"{pr['fetches']:>9.1f} {pr['box_tests']:>9.1f} {pr['leaves']:>10.2f} {pr['samples']:>11.1f}"


def benchmark_parser(
    doc: str, *, sizes: list[int], image: int, repeats: int, backend: str | None = "cpu", sizes_help: str | None = None
) -> argparse.ArgumentParser:
    """The parser of a render benchmark: `doc`'s first line as its description and the options those scripts share,
    at the script's defaults: --backend (one of engine.BACKENDS; none if `backend` is None), --sizes (n-body edge
    lengths), --image (pixels per side) and --repeats."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    if backend is not None:
        ap.add_argument("--backend", default=backend, choices=engine.BACKENDS)
    ap.add_argument("--sizes", type=int, nargs="+", default=sizes, help=sizes_help)
    ap.add_argument("--image", type=int, default=image)
    ap.add_argument("--repeats", type=int, default=repeats)
    return ap
