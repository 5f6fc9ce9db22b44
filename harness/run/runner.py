"""The runner: measures every configuration of a suite and appends one row per (configuration, repeat).

Order of work: each volume is read from the dataset cache (generated first, when missing, in a
child process, so the measuring process never runs the generators' thread pools), uploaded once
per backend and brick size, and each transfer function made once; those set-up times are
recorded (``generate_s``, ``upload_ms``) but never inside a measured frame. For every view the
naive image is the reference: measured first when naive is part of the suite, else rendered
once untimed. A measured frame is what the paper times per transfer-function change: the
builder's build (``build_ms``, the phases in ``phase_*_ms``) plus one render (``render_ms``; for
Embree also its brick enumeration, ``enumerate_ms``); ``frame_ms`` is their sum. Every repeat's
image is compared with the reference bit for bit (the vtk-fixed-point reference row's by PSNR instead,
harness.run.vtk_row). The configurations of one view (every builder
and mode) are measured interleaved, one frame of each per round (harness.run.timing.measure_interleaved).

Rows are flushed to the results store at least every ``FLUSH_SECONDS`` and when the run ends
or is interrupted, so an interrupted run resumes where it stopped; configurations measured
before for the same commit and machine are skipped unless ``force``.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
import uuid
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

import engine
from baselines import embree_sah, obvhs, registry, vtk_fixed_point
from baselines.render_build import render_build
from baselines.vtk_fixed_point import NAME as VTK_FIXED_POINT
from datasets_gen import cache, presets
from engine.vocabulary import DEFAULT_MODE
from harness.accuracy.image_compare import compare_images, save_difference_png, save_render_png
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference
from harness.run.machine_info import commit_info, machine_info
from harness.run.result_row import render_counters
from harness.run.results_store import STATUS_ERROR, STATUS_OK, STATUS_UNAVAILABLE, ResultsStore
from harness.run.suite import Configuration, Suite
from harness.run.timing import measure_interleaved
from harness.run.vtk_row import VtkRows

FLUSH_SECONDS = 10.0
TREE_STAT_COLUMNS = (
    "nodes",
    "leaves",
    "max_depth",
    "sah_cost",
    "separable",
    "overlapping_fraction",
    "disjoint_leaves",
    "tree_shape",
    "width",
    "wide_nodes",
    "wide_leaves",
    "wide_max_depth",
    "wide_sah_cost",
    "mean_children",
    "merged_leaves",
    "max_radius",
    "mean_empty_radius",
)
RENDERS_DIR, DIFFS_DIR, TREES_DIR = "renders", "diffs", "trees"
MAX_SAVED_TREE_BRICKS = 500_000  # larger builds are not saved for the 3-D view (file size, pyvista time)


@dataclass
class RunSummary:
    """What a run did: configurations planned, skipped, measured, failed, not available (an optional external
    reference not installed here: no failure), and the rows written."""

    run_id: str
    planned: int = 0
    skipped: int = 0
    measured: int = 0
    failed: int = 0
    unavailable: int = 0
    rows: int = 0
    interrupted: bool = False
    errors: list = field(default_factory=list)
    unavailable_reasons: list = field(default_factory=list)  # (label, reason) per configuration not available


def new_run_id() -> str:
    """A fresh run id: the start time and a random suffix."""
    return f"{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:6]}"


def _slug(text: str) -> str:
    """File-name-safe version of a label."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_")


class _Flusher:
    """Buffers rows and appends them to the store every FLUSH_SECONDS (and on close)."""

    def __init__(self, store: ResultsStore):
        self.store, self.buffer, self.last, self.written = store, [], time.monotonic(), 0

    def add(self, rows: list[dict]) -> None:
        """Buffers rows; appends the buffer to the store when FLUSH_SECONDS have passed."""
        self.buffer.extend(rows)
        if time.monotonic() - self.last >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Appends the buffered rows to the store now."""
        if self.buffer:
            self.store.append(self.buffer)
            self.written += len(self.buffer)
            self.buffer = []
        self.last = time.monotonic()


def _camera(config: Configuration, volume):
    """The engine camera of a configuration's view."""
    cls = engine.OrthoCamera if config.camera == "ortho" else engine.PerspectiveCamera
    return cls.fit(volume, config.width, config.height, rotation=config.rotation)


