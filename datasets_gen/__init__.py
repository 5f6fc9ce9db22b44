"""bvhbench datasets: synthetic n-body and aneurism-like generators, volume loaders,
transfer-function presets, brick sparsity and the volume cache.

- `VolumeData(array, spacing, origin, name, meta)`: what generators and loaders return.
- `nbody.generate(size, dtype, seed, out=None, progress=None)`, `aneurism.generate(size=256, seed=0)`.
- `cache.get_or_generate(name, size, dtype, seed)`: cached by content hash, written atomically.
- `loaders.load(path)` / `loaders.save(path, volume)`: raw + JSON sidecar, .npy, .nrrd, .vti.
- `presets.get(dataset, "sparse" | "dense" | "narrow", dtype)`: RGBA tables over a value domain.
- `sparsity.nonempty_brick_fraction(array, preset, brick_size=8)`: the engine's `range` rule.
"""

from datasets_gen.volume import VolumeData

__all__ = ["VolumeData"]
