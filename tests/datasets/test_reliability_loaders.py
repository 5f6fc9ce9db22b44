"""Loaders against hostile files (issue 16, class 6): headers and sizes are checked before anything is
allocated or handed to VTK, and every malformed file raises VolumeFileError naming it. Files that used
to kill the process are read in a subprocess. Ends with a bounded hypothesis fuzz over header fields
and truncations of every format."""

from __future__ import annotations

import gzip
import json
import re
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from datasets_gen.cache import _npy_layout
from datasets_gen.loaders import VolumeFileError, load, save
from datasets_gen.volume import VolumeData
from tests.helpers import REPO_ROOT as ROOT


def small_volume(dtype="uint8") -> VolumeData:
    rng = np.random.default_rng(16)
    return VolumeData(rng.integers(0, 200, (5, 4, 6)).astype(dtype), (1.0, 2.0, 0.5), (0.0, -1.0, 3.0), "v")


VTI_HEADER = """<?xml version="1.0"?>
<VTKFile type="ImageData" version="0.1" byte_order="LittleEndian">
  <ImageData WholeExtent="{extent}" Origin="0 0 0" Spacing="{spacing}">
  <Piece Extent="{extent}">
    <PointData Scalars="s">
      <DataArray type="{type}" Name="s" format="ascii">{values}</DataArray>
    </PointData>
  </Piece>
  </ImageData>
</VTKFile>
"""


def crafted_vti(path: Path, extent="0 2047 0 2047 0 2047", type="Float32", values="1 2 3", spacing="1 1 1") -> Path:
    path.write_text(VTI_HEADER.format(extent=extent, type=type, values=values, spacing=spacing))
    return path


def load_in_subprocess(path: Path) -> subprocess.CompletedProcess:
    code = textwrap.dedent(f"""
        import sys
        from datasets_gen.loaders import VolumeFileError, load
        try:
            load({str(path)!r})
        except VolumeFileError as err:
            print("refused:", err)
            sys.exit(3)
    """)
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({}, "exceeds the loader limit"),  # 2048^3 declared, three values (SIGABRT before)
        ({"type": "UInt8", "extent": "0 1023 0 1023 0 1023"}, "more than a"),
        ({"extent": "0 1 0 1 0 1", "type": "String", "values": "a b c d e f g h"}, "type 'String'"),  # SIGSEGV before
        ({"extent": "0 1 0 1"}, "WholeExtent"),
        ({"extent": "0 1 0 1 0 1", "values": "1 2 3 4 5 6 7 8", "spacing": "0 1 1"}, "spacing"),
    ],
)
def test_crafted_vti_is_refused_before_vtk(tmp_path, kwargs, message):
    pytest.importorskip("pyvista")
    path = crafted_vti(tmp_path / "c.vti", **kwargs)
    out = load_in_subprocess(path)
    assert out.returncode == 3, (out.returncode, out.stderr[-2000:])
    assert re.search(message, out.stdout) and str(path) in out.stdout


def refused_within(path: Path, message: str, limit_bytes: int) -> bool:
    """Whether loading path raises VolumeFileError matching message with a Python heap peak under the limit."""
    tracemalloc.start()
    try:
        with pytest.raises(VolumeFileError, match=message):
            load(path)
        return tracemalloc.get_traced_memory()[1] < limit_bytes
    finally:
        tracemalloc.stop()


def test_npy_header_claiming_a_huge_shape_allocates_nothing(tmp_path):
    path = tmp_path / "huge.npy"
    header = {"descr": "<f4", "fortran_order": False, "shape": (4096, 4096, 4096)}
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, header)
        f.write(b"\0" * 64)
    assert refused_within(path, "exceeds the loader limit|truncated", 16 * 2**20)


