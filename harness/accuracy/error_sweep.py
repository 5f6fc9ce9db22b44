"""Run time against error: every builder over step, early termination, brick size and classification
mode, each point timed and measured against the float64 reference, with the Pareto front per dataset.

Method: each scene's image is rendered once by ``harness.accuracy.reference_renderer`` (midpoint rule,
step ``reference_step``, no early termination); every sweep point renders the same camera with
the engine (naive, or a builder of ``baselines.registry``) and records its time (median of
``repeats`` renders) and its error (``harness.accuracy.image_metrics``) against that reference, plus
bitwise equality with the naive image of the same step and early-termination threshold. A point
is on the Pareto front of its dataset and camera if no other point there is both at most as
slow (``frame_ms``) and at most as wrong (``rmse``), one of them strictly (Pareto optimality;
e.g. Kung, Luccio, Preparata, "On finding the maxima of a set of vectors", JACM 22(4), 1975).

Rows are plain dicts (``ROW_FIELDS``); ``write_rows`` stores them as JSON and CSV and
``harness.report.accuracy_figures.plot_runtime_vs_error`` draws them.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import engine
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import REFERENCE_STEP, render_reference

STEPS = (2.0, 1.0, 0.5, 0.25, 0.125)
ERTS = (None, 0.99, 0.95)
BRICK_SIZES = engine.BRICK_SIZES
MODES = tuple(engine.CLASSIFY_MODES)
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
    "build_ms",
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
    builders: tuple = ("naive", "lbvh")
    repeats: int = 3
    reference_step: float = REFERENCE_STEP
    backend: str = "cpu"
    extra: dict = field(default_factory=dict)


def available_builders(include_obvhs: bool = True, include_embree: bool = True) -> list[str]:
    """Builders usable here: naive and lbvh always; embree if embreex imports; obvhs-* if the
    obvhs binary exists (or BVHBENCH_OBVHS_BINARY names one). Nothing is built."""
    names = ["naive", "lbvh"]
    try:
        from baselines import registry
    except ImportError:
        return names
    known = set(registry.builder_names())
    if include_embree and "embree" in known:
        try:
            import embreex  # noqa: F401

            names.append("embree")
        except ImportError:
            pass
    if include_obvhs:
        import os

        from baselines import obvhs

        prebuilt = os.environ.get("BVHBENCH_OBVHS_BINARY")
        if (prebuilt and Path(prebuilt).is_file()) or obvhs.binary_path().is_file():
            names.extend(n for n in OBVHS_BUILDERS if n in known)
    return names


def _camera(spec, volume):
    return spec(volume) if callable(spec) else spec


class _Renderer:
    """Builds one accelerator and renders with it (the registry's builders, or the engine's own)."""

    def __init__(self, builder, volume, tf, mode):
        self.builder = builder
        self.volume, self.tf = volume, tf
        self.result = None
        self.build_ms = 0.0
        self.bricks_nonempty, self.bricks_total = None, volume.brick_count
        try:
            from baselines import registry
        except ImportError:
            registry = None
        if registry is not None:
            self.result = registry.build(builder, volume, tf, mode=mode)
            self.build_ms = self.result.build_ms
            if self.result.bricks is not None:
                self.bricks_nonempty = self.result.bricks.count
        elif builder == "lbvh":
            self.tree, info = engine.build_lbvh(volume, tf, mode=mode, cache=False)
            self.build_ms = info.total_ms
            self.bricks_nonempty = info.bricks_nonempty
        elif builder != "naive":
            raise RuntimeError(f"builder {builder!r} needs the baselines package")

    def render(self, camera, step, ert):
        """(image, render_ms, frame_ms, samples, path) of one frame."""
        if self.result is not None:
            from baselines.render_build import render_build

            img, info = render_build(self.result, self.volume, self.tf, camera, step=step, ert=ert)
            return img, info["render_ms"], info["frame_ms"], info["samples"], info["path"]
        accel = None if self.builder == "naive" else self.tree
        img, info = engine.render(self.volume, self.tf, camera, accel, step=step, ert=ert)
        return img, info.ms, info.ms, info.samples, info.path


def _timed(renderer, camera, step, ert, repeats):
    runs = [renderer.render(camera, step, ert) for _ in range(max(1, repeats))]
    img = runs[0][0]
    return (img, statistics.median(r[1] for r in runs), statistics.median(r[2] for r in runs), runs[0][3], runs[0][4])


def run_sweep(scenes, config: SweepConfig | None = None, progress=None) -> list[dict]:
    """Rows (one per scene x camera x builder x brick size x mode x step x ert; naive once per
    step x ert) with time and error against each scene's float64 reference; Pareto marked.
    config: the sweep's axes (default SweepConfig())."""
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
        renderer = _Renderer("naive", base, scene.tf, "range")
        for cam_name, cam in cams.items():
            for step in config.steps:
                for ert in config.erts:
                    img, rms, fms, samples, path = _timed(renderer, cam, step, ert, config.repeats)
                    naive[cam_name, step, ert] = img
                    rows.append(
                        _row(
                            common,
                            cam_name,
                            cam,
                            "naive",
                            None,
                            None,
                            step,
                            ert,
                            0.0,
                            rms,
                            fms,
                            samples,
                            path,
                            None,
                            base.brick_count,
                            img,
                            refs[cam_name],
                            img,
                        )
                    )
        for builder in config.builders:
            if builder == "naive":
                continue
            for bs in config.brick_sizes:
                vol = engine.Volume(
                    scene.array, spacing=scene.spacing, origin=scene.origin, brick_size=bs, backend=config.backend
                )
                for mode in config.modes:
                    r = _Renderer(builder, vol, scene.tf, mode)
                    for cam_name, cam in cams.items():
                        for step in config.steps:
                            for ert in config.erts:
                                img, rms, fms, samples, path = _timed(r, cam, step, ert, config.repeats)
                                rows.append(
                                    _row(
                                        common,
                                        cam_name,
                                        cam,
                                        builder,
                                        mode,
                                        bs,
                                        step,
                                        ert,
                                        r.build_ms,
                                        rms,
                                        fms,
                                        samples,
                                        path,
                                        r.bricks_nonempty,
                                        r.bricks_total,
                                        img,
                                        refs[cam_name],
                                        naive[cam_name, step, ert],
                                    )
                                )
                    if progress:
                        progress(f"{scene.name}: {builder} brick {bs} {mode} done")
    return pareto_front(rows)


