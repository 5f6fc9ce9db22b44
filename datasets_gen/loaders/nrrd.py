"""NRRD reader and writer (the subset volume data uses), following the NRRD format specification
(Kindlmann, teem.sourceforge.net/nrrd/format.html).

Read: magic NRRD0001..NRRD0005, `field: value` lines and `key:=value` pairs, comments;
type (all standard spellings), dimension 3 (or 4 with a leading axis of size 1), sizes,
encoding raw | gzip (gz) | bzip2 (bz2) | ascii (text, txt), endian, byte skip, line skip,
data file (a single detached file, relative to the header), spacings or axis-aligned
space directions, space origin. NRRD's space origin is the position of the first
sample's centre; VolumeData.origin is the box corner, so origin = space origin - spacing / 2.
Write: NRRD0004 with attached raw or gzip data, little endian, space directions and
space origin.
"""

from __future__ import annotations

import bz2
import gzip
import os
import re
import zlib
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.sidecar import check_geometry, loader_errors, regular_file, volume_bytes
from datasets_gen.volume import VolumeData

MAX_HEADER_LINES = 10000

TYPE_NAMES = {
    "i1": ("signed char", "int8", "int8_t"),
    "u1": ("uchar", "unsigned char", "uint8", "uint8_t"),
    "i2": ("short", "short int", "signed short", "signed short int", "int16", "int16_t"),
    "u2": ("ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"),
    "i4": ("int", "signed int", "int32", "int32_t"),
    "u4": ("uint", "unsigned int", "uint32", "uint32_t"),
    "i8": ("longlong", "long long", "long long int", "signed long long", "signed long long int", "int64", "int64_t"),
    "u8": ("ulonglong", "unsigned long long", "unsigned long long int", "uint64", "uint64_t"),
    "f4": ("float",),
    "f8": ("double",),
}
NUMPY_OF_TYPE = {name: code for code, names in TYPE_NAMES.items() for name in names}
TYPE_OF_NUMPY = {
    "u1": "uint8",
    "i1": "int8",
    "u2": "uint16",
    "i2": "int16",
    "u4": "uint32",
    "i4": "int32",
    "u8": "uint64",
    "i8": "int64",
    "f4": "float",
    "f8": "double",
}
ENCODINGS = {
    "raw": "raw",
    "gzip": "gzip",
    "gz": "gzip",
    "bzip2": "bzip2",
    "bz2": "bzip2",
    "ascii": "ascii",
    "text": "ascii",
    "txt": "ascii",
}


def read_header(f, path) -> dict[str, str]:
    """Read the header lines from an open binary file up to the blank line; return field -> value (lower-case keys)."""
    magic = f.readline()
    if not re.match(rb"^NRRD000[1-5]\s*$", magic):
        raise VolumeFileError(path, "not an NRRD file (missing NRRD000x magic line)")
    fields: dict[str, str] = {}
    for _ in range(MAX_HEADER_LINES):
        line = f.readline(65536)
        if not line:
            break
        text = line.decode("latin-1").rstrip("\r\n")
        if text == "":
            break
        if text.startswith("#") or ":=" in text.split(": ", 1)[0]:
            continue
        if ": " not in text:
            raise VolumeFileError(path, f"malformed header line {text!r}")
        key, value = text.split(": ", 1)
        fields[key.strip().lower()] = value.strip()
    else:
        raise VolumeFileError(path, f"NRRD header has more than {MAX_HEADER_LINES} lines")
    return fields


def _skip_lines(payload: bytes, count: int) -> bytes:
    """payload after its first `count` lines (linear time: one slice)."""
    start = 0
    for _ in range(count):
        end = payload.find(b"\n", start)
        if end < 0:
            return b""
        start = end + 1
    return payload[start:]


def _inflate(payload: bytes, encoding: str, limit: int, source) -> bytes:
    """Decompressed gzip/bzip2 payload, stopping after `limit` bytes (a bomb never inflates further)."""
    if encoding == "gzip":
        decoder = zlib.decompressobj(wbits=47)  # gzip or zlib header, detected
        errors: tuple = (zlib.error,)
    else:
        decoder = bz2.BZ2Decompressor()
        errors = (OSError, ValueError, EOFError)
    out, data = [], payload
    total = 0
    try:
        while total <= limit:
            chunk = (
                decoder.decompress(data, limit + 1 - total)
                if encoding == "gzip"
                else decoder.decompress(data, max_length=limit + 1 - total)
            )
            total += len(chunk)
            out.append(chunk)
            data = decoder.unconsumed_tail if encoding == "gzip" else b""
            if decoder.eof or (encoding == "gzip" and not data) or (encoding == "bzip2" and decoder.needs_input):
                break
    except errors as err:
        raise VolumeFileError(source, f"{encoding} data is corrupt or truncated ({err})") from None
    result = b"".join(out)
    if len(result) > limit:
        raise VolumeFileError(
            source, f"size mismatch: {encoding} data inflates to more than the {limit} bytes the header declares"
        )
    if not decoder.eof:
        raise VolumeFileError(source, f"{encoding} data is truncated (stream ends before its end marker)")
    return result


