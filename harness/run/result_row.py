"""The result row: the columns of one (configuration, repeat) row of the results store, each named once.

A row is written by the runner (harness.run.runner) and the cluster, kept by the results store,
read by compare and the report. Its columns, by group:

- identity axes (IDENTITY_AXES): what makes a configuration, `Configuration.fields()`; the
  configuration's key is a digest of them. SCENE_AXES are those without the builder's
  (BUILDER_AXES): the configurations of one scene share a view and its naive control;
- provenance (PROVENANCE): run, suite, key, commit, timing policy, time of measurement;
- machine fields (MACHINE_FIELDS, harness.run.machine_info), MACHINE_ID a digest of
  MACHINE_IDENTITY; cluster rows add CLUSTER_FIELDS;
- times (TIMES, milliseconds);
- counters: RENDER_COUNTERS (the engine's per-render counts, summed over the image) and
  STRUCTURE_COUNTS (nodes, leaves and bricks of what was built). Both are deterministic: the same
  code on the same input counts the same on any machine, so WORK_COUNTERS compared exactly say
  whether two runs did the same work.

Older stores named the box-test counter `nodes_visited` (beside `box_tests`); `upgrade_rows` maps
RENAMED_COLUMNS when a store is read, so their results still compare and report.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from engine import DEFAULT_CLASSIFICATION

if TYPE_CHECKING:
    import pandas as pd

# The axes a suite sweeps and a row is identified by, in order: the volume and its transfer
# function, the builder, then the engine's settings (harness/run/suite.py's AXES take them too).
VOLUME_AXES = ("dataset", "size", "dtype", "seed", "tf")
ENGINE_AXES = ("backend", "mode", "brick_size", "step", "ert")
IDENTITY_AXES = (
    *VOLUME_AXES,
    "builder",
    "builder_name",
    "builder_options",
    *ENGINE_AXES,
    "image_w",
    "image_h",
    "camera",
    "rot_x",
    "rot_y",
    "rot_z",
    "classification",
)
BUILDER_AXES = ("builder", "builder_name", "builder_options", "mode")
SCENE_AXES = tuple(axis for axis in IDENTITY_AXES if axis not in BUILDER_AXES)
CONTROL_BUILDER = "naive"  # the builder every scene measures as its control (no acceleration structure)

PROVENANCE = ("run_id", "suite", "config_key", "commit", "dirty", "timing_policy", "measured_at")
MACHINE_IDENTITY = ("hostname", "cpu", "cpu_count", "engine_threads", "gpu", "gpu_driver")
MACHINE_FIELDS = MACHINE_IDENTITY + ("backends", "os", "python")
MACHINE_ID = "machine_id"
CLUSTER_FIELDS = (
    "cluster_worker",
    "gpu_device",
    "cpu_workers_on_host",
)  # rows measured on a cluster (harness.run.cluster)

TIMES = ("build_ms", "render_ms", "enumerate_ms", "frame_ms")
RENDER_COUNTERS = (
    "samples",  # samples taken
    "skips",  # jumps over empty bricks inside leaves that hold some
    "fetches",  # node records loaded
    "box_tests",  # ray/box slab tests (grids: DDA steps)
    "leaves_visited",  # leaves (sequence and grid paths: bricks) entered
    "rays",  # rays cast, one per pixel
    "rays_hit",  # rays that took at least one sample
    "rays_in_volume",  # rays whose segment enters the volume box, the per-ray denominator
)
STRUCTURE_COUNTS = ("nodes", "leaves", "wide_nodes", "wide_leaves", "merged_leaves", "bricks_nonempty", "bricks_total")
WORK_COUNTERS = ("render_path",) + RENDER_COUNTERS + STRUCTURE_COUNTS

RENAMED_COLUMNS = {"nodes_visited": "box_tests"}  # old name -> the name used now
# Columns added since a store version, with the value rows of older stores had: they classified points.
ADDED_COLUMNS = {"classification": DEFAULT_CLASSIFICATION}


def render_counters(info) -> dict:
    """The RENDER_COUNTERS of a frame's info (baselines.render_build.FrameInfo), as row columns."""
    return {name: getattr(info, name) for name in RENDER_COUNTERS}


def upgrade_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows of any store version under today's column names: each old name of RENAMED_COLUMNS becomes
    its new name (filling the new column where both exist) and is dropped; each of ADDED_COLUMNS missing
    (or empty in older rows) takes its old value."""
    old = [name for name in RENAMED_COLUMNS if name in frame.columns]
    added = {name: value for name, value in ADDED_COLUMNS.items() if name not in frame.columns}
    gaps = [name for name in ADDED_COLUMNS if name in frame.columns and frame[name].isna().any()]
    if not old and not added and not gaps:
        return frame
    frame = frame.copy()
    for name, value in added.items():
        frame[name] = value
    for name in gaps:
        frame[name] = frame[name].fillna(ADDED_COLUMNS[name])
    for name in old:
        new = RENAMED_COLUMNS[name]
        frame[new] = frame[name] if new not in frame.columns else frame[new].fillna(frame[name])
    return frame.drop(columns=old)
