"""VTK image data (.vti) through pyvista, imported lazily so the rest of datasets_gen works without it.

Point data: one sample per grid point; VTK's origin is the first point, i.e. the first
sample's centre, so VolumeData.origin = vtk origin - spacing / 2 and dims = point dims.
Cell data: one sample per cell; dims = point dims - 1 and VolumeData.origin = vtk origin.
The scalar array is the one named by array_name, else the active scalars, else the first
single-component point array, else the first single-component cell array.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.sidecar import check_geometry, loader_errors, regular_file, volume_bytes
from datasets_gen.volume import VolumeData

VTK_TYPES = {
    "Int8": 1,
    "UInt8": 1,
    "Int16": 2,
    "UInt16": 2,
    "Int32": 4,
    "UInt32": 4,
    "Int64": 8,
    "UInt64": 8,
    "Float32": 4,
    "Float64": 8,
}
# Largest ratio of declared bytes to file bytes accepted for compressed data (zlib tops out near 1032:1).
MAX_COMPRESSION_RATIO = 1100
SCAN_CHUNK = 1 << 20
TAG = re.compile(r"<(VTKFile|ImageData|Piece|DataArray|AppendedData)\b([^<>]*)>")
ATTR = re.compile(r"""([A-Za-z_]+)\s*=\s*(?:"([^"]*)"|'([^']*)')""")


def _xml_tags(path: Path) -> list[tuple[str, dict]]:
    """The VTKFile, ImageData, Piece and DataArray tags with their attributes, up to any appended data.

    Scans the file in chunks as text, so that binary appended data and long inline data cost no
    more than a pass; no XML parser (and no VTK) sees the file before these tags are checked.
    """
    tags, seen, carry, base = [], set(), "", 0
    with open(path, "rb") as f:
        while chunk := f.read(SCAN_CHUNK):
            text = carry + chunk.decode("latin-1")
            start = base - len(carry)
            for match in TAG.finditer(text):
                if start + match.start() in seen:
                    continue
                seen.add(start + match.start())
                if match.group(1) == "AppendedData":
                    return tags
                attrs = {
                    m.group(1): m.group(2) if m.group(2) is not None else m.group(3)
                    for m in ATTR.finditer(match.group(2))
                }
                tags.append((match.group(1), attrs))
            base += len(chunk)
            carry = text[-4096:]
    return tags


def check_vti_header(path: Path) -> None:
    """Checks a .vti's XML header (file type, extent, array types, declared sizes) before VTK reads it."""
    tags = _xml_tags(path)
    files = [a for t, a in tags if t == "VTKFile"]
    if not files or files[0].get("type") != "ImageData":
        raise VolumeFileError(path, 'not a VTK XML ImageData file (no <VTKFile type="ImageData">)')
    images = [a for t, a in tags if t == "ImageData"]
    if not images:
        raise VolumeFileError(path, "no <ImageData> element")
    try:
        extent = [int(v) for v in images[0].get("WholeExtent", "").split()]
    except ValueError:
        extent = []
    if len(extent) != 6 or any(extent[2 * a + 1] < extent[2 * a] for a in range(3)):
        raise VolumeFileError(
            path,
            f"field 'WholeExtent' must be 6 integers x0 x1 y0 y1 z0 z1 with x0 <= x1, "
            f"got {images[0].get('WholeExtent')!r}",
        )
    points = [extent[2 * a + 1] - extent[2 * a] + 1 for a in range(3)]
    for name in ("Spacing", "Origin"):
        if name in images[0]:
            try:
                values = [float(v) for v in images[0][name].split()]
            except ValueError:
                values = []
            if len(values) != 3:
                raise VolumeFileError(path, f"field {name!r} must be 3 numbers, got {images[0][name]!r}")
    compressed = "compressor" in files[0]
    file_bytes = path.stat().st_size
    for tag, attrs in tags:
        if tag != "DataArray":
            continue
        label = attrs.get("Name", "?")
        kind = attrs.get("type")
        if kind not in VTK_TYPES:
            raise VolumeFileError(path, f"array {label!r} has type {kind!r}; need one of {', '.join(VTK_TYPES)}")
        try:
            components = int(attrs.get("NumberOfComponents", "1"))
        except ValueError:
            components = 0
        if not 1 <= components <= 16:
            raise VolumeFileError(
                path,
                f"array {label!r}: field 'NumberOfComponents' must be 1..16, got {attrs.get('NumberOfComponents')!r}",
            )
        declared = volume_bytes(path, points + [components], VTK_TYPES[kind])
        allowed = file_bytes * (MAX_COMPRESSION_RATIO if compressed else 1)
        if declared > allowed:
            raise VolumeFileError(
                path,
                f"array {label!r}: extent {'x'.join(map(str, points))} declares {declared} "
                f"bytes, more than a {file_bytes}-byte file can hold",
            )


def _pyvista():
    """The pyvista module, or an ImportError saying it is needed for .vti."""
    try:
        # pyvista loads VTK and its OpenGL libraries: imported on first use, so what needs no 3-D view runs without them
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
                    raise VolumeFileError(
                        path, f"array {array_name!r} has {values.shape[1]} components, need a scalar array"
                    )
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


@loader_errors
def read_vti(path: str | os.PathLike, array_name: str | None = None) -> VolumeData:
    """Load a .vti volume's scalar point or cell data (its header checked before VTK reads it)."""
    path = regular_file(path)
    check_vti_header(path)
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
    spacing, origin = check_geometry(path, spacing, origin)
    nx, ny, nz = (int(d) for d in dims)
    if values.size != nx * ny * nz:
        raise VolumeFileError(
            path, f"array {name!r} has {values.size} values, {association} dims {nx}x{ny}x{nz} need {nx * ny * nz}"
        )
    array, conversion = to_engine_dtype(values.reshape(nz, ny, nx), path)
    meta = {"source": str(path), "format": "vti", "association": association, "array": name}
    direction = getattr(image, "direction_matrix", None)
    if direction is not None and not np.allclose(np.asarray(direction), np.eye(3)):
        meta["direction_matrix"] = np.asarray(direction).tolist()
    if conversion:
        meta["conversion"] = conversion
    return VolumeData(np.ascontiguousarray(array), spacing, origin, path.stem, meta)


def write_vti(
    path: str | os.PathLike, volume: VolumeData, cell_data: bool = False, array_name: str = "scalars"
) -> Path:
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
