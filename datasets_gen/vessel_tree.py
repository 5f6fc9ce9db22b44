"""Geometry of a synthetic arterial tree: tapered tube segments grown by random branching, plus saccular aneurysms.

Method: constrained random branching growth. Each branch is a persistent random walk
(steps about twice its radius, direction kept inside the volume by a soft boundary pull)
that ends in a bifurcation whose daughter radii follow Murray's law, r_parent^3 =
r_1^3 + r_2^3 (Murray 1926), with an asymmetry ratio and branching angles in the range
measured in human arterial trees (Zamir 1999). Aneurysms are spheres attached by a neck
to the side of a vessel near a bifurcation, where saccular aneurysms typically form.
All lengths are in voxels of the target grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TubeSegment:
    """A straight tapered tube from p0 (radius r0) to p1 (radius r1); points are (x, y, z) voxel coordinates."""

    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    r0: float
    r1: float


@dataclass(frozen=True)
class Aneurysm:
    """A saccular aneurysm: a sphere (centre, radius) joined to its parent vessel at neck_point."""

    centre: tuple[float, float, float]
    radius: float
    neck_point: tuple[float, float, float]
    neck_radius: float


@dataclass
class VesselTree:
    """The tube segments, bifurcation points and aneurysms of one synthetic tree."""

    segments: list[TubeSegment]
    bifurcations: list[tuple[tuple[float, float, float], tuple[float, float, float], float]]
    aneurysms: list[Aneurysm]


def _unit(v: np.ndarray) -> np.ndarray:
    """v scaled to unit length."""
    return v / np.linalg.norm(v)


def _rotate_away(direction: np.ndarray, angle: float, azimuth: float) -> np.ndarray:
    """direction tilted by `angle` (radians) towards the perpendicular at `azimuth` around it."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(direction[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = _unit(np.cross(direction, helper))
    w = np.cross(direction, u)
    perpendicular = np.cos(azimuth) * u + np.sin(azimuth) * w
    return _unit(np.cos(angle) * direction + np.sin(angle) * perpendicular)


def grow_tree(
    size: int,
    rng: np.random.Generator,
    root_radius: float = 7.5,
    min_radius: float = 1.0,
    min_bifurcations: int = 20,
    aneurysm_count: int = 3,
) -> VesselTree:
    """Grow a branching vessel tree filling a size^3 volume, with at least min_bifurcations and aneurysm_count aneurysms."""
    scale = size / 256.0
    margin = 6.0 * scale
    centre = np.full(3, size / 2.0)
    for _attempt in range(64):
        segments: list[TubeSegment] = []
        bifurcations: list[tuple[tuple[float, float, float], tuple[float, float, float], float]] = []
        start = np.array([size * 0.5 + rng.uniform(-8, 8) * scale, size * 0.5 + rng.uniform(-8, 8) * scale, margin])
        stack = [(start, np.array([0.0, 0.0, 1.0]), root_radius * scale, 0)]
        while stack:
            point, direction, radius, depth = stack.pop()
            length = rng.uniform(7.0, 12.0) * max(radius, 1.5 * scale) + 10.0 * scale
            if depth == 0:
                length = size * 0.35
            travelled = 0.0
            end_radius = radius * 0.93
            inside = True
            while travelled < length:
                step = max(2.0 * radius, 3.0 * scale)
                to_centre = centre - point
                pull = np.zeros(3)
                for axis in range(3):
                    if point[axis] < margin * 3 or point[axis] > size - margin * 3:
                        pull[axis] = to_centre[axis] / size
                direction = _unit(direction + rng.normal(0.0, 0.18, 3) + 1.5 * pull)
                t0 = travelled / length
                travelled = min(length, travelled + step)
                t1 = travelled / length
                nxt = point + direction * step
                r0 = radius + (end_radius - radius) * t0
                r1 = radius + (end_radius - radius) * t1
                segments.append(TubeSegment(tuple(point), tuple(nxt), r0, r1))
                point = nxt
                if np.any(point < margin) or np.any(point > size - margin):
                    inside = False
                    break
            if not inside:
                continue
            asymmetry = rng.uniform(0.55, 1.0)
            r_major = end_radius / (1.0 + asymmetry**3) ** (1.0 / 3.0)
            r_minor = asymmetry * r_major
            if r_minor < min_radius * scale:
                continue
            bifurcations.append((tuple(point), tuple(direction), end_radius))
            azimuth = rng.uniform(0.0, 2.0 * np.pi)
            angle_major = np.radians(rng.uniform(15.0, 35.0))
            angle_minor = np.radians(rng.uniform(35.0, 70.0))
            stack.append((point, _rotate_away(direction, angle_minor, azimuth + np.pi), r_minor, depth + 1))
            stack.append((point, _rotate_away(direction, angle_major, azimuth), r_major, depth + 1))
        if len(bifurcations) < min_bifurcations:
            continue
        aneurysms = _place_aneurysms(bifurcations, aneurysm_count, scale, size, rng)
        if len(aneurysms) == aneurysm_count:
            return VesselTree(segments, bifurcations, aneurysms)
    raise RuntimeError("could not grow a vessel tree with the requested bifurcations and aneurysms")


def _place_aneurysms(bifurcations, count: int, scale: float, size: int, rng: np.random.Generator) -> list[Aneurysm]:
    """Put `count` aneurysms at bifurcations of medium vessels (radius 2..5 voxels at 256^3), bulging sideways.

    The sac is about twice as wide as its parent vessel (radius 4..10 voxels at 256^3) and
    joins it through a neck narrower than the sac, as saccular aneurysms do.
    """
    medium = [b for b in range(len(bifurcations)) if 2.0 * scale <= bifurcations[b][2] <= 5.0 * scale]
    candidates = sorted(medium, key=lambda b: -bifurcations[b][2])[: count * 3]
    if len(candidates) < count:
        return []
    chosen = rng.choice(len(candidates), size=count, replace=False)
    aneurysms = []
    for c in sorted(chosen):
        point, direction, radius = bifurcations[candidates[c]]
        point = np.asarray(point)
        direction = np.asarray(direction)
        sac_radius = float(np.clip(rng.uniform(1.6, 2.4) * radius, 4.0 * scale, 10.0 * scale))
        side = _rotate_away(direction, np.radians(rng.uniform(60.0, 90.0)), rng.uniform(0.0, 2.0 * np.pi))
        neck_point = point - direction * radius
        sac_centre = neck_point + side * (radius + 0.7 * sac_radius)
        sac_centre = np.clip(sac_centre, sac_radius + 2.0, size - sac_radius - 2.0)
        aneurysms.append(
            Aneurysm(tuple(sac_centre), sac_radius, tuple(neck_point), max(0.8 * radius, 0.5 * sac_radius))
        )
    return aneurysms
