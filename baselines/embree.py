"""Embree baseline: Embree's SAH BVH over the brick boxes, enumerated front to back per ray.

Algorithms: Embree's binned SAH BVH builder (Wald, "On fast Construction of SAH-based
Bounding Volume Hierarchies", IEEE RT 2007; Wald, Woop, Benthin, Johnson, Ernst, "Embree: A
Kernel Framework for Efficient CPU Ray Tracing", ACM TOG 33(4), 2014), driven through
embreex, over 12 triangles per brick box. The brick lists it produces are the ones defined in
``baselines.brick_sequences`` (same rule as the engine's traversal), so the engine can march
them under the exact-equality contract.

Why not a single scene of shrunk boxes. embreex only returns the closest hit with tnear fixed
at 0, so enumerating all bricks on a ray means recasting from a point past the last brick
found. With every brick in one scene and boxes shrunk by a delta (so that a recast from a
shared face does not hit the brick just left), a ray whose path through a brick stays within
delta of the brick's faces (a corner clipped, or a ray running almost parallel to a face, as
axis-aligned and slightly rotated views produce) misses the brick, and its samples are lost.
Instead the bricks are split into the 8 parity classes of their coordinates
(bx % 2, by % 2, bz % 2). Two bricks of one class share no point: a whole brick (at least one
voxel wide) lies between them on some axis. Each class gets its own Embree scene whose boxes
are *grown* by ``BOX_PAD`` (1/64 voxel), which keeps them disjoint and makes every hit test
conservative. Per class and per ray: cast from the current point; a hit names brick
primID // 12; step to the far face of that brick's grown box plus ``STEP_PAST`` (1/8 voxel,
less than the gap to the next brick of the class, so no brick is skipped) and cast again,
batched over the still-active rays, until a cast misses or the step passes the ray's length.
Casts are unbounded (no tfar): from a point inside a grown box the only hit is that box's
far face, which may lie past the ray's length while the brick itself does not. Every
candidate (ray, brick) pair is then checked with the exact rule (true box, float64 slab test,
half-open planes for zero direction components) and the survivors of all 8 classes are
merged by entry t.

Timings: ``mesh`` is building the vertex/index arrays and embreex's TriangleMesh (the
geometry upload) for all scenes; ``commit`` is the scene commit, i.e. Embree's BVH build,
forced by an empty ``run`` (embreex commits lazily on the first ``run``). Ray casts run on
Python threads: embreex's ``run`` releases the GIL around its per-ray loop (two threads on
two idle cores: 1.76x faster, CPU time 1.97x wall time). The numpy work between casts
(gathers, the exit-face step, the exact check) takes most of the time and contends for the
GIL, so more threads stop helping: on a 16-core H200 host, 1 / 2 / 4 / 8 / 16 threads
enumerated 1024^2 rays over 12k bricks in 2416 / 1174 / 785 / 1242 / 2095 ms (measured with
the earlier float64 stepping, about twice slower on one thread than this one). The default is
therefore ``min(cores, DEFAULT_MAX_THREADS)``; ``benchmarks.builders`` measures it.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

import engine
from baselines.brick_sequences import as_ray_arrays, concatenate_csr, csr_from_pairs, ray_brick_intervals

DEFAULT_MAX_THREADS = 4
BOX_PAD = 1.0 / 64.0
STEP_PAST = 1.0 / 8.0
PARITY_CLASSES = 8
TRIANGLES_PER_BOX = 12

# Corner k of a box is (lo or hi) per axis by bits (x: bit 0, y: bit 1, z: bit 2).
_BOX_CORNER_BITS = np.array([[(k >> 0) & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], dtype=bool)
# Two triangles per face over the corners above (-x, +x, -y, +y, -z, +z).
_BOX_TRIANGLES = np.array(
    [
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
    ],
    dtype=np.int32,
)


def _import_embreex():
    try:
        # embreex (Embree) is imported on first use: where its wheel is missing, every other builder still runs
        from embreex.mesh_construction import TriangleMesh
        from embreex.rtcore_scene import EmbreeScene
    except ImportError as err:
        raise RuntimeError("the Embree baseline needs the embreex package (pip install embreex)") from err
    return EmbreeScene, TriangleMesh


def core_count() -> int:
    """Return the number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def default_thread_count() -> int:
    """Threads for the ray casts when none are given: the cores, at most DEFAULT_MAX_THREADS."""
    return min(core_count(), DEFAULT_MAX_THREADS)


