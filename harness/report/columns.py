"""The result-row columns the report groups and shows by: timings, a scene's identity, a view set's, a machine's.

A scene is a configuration without its rotation; a view set is a scene without its builder, mode and transfer
function (the scenes whose images and timings can be compared with each other).
"""

from __future__ import annotations

from engine import PHASES
from harness.run.result_row import BUILDER_AXES, CLUSTER_FIELDS, MACHINE_FIELDS, SCENE_AXES, TIMES

LBVH_PHASES = tuple(PHASES)  # the engine's phase list, in pipeline order
TIMING_COLUMNS = TIMES
VIEW_SET_COLUMNS = tuple(a for a in SCENE_AXES if a not in ("tf", "rot_x", "rot_y", "rot_z"))
SCENE_COLUMNS = VIEW_SET_COLUMNS + ("dims", "tf") + BUILDER_AXES
MACHINE_COLUMNS = MACHINE_FIELDS + tuple(f for f in CLUSTER_FIELDS if f != "cluster_worker")  # cluster: gpu, workers
