"""Builder registry: every builder's result type, and images bit-identical to naive on the same backend."""

from __future__ import annotations

import numpy as np
import pytest

engine = pytest.importorskip("engine")

from tests.helpers.images import assert_images_equal  # noqa: E402

from baselines import registry  # noqa: E402
from baselines.embree import EmbreeBrickScene  # noqa: E402
from baselines.render_build import render_build  # noqa: E402
from engine.scenes import blobs, noise_cubes, shell, threshold_tf  # noqa: E402

BUILDERS = [
    "naive",
    "lbvh",
    "embree",
    "embree-sah",
    "grid-dda",
    "grid-distance",
    "ploc-r8",
    "ploc-r16",
    "obvhs-fastest",
    "obvhs-fast",
    "obvhs-medium",
    "obvhs-slow",
]
MODES = ["vote", "range"]


def sparse_tf(domain):
    """engine.scenes.threshold_tf cutting at 35 % of the value domain: most bricks empty."""
    lo, hi = domain
    return threshold_tf(lo + 0.35 * (hi - lo), domain)


# name -> () -> (array, spacing, value domain), the scenes of engine.scenes: float32 blobs with dims that are
# not multiples of 8; uint8 hard-edged cubes on and off brick borders, dims 2^k +- 1, anisotropic spacing;
# a uint16 noisy shell
VOLUMES = {
    "blobs-f32": lambda: (blobs((45, 33, 57), count=9, seed=21, dtype=np.float32), (1.0, 1.0, 1.0), (0.0, 255.0)),
    "cubes-u8": lambda: (noise_cubes((33, 17, 65), dtype=np.uint8, seed=22), (1.0, 0.5, 2.0), (0.0, 255.0)),
    "shell-u16": lambda: (shell((31, 41, 39), dtype=np.uint16, seed=23), (0.8, 1.0, 1.1), (0.0, 65535.0)),
}
CAMERAS = {
    "ortho-axis-z": lambda v: engine.OrthoCamera.fit(v, 48, 40, rotation=(0, 0, 0)),
    "ortho-axis-x": lambda v: engine.OrthoCamera.fit(v, 48, 40, rotation=(0, 90, 0)),
    "ortho-axis-y": lambda v: engine.OrthoCamera.fit(v, 40, 48, rotation=(90, 0, 0)),
    "persp-oblique": lambda v: engine.PerspectiveCamera.fit(v, 48, 40, rotation=(20, 35, 10)),
}


@pytest.fixture(scope="module")
def volumes():
    return {name: make() for name, make in VOLUMES.items()}


def test_every_builder_is_registered():
    assert registry.builder_names() == BUILDERS
    with pytest.raises(ValueError, match="unknown builder"):
        registry.build("bvh-from-nowhere", None, None)


