"""build_lbvh: the timed LBVH pipeline (classify, compact, morton, sort, split, refit, world)."""
from __future__ import annotations

from dataclasses import dataclass, field

from . import _backend
from .scene_key import SceneKey
from .tree import BrickSet, Tree
from .volume import Volume, check_mode, check_tf

REFIT_MODES = {"bottom_up": 0, "walk_to_root": 1}
PHASES = ("classify", "compact", "morton", "sort", "split", "refit", "world")


@dataclass
class BuildInfo:
    """Phase timings (ms, pipeline order) and counts of one build."""
    phases: dict = field(default_factory=dict)
    cached: bool = False
    bricks_total: int = 0
    bricks_nonempty: int = 0
    key_bits: int = 30
    mode: str = "range"
    refit: str = "bottom_up"
    backend: str = "cpu"

    @property
    def total_ms(self) -> float:
        """Sum of all phases (the cache check included when it ran)."""
        return float(sum(self.phases.values()))

    def __getitem__(self, phase: str) -> float:
        return self.phases[phase]


def build_lbvh(volume: Volume, tf, mode: str = "range", refit: str = "bottom_up", cache: bool = True):
    """Builds an LBVH over the bricks of `volume` that `tf` makes non-empty.

    Returns (Tree, BuildInfo). With `cache`, a classification equal to the previous build's
    (same mode and refit) returns that tree: BuildInfo.cached is True and only
    `classify` and `cache_check` are timed.
    """
    if not isinstance(volume, Volume):
        raise TypeError(f"expected an engine.Volume, got {type(volume).__name__}")
    check_tf(tf)
    code = check_mode(mode)
    if refit not in REFIT_MODES:
        raise ValueError(f"unknown refit variant {refit!r}: expected one of {tuple(REFIT_MODES)}")
    with volume.lock:
        return _build_locked(volume, tf, mode, code, refit, cache)


def _build_locked(volume: Volume, tf, mode: str, code: int, refit: str, cache: bool):
    """build_lbvh's engine call and tree cache, with the volume's lock held."""
    out = _backend.core(volume.backend).build_lbvh(volume._core, tf.table, tf.domain[0], tf.domain[1], code,
                                                   REFIT_MODES[refit], bool(cache))
    info = BuildInfo(phases={name: float(ms) for name, ms in out["times"]}, cached=bool(out["cached"]),
                     bricks_total=int(out["bricks_total"]), bricks_nonempty=int(out["bricks_nonempty"]),
                     key_bits=int(out["key_bits"]), mode=mode, refit=refit, backend=volume.backend)
    key = (mode, refit)
    trees = volume._tree_cache
    scene = SceneKey.of(volume, tf, mode)
    if info.cached and key in trees:
        tree = trees[key]
        if tree.scene != scene:  # an equal classification under another transfer function
            tree = tree.rebound(BrickSet(tree.bricks.ids, volume.brick_dims, volume.brick_size, volume.dims,
                                         mode=mode, scene=scene))
        return tree, info
    core = out["tree"]
    bricks = BrickSet(core.brick_ids(), volume.brick_dims, volume.brick_size, volume.dims, mode=mode, scene=scene)
    tree = Tree(core, volume.backend, bricks, builder=f"lbvh-{volume.backend}")
    if cache:
        trees[key] = tree
    return tree, info
