"""External reference renderers: rows of a renderer that is not ours (VTK's fixed-point CPU ray caster).

Their images are not ours, so they are never bit-equal to naive marching and are not accelerators: the report
shows them apart, with their PSNR against our naive image, and never counts them as failing equality or as
winning a frame.
"""

from __future__ import annotations

import pandas as pd

from baselines.vtk_fixed_point import NAME as VTK_FIXED_POINT  # VTK's vtkFixedPointVolumeRayCastMapper row
from harness.run.vtk_row import NAIVE_PSNR as PSNR_VS_NAIVE  # the row's PSNR (dB) against naive of the same view

EXTERNAL_REFERENCES = (VTK_FIXED_POINT,)
__all__ = ["EXTERNAL_REFERENCES", "PSNR_VS_NAIVE", "VTK_FIXED_POINT", "is_accelerated", "is_external"]


def is_external(frame: pd.DataFrame) -> pd.Series:
    """Rows of an external reference renderer."""
    return frame["builder_name"].isin(EXTERNAL_REFERENCES)


def is_accelerated(frame: pd.DataFrame) -> pd.Series:
    """Rows of our accelerated structures: neither naive marching nor an external reference."""
    return (frame["builder_name"] != "naive") & ~is_external(frame)