def box_mesh(lo: np.ndarray, hi: np.ndarray):
    """Return (vertices (8n, 3) float32, triangles (12n, 3) int32) of n boxes; triangle 12i+j is on box i."""
    lo = np.asarray(lo, dtype=np.float32).reshape(-1, 3)
    hi = np.asarray(hi, dtype=np.float32).reshape(-1, 3)
    vertices = np.where(_BOX_CORNER_BITS[None, :, :], hi[:, None, :], lo[:, None, :]).reshape(-1, 3)
    base = (np.arange(lo.shape[0], dtype=np.int32) * 8)[:, None, None]
    triangles = (base + _BOX_TRIANGLES[None]).reshape(-1, 3)
    return np.ascontiguousarray(vertices, dtype=np.float32), np.ascontiguousarray(triangles, dtype=np.int32)


def parity_class(coords: np.ndarray) -> np.ndarray:
    """Return each brick's parity class (bx % 2) + 2 (by % 2) + 4 (bz % 2), (n,) int64."""
    coords = np.asarray(coords, dtype=np.int64).reshape(-1, 3)
    return (coords[:, 0] & 1) + 2 * (coords[:, 1] & 1) + 4 * (coords[:, 2] & 1)


@dataclass
class _ClassScene:
    scene: object
    bricks: np.ndarray  # (m,) int32 global brick indices of this class, in primitive order
    boxes: np.ndarray  # (m, 6) float32 grown boxes (lo.xyz, hi.xyz), as given to Embree


