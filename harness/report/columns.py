"""The result-row columns the report groups and shows by: timings, a scene's identity, a view set's, a machine's.

A scene is a configuration without its rotation; a view set is a scene without its builder, mode and transfer
function (the scenes whose images and timings can be compared with each other).
"""

from __future__ import annotations

from engine import PHASES

LBVH_PHASES = tuple(PHASES)  # the engine's phase list, in pipeline order
TIMING_COLUMNS = ("build_ms", "render_ms", "enumerate_ms", "frame_ms")
VIEW_SET_COLUMNS = (
    "dataset",
    "size",
    "dtype",
    "seed",
    "backend",
    "brick_size",
    "step",
    "ert",
    "image_w",
    "image_h",
    "camera",
)
SCENE_COLUMNS = VIEW_SET_COLUMNS + ("dims", "tf", "builder", "builder_name", "builder_options", "mode")
MACHINE_COLUMNS = (
    "hostname",
    "cpu",
    "cpu_count",
    "engine_threads",
    "gpu",
    "gpu_driver",
    "backends",
    "os",
    "python",
    "gpu_device",
    "cpu_workers_on_host",
)  # the last two: cluster rows only (harness.run.cluster)
