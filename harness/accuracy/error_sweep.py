"""Run time against error: every builder over step, early termination, brick size, brick classification
mode and sample classification (point or pre-integrated), each point timed and measured against the float64
reference, with one Pareto front per dataset, camera and sample classification.

Method: each scene's image is rendered once by ``harness.accuracy.reference_renderer`` (midpoint rule,
step ``reference_step``, no early termination); every sweep point renders the same camera with
the engine (naive, or a builder of ``baselines.registry``) and records its time (median of
``repeats`` renders) and its error (``harness.accuracy.image_metrics``) against that reference, plus
bitwise equality with the naive image of the same step, early-termination threshold and sample
classification. The reference integrates the continuous model both classifications approximate (the
trilinear field along the ray, extinction and colour linear in value between table entries,
emission-absorption): point samples converge to it as the step shrinks, and pre-integrated segments
integrate it exactly between samples under a field linear from one sample to the next
(engine/include/bvh/render/preintegration.h). A point is on the Pareto front of its dataset, camera and
sample classification if no other point there is both at most as
slow (``frame_ms``) and at most as wrong (``rmse``), one of them strictly (Pareto optimality;
e.g. Kung, Luccio, Preparata, "On finding the maxima of a set of vectors", JACM 22(4), 1975).

Rows are plain dicts (``ROW_FIELDS``); ``write_rows`` stores them as JSON and CSV and
``harness.report.accuracy_figures.plot_runtime_vs_error`` draws them.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import engine
from baselines import obvhs, registry
from baselines.render_build import render_build
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import REFERENCE_STEP, render_reference

STEPS = (2.0, 1.0, 0.5, 0.25, 0.125)
ERTS = (None, 0.99, 0.95)
BRICK_SIZES = engine.BRICK_SIZES
MODES = tuple(engine.CLASSIFY_MODES)
CLASSIFICATIONS = engine.CLASSIFICATIONS
OBVHS_BUILDERS = ("obvhs-fastest", "obvhs-fast", "obvhs-medium", "obvhs-slow")

ROW_FIELDS = (
    "dataset",
    "dims",
    "dtype",
    "camera",
    "image",
    "builder",
    "backend",
    "mode",
    "brick_size",
    "step",
    "ert",
    "classification",
    "build_ms",
    "preintegration_ms",
    "render_ms",
    "frame_ms",
    "samples",
    "path",
    "bricks_nonempty",
    "bricks_total",
    "rmse",
    "max_abs",
    "psnr",
    "frac_off",
    "equal_to_naive",
    "pixels_differing_from_naive",
    "reference_step",
    "pareto",
)


@dataclass
class SweepScene:
    """One dataset of the sweep: voxels, placement, transfer function and named cameras.

    ``cameras`` maps a name to an engine camera, or to a function of an engine.Volume returning
    one (e.g. ``lambda v: engine.OrthoCamera.fit(v, 128, 128, (20, 30, 0))``).
    """

    name: str
    array: np.ndarray
    tf: object
    cameras: dict
    spacing: tuple = (1.0, 1.0, 1.0)
    origin: tuple = (0.0, 0.0, 0.0)


@dataclass
class SweepConfig:
    """The axes of the sweep; ``builders`` are names of ``baselines.registry`` (or ``naive``/``lbvh``)."""

    steps: tuple = STEPS
    erts: tuple = ERTS
    brick_sizes: tuple = BRICK_SIZES
    modes: tuple = MODES
    classifications: tuple = CLASSIFICATIONS
    builders: tuple = ("naive", "lbvh")
    repeats: int = 3
    reference_step: float = REFERENCE_STEP
    backend: str = "cpu"
    extra: dict = field(default_factory=dict)


def available_builders(include_obvhs: bool = True, include_embree: bool = True) -> list[str]:
    """Builders usable here: naive and lbvh always; embree if embreex imports; obvhs-* if the
    obvhs binary exists (or BVHBENCH_OBVHS_BINARY names one). Nothing is built."""
    names = ["naive", "lbvh"]
    known = set(registry.builder_names())
    if include_embree and "embree" in known:
        try:
            import embreex  # noqa: F401

            names.append("embree")
        except ImportError:
            pass
    if include_obvhs:
        prebuilt = os.environ.get("BVHBENCH_OBVHS_BINARY")
        if (prebuilt and Path(prebuilt).is_file()) or obvhs.binary_path().is_file():
            names.extend(n for n in OBVHS_BUILDERS if n in known)
    return names


def _camera(spec, volume):
    return spec(volume) if callable(spec) else spec


class _Renderer:
    """Builds one accelerator through the registry and renders with it."""

    def __init__(self, builder, volume, tf, mode):
        self.builder = builder
        self.volume, self.tf = volume, tf
        self.result = registry.build(builder, volume, tf, mode=mode)
        self.build_ms = self.result.build_ms
        self.bricks_total = volume.brick_count
        self.bricks_nonempty = self.result.bricks.count if self.result.bricks is not None else None

    def render(self, camera, step, ert, classification):
        """(image, render_ms, frame_ms, samples, path, preintegration_ms) of one frame."""
        img, info = render_build(
            self.result, self.volume, self.tf, camera, step=step, ert=ert, classification=classification
        )
        return img, info.render_ms, info.frame_ms, info.samples, info.path, info.preintegration_ms


def _timed(renderer, camera, step, ert, classification, repeats):
    """(image, median render_ms, median frame_ms, samples, path, table build ms of the first frame)."""
    runs = [renderer.render(camera, step, ert, classification) for _ in range(max(1, repeats))]
    img = runs[0][0]
    return (
        img,
        statistics.median(r[1] for r in runs),
        statistics.median(r[2] for r in runs),
        runs[0][3],
        runs[0][4],
        max(r[5] for r in runs),
    )


def run_sweep(scenes, config: SweepConfig | None = None, progress=None) -> list[dict]:
    """Rows (one per scene x camera x builder x brick size x mode x classification x step x ert; naive
    once per classification x step x ert) with time and error against each scene's float64 reference;
    Pareto marked per dataset, camera and classification. config: the sweep's axes (default SweepConfig())."""
    if config is None:
        config = SweepConfig()
    rows = []
    for scene in scenes:
        base = engine.Volume(scene.array, spacing=scene.spacing, origin=scene.origin, backend=config.backend)
        cams = {n: _camera(c, base) for n, c in scene.cameras.items()}
        t0 = time.perf_counter()
        refs = {
            n: render_reference(scene.array, scene.tf, c, scene.spacing, scene.origin, step=config.reference_step)
            for n, c in cams.items()
        }
        if progress:
            progress(f"{scene.name}: reference ({len(cams)} camera(s)) in {time.perf_counter() - t0:.1f} s")
        common = {
            "dataset": scene.name,
            "dims": "x".join(map(str, base.dims)),
            "dtype": str(scene.array.dtype),
            "backend": config.backend,
            "reference_step": config.reference_step,
        }
        naive = {}

        scene_views = (common, cams, refs, naive, config)
        rows += _sweep(_Renderer("naive", base, scene.tf, "range"), "naive", None, None, *scene_views)
        for builder in config.builders:
            if builder == "naive":
                continue
            for bs in config.brick_sizes:
                vol = engine.Volume(
                    scene.array, spacing=scene.spacing, origin=scene.origin, brick_size=bs, backend=config.backend
                )
                for mode in config.modes:
                    rows += _sweep(_Renderer(builder, vol, scene.tf, mode), builder, mode, bs, *scene_views)
                    if progress:
                        progress(f"{scene.name}: {builder} brick {bs} {mode} done")
    return pareto_front(rows)


