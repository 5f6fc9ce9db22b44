"""Fuzz cases for every binding of the extension that takes arrays, run in a child interpreter
(`python -m tests.helpers.binding_fuzz BINDING SEED CASES`) so that a crash fails the test instead of
killing pytest. Each case mutates a valid call (indices, offsets, counts, lengths, codes, numbers) and
makes it; the call must succeed or raise ValueError or TypeError. The child prints one line per
outcome kind and "fuzzed N" at the end."""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np

import engine
from engine import _backend
from engine.scenes import blobs, threshold_tf

CORE = _backend.core("cpu")
# Values an adversarial caller tries for an index, an offset, a count or a code.
INTERESTING = (-(2**31), -2, -1, 0, 1, 2, 3, 7, 8, 63, 64, 255, 256, 65535, 65536, 2**31 - 1)
CLEAN = (ValueError, TypeError)


class Scene:
    """A small volume, transfer function, camera, and valid arrays of a binary and a wide tree."""

    def __init__(self):
        self.volume = engine.Volume(blobs((20, 18, 22)), brick_size=4)
        self.tf = threshold_tf()
        self.cam = engine.OrthoCamera.fit(self.volume, 12, 10, (20, 30, 0))
        tree, _ = engine.build_lbvh(self.volume, self.tf, cache=False, leaves="brick")
        self.arrays = {k: np.array(v) for k, v in tree.arrays.items() if k != "world"}
        self.brick_ids = np.array(tree.bricks.ids)
        wide, _ = engine.build_lbvh(self.volume, self.tf, cache=False, leaves="brick", width=8)
        self.wide_arrays = {k: np.array(v) for k, v in wide.arrays.items() if k != "world"}
        self.wide_ids = np.array(wide.bricks.ids)
        self.records = np.array(wide.wide.records).view(np.uint8).reshape(len(wide.wide.records), -1)
        self.leaves = np.ascontiguousarray(wide.wide.leaves, dtype=np.int32)

    def render(self, tree=None, offsets=None, bricks=None, path=0, step=0.5, ert=0.99, cam=None, grid=None):
        """One call of the render binding over this scene."""
        t = self.tf
        camera = CORE.Camera(**(self.cam.params() if cam is None else cam))
        return CORE.render(
            self.volume._core,
            t.table,
            *t.domain,
            camera=camera,
            path=path,
            step=step,
            ert=ert,
            tree=tree,
            seq_offsets=offsets,
            seq_bricks=bricks,
            grid=grid,
        )

    def tree_core(self, arrays, ids):
        """TreeCore.from_host of binary tree arrays."""
        a = arrays
        return CORE.TreeCore.from_host(a["lo"], a["hi"], a["left"], a["right"], a["prims"], ids)


def mutate(rng: np.random.Generator, array: np.ndarray) -> np.ndarray:
    """A copy of `array` with one to three entries set to interesting or random values (or the array cut)."""
    out = np.array(array)
    if out.size and rng.random() < 0.15:
        return out.reshape(-1)[: int(rng.integers(0, out.size))].copy().reshape(-1, *out.shape[1:])
    flat = out.reshape(-1)
    for _ in range(int(rng.integers(1, 4))):
        if not flat.size:
            break
        i = int(rng.integers(0, flat.size))
        info = np.iinfo(flat.dtype) if flat.dtype.kind in "iu" else None
        if info is not None:
            value = int(rng.choice(INTERESTING)) if rng.random() < 0.7 else int(rng.integers(info.min, info.max))
            flat[i] = np.clip(value, info.min, info.max)
        else:
            flat[i] = rng.choice([np.nan, np.inf, -np.inf, -1e30, 1e30, 0.0, -1.0, 1e-30, float(rng.normal() * 100)])
    return out


