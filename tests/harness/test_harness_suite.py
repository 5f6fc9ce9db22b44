"""Suites: TOML parsing, expansion of named axes into configurations, rotation sweeps and --stride."""

from __future__ import annotations

import pytest

import engine
from baselines import registry
from harness.run.suite import MODELESS_BUILDERS, Configuration, load_suite, parse_suite, suite_path, sweep_rotations

BASE = """
name = "t"
[timing]
warmup = 0
min_repeats = 1
max_repeats = 2
[axes]
dataset = ["nbody"]
size = [32]
builder = ["naive", "lbvh"]
mode = ["range", "vote"]
"""


def test_cross_product_and_naive_has_no_mode():
    suite = parse_suite(BASE + "rotations = [[0, 0, 0], [10, 0, 0]]\n")
    configs = suite.configurations(backends=["cpu"])
    # naive: 1 (no mode) x 2 rotations; lbvh: 2 modes x 2 rotations
    assert len(configs) == 6
    assert {c.mode for c in configs if c.builder.name == "naive"} == {None}
    assert {c.mode for c in configs if c.builder.name == "lbvh"} == {"range", "vote"}
    assert len({c.key for c in configs}) == 6


def test_groups_override_axes_and_duplicates_are_dropped():
    text = (
        BASE
        + """
[[group]]
name = "a"
[[group]]
name = "b"
size = [32, 48]
"""
    )
    configs = parse_suite(text).configurations(backends=["cpu"])
    assert sorted({c.size for c in configs}) == [32, 48]
    assert len(configs) == 6  # group b repeats group a's 32^3 configurations


def test_auto_backend_uses_available_backends_and_drops_missing_ones():
    suite = parse_suite(BASE + 'backend = ["auto"]\n')
    assert {c.backend for c in suite.configurations(backends=["cpu", "cuda"])} == {"cpu", "cuda"}
    suite = parse_suite(BASE + 'backend = ["cuda"]\n')
    assert suite.configurations(backends=["cpu"]) == []


def test_rotation_sweep_and_stride():
    assert sweep_rotations({"axes": ["y"], "start": 0, "stop": 10, "step": 2}) == [
        (0.0, a, 0.0) for a in (0.0, 2.0, 4.0, 6.0, 8.0)
    ]
    suite = parse_suite(
        BASE.replace('builder = ["naive", "lbvh"]', 'builder = ["naive"]')
        + 'rotation_sweep = { axes = ["x", "y", "z"], start = 0, stop = 360, step = 2 }\n'
    )
    assert len(suite.configurations(backends=["cpu"])) == 3 * 180 - 2  # (0,0,0) appears once
    thinned = suite.configurations(stride=10, backends=["cpu"])
    assert len(thinned) == len(range(0, 538, 10))


def test_builder_inline_table_with_options_and_label():
    text = BASE.replace(
        'builder = ["naive", "lbvh"]',
        'builder = [{ name = "obvhs-fast", label = "obvhs-fast-leaf4", max_prims_per_leaf = 4 }]',
    )
    (config, *_) = parse_suite(text).configurations(backends=["cpu"])
    assert config.builder.name == "obvhs-fast" and config.builder.label == "obvhs-fast-leaf4"
    assert config.builder.options_dict() == {"max_prims_per_leaf": 4}
    assert config.fields()["builder_options"] == '{"max_prims_per_leaf": 4}'


@pytest.mark.parametrize(
    "bad, message",
    [
        ('colour = ["red"]\n', "unknown axis"),
        ("size = 32\n", "must be a list"),
        ('camera = ["fisheye"]\n', "axis 'camera' value 'fisheye'"),
        ("image = [[0, 10]]\n", r"axis 'image' value \[0, 10\]"),
    ],
)
def test_invalid_axes_are_rejected(bad, message):
    text = BASE.replace("size = [32]\n", "") if bad.startswith("size") else BASE
    with pytest.raises(ValueError, match=message):
        parse_suite(text + bad).configurations(backends=["cpu"])


def test_key_is_stable_and_ignores_nothing_of_the_view():
    a = parse_suite(BASE).configurations(backends=["cpu"])[0]
    b = parse_suite(BASE).configurations(backends=["cpu"])[0]
    assert a.key == b.key
    fields = {**Configuration.__dataclass_fields__}
    assert "rotation" in fields and "step" in fields


@pytest.mark.parametrize("name, backend", [("tiny", "cpu"), ("quick", "cpu"), ("paper", "cuda"), ("paper-cpu", "cpu")])
def test_shipped_suites_load(name, backend):
    suite = load_suite(name)
    assert suite_path(name).name == f"{name}.toml"
    configs = suite.configurations(backends=[backend])
    assert configs and all(c.backend == backend for c in configs)
    assert {c.builder.name for c in configs} <= set(registry.builder_names()) | set(MODELESS_BUILDERS)


def test_paper_suite_follows_the_paper_protocol():
    configs = load_suite("paper").configurations(backends=["cuda"])
    assert {(c.width, c.height) for c in configs} == {(2160, 2160)}
    assert {c.camera for c in configs} == {"ortho"}
    assert {c.size for c in configs if c.dataset == "nbody"} == {256, 512, 1024, 2048}
    assert {c.size for c in configs if c.dataset == "aneurism"} == {256}
    angles = {c.rotation for c in configs if c.dataset == "aneurism" and c.builder.name == "naive" and c.tf == "sparse"}
    assert len(angles) == 3 * 180 - 2


def test_classification_axis_expands_and_keeps_point_keys():
    """Point samples are the default; a point configuration keeps the key it had before the axis existed
    (old stores still compare), and each pre-integrated one has its own key and naive reference."""
    plain = parse_suite(BASE).configurations(backends=["cpu"])
    both = parse_suite(BASE + 'classification = ["point", "preintegrated"]\n').configurations(backends=["cpu"])
    assert {c.classification for c in plain} == {engine.DEFAULT_CLASSIFICATION}
    assert len(both) == 2 * len(plain) and {c.classification for c in both} == set(engine.CLASSIFICATIONS)
    point = [c for c in both if c.classification == engine.DEFAULT_CLASSIFICATION]
    assert [c.key for c in point] == [c.key for c in plain]
    assert len({c.key for c in both}) == len(both) and len({c.view_key for c in both}) == 2
    with pytest.raises(ValueError, match="axis 'classification' value 'exact'"):
        parse_suite(BASE + 'classification = ["exact"]\n').configurations(backends=["cpu"])


def test_quick_suite_has_both_classifications_on_sparse_and_narrow_presets():
    configs = load_suite("quick").configurations(backends=["cpu"])
    pre = {(c.dataset, c.tf, c.builder.name) for c in configs if c.classification == "preintegrated"}
    for dataset in ("nbody", "aneurism"):
        for tf in ("sparse", "narrow"):
            assert {(dataset, tf, "naive"), (dataset, tf, "lbvh")} <= pre
