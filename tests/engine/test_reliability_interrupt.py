"""Ctrl-C and runaway work (issue 29, class 2): every long-running engine entry point stops within
a second of SIGINT with KeyboardInterrupt raised from inside the call (the engine polls between
bounded steps, interrupt.h), and arguments that imply unbounded work are refused up front by the
Python API and by the extension alike. The SIGINT tests run in a child interpreter; each call is
several times longer than its delay, so a call that ignored the signal would return first."""

from __future__ import annotations

import math

import numpy as np
import pytest

import engine
from engine import _backend, vocabulary
from tests.helpers.processes import START_LINE, interrupt_after_start

# Seconds from SIGINT to the child's exit (the poll interval, the unwinding and os._exit).
LATENCY_BOUND_S = 1.0
CHILD = """
import os, signal, sys, time
import numpy as np, engine
from engine import _backend, vocabulary
from engine.scenes import blobs, threshold_tf
signal.signal(signal.SIGINT, signal.default_int_handler)
tf = threshold_tf()
{setup}
print("{start}", flush=True)
returned = False
try:
    {call}
    returned = True
    time.sleep(60)
except KeyboardInterrupt:
    print("interrupted after the call" if returned else "interrupted inside the call", flush=True)
    {after}
    sys.stdout.flush()
    os._exit(5)
"""
DENSE_640 = "vol = engine.Volume(np.full((640, 640, 640), 200, np.uint8), brick_size=4)"
# entry point: (set-up, the long call, seconds before SIGINT, what the child does after the interrupt)
ENTRY_POINTS = {
    "volume": ("data = np.full((640, 640, 640), 200, np.uint8)", "engine.Volume(data, brick_size=4)", 0.5, ""),
    "build_lbvh": (DENSE_640, "engine.build_lbvh(vol, tf, cache=False, leaves='brick')", 0.1, ""),
    "build_ploc": (
        "vol = engine.Volume(np.full((256, 256, 256), 200, np.uint8), brick_size=4)",
        "engine.build_ploc(vol, tf, radius=vocabulary.MAX_PLOC_RADIUS)",
        0.5,
        "",
    ),
    "classify": (
        "block = np.random.default_rng(0).integers(0, 255, (64, 64, 64), dtype=np.uint8)\n"
        "vol = engine.Volume(np.tile(block, (16, 16, 16)), brick_size=8)",
        "vol.classify(tf, 'vote')",
        0.02,  # the call takes 0.13-0.17 s on the quiet 2-core machine (2026-12-20): SIGINT well inside it
        "",
    ),
    "grid_cells": (
        "flags = np.zeros((256, 256, 256), np.uint8)",
        "_backend.core('cpu').grid_cells(flags, vocabulary.MAX_GRID_RADIUS, True)",
        0.5,
        "",
    ),
    "ray_setup": (
        "vol = engine.Volume(blobs((64, 64, 64)))",
        "engine.ray_setup(vol, engine.OrthoCamera.fit(vol, 4096, 4096))",
        0.5,
        "",
    ),
    "render": (
        "vol = engine.Volume(blobs((64, 64, 64), count=10))",
        "engine.render(vol, tf, engine.OrthoCamera.fit(vol, 4096, 4096), step=0.01, ert=None)",
        1.0,
        "print('usable', engine.render(vol, tf, engine.OrthoCamera.fit(vol, 8, 8))[0].shape, flush=True)",
    ),
}


@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
def test_entry_point_stops_within_a_second_of_sigint(entry):
    setup, call, delay, after = ENTRY_POINTS[entry]
    code = CHILD.format(setup=setup, call=call, after=after or "pass", start=START_LINE)
    got = interrupt_after_start(code, delay=delay)
    assert got.returncode == 5, (got.returncode, got.stderr[-2000:])
    assert "interrupted inside the call" in got.stdout, got.stdout
    assert got.seconds < LATENCY_BOUND_S, f"{entry} took {got.seconds:.2f} s to stop"
    if entry == "render":
        assert "usable (8, 8, 4)" in got.stdout


@pytest.mark.parametrize("step", [0.0, 1e-30, -1.0, math.nan, math.inf])
def test_unbounded_steps_are_refused_by_python_and_the_extension(scene, step):
    volume, tf, cam = scene
    core = _backend.core("cpu")
    with pytest.raises(ValueError, match="step"):
        engine.render(volume, tf, cam, step=step)
    with pytest.raises(ValueError, match="step"):
        engine.ray_setup(volume, cam, step=step)
    with pytest.raises(ValueError, match="step"):
        core.render(volume._core, tf.table, *tf.domain, camera=core.Camera(**cam.params()), path=0, step=step, ert=0.99)
    with pytest.raises(ValueError, match="step"):
        core.ray_setup(volume._core, core.Camera(**cam.params()), step)


def test_giant_camera_at_a_tiny_step_is_refused_up_front(scene):
    """16384^2 pixels at 1e-3 voxels is about 2^44 samples: refused, by both layers, before any ray runs."""
    volume, tf, _ = scene
    cam = engine.OrthoCamera.fit(volume, 16384, 16384)
    with pytest.raises(ValueError, match="2\\^40"):
        engine.render(volume, tf, cam, step=1e-3)
    with pytest.raises(ValueError, match="2\\^40"):
        core = _backend.core("cpu")
        core.render(volume._core, tf.table, *tf.domain, camera=core.Camera(**cam.params()), path=0, step=1e-3, ert=0.99)


def test_ploc_radius_beyond_the_limit_is_refused(scene):
    volume, tf, _ = scene
    limit = vocabulary.MAX_PLOC_RADIUS
    engine.build_ploc(volume, tf, radius=limit)
    for radius in (limit + 1, 10**9, 0, 2.5, math.inf):
        with pytest.raises(ValueError, match="radius"):
            engine.build_ploc(volume, tf, radius=radius)
    with pytest.raises(ValueError, match="radius"):
        _backend.core("cpu").build_ploc(volume._core, tf.table, *tf.domain, 2, limit + 1)


def test_banded_volume_set_up_gives_every_brick_its_range():
    """The value-range pass runs in bands of bricks (here three, at 4^3 bricks); bricks at the band
    edges get the min and max over brick + apron that numpy finds."""
    data = np.random.default_rng(3).integers(0, 200, (368, 360, 352), dtype=np.uint8)
    ranges = engine.Volume(data, brick_size=4).brick_value_ranges()
    bnz, bny, bnx = ranges.shape[:3]
    band = int(64 * 2**20 / 6**3)  # interrupt_band of a brick's (4 + 2)^3 voxels
    assert bnz * bny * bnx > 2 * band
    for brick in (0, band - 1, band, 2 * band, bnz * bny * bnx - 1):
        z, rest = divmod(brick, bny * bnx)
        y, x = divmod(rest, bnx)
        block = data[max(4 * z - 1, 0) : 4 * z + 5, max(4 * y - 1, 0) : 4 * y + 5, max(4 * x - 1, 0) : 4 * x + 5]
        assert tuple(ranges[z, y, x]) == (block.min(), block.max()), brick