def fuzz_render_sequence(scene, rng):
    """render with CSR sequence offsets and brick ids past their arrays, decreasing, or cut."""
    n = scene.cam.width * scene.cam.height
    counts = rng.integers(0, 4, n)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    bricks = rng.integers(0, scene.volume.brick_count, int(offsets[-1])).astype(np.int32)
    which = rng.integers(0, 3)
    if which == 0:
        offsets = mutate(rng, offsets)
    elif which == 1:
        bricks = mutate(rng, bricks)
    else:
        offsets, bricks = mutate(rng, offsets), mutate(rng, bricks)
    scene.render(offsets=offsets, bricks=bricks, path=2)


def fuzz_tree_from_host(scene, rng):
    """TreeCore.from_host with a child index, leaf range, prim or brick id out of range, then renders."""
    arrays = dict(scene.arrays)
    ids = scene.brick_ids
    key = rng.choice(["left", "right", "prims", "ids", "lo", "hi"])
    if key == "ids":
        ids = mutate(rng, ids)
    else:
        arrays[key] = mutate(rng, arrays[key])
    core = scene.tree_core(arrays, ids)
    for path in (1, 3, 4):
        scene.render(tree=core, path=path)


def fuzz_tree_set_wide(scene, rng):
    """set_wide with records (child links, counts, masks, order tables) or leaf slots rewritten, then renders."""
    core = scene.tree_core(scene.wide_arrays, scene.wide_ids)
    records, leaves = scene.records, scene.leaves
    if rng.random() < 0.7:
        records = mutate(rng, records)
    else:
        leaves = mutate(rng, leaves)
    width = int(rng.choice([8, 8, 8, 4, 2, 3]))
    core.set_wide(width, records, leaves)
    scene.render(tree=core, path=1)


def fuzz_tree_set_occupancy(scene, rng):
    """set_occupancy with a bitmap of any length and content, then renders."""
    core = scene.tree_core(scene.arrays, scene.brick_ids)
    words = rng.integers(0, 2**32, int(rng.choice([0, 1, 2, 3, 40, 1000])), dtype=np.uint64).astype(np.uint32)
    core.set_occupancy(words)
    scene.render(tree=core, path=1)


def fuzz_volume(scene, rng):
    """VolumeCore with voxel type codes, dtypes, brick sizes, origins and spacings out of range."""
    valid = rng.random(5) < 0.75  # each argument valid in three cases of four
    code = int(rng.integers(0, 3)) if valid[0] else int(rng.choice([-1, 3, 100]))
    dtype = [np.uint8, np.uint16, np.float32][code % 3] if valid[1] else rng.choice([np.int8, np.float64, np.uint16])
    shape = tuple(int(v) for v in rng.integers(1, 12, 3))
    data = (rng.random(shape) * 200).astype(dtype)
    brick = int(rng.choice([4, 8, 16, 32])) if valid[2] else int(rng.choice([0, 1, 3, 64, -4]))
    origin = [float(rng.choice([0.0, 5.0, -1e6] if valid[3] else [1e30, -1e31, np.nan, 1e20])) for _ in range(3)]
    spacing = [float(rng.choice([1.0, 0.5, 1e-3] if valid[4] else [1e-31, 0.0, -1.0, np.inf, 1e31])) for _ in range(3)]
    volume = CORE.VolumeCore(data, code, brick, origin, spacing)
    volume.brick_ranges()


def fuzz_classify_and_build(scene, rng):
    """classify, build_lbvh, build_ploc and build_grid with codes, radii and tables out of range."""
    v, t = scene.volume._core, scene.tf
    table = t.table if rng.random() < 0.7 else mutate(rng, t.table.astype(np.float32))
    mode = int(rng.choice([-1, 0, 1, 2, 3, 2**31 - 1]))
    kind = int(rng.integers(0, 4))
    if kind == 0:
        v.classify(table, t.domain[0], t.domain[1], mode, int(rng.choice([-1, 0, 1, 2, 3, 4])))
    elif kind == 1:
        refit = int(rng.choice([-1, 0, 1, 2]))
        leaves, width = int(rng.choice([-1, 0, 1, 2, 3])), int(rng.choice([1, 2, 4, 8, 16]))
        shape = CORE.ShapeOptions(leaves=leaves, min_fill=float(rng.random()), width=width)
        CORE.build_lbvh(v, table, *t.domain, mode=mode, refit=refit, shape=shape)
    elif kind == 2:
        CORE.build_ploc(v, table, t.domain[0], t.domain[1], mode, int(rng.choice(INTERESTING)))
    else:
        CORE.build_grid(v, table, t.domain[0], t.domain[1], mode, int(rng.choice(INTERESTING)))