def _sweep(renderer, builder, mode, brick_size, common, cams, refs, naive, config) -> list[dict]:
    """Rows of one renderer over a scene's cameras, classifications, steps and early-termination settings;
    ``naive`` collects (and supplies) the first renderer's images as the equality reference."""
    rows = []
    for cam_name, cam in cams.items():
        for view in itertools.product(config.classifications, config.steps, config.erts):
            classification, step, ert = view
            img, rms, fms, samples, path, table_ms = _timed(renderer, cam, step, ert, classification, config.repeats)
            naive.setdefault((cam_name, view), img)
            point = {
                "camera": cam_name,
                "image": f"{cam.width}x{cam.height}",
                "builder": builder,
                "mode": mode,
                "brick_size": brick_size,
                "step": step,
                "ert": ert,
                "classification": classification,
                "build_ms": float(renderer.build_ms),
                "render_ms": float(rms),
                "frame_ms": float(fms),
                "preintegration_ms": float(table_ms),
                "samples": int(samples),
                "path": path,
                "bricks_nonempty": renderer.bricks_nonempty,
                "bricks_total": renderer.bricks_total,
            }
            rows.append(_row(common, point, img, refs[cam_name], naive[cam_name, view]))
    return rows


def _row(common, point, img, ref, naive_img):
    """A sweep row: the scene's fields, the point's, its error against the reference and its equality with naive."""
    err = image_error(img, ref)
    differing = int(np.count_nonzero(np.any(img != naive_img, axis=-1)))
    return {
        **common,
        **point,
        "rmse": err.rmse,
        "max_abs": err.max_abs,
        "psnr": err.psnr,
        "frac_off": err.frac_off,
        "equal_to_naive": differing == 0,
        "pixels_differing_from_naive": differing,
        "pareto": False,
    }


