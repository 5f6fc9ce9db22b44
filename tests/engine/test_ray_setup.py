"""A pixel's ray set up from the image's shared direction (pixel_direction, engine/include/bvh/core/ray.h)
equals the ray set up in full, bit for bit: ray_setup_check.cpp compares both forms over random
orthographic and perspective cameras and volume frames, axis-aligned directions included."""

from __future__ import annotations

from pathlib import Path

from tests.helpers.host_check import check_counts

SOURCE = Path(__file__).with_name("ray_setup_check.cpp")


def test_shared_direction_gives_the_full_setup(tmp_path):
    checks, shared = check_counts(SOURCE, tmp_path, 2)
    assert checks > 100_000
    assert 200 < shared < 320  # most orthographic images share; axis-aligned ones and perspective do not