def _vector(text: str, path, field: str) -> list[float] | None:
    """Parse '(a,b,c)' into floats, 'none' into None."""
    if text.strip().lower() == "none":
        return None
    match = re.fullmatch(r"\s*\(([^)]*)\)\s*", text)
    if not match:
        raise VolumeFileError(path, f"malformed vector {text!r} in field {field!r}")
    try:
        return [float(v) for v in match.group(1).split(",")]
    except ValueError:
        raise VolumeFileError(path, f"malformed vector {text!r} in field {field!r}") from None


def _geometry(fields: dict[str, str], ndim: int, path) -> tuple[list[float], list[float] | None, dict]:
    """Per-axis spacing, the first sample's position (or None) and extra meta from spacings / space fields."""
    meta: dict = {}
    spacing = [1.0] * ndim
    origin = None
    if "space directions" in fields:
        vectors = [
            _vector(v, path, "space directions")
            for v in re.findall(r"\([^)]*\)|none", fields["space directions"], flags=re.I)
        ]
        if len(vectors) != ndim:
            raise VolumeFileError(path, f"'space directions' has {len(vectors)} entries for dimension {ndim}")
        for axis, vector in enumerate(vectors):
            if vector is None:
                continue
            norm = float(np.linalg.norm(vector))
            if norm <= 0:
                raise VolumeFileError(path, "a space direction has zero length")
            spacing[axis] = norm
            off_axis = [abs(c) for i, c in enumerate(vector) if i != axis - (ndim - len(vector))]
            if any(c > 1e-6 * norm for c in off_axis):
                meta["space_directions"] = fields["space directions"]
    elif "spacings" in fields:
        parts = fields["spacings"].split()
        if len(parts) != ndim:
            raise VolumeFileError(path, f"'spacings' has {len(parts)} entries for dimension {ndim}")
        try:
            spacing = [1.0 if p.lower() == "nan" else float(p) for p in parts]
        except ValueError:
            raise VolumeFileError(path, f"malformed 'spacings' field {fields['spacings']!r}") from None
        if not all(s > 0 and np.isfinite(s) for s in spacing):
            raise VolumeFileError(path, f"'spacings' must be positive, got {fields['spacings']!r}")
    if "space origin" in fields:
        origin = _vector(fields["space origin"], path, "space origin")
    if "space" in fields:
        meta["space"] = fields["space"]
    return spacing, origin, meta