@pytest.mark.parametrize("classification", engine.CLASSIFICATIONS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("volume_name", list(VOLUMES))
@pytest.mark.parametrize("builder", BUILDERS)
def test_images_equal_naive(backend, volumes, builder, volume_name, mode, classification):
    data, spacing, domain = volumes[volume_name]
    volume = engine.Volume(data, spacing=spacing, backend=backend)
    tf = sparse_tf(domain)
    naive = registry.build("naive", volume, tf)
    result = registry.build(builder, volume, tf, mode=mode)
    if builder != "naive":
        assert 0 < result.bricks.count < result.bricks.total
    for camera_name, make_camera in CAMERAS.items():
        camera = make_camera(volume)
        reference, ref_info = render_build(naive, volume, tf, camera, classification=classification)
        assert ref_info.path == "naive" and np.any(reference[..., 3] > 0)
        image, info = render_build(result, volume, tf, camera, classification=classification)
        assert info.classification == classification
        assert_images_equal(
            image, reference, f"{builder}_{volume_name}_{mode}_{camera_name}_{backend}_{classification}"
        )
        assert info.frame_ms >= info.render_ms >= 0


def tiny_volume(kind: str, backend: str):
    """Edge-case volumes: no non-empty brick, exactly one, all of them."""
    shape = (24, 17, 31)
    data = np.zeros(shape, np.uint8)
    if kind == "one-brick":
        data[10:13, 3:6, 18:22] = 200  # inside brick (2, 0, 1), two voxels away from its faces
    elif kind == "all-bricks":
        data[:] = np.random.default_rng(5).integers(0, 255, shape)
    volume = engine.Volume(data, backend=backend)
    if kind == "all-bricks":
        tf = engine.TransferFunction.from_points([(0, 0.2, 0.2, 0.2, 0.02), (255, 1, 1, 1, 0.3)], (0, 255))
    else:
        tf = sparse_tf((0.0, 255.0))
    return volume, tf


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind,expected", [("no-brick", 0), ("one-brick", 1), ("all-bricks", None)])
@pytest.mark.parametrize("builder", BUILDERS)
def test_edge_case_brick_sets(backend, builder, kind, expected, mode):
    volume, tf = tiny_volume(kind, backend)
    result = registry.build(builder, volume, tf, mode=mode)
    if builder != "naive":
        want = volume.brick_count if expected is None else expected
        assert result.bricks.count == want
    for rotation in [(0, 0, 0), (0, 90, 0), (31, 12, 7)]:
        camera = engine.OrthoCamera.fit(volume, 32, 24, rotation=rotation)
        reference, _ = render_build(registry.build("naive", volume, tf), volume, tf, camera)
        if kind == "no-brick":
            assert not np.any(reference)
        image, _ = render_build(result, volume, tf, camera)
        assert_images_equal(image, reference, f"{builder}_{kind}_{mode}_{rotation}_{backend}")


def test_result_types_and_timings(volumes):
    data, spacing, domain = volumes["blobs-f32"]
    volume = engine.Volume(data, spacing=spacing)
    tf = sparse_tf(domain)

    naive = registry.build("naive", volume, tf)
    assert naive.accelerator is None and naive.build_ms == 0.0 and naive.stats == {}

    lbvh = registry.build("lbvh", volume, tf, refit="walk_to_root")
    assert isinstance(lbvh.accelerator, engine.Tree)
    assert lbvh.build_phases == engine.PHASES
    assert lbvh.build_ms == pytest.approx(sum(lbvh.timings_ms.values()))
    assert lbvh.stats["refit"] == "walk_to_root" and lbvh.stats["separable"]
    assert {"nodes", "leaves", "max_depth", "depth_histogram", "sah_cost", "overlapping_fraction"} <= set(lbvh.stats)

    embree = registry.build("embree", volume, tf)
    assert isinstance(embree.accelerator, EmbreeBrickScene)
    assert set(embree.timings_ms) == {"classify", "mesh", "commit"}
    assert embree.build_ms == pytest.approx(embree.timings_ms["classify"] + embree.timings_ms["commit"])
    assert embree.stats["bricks"] == embree.bricks.count

    for preset in registry.OBVHS_PRESETS:
        result = registry.build(f"obvhs-{preset}", volume, tf)
        assert isinstance(result.accelerator, engine.Tree)
        assert {"classify", "builder", "write_boxes", "process", "read_tree", "convert", "import"} == set(
            result.timings_ms
        )
        assert result.build_ms == pytest.approx(result.timings_ms["classify"] + result.timings_ms["builder"])
        assert result.stats["nodes"] == result.accelerator.node_count
        assert result.stats["leaves"] == result.bricks.count and result.stats["max_prims_per_leaf"] == 1
        assert result.stats["disjoint_leaves"]
        assert 0.0 <= result.stats["overlapping_fraction"] <= 1.0

    with pytest.raises(TypeError):
        registry.build("naive", volume, tf, refit="bottom_up")


@pytest.mark.parametrize("preset", registry.OBVHS_PRESETS, ids=lambda p: f"preset-{p}")
@pytest.mark.parametrize("volume_name", list(VOLUMES))
def test_obvhs_preset_leaves_render_exactly_or_are_refused(backend, volumes, volume_name, preset):
    """With the presets' own leaves (several bricks each), a tree with disjoint leaves renders
    like naive; one whose leaf boxes overlap is refused before rendering."""
    data, spacing, domain = volumes[volume_name]
    volume = engine.Volume(data, spacing=spacing, backend=backend)
    tf = sparse_tf(domain)
    result = registry.build(f"obvhs-{preset}", volume, tf, max_prims_per_leaf=None)
    assert result.stats["max_prims_per_leaf"] == (1 if preset == "fastest" else 8)
    camera = CAMERAS["persp-oblique"](volume)
    reference, _ = render_build(registry.build("naive", volume, tf), volume, tf, camera)
    if result.stats["separable"] or result.stats["disjoint_leaves"]:
        image, _ = render_build(result, volume, tf, camera)
        assert_images_equal(image, reference, f"obvhs-{preset}-preset-leaves_{volume_name}_{backend}")
    else:
        with pytest.raises(ValueError, match="overlapping leaves"):
            render_build(result, volume, tf, camera)
