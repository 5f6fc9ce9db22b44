"""bvhbench datasets: synthetic n-body and aneurism-like generators, volume loaders,
transfer-function presets, brick sparsity and the volume cache."""
from datasets_gen.volume import VolumeData

__all__ = ["VolumeData"]