@loader_errors
def read_nrrd(path: str | os.PathLike) -> VolumeData:
    """Load a 3-D scalar NRRD volume (.nrrd with attached data, or .nhdr with a detached data file)."""
    path = regular_file(path)
    try:
        f = open(path, "rb")
    except OSError as err:
        raise VolumeFileError(path, f"cannot open: {err.strerror}") from None
    with f:
        fields = read_header(f, path)
        data_start = f.tell()
    for required in ("type", "dimension", "sizes", "encoding"):
        if required not in fields:
            raise VolumeFileError(path, f"NRRD header is missing required field {required!r}")
    type_code = NUMPY_OF_TYPE.get(fields["type"].lower())
    if type_code is None:
        raise VolumeFileError(path, f"unsupported NRRD type {fields['type']!r}")
    try:
        ndim = int(fields["dimension"])
        sizes = [int(s) for s in fields["sizes"].split()]
    except ValueError:
        raise VolumeFileError(path, "malformed 'dimension' or 'sizes' field") from None
    if len(sizes) != ndim:
        raise VolumeFileError(path, f"'sizes' lists {len(sizes)} axes but dimension is {ndim}")
    if not (ndim == 3 or (ndim == 4 and sizes[0] == 1)):
        raise VolumeFileError(path, f"no 3-D scalar array: dimension {ndim} with sizes {sizes}")
    if any(s <= 0 for s in sizes):
        raise VolumeFileError(path, f"'sizes' must be positive, got {sizes}")
    encoding = ENCODINGS.get(fields["encoding"].lower())
    if encoding is None:
        raise VolumeFileError(path, f"unsupported NRRD encoding {fields['encoding']!r}")
    dtype = np.dtype(type_code)
    if dtype.itemsize > 1 and encoding != "ascii":
        endian = fields.get("endian", "").lower()
        if endian not in ("little", "big"):
            raise VolumeFileError(path, "NRRD header needs 'endian: little|big' for multi-byte types")
        dtype = dtype.newbyteorder("<" if endian == "little" else ">")
    count = 1
    for n in sizes:
        count *= n
    expected = volume_bytes(path, sizes, dtype.itemsize)
    try:
        line_skip = int(fields.get("line skip", fields.get("lineskip", "0")))
        byte_skip = int(fields.get("byte skip", fields.get("byteskip", "0")))
    except ValueError:
        raise VolumeFileError(path, "malformed 'line skip' or 'byte skip' field") from None
    if line_skip < 0 or byte_skip < -1:
        raise VolumeFileError(path, f"'line skip' must be >= 0 and 'byte skip' >= -1, got {line_skip}, {byte_skip}")
    data_source, offset = path, data_start
    data_file = fields.get("data file", fields.get("datafile"))
    if data_file is not None:
        if data_file.upper().startswith("LIST") or "%" in data_file:
            raise VolumeFileError(path, "multi-file NRRD data ('data file' lists or patterns) is not supported")
        data_source, offset = path.parent / data_file, 0
        if not data_source.is_file():
            raise VolumeFileError(path, f"detached data file {data_file!r} is missing or not a regular file")
    # Read only what the header allows: raw data needs at most skips + expected (+1 to see excess).
    size = data_source.stat().st_size - offset
    if encoding == "raw" and line_skip == 0 and byte_skip >= 0:
        size = min(size, byte_skip + expected + 1)
    with open(data_source, "rb") as f:
        f.seek(offset)
        payload = f.read(size)
    payload = _skip_lines(payload, line_skip)
    if encoding == "ascii":
        try:
            values = np.array(payload.decode("latin-1").split(), dtype=dtype)
        except ValueError:
            raise VolumeFileError(data_source, "ascii NRRD data holds a non-numeric token") from None
        if values.size != count:
            raise VolumeFileError(data_source, f"ascii data has {values.size} values, sizes need {count}")
        raw = values.tobytes()
        dtype = values.dtype
    else:
        if encoding in ("gzip", "bzip2"):
            if byte_skip == -1:
                raise VolumeFileError(path, "'byte skip: -1' needs raw encoding")
            payload = _inflate(payload, encoding, expected + byte_skip, data_source)
        if byte_skip == -1:
            payload = payload[len(payload) - expected :] if len(payload) >= expected else payload
        elif byte_skip > 0:
            payload = payload[byte_skip:]
        if len(payload) < expected:
            raise VolumeFileError(
                data_source, f"truncated: sizes {sizes} {dtype.name} need {expected} bytes, found {len(payload)}"
            )
        if len(payload) > expected:
            raise VolumeFileError(
                data_source, f"size mismatch: sizes {sizes} {dtype.name} need {expected} bytes, found {len(payload)}"
            )
        raw = payload
    spacing, first_sample, meta = _geometry(fields, ndim, path)
    sizes3, spacing3 = sizes[-3:], spacing[-3:]
    nx, ny, nz = sizes3
    array = np.frombuffer(raw, dtype=dtype).reshape(nz, ny, nx)
    array, conversion = to_engine_dtype(array, path)
    if not array.flags.writeable:
        array = array.copy()
    if first_sample is None:
        first_sample = [0.5 * s for s in spacing3]
    if len(first_sample) != 3:
        raise VolumeFileError(path, f"'space origin' must have 3 components, got {len(first_sample)}")
    spacing3, first_sample = check_geometry(path, spacing3, first_sample)
    origin = tuple(o - 0.5 * s for o, s in zip(first_sample, spacing3))
    meta.update({"source": str(path), "format": "nrrd", "encoding": encoding})
    if conversion:
        meta["conversion"] = conversion
    return VolumeData(array, tuple(spacing3), origin, fields.get("content", path.stem), meta)


def write_nrrd(path: str | os.PathLike, volume: VolumeData, encoding: str = "gzip") -> Path:
    """Write volume as NRRD0004 with attached raw or gzip data; return the path."""
    path = Path(path)
    if encoding not in ("raw", "gzip"):
        raise ValueError(f"NRRD writer encodings are 'raw' and 'gzip', got {encoding!r}")
    array = volume.array.astype(volume.array.dtype.newbyteorder("<"), copy=False)
    nx, ny, nz = volume.dims
    sx, sy, sz = volume.spacing
    first = [o + 0.5 * s for o, s in zip(volume.origin, volume.spacing)]
    header = [
        "NRRD0004",
        "# written by bvhbench datasets_gen",
        f"type: {TYPE_OF_NUMPY[array.dtype.str[1:]]}",
        "dimension: 3",
        "space dimension: 3",
        f"sizes: {nx} {ny} {nz}",
        f"space directions: ({sx!r},0,0) (0,{sy!r},0) (0,0,{sz!r})",
        "kinds: domain domain domain",
        "endian: little",
        f"encoding: {encoding}",
        f"space origin: ({first[0]!r},{first[1]!r},{first[2]!r})",
    ]
    if volume.name:
        header.insert(2, f"content: {volume.name}")
    data = array.tobytes()
    if encoding == "gzip":
        data = gzip.compress(data, compresslevel=1)
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n\n").encode("latin-1"))
        f.write(data)
    return path
