"""Render one frame with any builder's result: the engine marches the tree, the brick lists, or naively.

For ``embree`` results the frame is two steps: the engine's ray setup gives each pixel's
voxel-space segment, ``EmbreeBrickScene.sequences`` lists its bricks front to back, and the
engine marches those lists (``engine.BrickSequence``). Its frame time is therefore
``enumerate_ms`` (ray setup + Embree casts) plus the engine's ``render_ms``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import engine
from baselines.embree import EmbreeBrickScene
from baselines.registry import BuildResult


@dataclass(frozen=True)
class FrameInfo:
    """One frame of render_build: times, the path taken and the work counters under the result row's names
    (samples, box_tests, leaves_visited, rays, rays_hit, fetches, skips, rays_in_volume:
    harness.run.result_row.RENDER_COUNTERS)."""

    path: str
    render_ms: float  # the engine's render
    enumerate_ms: float  # Embree ray setup + casts (0 for other accelerators)
    frame_ms: float  # their sum
    samples: int
    box_tests: int
    leaves_visited: int
    rays: int
    rays_hit: int
    fetches: int
    skips: int
    rays_in_volume: int
    choice: str  # "auto" (the cost model chose the path) or "forced"
    cost_naive: float
    cost_bvh: float
    classification: str
    preintegration_ms: float


def render_build(
    result: BuildResult,
    volume,
    tf,
    camera,
    step: float = 0.5,
    ert=0.99,
    threads: int | None = None,
    classification: str | None = None,
):
    """Return (float32 RGBA image (H, W, 4), FrameInfo) of ``camera``'s view with ``result``'s accelerator."""
    enumerate_ms = 0.0
    accel = result.accelerator
    if isinstance(accel, EmbreeBrickScene):
        start = time.perf_counter()
        rays = engine.ray_setup(volume, camera, step=step)
        accel = accel.sequences(rays["entry"], rays["dir"], rays["length"], threads=threads, builder=result.builder)
        enumerate_ms = (time.perf_counter() - start) * 1e3
    classification = classification or engine.DEFAULT_CLASSIFICATION
    image, info = engine.render(volume, tf, camera, accel=accel, step=step, ert=ert, classification=classification)
    # the engine's names, but for the leaves entered (leaves_visited in a row) and the two times
    same = ("path", "samples", "box_tests", "rays", "rays_hit", "fetches", "skips", "rays_in_volume", "choice")
    same += ("cost_naive", "cost_bvh", "classification", "preintegration_ms")
    return image, FrameInfo(
        render_ms=info.ms,
        enumerate_ms=enumerate_ms,
        frame_ms=info.ms + enumerate_ms,
        leaves_visited=info.leaves,
        **{name: getattr(info, name) for name in same},
    )