def test_gzip_bomb_stops_at_the_declared_size(tmp_path):
    path = tmp_path / "bomb.nrrd"
    with open(path, "wb") as f:
        f.write(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n\n")
        f.write(gzip.compress(b"\0" * (256 * 2**20), compresslevel=9))
    assert refused_within(path, "inflates to more than", 32 * 2**20)


def test_detached_data_file_must_be_a_regular_file(tmp_path):
    path = tmp_path / "z.nhdr"
    path.write_text("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: /dev/zero\n\n")
    with pytest.raises(VolumeFileError, match="not a regular file"):
        load(path)


def test_line_skip_is_linear(tmp_path):
    """200k lines skipped in one pass (the old loop copied the payload once per line)."""
    body = b"x\n" * 200_000 + bytes(range(64))
    path = tmp_path / "skip.nrrd"
    path.write_bytes(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nline skip: 200000\n\n" + body)
    assert load(path).array.ravel().tolist() == list(range(64))


@pytest.mark.parametrize(
    "extra, message",
    [
        ("space origin: (nan,0,0)\n", "origin"),
        ("space directions: (nan,0,0) (0,1,0) (0,0,1)\n", "spacing"),
        ("byte skip: -5\n", "byte skip"),
        ("sizes: 0 4 4\n", "sizes"),
    ],
)
def test_nrrd_bad_values_are_refused(tmp_path, extra, message):
    lines = ["NRRD0004", "type: uint8", "dimension: 3", "encoding: raw"]
    if not extra.startswith("sizes"):
        lines.append("sizes: 4 4 4")
    path = tmp_path / "bad.nrrd"
    path.write_bytes(("\n".join(lines) + "\n" + extra + "\n").encode() + bytes(64))
    with pytest.raises(VolumeFileError, match=message):
        load(path)


def test_paths_that_are_not_files(tmp_path):
    (tmp_path / "dir.npy").mkdir()
    for name in ("dir.npy",):
        with pytest.raises(VolumeFileError, match="not a regular file"):
            load(tmp_path / name)


def test_npy_sidecar_dims_of_the_wrong_type(tmp_path):
    save(tmp_path / "s.npy", small_volume())
    (tmp_path / "s.npy.json").write_text(json.dumps({"dims": 5}))
    with pytest.raises(VolumeFileError, match="dims"):
        load(tmp_path / "s.npy")


# --- fuzz ------------------------------------------------------------------------------------------------

FORMATS = (".raw", ".npy", ".nrrd", ".vti")


def written(tmp_path: Path, suffix: str) -> list[Path]:
    """A small volume saved in one format; the files that make it up (data first)."""
    path = tmp_path / f"v{suffix}"
    save(path, small_volume("uint16"))
    files = [path] + [p for p in tmp_path.iterdir() if p != path and p.name.startswith("v")]
    return files


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    suffix=st.sampled_from(FORMATS),
    which=st.integers(0, 1),
    cut=st.floats(0, 1),
    flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), max_size=4),
    junk=st.binary(max_size=24),
)
def test_fuzz_loaders_raise_only_volume_file_errors(tmp_path_factory, suffix, which, cut, flips, junk):
    """Truncations, byte changes and inserted junk in data or header files: a load either succeeds with a
    valid VolumeData or raises VolumeFileError; nothing else escapes (bounded to 150 examples)."""
    if suffix == ".vti":
        pytest.importorskip("pyvista")
    tmp = tmp_path_factory.mktemp("fuzz")
    files = written(tmp, suffix)
    target = files[min(which, len(files) - 1)]
    data = bytearray(target.read_bytes())
    for pos, value in flips:
        if data:
            data[int(pos * (len(data) - 1))] = value
    at = int(cut * len(data))
    data = data[:at] + junk + data[at:] if junk else data[: max(at, 1)]
    target.write_bytes(bytes(data))
    try:
        volume = load(files[0])
    except VolumeFileError as err:
        assert str(files[0].parent) in str(err)
        return
    assert_valid(volume)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    fields=st.dictionaries(
        st.sampled_from(
            [
                "type",
                "dimension",
                "sizes",
                "encoding",
                "endian",
                "byte skip",
                "line skip",
                "space origin",
                "spacings",
                "data file",
            ]
        ),
        st.one_of(
            st.sampled_from(
                [
                    "uint8",
                    "float",
                    "3",
                    "4 4 4",
                    "raw",
                    "gzip",
                    "little",
                    "-1",
                    "0",
                    "(1,2,3)",
                    "(nan,0,0)",
                    "1e308 1 1",
                    "999999 999999 999999",
                    "/dev/zero",
                    ".",
                ]
            ),
            st.text(max_size=12),
        ),
    ),
    payload=st.binary(max_size=128),
)
def test_fuzz_nrrd_header_fields(tmp_path_factory, fields, payload):
    """Arbitrary NRRD header field values: VolumeFileError or a valid volume, never another exception."""
    tmp = tmp_path_factory.mktemp("nrrd")
    lines = ["NRRD0004"] + [f"{k}: {v}".replace("\n", " ").replace("\r", " ") for k, v in fields.items()]
    path = tmp / "f.nrrd"
    path.write_bytes(("\n".join(lines) + "\n\n").encode("utf-8", "replace") + payload)
    try:
        volume = load(path)
    except VolumeFileError:
        return
    assert_valid(volume)


def assert_valid(volume: VolumeData) -> None:
    """What every successful load must give: a 3-D array and finite geometry with positive spacing."""
    assert volume.array.ndim == 3 and min(volume.array.shape) > 0
    assert all(np.isfinite(s) and s > 0 for s in volume.spacing) and all(np.isfinite(volume.origin))


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    suffix=st.sampled_from([".raw", ".npy"]),
    changes=st.dictionaries(
        st.sampled_from(["dims", "dtype", "spacing", "origin", "byte_order", "header_bytes", "name"]),
        st.one_of(
            JSON_VALUES,
            st.sampled_from([[6, 4, 5], [6, 4, 0], [1e9, 1, 1], "uint16", "float64", [1, 1, float("nan")], -3]),
        ),
        max_size=3,
    ),
)
def test_fuzz_sidecar_fields(tmp_path_factory, suffix, changes):
    """Arbitrary JSON in the sidecar of a raw or .npy file: VolumeFileError or a valid volume."""
    tmp = tmp_path_factory.mktemp("side")
    path = tmp / f"v{suffix}"
    save(path, small_volume("uint16"))
    side = path.with_name(path.name + ".json")
    fields = json.loads(side.read_text())
    fields.update(changes)
    side.write_text(json.dumps(fields))
    try:
        volume = load(path)
    except VolumeFileError:
        return
    assert_valid(volume)


@pytest.mark.parametrize("text", ["{'descr': '<f4', 'shape': (4,", "{'descr': '<f4', 'shape': \"\"\"(4,)"])
def test_npy_header_that_does_not_parse_is_a_volume_file_error(tmp_path, text):
    """Headers numpy's parser fails on with tokenize.TokenError (an unclosed bracket or string,
    the case the fuzz test found): the loader and the dataset cache refuse them cleanly."""
    path = tmp_path / "broken.npy"
    body = text.encode("latin1")
    pad = 63 - (10 + len(body)) % 64
    with open(path, "wb") as f:
        f.write(b"\x93NUMPY\x01\x00" + (len(body) + pad + 1).to_bytes(2, "little") + body + b" " * pad + b"\n")
        f.write(b"\0" * 64)
    with pytest.raises(VolumeFileError, match="not a readable .npy file"):
        load(path)
    assert _npy_layout(path) is None
