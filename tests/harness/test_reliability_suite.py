"""Suite files and CLI arguments (issue 16, class 7): every bad value is one line on stderr naming the
file, the key and the value, with exit status 2; no traceback, and no silent default."""

from __future__ import annotations


import pytest

from datasets_gen import cache
from harness.run.suite import SuiteError, parse_suite
from tests.helpers.cli import bvhbench

GOOD = """name = "t"
[axes]
dataset = ["aneurism"]
size = [16]
builder = ["naive"]
"""


BAD = [
    ("size = [0]", "size", "0"),
    ("size = [-8]", "size", "-8"),
    ('size = ["big"]', "size", "'big'"),
    ("size = [true]", "size", "True"),
    ("step = [0]", "step", "0"),
    ("ert = [2.0]", "ert", "2.0"),
    ("image = [[64]]", "image", "[64]"),
    ('image = [[64, "x"]]', "image", "[64, 'x']"),
    ("rotations = [[0, 0]]", "rotations", "[0, 0]"),
    ('rotations = [["a", 0, 0]]', "rotations", "['a', 0, 0]"),
    ("brick_size = [7]", "brick_size", "7"),
    ('mode = ["fast"]', "mode", "'fast'"),
    ('dtype = ["int8"]', "dtype", "'int8'"),
    ("builder = [3]", "builder", "3"),
    ("rotation_sweep = { step = 0 }", "step", "0"),
    ('rotation_sweep = { axes = ["w"] }', "axes", "['w']"),
    ('colour = ["red"]', "colour", "colour"),
    ("rotation_sweep = { step = 1e-9 }", "step", "1e-09"),  # issue 29: 3.6e11 angles
    ("rotation_sweep = { step = 5e-324 }", "step", "5e-324"),  # overflows the angle count
    ("rotation_sweep = { start = -1.7e308, stop = 1.7e308 }", "start", "-1.7e+308"),  # overflows the span
]


@pytest.mark.parametrize("line, key, value", BAD)
def test_bad_axis_values_name_key_and_value(line, key, value):
    name = line.split(" =")[0]
    text = "\n".join(l for l in GOOD.splitlines() if not l.startswith(f"{name} =")) + "\n" + line + "\n"
    with pytest.raises(SuiteError) as info:
        parse_suite(text, "bad.toml")
    message = str(info.value)
    assert "bad.toml" in message and key in message and value in message and "\n" not in message


@pytest.mark.parametrize(
    "top, tail, key",
    [
        ("", '[timing]\nwarmup = "one"\n', "warmup"),
        ("", "[timing]\nrepeats = 3\n", "repeats"),
        ("", "[timing]\nmin_repeats = 0\n", "min_repeats"),
        ("", '[accuracy]\npixels = "many"\n', "pixels"),
        ("timing = 3\n", "", "timing"),
        ("description = 5\n", "", "description"),
        ("", "[axes\n", "TOML"),
        ("", "[report]\ngallery_views = inf\n", "gallery_views"),
        ("", "[report]\ngallery_views = 'two'\n", "gallery_views"),
        ("", "[report]\naccuracy_sweep = 5\n", "accuracy_sweep"),
        ("", "[report]\nmax_difference_images = -1\n", "max_difference_images"),
        ("", "[report]\ncolour = 'red'\n", "colour"),
        ("", "[accuracy]\nreference_step = 0\n", "reference_step"),
        ("", "[accuracy]\nviews = 1e12\n", "views"),
    ],
)
def test_bad_tables_and_syntax(top, tail, key):
    with pytest.raises(SuiteError, match=key):
        parse_suite(top + GOOD + tail, "bad.toml")


def test_good_suite_still_parses():
    configs = parse_suite(GOOD, "good.toml").configurations(backends=["cpu"])
    assert len(configs) == 1 and configs[0].size == 16


@pytest.mark.parametrize(
    "line, tail, key",
    [
        ("size = [0]", "", "size"),
        ("image = [[64]]", "", "image"),
        ("rotations = [[1, 2]]", "", "rotations"),
        ('size = ["x"]', "", "size"),
        ("", "[report]\ngallery_views = 'two'\n", "gallery_views"),
        ("", "[report]\naccuracy_sweep = 5\n", "accuracy_sweep"),
    ],
)
def test_cli_bad_suite_is_one_line_exit_2(tmp_path, line, tail, key):
    """One line naming the file and the key, exit 2, before anything is measured."""
    path = tmp_path / "bad.toml"
    kept = "\n".join(entry for entry in GOOD.splitlines() if not entry.startswith(f"{key} ="))
    path.write_text(kept + "\n" + line + "\n" + tail)
    out = bvhbench("run", "--suite", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert str(path) in out.stderr and key in out.stderr
    assert not (tmp_path / "out" / "results.parquet").exists()


@pytest.mark.parametrize("stride", ["0", "-3"])
def test_cli_stride_must_be_positive(tmp_path, stride):
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    out = bvhbench("run", "--suite", str(path), "--out", str(tmp_path / "out"), "--stride", stride, "--no-progress")
    assert out.returncode == 2 and "--stride" in out.stderr and "Traceback" not in out.stderr


def test_size_zero_is_an_error_not_the_default(tmp_path):
    with pytest.raises(ValueError, match="positive integer"):
        cache.get_or_generate("aneurism", 0, directory=tmp_path)


# --- issue 29: values that ran out of memory, overflowed, recursed or failed after the rows were stored ---


def test_deeply_nested_arrays_are_one_error():
    nested = "[" * 5000 + "]" * 5000
    with pytest.raises(SuiteError, match="nested too deeply"):
        parse_suite(GOOD + f"rotations = {nested}\n", "bad.toml")