def pareto_front(rows, x: str = "frame_ms", y: str = "rmse", by=("dataset", "camera", "classification")) -> list[dict]:
    """Sets ``row["pareto"]``: True where no row of the same group (``by``) has x <= and y <=
    with one of them strictly smaller (both minimised); returns the rows."""
    groups = {}
    for r in rows:
        groups.setdefault(
            tuple(r.get(k, engine.DEFAULT_CLASSIFICATION if k == "classification" else None) for k in by), []
        ).append(r)
    for members in groups.values():
        order = sorted(members, key=lambda r: (r[x], r[y]))
        best = math.inf
        for r in order:
            r["pareto"] = False
        i = 0
        while i < len(order):
            j = i
            while j < len(order) and order[j][x] == order[i][x]:
                j += 1
            tie = order[i:j]
            low = min(t[y] for t in tie)
            if low < best:
                for t in tie:
                    t["pareto"] = t[y] == low
                best = low
            i = j
    return rows


def pareto_rows(rows) -> list[dict]:
    """The rows on a Pareto front, by dataset, camera, classification and time."""
    return sorted(
        (r for r in rows if r["pareto"]),
        key=lambda r: (
            r["dataset"],
            r["camera"],
            r.get("classification", engine.DEFAULT_CLASSIFICATION),
            r["frame_ms"],
        ),
    )


def write_rows(rows, json_path=None, csv_path=None) -> None:
    """Writes rows as a JSON list and/or a CSV table (columns ``ROW_FIELDS``; None as empty)."""
    if json_path is not None:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(
            json.dumps([{k: _plain(r.get(k)) for k in ROW_FIELDS} for r in rows], indent=1) + "\n"
        )
    if csv_path is not None:
        Path(csv_path).parent.mkdir(parents=True, exist_ok=True)
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=ROW_FIELDS)
            w.writeheader()
            for r in rows:
                w.writerow({k: "" if r.get(k) is None else r.get(k) for k in ROW_FIELDS})


def read_rows(json_path) -> list[dict]:
    """Rows written by ``write_rows`` (JSON), with inf restored."""
    rows = json.loads(Path(json_path).read_text())
    for r in rows:
        for k in ("psnr", "rmse", "max_abs"):
            if isinstance(r.get(k), str):
                r[k] = float(r[k])
    return rows


def _plain(v):
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, np.generic):
        return v.item()
    return v
