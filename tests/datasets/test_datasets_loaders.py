"""Loaders: every format round-trips (odd dims, anisotropic spacing, origin), dtype conversion rule, malformed input."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from datasets_gen import VolumeData
from datasets_gen.loaders import VolumeFileError, load, save, write_nrrd, write_raw, write_vti

SPACING = (0.5, 1.25, 2.0)
ORIGIN = (-3.0, 4.5, 10.25)


def make_volume(dtype: str, dims=(7, 9, 13), seed: int = 0) -> VolumeData:
    """A random volume of the given dtype and (nx, ny, nz) dims."""
    rng = np.random.default_rng(seed)
    nx, ny, nz = dims
    if dtype == "float32":
        array = rng.standard_normal((nz, ny, nx)).astype(np.float32)
    else:
        array = rng.integers(0, np.iinfo(dtype).max, (nz, ny, nx), endpoint=True).astype(dtype)
    return VolumeData(array, SPACING, ORIGIN, "probe")


def assert_same(loaded: VolumeData, original: VolumeData) -> None:
    """Same voxels, dtype, spacing and origin."""
    assert loaded.array.dtype == original.array.dtype
    assert loaded.array.shape == original.array.shape
    assert loaded.array.flags.c_contiguous
    np.testing.assert_array_equal(loaded.array, original.array)
    np.testing.assert_allclose(loaded.spacing, original.spacing)
    np.testing.assert_allclose(loaded.origin, original.origin)


DTYPES = ["uint8", "uint16", "float32"]
# Each writer's round trip by name: the file's suffix, the writer and its options, and whether the
# file can be loaded memory-mapped too (vti files, read through pyvista, are tested on their own).
ROUND_TRIPS = {
    "raw-little": (".raw", write_raw, {"byte_order": "little"}, True),
    "raw-big": (".raw", write_raw, {"byte_order": "big"}, True),
    "npy": (".npy", save, {}, True),
    "nrrd-raw": (".nrrd", write_nrrd, {"encoding": "raw"}, False),
    "nrrd-gzip": (".nrrd", write_nrrd, {"encoding": "gzip"}, False),
}


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("kind", ROUND_TRIPS)
def test_round_trip(tmp_path, dtype, kind):
    suffix, write, options, mappable = ROUND_TRIPS[kind]
    volume = make_volume(dtype)
    path = tmp_path / f"v{suffix}"
    write(path, volume, **options)
    assert_same(load(path), volume)
    if mappable:
        assert_same(load(path, mmap=True), volume)


def test_raw_sidecar_by_stem(tmp_path):
    volume = make_volume("uint8")
    path = tmp_path / "v.raw"
    sidecar = write_raw(path, volume)
    sidecar.rename(tmp_path / "v.json")
    assert_same(load(path), volume)


def test_npy_without_sidecar_defaults(tmp_path):
    array = np.arange(7 * 9 * 13, dtype=np.uint16).reshape(13, 9, 7)
    np.save(tmp_path / "plain.npy", array)
    loaded = load(tmp_path / "plain.npy")
    np.testing.assert_array_equal(loaded.array, array)
    assert loaded.spacing == (1.0, 1.0, 1.0) and loaded.origin == (0.0, 0.0, 0.0)


def _nrrd_bytes(header_lines: list[str], data: bytes) -> bytes:
    return ("\n".join(header_lines) + "\n\n").encode() + data


def test_nrrd_reads_common_variants(tmp_path):
    array = (np.arange(3 * 4 * 5, dtype=np.int16) - 30).reshape(5, 4, 3)
    path = tmp_path / "big.nrrd"
    path.write_bytes(
        _nrrd_bytes(
            [
                "NRRD0005",
                "# comment",
                "type: short",
                "dimension: 3",
                "sizes: 3 4 5",
                "spacings: 0.5 1 2",
                "endian: big",
                "encoding: gz",
                "key:=value",
            ],
            gzip.compress(array.astype(">i2").tobytes()),
        )
    )
    loaded = load(path)
    assert loaded.array.dtype == np.uint16
    assert loaded.meta["conversion"]["value_offset"] == -30
    np.testing.assert_array_equal(loaded.array.astype(np.int64) - 30, array.astype(np.int64))
    assert loaded.spacing == (0.5, 1.0, 2.0)
    np.testing.assert_allclose(loaded.origin, (0.0, 0.0, 0.0))

    detached = tmp_path / "v.nhdr"
    (tmp_path / "v.raw").write_bytes(np.arange(60, dtype="<f4").tobytes())
    detached.write_text(
        "NRRD0004\ntype: float\ndimension: 3\nsizes: 3 4 5\nendian: little\nencoding: raw\n"
        "space dimension: 3\nspace directions: (2,0,0) (0,3,0) (0,0,4)\nspace origin: (1,1,1)\n"
        "data file: v.raw\n"
    )
    loaded = load(detached)
    np.testing.assert_array_equal(loaded.array.ravel(), np.arange(60, dtype=np.float32))
    assert loaded.spacing == (2.0, 3.0, 4.0)
    np.testing.assert_allclose(loaded.origin, (0.0, -0.5, -1.0))

    ascii_path = tmp_path / "a.nrrd"
    ascii_path.write_bytes(
        _nrrd_bytes(["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 1 2", "encoding: ascii"], b"1 2\n3 4\n")
    )
    np.testing.assert_array_equal(load(ascii_path).array.ravel(), [1, 2, 3, 4])


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("cell_data", [False, True])
def test_vti_round_trip(tmp_path, dtype, cell_data):
    pytest.importorskip("pyvista")
    volume = make_volume(dtype)
    path = tmp_path / "v.vti"
    write_vti(path, volume, cell_data=cell_data)
    loaded = load(path)
    assert loaded.meta["association"] == ("cell" if cell_data else "point")
    assert_same(loaded, volume)


def test_vti_no_scalar_array(tmp_path):
    pv = pytest.importorskip("pyvista")
    image = pv.ImageData(dimensions=(3, 4, 5))
    image.point_data["velocity"] = np.zeros((60, 3), dtype=np.float32)
    path = tmp_path / "vectors.vti"
    image.save(path)
    with pytest.raises(ValueError, match=r"vectors\.vti: no scalar array"):
        load(path)


def test_vti_garbage_file(tmp_path):
    pytest.importorskip("pyvista")
    path = tmp_path / "broken.vti"
    path.write_bytes(b"<?xml version='1.0'?><VTKFile type='ImageData'><Imag")
    with pytest.raises(ValueError, match=r"broken\.vti"):
        load(path)


@pytest.mark.parametrize(
    "source, values, expected_dtype, offset",
    [
        ("int8", [-5, 0, 100], "uint8", -5),
        ("int8", [0, 1, 127], "uint8", None),
        ("int16", [-1024, 0, 3071], "uint16", -1024),
        ("int16", [0, 10, 4095], "uint16", None),
        ("uint32", [0, 5, 65535], "uint16", None),
        ("int32", [-70000, 0, 70000], "float32", None),
        ("int64", [100000, 100001, 165535], "uint16", 100000),
        ("uint64", [0, 1, 2**40], "float32", None),
        ("float64", [-1.5, 0.0, 1e30], "float32", None),
        ("bool", [True, False, True], "uint8", None),
    ],
)
def test_dtype_conversion_rule(tmp_path, source, values, expected_dtype, offset):
    array = np.resize(np.array(values, dtype=source), 7 * 9 * 13).reshape(13, 9, 7)
    np.save(tmp_path / "c.npy", array)
    loaded = load(tmp_path / "c.npy")
    assert loaded.array.dtype == np.dtype(expected_dtype)
    record = loaded.meta["conversion"]
    assert record["from"] == source and record["to"] == expected_dtype
    assert record.get("value_offset") == offset
    restored = loaded.array.astype(np.float64) + (offset or 0)
    np.testing.assert_allclose(restored, array.astype(np.float64), rtol=1e-6)


def test_float64_overflow_is_an_error(tmp_path):
    np.save(tmp_path / "huge.npy", np.full((2, 2, 2), 1e300))
    with pytest.raises(ValueError, match=r"huge\.npy: .*float32 range"):
        load(tmp_path / "huge.npy")


def test_float_nan_passes_through(tmp_path):
    array = np.zeros((2, 3, 4))
    array[1, 1, 1] = np.nan
    np.save(tmp_path / "nan.npy", array)
    assert np.isnan(load(tmp_path / "nan.npy").array[1, 1, 1])


# --- malformed input -------------------------------------------------------------------------


def _raw_with_sidecar(tmp_path, data: bytes, **fields) -> object:
    path = tmp_path / "m.raw"
    path.write_bytes(data)
    sidecar = {"dims": [2, 3, 4], "dtype": "uint16", "spacing": [1, 1, 1], "origin": [0, 0, 0]}
    sidecar.update(fields)
    sidecar = {k: v for k, v in sidecar.items() if v is not None}
    (tmp_path / "m.raw.json").write_text(json.dumps(sidecar))
    return path


def test_raw_truncated(tmp_path):
    path = _raw_with_sidecar(tmp_path, bytes(2 * 3 * 4 * 2 - 1))
    with pytest.raises(ValueError, match=r"m\.raw: truncated"):
        load(path)


def test_raw_size_mismatch(tmp_path):
    path = _raw_with_sidecar(tmp_path, bytes(2 * 3 * 4 * 4))
    with pytest.raises(ValueError, match=r"m\.raw: size mismatch"):
        load(path)


def test_raw_dtype_mismatch_is_a_size_mismatch(tmp_path):
    path = _raw_with_sidecar(tmp_path, bytes(2 * 3 * 4 * 2), dtype="float32")
    with pytest.raises(ValueError, match=r"m\.raw: truncated"):
        load(path)


@pytest.mark.parametrize("missing", ["dims", "dtype", "spacing", "origin"])
def test_raw_missing_sidecar_field(tmp_path, missing):
    path = _raw_with_sidecar(tmp_path, bytes(48), **{missing: None})
    with pytest.raises(ValueError, match=rf"m\.raw\.json: sidecar is missing required field\(s\): {missing}"):
        load(path)


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"dims": [2, 3]}, "field 'dims'"),
        ({"dims": [2, 3, 0]}, "field 'dims' must be positive"),
        ({"dtype": "complex64"}, "field 'dtype'"),
        ({"spacing": [1, -1, 1]}, "field 'spacing' must be positive"),
        ({"origin": [0, "a", 0]}, "field 'origin'"),
        ({"byte_order": "middle"}, "field 'byte_order'"),
    ],
)
def test_raw_bad_sidecar_fields(tmp_path, fields, message):
    path = _raw_with_sidecar(tmp_path, bytes(48), **fields)
    with pytest.raises(ValueError, match=rf"m\.raw\.json: {message}"):
        load(path)


def test_raw_without_sidecar(tmp_path):
    (tmp_path / "lonely.raw").write_bytes(bytes(8))
    with pytest.raises(ValueError, match=r"lonely\.raw: raw file has no JSON sidecar"):
        load(tmp_path / "lonely.raw")


def test_raw_sidecar_not_json(tmp_path):
    path = _raw_with_sidecar(tmp_path, bytes(48))
    (tmp_path / "m.raw.json").write_text("{dims: 2")
    with pytest.raises(ValueError, match=r"m\.raw\.json: sidecar is not valid JSON"):
        load(path)


def test_missing_file_and_unknown_extension(tmp_path):
    with pytest.raises(ValueError, match=r"nothing\.npy: no such file"):
        load(tmp_path / "nothing.npy")
    (tmp_path / "v.xyz").write_bytes(b"")
    with pytest.raises(ValueError, match=r"v\.xyz: unknown volume file extension"):
        load(tmp_path / "v.xyz")


def test_npy_not_3d(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"flat\.npy: no scalar 3-D array"):
        load(tmp_path / "flat.npy")


def test_npy_structured_or_complex(tmp_path):
    np.save(tmp_path / "rec.npy", np.zeros((2, 2, 2), dtype=[("a", "u1"), ("b", "f4")]))
    with pytest.raises(ValueError, match=r"rec\.npy: no scalar array"):
        load(tmp_path / "rec.npy")
    np.save(tmp_path / "cplx.npy", np.zeros((2, 2, 2), dtype=np.complex64))
    with pytest.raises(ValueError, match=r"cplx\.npy: no scalar array"):
        load(tmp_path / "cplx.npy")


def test_npy_truncated(tmp_path):
    np.save(tmp_path / "t.npy", np.zeros((8, 8, 8), dtype=np.uint16))
    data = (tmp_path / "t.npy").read_bytes()
    (tmp_path / "t.npy").write_bytes(data[:-10])
    with pytest.raises(ValueError, match=r"t\.npy: truncated"):
        load(tmp_path / "t.npy")


def test_npy_sidecar_dims_mismatch(tmp_path):
    save(tmp_path / "s.npy", make_volume("uint8"))
    (tmp_path / "s.npy.json").write_text(json.dumps({"dims": [9, 7, 13]}))
    with pytest.raises(ValueError, match=r"s\.npy\.json: sidecar dims"):
        load(tmp_path / "s.npy")


@pytest.mark.parametrize(
    "header, data, message",
    [
        (["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: raw"], bytes(7), "truncated"),
        (["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: raw"], bytes(9), "size mismatch"),
        (["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: gzip"], b"notgzip", "gzip data"),
        (["NRRD0004", "type: uchar", "dimension: 2", "sizes: 2 2", "encoding: raw"], bytes(4), "no 3-D scalar array"),
        (["NRRD0004", "type: uchar", "dimension: 3", "encoding: raw"], bytes(8), "missing required field 'sizes'"),
        (["NRRD0004", "type: short", "dimension: 3", "sizes: 2 2 2", "encoding: raw"], bytes(16), "endian"),
        (
            ["NRRD0004", "type: quaternion", "dimension: 3", "sizes: 2 2 2", "encoding: raw"],
            bytes(8),
            "unsupported NRRD type",
        ),
        (
            ["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: hex"],
            bytes(8),
            "unsupported NRRD encoding",
        ),
        (["NOTNRRD", "type: uchar"], bytes(8), "not an NRRD file"),
        (
            ["NRRD0004", "type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: raw", "spacings: 1 x 1"],
            bytes(8),
            "malformed 'spacings'",
        ),
    ],
)
def test_nrrd_malformed(tmp_path, header, data, message):
    path = tmp_path / "bad.nrrd"
    path.write_bytes(_nrrd_bytes(header, data))
    with pytest.raises(ValueError, match=rf"bad\.nrrd: .*{message}"):
        load(path)


def test_errors_are_value_errors_with_path(tmp_path):
    err = VolumeFileError(tmp_path / "x.raw", "problem")
    assert isinstance(err, ValueError) and str(err).endswith("x.raw: problem") and err.problem == "problem"


def test_vti_truncated(tmp_path):
    pytest.importorskip("pyvista")
    path = tmp_path / "cut.vti"
    write_vti(path, make_volume("float32"))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"cut\.vti"):
        load(path)
