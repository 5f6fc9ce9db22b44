"""The registry of named volume generators: what `bvhbench generate NAME` and the cache can build."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from datasets_gen import aneurism, nbody
from datasets_gen.volume import VolumeData


@dataclass(frozen=True)
class Generator:
    """A named generator: version (bump on any change of output), dtypes, default size and the function."""

    name: str
    version: int
    dtypes: tuple[str, ...]
    default_size: int
    run: Callable[[int, str, int, np.ndarray | None, Callable[[float], None] | None], VolumeData]
    description: str


GENERATORS = {
    "nbody": Generator(
        "nbody", nbody.GENERATOR_VERSION, nbody.DTYPES, 256,
        lambda size, dtype, seed, out, progress: nbody.generate(size, dtype, seed, out=out, progress=progress),
        "particle-mesh n-body density (halos, filaments, voids)"),
    "aneurism": Generator(
        "aneurism", aneurism.GENERATOR_VERSION, aneurism.DTYPES, aneurism.DEFAULT_SIZE,
        lambda size, dtype, seed, out, progress: aneurism.generate(size, seed, dtype, out=out, progress=progress),
        "branching vessel tree with saccular aneurysms (angiography-like)"),
}


def get_generator(name: str) -> Generator:
    """The generator registered under name, or ValueError listing the known ones."""
    try:
        return GENERATORS[name]
    except KeyError:
        raise ValueError(f"unknown dataset generator {name!r}; known: {', '.join(GENERATORS)}") from None
