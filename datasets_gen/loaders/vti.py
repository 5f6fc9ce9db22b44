"""VTK image data (.vti) through pyvista, imported lazily so the rest of datasets_gen works without it.

Point data: one sample per grid point; VTK's origin is the first point, i.e. the first
sample's centre, so VolumeData.origin = vtk origin - spacing / 2 and dims = point dims.
Cell data: one sample per cell; dims = point dims - 1 and VolumeData.origin = vtk origin.
The scalar array is the one named by array_name, else the active scalars, else the first
single-component point array, else the first single-component cell array.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.volume import VolumeData


def _pyvista():
    """The pyvista module, or an ImportError saying it is needed for .vti."""
    try:
        import pyvista
    except ImportError as err:
        raise ImportError("reading or writing .vti files needs pyvista (pip install pyvista)") from err
    return pyvista


def _pick_array(image, array_name: str | None, path) -> tuple[np.ndarray, str, str]:
    """(values, association 'point'|'cell', name) of the scalar array to load."""
    if array_name is not None:
        for association, data in (("point", image.point_data), ("cell", image.cell_data)):
            if array_name in data.keys():
                values = np.asarray(data[array_name])
                if values.ndim != 1:
                    raise VolumeFileError(path, f"array {array_name!r} has {values.shape[1]} components, "
                                                "need a scalar array")
                return values, association, array_name
        raise VolumeFileError(path, f"no array named {array_name!r}")
    active = image.active_scalars_name
    for association, data in (("point", image.point_data), ("cell", image.cell_data)):
        if active is not None and active in data.keys() and np.asarray(data[active]).ndim == 1:
            return np.asarray(data[active]), association, active
    for association, data in (("point", image.point_data), ("cell", image.cell_data)):
        for name in data.keys():
            values = np.asarray(data[name])
            if values.ndim == 1 and values.dtype.kind in "biuf":
                return values, association, name
    raise VolumeFileError(path, "no scalar array (no single-component point or cell data)")


def read_vti(path: str | os.PathLike, array_name: str | None = None) -> VolumeData:
    """Load a .vti volume's scalar point or cell data."""
    path = Path(path)
    if not path.is_file():
        raise VolumeFileError(path, "no such file")
    pv = _pyvista()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            image = pv.read(path)
        except Exception as err:  # vtk reports parse failures through many exception types
            raise VolumeFileError(path, f"not a readable VTK image file ({err})") from None
    if caught:
        raise VolumeFileError(path, f"not a readable VTK image file ({caught[0].message})")
    if not isinstance(image, pv.ImageData) or image.n_points == 0:
        raise VolumeFileError(path, "not VTK image data (or it is empty)")
    values, association, name = _pick_array(image, array_name, path)
    dims = np.array(image.dimensions, dtype=int)
    spacing = np.array(image.spacing, dtype=float)
    origin = np.array(image.origin, dtype=float)
    if association == "cell":
        dims = np.maximum(dims - 1, 1)
    else:
        origin = origin - 0.5 * spacing
    nx, ny, nz = (int(d) for d in dims)
    if values.size != nx * ny * nz:
        raise VolumeFileError(path, f"array {name!r} has {values.size} values, {association} dims "
                                    f"{nx}x{ny}x{nz} need {nx * ny * nz}")
    array, conversion = to_engine_dtype(values.reshape(nz, ny, nx), path)
    meta = {"source": str(path), "format": "vti", "association": association, "array": name}
    direction = getattr(image, "direction_matrix", None)
    if direction is not None and not np.allclose(np.asarray(direction), np.eye(3)):
        meta["direction_matrix"] = np.asarray(direction).tolist()
    if conversion:
        meta["conversion"] = conversion
    return VolumeData(np.ascontiguousarray(array), tuple(spacing), tuple(origin), path.stem, meta)


def write_vti(path: str | os.PathLike, volume: VolumeData, cell_data: bool = False,
              array_name: str = "scalars") -> Path:
    """Write volume to .vti as point data (default) or cell data; return the path."""
    pv = _pyvista()
    path = Path(path)
    nx, ny, nz = volume.dims
    spacing = np.array(volume.spacing)
    origin = np.array(volume.origin)
    if cell_data:
        image = pv.ImageData(dimensions=(nx + 1, ny + 1, nz + 1), spacing=tuple(spacing), origin=tuple(origin))
        image.cell_data[array_name] = volume.array.ravel()
    else:
        image = pv.ImageData(dimensions=(nx, ny, nz), spacing=tuple(spacing), origin=tuple(origin + 0.5 * spacing))
        image.point_data[array_name] = volume.array.ravel()
    image.save(path)
    return path
