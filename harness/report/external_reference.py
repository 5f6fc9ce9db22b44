"""External reference renderers: rows of a renderer that is not ours (VTK's fixed-point CPU ray caster).

Their images are not ours, so they are never bit-equal to naive marching and are not accelerators: the report
shows them apart, with their PSNR against our naive image, and never counts them as failing equality or as
winning a frame.
"""

from __future__ import annotations

import pandas as pd

VTK_FIXED_POINT = "vtk-fixed-point"  # builder name of VTK's vtkFixedPointVolumeRayCastMapper row
EXTERNAL_REFERENCES = (VTK_FIXED_POINT,)
PSNR_VS_NAIVE = "psnr_vs_naive"  # the row's PSNR (dB) of its image against naive marching of the same view


def is_external(frame: pd.DataFrame) -> pd.Series:
    """Rows of an external reference renderer."""
    return frame["builder_name"].isin(EXTERNAL_REFERENCES)


def is_accelerated(frame: pd.DataFrame) -> pd.Series:
    """Rows of our accelerated structures: neither naive marching nor an external reference."""
    return (frame["builder_name"] != "naive") & ~is_external(frame)