@dataclass
class EmbreeBrickScene:
    """Embree scenes over the boxes of an engine BrickSet; ``sequences`` enumerates bricks front to back."""

    bricks: engine.BrickSet
    lo: np.ndarray
    hi: np.ndarray
    extent: tuple
    timings_ms: dict = field(default_factory=dict)
    _classes: list = field(default_factory=list, repr=False)

    @classmethod
    def from_brick_set(cls, bricks: engine.BrickSet, extent, robust: bool = True):
        """Build the 8 parity-class scenes over the boxes of ``bricks`` (``.boxes()``, ``.coords``) in a volume of
        ``extent`` (nx, ny, nz); times mesh and commit."""
        EmbreeScene, TriangleMesh = _import_embreex()
        lo, hi = (np.ascontiguousarray(v) for v in bricks.boxes())
        result = cls(bricks=bricks, lo=lo, hi=hi, extent=tuple(float(v) for v in extent))
        klass = parity_class(bricks.coords)
        mesh_ms = 0.0
        commit_ms = 0.0
        empty = np.zeros((0, 3), dtype=np.float32)
        for c in range(PARITY_CLASSES):
            members = np.nonzero(klass == c)[0].astype(np.int32)
            if members.size == 0:
                continue
            boxes = np.concatenate([lo[members] - np.float32(BOX_PAD), hi[members] + np.float32(BOX_PAD)], axis=1)
            start = time.perf_counter()
            vertices, triangles = box_mesh(boxes[:, :3], boxes[:, 3:])
            scene = EmbreeScene(robust=robust)
            TriangleMesh(scene, vertices, triangles)
            mesh_ms += (time.perf_counter() - start) * 1e3
            start = time.perf_counter()
            scene.run(empty, empty)
            commit_ms += (time.perf_counter() - start) * 1e3
            result._classes.append(_ClassScene(scene=scene, bricks=members, boxes=boxes))
        result.timings_ms = {"mesh": mesh_ms, "commit": commit_ms}
        return result

    @property
    def brick_count(self) -> int:
        """Number of bricks in the scenes."""
        return int(self.lo.shape[0])

    def stats(self) -> dict:
        """Return scene statistics: bricks, triangles, scenes."""
        return {
            "bricks": self.brick_count,
            "triangles": self.brick_count * TRIANGLES_PER_BOX,
            "scenes": len(self._classes),
        }

    def _candidates_of_class(self, part: _ClassScene, rays: dict):
        """Cast rays repeatedly in one class scene; return candidate (ray, brick) index arrays."""
        e, d, length = rays["e"], rays["d"], rays["length"]
        rays_found, bricks_found = [], []
        active = np.nonzero(length > 0)[0]
        t = np.zeros(active.shape[0], dtype=np.float32)
        while active.size:
            ea = e[active]
            da = d[active]
            prim = part.scene.run(ea + t[:, None] * da, da)
            hit = prim >= 0
            active, t, ea = active[hit], t[hit], ea[hit]
            local = prim[hit] // TRIANGLES_PER_BOX
            rays_found.append(active)
            bricks_found.append(part.bricks[local])
            box = part.boxes[local]
            # far face of the grown box per axis: hi where d > 0, lo where d < 0, none where d == 0
            plane = np.where(rays["positive"][active], box[:, 3:], box[:, :3])
            t_axis = (plane - ea) * rays["inv"][active] + rays["never"][active]
            exit_t = np.minimum(np.minimum(t_axis[:, 0], t_axis[:, 1]), t_axis[:, 2])
            t = np.maximum(exit_t, t) + rays["step"][active]
            keep = t < length[active]
            active, t = active[keep], t[keep]
        if not rays_found:
            return np.zeros(0, np.int64), np.zeros(0, np.int32)
        return np.concatenate(rays_found), np.concatenate(bricks_found)

    def _chunk_sequences(self, e, d, length):
        """Exact brick lists of a chunk of rays, over all classes: (offsets, brick indices)."""
        zero = d == 0
        norm = np.sqrt((d.astype(np.float64) ** 2).sum(axis=1))
        rays = {
            "e": e,
            "d": d,
            "length": length,
            "positive": d > 0,
            "inv": np.where(zero, np.float32(0), np.float32(1) / np.where(zero, np.float32(1), d)).astype(np.float32),
            "never": np.where(zero, np.float32(np.inf), np.float32(0)),
            "step": (STEP_PAST / np.where(norm > 0, norm, 1.0)).astype(np.float32),
        }
        found = [self._candidates_of_class(part, rays) for part in self._classes]
        if not found:
            return np.zeros(e.shape[0] + 1, np.int64), np.zeros(0, np.int32)
        ray_ids = np.concatenate([f[0] for f in found])
        bricks = np.concatenate([f[1] for f in found])
        t_in, _, on = ray_brick_intervals(
            e[ray_ids], d[ray_ids], length[ray_ids], self.lo[bricks], self.hi[bricks], self.extent
        )
        return csr_from_pairs(e.shape[0], ray_ids[on], bricks[on], t_in[on])

    def sequences(
        self, entry, direction, length, threads: int | None = None, chunk: int = 16384, builder: str = "embree"
    ) -> engine.BrickSequence:
        """Return each ray's bricks front to back (the rule of ``baselines.brick_sequences``) as an
        ``engine.BrickSequence`` over this scene's BrickSet.

        ``entry``/``direction``/``length`` are the engine's voxel-space rays (any leading shape,
        flattened in C order). Chunks of ``chunk`` rays are cast on ``threads`` Python threads
        (default: ``default_thread_count()``).
        """
        e, d, length = as_ray_arrays(entry, direction, length)
        if not np.all(np.isfinite(e)) or not np.all(np.isfinite(d)) or not np.all(np.isfinite(length)):
            raise ValueError("rays must be finite")
        ray_count = e.shape[0]
        if np.any((length > 0) & np.all(d == 0, axis=1)):
            raise ValueError("a ray with positive length has a zero direction")
        threads = default_thread_count() if threads is None else max(1, int(threads))
        starts = list(range(0, ray_count, max(1, chunk)))

        def run_chunk(start):
            sl = slice(start, min(ray_count, start + chunk))
            return self._chunk_sequences(e[sl], d[sl], length[sl])

        if threads == 1 or len(starts) <= 1:
            parts = [run_chunk(s) for s in starts]
        else:
            with ThreadPoolExecutor(max_workers=threads) as pool:
                parts = list(pool.map(run_chunk, starts))
        offsets, indices = concatenate_csr(parts)
        return engine.BrickSequence(offsets, indices, self.bricks, builder=builder)
