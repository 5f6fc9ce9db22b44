"""build_grid: the brick grid as the accelerator (a value-range macrocell grid, as in Open VKL),
optionally with a Chebyshev distance field for multi-brick jumps (engine/include/bvh/render/grid_dda.h)."""

from __future__ import annotations

import numpy as np

from . import _backend
from .build import BuildInfo
from .scene_key import SceneKey
from .tree import BrickSet
from .vocabulary import DEFAULT_MODE
from .vocabulary import MAX_GRID_RADIUS as MAX_RADIUS
from .volume import Volume, check_mode, check_tf


class MacrocellGrid:
    """One byte per brick on a backend: 0 for a non-empty brick, else a radius r >= 1 such that
    every brick within Chebyshev distance r - 1 is empty. `max_radius` 1 is the plain
    macrocell grid (the classification itself); larger values a distance field capped there.
    engine.render marches it with an exact 3-D DDA (RenderInfo.path "grid")."""

    def __init__(self, core, volume: Volume, mode: str, max_radius: int, scene: SceneKey | None = None):
        self._core = core
        self.scene = scene  # what it was built for: engine.render refuses another volume or TF
        self.backend = volume.backend
        self.brick_dims = volume.brick_dims
        self.brick_size = volume.brick_size
        self.dims = volume.dims
        self.mode = mode
        self.max_radius = int(max_radius)
        self._cells = None
        self._bricks = None

    @property
    def builder(self) -> str:
        """Name of the structure: 'grid-dda' or 'grid-distance<r>'."""
        return "grid-dda" if self.max_radius == 1 else f"grid-distance{self.max_radius}"

    @property
    def cells(self) -> np.ndarray:
        """(bnz, bny, bnx) uint8 host copy of the cell bytes."""
        if self._cells is None:
            bx, by, bz = self.brick_dims
            self._cells = np.asarray(self._core.cells()).reshape(bz, by, bx)
        return self._cells

    @property
    def bricks(self) -> BrickSet:
        """The non-empty bricks (cells equal to 0)."""
        if self._bricks is None:
            ids = np.flatnonzero(self.cells.reshape(-1) == 0).astype(np.int32)
            self._bricks = BrickSet(ids, self.brick_dims, self.brick_size, self.dims, mode=self.mode, scene=self.scene)
        return self._bricks

    def stats(self) -> dict:
        """Cell counts and the radius histogram summary, for result rows."""
        c = self.cells
        empty = c[c > 0].astype(np.float64)
        return {
            "cells": int(c.size),
            "bricks": self.bricks.count,
            "max_radius": self.max_radius,
            "mean_empty_radius": float(empty.mean()) if empty.size else 0.0,
        }

    def __repr__(self) -> str:
        return f"MacrocellGrid({self.builder}, bricks={self.brick_dims}, backend={self.backend!r})"


def build_grid(volume: Volume, tf, mode: str = DEFAULT_MODE, max_radius: int = 1):
    """Classifies `volume` under `tf` and builds its cell grid; returns (MacrocellGrid, BuildInfo).

    max_radius 1: the macrocell grid, whose build is the classification plus one byte per
    brick (phase `cells`); 2..255: the Chebyshev distance to the nearest non-empty brick,
    capped at max_radius, from three separable passes (phase `distance`, cost grows with the
    cap), so that the DDA jumps up to max_radius - 1 empty bricks at once. Images equal naive
    marching bit for bit either way.
    """
    if not isinstance(volume, Volume):
        raise TypeError(f"expected an engine.Volume, got {type(volume).__name__}")
    check_tf(tf)
    code = check_mode(mode)
    if isinstance(max_radius, bool) or int(max_radius) != max_radius or not 1 <= int(max_radius) <= MAX_RADIUS:
        raise ValueError(f"max_radius must be an integer in [1, {MAX_RADIUS}], got {max_radius!r}")
    with volume.lock:
        out = _backend.core(volume.backend).build_grid(
            volume._core, tf.table, tf.domain[0], tf.domain[1], code, int(max_radius)
        )
    grid = MacrocellGrid(out.grid, volume, mode, int(max_radius), scene=SceneKey.of(volume, tf, mode))
    info = BuildInfo(
        phases=dict(out.times),
        bricks_total=out.bricks_total,
        bricks_nonempty=out.bricks_nonempty,
        mode=mode,
        backend=volume.backend,
        shape=grid.builder,
    )
    return grid, info