def fuzz_grid_cells(scene, rng):
    """grid_cells with flag grids of any shape and radii out of range."""
    shape = tuple(int(v) for v in rng.integers(0, 6, 3))
    CORE.grid_cells(rng.integers(0, 2, shape).astype(np.uint8), int(rng.choice(INTERESTING)), bool(rng.random() < 0.5))


def fuzz_morton_and_karras(scene, rng):
    """morton_codes and karras_links with coordinates, shapes, bit widths and unsorted or repeated keys."""
    n = int(rng.integers(0, 20))
    if rng.random() < 0.5:
        xyz = rng.integers(-(2**31), 2**31, (n, int(rng.choice([2, 3, 3, 4]))), dtype=np.int64).astype(np.int32)
        CORE.morton_codes(xyz, int(rng.choice([0, 30, 31, 63, 64])))
    else:
        keys = np.sort(rng.integers(0, 2**30, n, dtype=np.uint64))
        keys = mutate(rng, keys) if rng.random() < 0.7 else keys
        CORE.karras_links(keys, int(rng.choice([0, 30, 63])))


def fuzz_camera(scene, rng):
    """render and ray_setup with camera records whose kind, size, vectors or scale are out of range."""
    cam = dict(scene.cam.params())
    field = rng.choice(["kind", "width", "height", "eye", "forward", "right", "up", "pixel_size"])
    if field in ("kind", "width", "height"):
        cam[field] = int(rng.choice(INTERESTING))
    elif field == "pixel_size":
        cam[field] = float(rng.choice([0.0, -1.0, np.nan, np.inf, 1e-300, 1e300]))
    else:
        cam[field] = [float(rng.choice([0.0, 1.0, 1e-300, 1e300, np.nan, 2.0, -1.0])) for _ in range(3)]
    step = float(rng.choice([0.5, 0.0, -1.0, 1e-30, np.nan, np.inf, 1e-3]))
    if rng.random() < 0.5:
        scene.render(cam=cam, step=step, path=int(rng.choice([-1, 0, 2, 5, 6])), ert=float(rng.choice([0.99, 0, -1])))
    else:
        CORE.ray_setup(scene.volume._core, CORE.Camera(**cam), step)


BINDINGS = {
    "render_sequence": fuzz_render_sequence,
    "tree_from_host": fuzz_tree_from_host,
    "tree_set_wide": fuzz_tree_set_wide,
    "tree_set_occupancy": fuzz_tree_set_occupancy,
    "volume": fuzz_volume,
    "classify_and_build": fuzz_classify_and_build,
    "grid_cells": fuzz_grid_cells,
    "morton_and_karras": fuzz_morton_and_karras,
    "camera": fuzz_camera,
}


def main(argv: list[str]) -> int:
    """Runs CASES fuzz cases of BINDING from SEED; prints the outcome counts."""
    name, seed, cases = argv[0], int(argv[1]), int(argv[2])
    scene, rng, outcomes = Scene(), np.random.default_rng(seed), Counter()
    for _ in range(cases):
        try:
            BINDINGS[name](scene, rng)
            outcomes["accepted"] += 1
        except CLEAN as err:
            outcomes[type(err).__name__] += 1
    for kind, count in sorted(outcomes.items()):
        print(kind, count)
    print("fuzzed", cases, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
