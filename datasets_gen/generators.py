"""The registry of named volume generators: what `bvhbench generate NAME` and the cache can build."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


from datasets_gen import aneurism, nbody
from datasets_gen.deposit_gpu import DEVICES
from datasets_gen.deposit_gpu import resolve_device as _resolve_gpu_device
from datasets_gen.volume import VolumeData


@dataclass(frozen=True)
class Generator:
    """A named generator: version (bump on any change of output), dtypes, default size, the function, its devices
    and the smallest size it makes.

    run(size, dtype, seed, out, progress) runs on the CPU; a generator whose devices include
    "gpu" also takes run(..., device="gpu").
    """

    name: str
    version: int
    dtypes: tuple[str, ...]
    default_size: int
    run: Callable[..., VolumeData]
    description: str
    devices: tuple[str, ...] = ("cpu",)
    min_size: int = 1


GENERATORS = {
    "nbody": Generator(
        "nbody",
        nbody.GENERATOR_VERSION,
        nbody.DTYPES,
        256,
        lambda size, dtype, seed, out, progress, device="cpu": nbody.generate(
            size, dtype, seed, out=out, progress=progress, device=device
        ),
        "particle-mesh n-body density (halos, filaments, voids)",
        ("cpu", "gpu"),
        nbody.MIN_SIZE,
    ),
    "aneurism": Generator(
        "aneurism",
        aneurism.GENERATOR_VERSION,
        aneurism.DTYPES,
        aneurism.DEFAULT_SIZE,
        lambda size, dtype, seed, out, progress: aneurism.generate(size, seed, dtype, out=out, progress=progress),
        "branching vessel tree with saccular aneurysms (angiography-like)",
        min_size=aneurism.MIN_SIZE,
    ),
}


def get_generator(name: str) -> Generator:
    """The generator registered under name, or ValueError listing the known ones."""
    try:
        return GENERATORS[name]
    except KeyError:
        raise ValueError(f"unknown dataset generator {name!r}; known: {', '.join(GENERATORS)}") from None


def resolve_device(generator: Generator, device: str, size: int) -> str:
    """The device ('cpu' or 'gpu') a run uses; 'auto' takes the GPU only for a generator with a GPU path."""
    if device not in DEVICES:
        raise ValueError(f"device must be one of {DEVICES}, got {device!r}")
    if device == "gpu" and "gpu" not in generator.devices:
        raise ValueError(f"generator {generator.name!r} has no GPU path; use device 'cpu' or 'auto'")
    if device == "auto" and "gpu" not in generator.devices:
        return "cpu"
    return _resolve_gpu_device(device, size)
