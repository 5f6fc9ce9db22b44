"""Fixtures of the engine tests: the small scene the reliability tests share."""

from __future__ import annotations

import pytest

import engine
from engine.scenes import blobs, threshold_tf


@pytest.fixture(scope="module")
def scene():
    """A 22x18x20 blob volume with 4^3 bricks, the threshold transfer function and a 12x10 ortho camera."""
    volume = engine.Volume(blobs((20, 18, 22)), brick_size=4)
    return volume, threshold_tf(), engine.OrthoCamera.fit(volume, 12, 10, (20, 30, 0))