def _row(
    common,
    cam_name,
    cam,
    builder,
    mode,
    bs,
    step,
    ert,
    build_ms,
    render_ms,
    frame_ms,
    samples,
    path,
    nonempty,
    total,
    img,
    ref,
    naive_img,
):
    err = image_error(img, ref)
    differing = int(np.count_nonzero(np.any(img != naive_img, axis=-1)))
    return {
        **common,
        "camera": cam_name,
        "image": f"{cam.width}x{cam.height}",
        "builder": builder,
        "mode": mode,
        "brick_size": bs,
        "step": step,
        "ert": ert,
        "build_ms": float(build_ms),
        "render_ms": float(render_ms),
        "frame_ms": float(frame_ms),
        "samples": int(samples),
        "path": path,
        "bricks_nonempty": nonempty,
        "bricks_total": total,
        "rmse": err.rmse,
        "max_abs": err.max_abs,
        "psnr": err.psnr,
        "frac_off": err.frac_off,
        "equal_to_naive": differing == 0,
        "pixels_differing_from_naive": differing,
        "pareto": False,
    }


def pareto_front(rows, x: str = "frame_ms", y: str = "rmse", by=("dataset", "camera")) -> list[dict]:
    """Sets ``row["pareto"]``: True where no row of the same group (``by``) has x <= and y <=
    with one of them strictly smaller (both minimised); returns the rows."""
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in by), []).append(r)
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
    """The rows on a Pareto front, by dataset, camera and time."""
    return sorted((r for r in rows if r["pareto"]), key=lambda r: (r["dataset"], r["camera"], r["frame_ms"]))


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