def _tree_rows(result) -> dict:
    """Tree-quality and brick-count fields of a build result."""
    stats = dict(result.stats or {})
    out = {k: stats.get(k) for k in TREE_STAT_COLUMNS}
    out["depth_histogram"] = json.dumps(stats.get("depth_histogram")) if "depth_histogram" in stats else None
    out["bricks_nonempty"] = result.bricks.count if result.bricks is not None else None
    out["build_phases"] = json.dumps(list(result.build_phases))
    return out


def _save_tree(result, path: Path) -> Path | None:
    """Writes the brick boxes and, for tree builders, node boxes, node depths and each brick's position in
    leaf order as .npz (the input of harness.report.leaves_view); None if the build has no bricks."""
    if result.bricks is None:
        return None
    brick_lo, brick_hi = result.bricks.boxes()
    arrays = {"brick_lo": brick_lo, "brick_hi": brick_hi, "dims": np.array(result.bricks.dims)}
    if isinstance(result.accelerator, engine.Tree) and result.accelerator.node_count:
        a = result.accelerator.arrays
        left, right = a["left"].astype(np.int64), a["right"].astype(np.int64)
        leaves = np.flatnonzero(right < 0)
        leaves = leaves[np.argsort(left[leaves], kind="stable")]
        counts = -right[leaves]
        starts = np.repeat(left[leaves], counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        leaf_order = np.zeros(result.bricks.count, dtype=np.int32)
        leaf_order[a["prims"][starts + offsets]] = np.repeat(np.arange(leaves.size, dtype=np.int32), counts)
        arrays.update(
            node_lo=a["lo"], node_hi=a["hi"], node_depth=result.accelerator.stats.node_depths, leaf_order=leaf_order
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return path


class _ViewReference:
    """The naive image of one view: the equality reference of every configuration of the view."""

    def __init__(self):
        self.image = None


@dataclass
class _ErrorReference:
    """Float64 reference colours of a fixed sample of pixels of one optical view (any step, ert or backend)."""

    pixels: np.ndarray
    colours: np.ndarray
    step: float


class Runner:
    """Measures a suite's configurations into a results store under `out_dir`."""

    def __init__(
        self,
        suite: Suite,
        out_dir: str | Path,
        stride: int = 1,
        force: bool = False,
        progress: bool = True,
        log=print,
        backends: list[str] | None = None,
    ):
        self.suite, self.out_dir, self.stride, self.force = suite, Path(out_dir), stride, force
        self.progress, self.log, self.backends = progress, log, backends
        self.store = ResultsStore(self.out_dir)
        self.report = dict(suite.report)
        self.accuracy = dict(suite.accuracy)
        self.gallery_views = int(self.report.get("gallery_views", 3))
        self.max_difference_images = int(self.report.get("max_difference_images", 24))
        self.difference_images = 0
        self.saved_trees: set = set()
        self.gallery_counts: dict = {}
        self.error_views: dict = {}
        self.error_references: dict = {}
        self.vtk_rows = VtkRows()

    def run(self) -> RunSummary:
        """Runs every configuration not yet measured; returns the summary (rows are in the store)."""
        summary = RunSummary(run_id=new_run_id())
        configs = self.suite.configurations(self.stride, self.backends)
        summary.planned = len(configs)
        if not configs:
            return summary
        self.machine, self.commit = machine_info(), commit_info()
        self.store.remove_temporaries()
        done = set() if self.force else self.store.measured_keys(self.commit["commit"], self.machine["machine_id"])
        todo = [c for c in configs if c.key not in done]
        summary.skipped = len(configs) - len(todo)
        if summary.skipped:
            self.log(
                f"skipping {summary.skipped} configurations already measured at commit "
                f"{self.commit['commit'][:10]} on this machine (use --force to measure again)"
            )
        flusher = _Flusher(self.store)
        bar = None
        try:
            # Set-up (the obvhs cargo build) before the bar exists, so it neither sits at 0 nor skews the ETA.
            todo = self._prepare_builders(todo, flusher, None, summary)
            bar = self._bar(len(todo))
            self._measure_prepared(todo, flusher, bar, summary)
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            flusher.flush()
            if bar is not None:
                bar.close()
        summary.rows = flusher.written
        if not summary.interrupted:
            self.store.compact()
        return summary

    def measure(self, configs: list[Configuration], sink, bar, summary: RunSummary) -> None:
        """Measures `configs` in suite order with self.machine and self.commit set, handing each configuration's
        rows to sink.add (a _Flusher, or a cluster task's collector) and advancing `bar` (or None) per configuration."""
        self._measure_prepared(self._prepare_builders(configs, sink, bar, summary), sink, bar, summary)

    def _measure_prepared(self, configs: list[Configuration], sink, bar, summary: RunSummary) -> None:
        """measure() after the builders' set-up: volume by volume, in suite order; closes the VTK renderers."""
        try:
            for volume_key, by_volume in _group(configs, lambda c: c.volume_key).items():
                self._run_volume(volume_key, by_volume, sink, bar, summary)
        finally:
            self.vtk_rows.close()

    def _prepare_builders(self, configs, flusher, bar, summary) -> list:
        """Set-up outside every measurement: compiles the embree-sah helper and builds the obvhs binary (cargo)
        on first use when the suite needs them. Configurations of a builder whose set-up fails get an error row
        with the reason; returns the others. The vtk-fixed-point row needs VTK's offscreen window (probed once): where
        vtk is not installed (it is optional), its configurations are recorded as not available, with the reason, and
        the run is not failed by them; where it is installed and the probe fails, they are error rows."""
        if any(c.builder.name == VTK_FIXED_POINT for c in configs):
            probe = vtk_fixed_point.probe_offscreen()  # a module attribute: tests replace it
            if not probe.ok:
                vtk_configs = [c for c in configs if c.builder.name == VTK_FIXED_POINT]
                status = STATUS_ERROR if probe.installed else STATUS_UNAVAILABLE
                self._fail_all(vtk_configs, f"VTK reference unavailable: {probe.reason}", flusher, bar, summary, status)
                configs = [c for c in configs if c.builder.name != VTK_FIXED_POINT]
        if any(c.builder.name == "embree-sah" for c in configs):
            try:
                embree_sah.ensure_library()
            except Exception as err:
                failed = [c for c in configs if c.builder.name == "embree-sah"]
                self._fail_all(
                    failed, f"Embree builder helper unavailable: {type(err).__name__}: {err}", flusher, bar, summary
                )
                configs = [c for c in configs if c.builder.name != "embree-sah"]
        if not any(c.builder.name.startswith("obvhs") for c in configs):
            return configs
        started = time.perf_counter()
        if obvhs.needs_build():
            self.log("building the obvhs baseline with cargo (first use only; about a minute on two cores) ...")
        try:
            path = obvhs.ensure_binary()
        except Exception as err:
            failed = [c for c in configs if c.builder.name.startswith("obvhs")]
            self._fail_all(failed, f"obvhs binary unavailable: {type(err).__name__}: {err}", flusher, bar, summary)
            return [c for c in configs if not c.builder.name.startswith("obvhs")]
        self.log(f"obvhs binary ready in {time.perf_counter() - started:.1f} s: {path}")
        return configs

    def _bar(self, total: int):
        """A tqdm progress bar over configurations (None when progress is off)."""
        if not self.progress:
            return None
        return tqdm(total=total, unit="config", desc=self.suite.name, dynamic_ncols=True)

    def _base_row(self, summary: RunSummary, config: Configuration) -> dict:
        """Identity, machine and commit fields shared by a configuration's rows."""
        return {
            "run_id": summary.run_id,
            "suite": self.suite.name,
            "config_key": config.key,
            **config.fields(),
            **self.machine,
            "commit": self.commit["commit"],
            "dirty": self.commit["dirty"],
            "timing_policy": json.dumps(asdict(self.suite.timing), sort_keys=True),
        }

    def _run_volume(self, volume_key, configs, flusher, bar, summary) -> None:
        """Generates or loads one volume, then runs its configurations backend by backend."""
        dataset, size, dtype, seed = volume_key
        started = time.perf_counter()
        try:
            data = cache.lookup(dataset, size, dtype, seed)
            if data is None:
                data = _generate_in_child(dataset, size, dtype, seed, self.log, self.progress)
        except Exception as err:  # a volume that cannot be made fails all its configurations, with the reason
            self._fail_all(configs, f"volume {dataset} {size}^3: {type(err).__name__}: {err}", flusher, bar, summary)
            return
        generate_s = time.perf_counter() - started
        self.log(f"volume {dataset} {size}^3 {dtype} (seed {seed}) ready in {generate_s:.1f} s")
        for (backend, brick_size), group in _group(configs, lambda c: (c.backend, c.brick_size)).items():
            try:
                volume = engine.Volume(data.array, data.spacing, data.origin, brick_size=brick_size, backend=backend)
            except Exception as err:
                self._fail_all(group, f"upload to {backend}: {type(err).__name__}: {err}", flusher, bar, summary)
                continue
            setup = {
                "dims": "x".join(str(d) for d in volume.dims),
                "generate_s": generate_s,
                "upload_ms": volume.upload_ms,
                "ranges_ms": volume.ranges_ms,
                "bricks_total": volume.brick_count,
            }
            for tf_name, by_tf in _group(group, lambda c: c.tf).items():
                try:
                    tf = self._transfer_function(dataset, tf_name, dtype)
                except Exception as err:
                    self._fail_all(
                        by_tf, f"transfer function {tf_name!r}: {type(err).__name__}: {err}", flusher, bar, summary
                    )
                    continue
                for view in _group(by_tf, lambda c: c.view_key).values():
                    self._run_view(view, data, volume, tf, setup, flusher, bar, summary)
            del volume

    @staticmethod
    def _transfer_function(dataset: str, preset: str, dtype: str):
        """The engine transfer function of a dataset preset."""
        p = presets.get(dataset, preset, dtype)
        return engine.TransferFunction(p.table, p.domain)

    def _run_view(self, configs, data, volume, tf, setup, flusher, bar, summary) -> None:
        """Runs one view's configurations, naive first, comparing every image to the naive reference."""
        configs = sorted(configs, key=lambda c: c.builder.name != "naive")
        first = configs[0]
        camera = _camera(first, volume)
        ref = _ViewReference()
        if first.builder.name != "naive":
            try:
                ref.image = self._naive_image(first, volume, tf, camera)
            except Exception as err:
                self._fail_all(configs, f"naive reference render: {type(err).__name__}: {err}", flusher, bar, summary)
                return
        if bar is not None:
            bar.set_postfix_str(f"{first.label} and {len(configs) - 1} more, interleaved", refresh=False)
        prepared = [self._config_frame(config, data, volume, tf, camera, ref, setup, summary) for config in configs]
        measurements = measure_interleaved([frame for frame, _, _ in prepared], self.suite.timing)
        for config, (_, state, base), measurement in zip(configs, prepared, measurements):
            base["interleaved"] = len(configs)
            flusher.add(self._config_rows(config, data, tf, camera, ref, state, base, measurement, summary))
            if bar is not None:
                bar.update(1)

    @staticmethod
    def _naive_image(config, volume, tf, camera):
        """The untimed naive render of a view."""
        image, _ = engine.render(
            volume, tf, camera, step=config.step, ert=config.ert or None, classification=config.classification
        )
        return image

    def _config_frame(self, config, data, volume, tf, camera, ref, setup, summary):
        """(frame, state, base row) of one configuration: the measured frame function, the first repeat's image
        and build it keeps in state, and the identity fields of its rows."""
        base = {**self._base_row(summary, config), **setup}
        if config.builder.name == VTK_FIXED_POINT:
            return (*self.vtk_rows.config_frame(config, data, tf, camera, ref), base)
        # the pre-integrated table is built on the first frame (a TF change) and reused while the TF stays
        state = {"image": None, "result": None, "diff_saved": None, "preintegration_ms": 0.0}

        def frame() -> dict:
            """One measured frame: build, render, compare with the reference; returns the repeat's fields."""
            result = registry.build(
                config.builder.name, volume, tf, mode=config.mode or DEFAULT_MODE, **config.builder.options_dict()
            )
            image, info = render_build(
                result,
                volume,
                tf,
                camera,
                step=config.step,
                ert=config.ert or None,
                classification=config.classification,
            )
            state["preintegration_ms"] = state["preintegration_ms"] or info.preintegration_ms
            if ref.image is None:
                ref.image = image
            comparison = compare_images(image, ref.image)
            if state["image"] is None:
                state["image"], state["result"] = image, result
            if not comparison.bitwise_equal and state["diff_saved"] is None:
                state["diff_saved"] = self._save_difference(config, image, ref.image)
            return {
                "build_ms": result.build_ms,
                "render_ms": info.render_ms,
                "enumerate_ms": info.enumerate_ms,
                "frame_ms": result.build_ms + info.frame_ms,
                **{f"phase_{k}_ms": float(v) for k, v in result.timings_ms.items()},
                **_tree_rows(result),
                "render_path": info.path,
                **render_counters(info),
                "render_choice": info.choice,
                "cost_naive": info.cost_naive,
                "cost_bvh": info.cost_bvh,
                **comparison.as_row(),
            }

        return frame, state, base

    def _config_rows(self, config, data, tf, camera, ref, state, base, measurement, summary) -> list[dict]:
        """A measured configuration's rows (one per repeat), or one error row when its frame raised."""
        if isinstance(measurement, Exception):
            err = measurement
            summary.failed += 1
            message = f"{type(err).__name__}: {err}"
            summary.errors.append((config.label, message))
            return [
                {
                    **base,
                    "repeat": 0,
                    "status": STATUS_ERROR,
                    "error": message,
                    "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                }
            ]
        summary.measured += 1
        extras = {
            "render_png": self._save_gallery(config, ref.image),
            "diff_png": state["diff_saved"],
            "tree_npz": self._save_tree_once(config, state["result"]),
            "preintegration_ms": state.get("preintegration_ms", 0.0),
            **self._reference_error(config, data, tf, camera, ref, state["image"]),
        }
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
        return [
            {
                **base,
                **extras,
                **values,
                "repeat": i,
                "repeats": len(measurement.repeats),
                "warmup": measurement.warmup,
                "stop_reason": measurement.stop_reason,
                "wall_s": measurement.wall_s,
                "status": STATUS_OK,
                "error": None,
                "measured_at": stamp,
            }
            for i, values in enumerate(measurement.repeats)
        ]

    def _fail_all(self, configs, message, flusher, bar, summary, status: str = STATUS_ERROR) -> None:
        """Records one error row per configuration with the shared reason (with STATUS_UNAVAILABLE: one row saying
        the configuration is not available here, counted in summary.unavailable instead of summary.failed)."""
        rows = []
        for config in configs:
            rows.append(
                {
                    **self._base_row(summary, config),
                    "repeat": 0,
                    "status": status,
                    "error": message,
                    "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                }
            )
            if status == STATUS_UNAVAILABLE:
                summary.unavailable += 1
                summary.unavailable_reasons.append((config.label, message))
            else:
                summary.failed += 1
                summary.errors.append((config.label, message))
            if bar is not None:
                bar.update(1)
        flusher.add(rows)

    def _save_gallery(self, config, image) -> str | None:
        """Saves the view's reference render for the gallery (first gallery_views views per scene); rel. path."""
        rx, ry, rz = config.rotation
        view_id = _slug(
            f"{config.dataset}{config.size}-{config.tf}-{config.backend}-b{config.brick_size}-"
            f"s{config.step:g}-{config.width}x{config.height}-{config.camera}-r{rx:g}_{ry:g}_{rz:g}"
        )
        path = self.out_dir / RENDERS_DIR / f"{view_id}.png"
        if path.exists():
            return str(path.relative_to(self.out_dir))
        views = self.gallery_counts.setdefault(gallery_scene(config), set())
        if config.rotation not in views and len(views) >= self.gallery_views:
            return None
        views.add(config.rotation)
        save_render_png(image, path)
        return str(path.relative_to(self.out_dir))

    def _save_difference(self, config, image, reference) -> str | None:
        """Saves reference | image | difference for a configuration whose image differs; rel. path."""
        if self.difference_images >= self.max_difference_images:
            return None
        self.difference_images += 1
        path = self.out_dir / DIFFS_DIR / f"{config.key}-{_slug(config.label)}.png"
        save_difference_png(image, reference, path)
        return str(path.relative_to(self.out_dir))

    def _save_tree_once(self, config, result) -> str | None:
        """Saves brick and leaf boxes for the first view of each build configuration; rel. path."""
        if result is None or result.bricks is None or result.bricks.count > MAX_SAVED_TREE_BRICKS:
            return None
        build_id = (config.volume_key, config.tf, config.backend, config.brick_size, config.builder, config.mode)
        name = (
            _slug(
                f"{config.dataset}{config.size}-{config.tf}-{config.backend}-b{config.brick_size}-"
                f"{config.builder.label}-{config.mode}"
            )
            + ".npz"
        )
        path = self.out_dir / TREES_DIR / name
        if build_id not in self.saved_trees:
            self.saved_trees.add(build_id)
            _save_tree(result, path)
        return str(path.relative_to(self.out_dir)) if path.exists() else None

    def _reference_error(self, config, data, tf, camera, ref, image) -> dict:
        """Error of the first repeat's image against the float64 reference renderer on a fixed sample of
        visible pixels, for the first `views` views of each scene when the suite has an [accuracy] table."""
        pixels = int(self.accuracy.get("pixels", 0))
        if pixels <= 0 or image is None:
            return {}
        views = self.error_views.setdefault(error_scene(config), [])
        if config.rotation not in views:
            if len(views) >= int(self.accuracy.get("views", 1)):
                return {}
            views.append(config.rotation)
        optical_view = (config.volume_key, config.tf, config.width, config.height, config.camera, config.rotation)
        reference = self.error_references.get(optical_view)
        if reference is None:
            try:
                reference = self._error_reference(data, tf, camera, ref.image, pixels)
            except ImportError as err:
                return {"ref_note": f"float64 reference renderer not importable: {err}"}
            self.error_references[optical_view] = reference
        if reference.pixels.size == 0:
            return {"ref_note": "no visible pixel in this view", "ref_step": reference.step, "ref_pixels": 0}
        error = image_error(image.reshape(-1, 4)[reference.pixels], reference.colours)
        return {
            "ref_rmse": error.rmse,
            "ref_max_abs": error.max_abs,
            "ref_psnr": error.psnr,
            "ref_frac_off": error.frac_off,
            "ref_pixels": error.pixels,
            "ref_step": reference.step,
        }

    def _error_reference(self, data, tf, camera, naive_image, pixels: int) -> _ErrorReference:
        """Renders the float64 reference on `pixels` visible pixels (alpha > 0 in the naive image), fixed seed."""
        step = float(self.accuracy.get("reference_step", 1.0 / 32.0))
        visible = np.flatnonzero(naive_image[..., 3].ravel() > 0)
        rng = np.random.default_rng(int(self.accuracy.get("seed", 0)))
        chosen = np.sort(rng.choice(visible, size=min(pixels, visible.size), replace=False))
        colours = (
            render_reference(data.array, tf, camera, data.spacing, data.origin, step=step, pixels=chosen)
            if chosen.size
            else np.zeros((0, 4))
        )
        return _ErrorReference(chosen, colours, step)


def _generate_in_child(dataset: str, size: int, dtype: str, seed: int, log=print, progress: bool = True):
    """Generates a volume into the dataset cache in a child process (`bvhbench generate`; its progress bar on
    stderr when progress is on) and opens the entry here. The measuring process never runs the generators, so no thread pool, nesting
    setting or heap they leave behind (numba's OpenMP layer, its workers) can touch a measured phase."""
    log(f"generating {dataset} {size}^3 {dtype} (seed {seed}) in a child process")
    command = [
        sys.executable,
        "-m",
        "harness.cli",
        "generate",
        dataset,
        "--size",
        str(size),
        "--dtype",
        dtype,
        "--seed",
        str(seed),
    ]
    done = subprocess.run(command, stdout=subprocess.PIPE, stderr=None if progress else subprocess.PIPE, text=True)
    if done.returncode != 0:
        tail = (done.stderr or "").strip().splitlines()[-1:] if not progress else []
        raise RuntimeError(
            f"`{' '.join(command[2:])}` exited with status {done.returncode}" + (f": {tail[0]}" if tail else "")
        )
    data = cache.lookup(dataset, size, dtype, seed)
    if data is None:
        raise RuntimeError(f"`{' '.join(command[2:])}` finished but the cache holds no entry")
    return data


def gallery_scene(config: Configuration) -> tuple:
    """The scene whose first `gallery_views` rotations get a gallery render (Runner.gallery_counts key)."""
    return (
        config.volume_key,
        config.tf,
        config.backend,
        config.brick_size,
        config.step,
        config.width,
        config.height,
        config.camera,
    )


def error_scene(config: Configuration) -> tuple:
    """The scene whose first [accuracy] `views` rotations get the float64 reference error (Runner.error_views key):
    the gallery's scene, at one early-termination opacity."""
    return (*gallery_scene(config), config.ert)


def _group(items, key) -> OrderedDict:
    """Items grouped by key(item), groups and items in first-seen order."""
    out: OrderedDict = OrderedDict()
    for item in items:
        out.setdefault(key(item), []).append(item)
    return out


def run_suite(
    suite: Suite,
    out_dir,
    stride: int = 1,
    force: bool = False,
    progress: bool = True,
    log=print,
    backends: list[str] | None = None,
) -> RunSummary:
    """Measures `suite` into the results store at `out_dir`; returns the run summary."""
    return Runner(suite, out_dir, stride, force, progress, log, backends).run()
