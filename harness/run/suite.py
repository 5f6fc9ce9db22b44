"""Benchmark suites: TOML files of named axes, expanded into the list of configurations to measure.

A suite file has a top-level ``name`` and ``description``, a ``[timing]`` table (see
``harness.run.timing.TimingPolicy``), a ``[report]`` table, an optional ``[accuracy]`` table (error
against the float64 reference, see ACCURACY_KEYS), an ``[axes]`` table of default axis
values and one or more ``[[group]]`` tables that override axes. Each group expands to the
cross product of its axes; the suite is the union of its groups (duplicates removed, order
kept). Axes (every value is a list):

- ``dataset`` ("nbody" | "aneurism"), ``size`` (edge in voxels), ``dtype``, ``seed``;
- ``tf``: transfer-function preset ("sparse" | "dense" | "narrow", ``datasets_gen.presets``);
- ``builder``: a registered builder name (``baselines.registry``) or an inline table
  ``{name = "obvhs-fast", label = "obvhs-fast-leaf1", max_prims_per_leaf = 1}``; or ``vtk-fixed-point``, VTK's
  CPU ray caster as an external reference row (``harness.run.vtk_row``: no mode, image compared by PSNR);
- ``backend``: "cpu", "cuda" or "auto" (every backend ``engine.available_backends()`` lists);
- ``mode``: classification mode ("range" | "vote" | "paper"; ignored by ``naive``);
- ``brick_size``, ``step`` (voxels), ``ert`` (early-termination opacity, 0 = off);
- ``classification``: how samples are classified, ``engine.CLASSIFICATIONS`` ("point": each sample;
  "preintegrated": each segment between samples through the pre-integrated table);
- ``image``: ``[width, height]`` pairs; ``camera``: "ortho" | "perspective";
- ``rotations``: explicit ``[rx, ry, rz]`` triples (degrees), and/or
- ``rotation_sweep``: ``{axes = ["x", "y", "z"], start = 0, stop = 360, step = 2}``, each axis
  swept on its own with the other two angles 0 (the paper's protocol).

``--stride N`` keeps every N-th rotation of each group.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

import engine
from baselines.vtk_fixed_point import NAME as VTK_FIXED_POINT
from harness.run.result_row import ENGINE_AXES, IDENTITY_AXES, VOLUME_AXES
from harness.run.timing import TimingPolicy

SUITES_DIR = Path(__file__).resolve().parents[1] / "suites"  # harness/suites
AXES = (
    *VOLUME_AXES,
    "builder",
    *ENGINE_AXES,
    "classification",
    "image",
    "camera",
    "rotations",
    "rotation_sweep",
)
AXIS_DEFAULTS = {
    "dtype": ["uint8"],
    "seed": [0],
    "tf": ["sparse"],
    "backend": ["auto"],
    "mode": [engine.DEFAULT_MODE],
    "brick_size": [8],
    "step": [0.5],
    "ert": [0.99],
    "classification": [engine.DEFAULT_CLASSIFICATION],
    "image": [[256, 256]],
    "camera": ["ortho"],
}
REQUIRED_AXES = ("dataset", "size", "builder")
CAMERAS = ("ortho", "perspective")
DTYPES = ("uint8", "uint16", "float32")
MODES = tuple(engine.CLASSIFY_MODES)
BRICK_SIZES = engine.BRICK_SIZES
MAX_SIZE = 4096
SWEEP_AXES = {"x": 0, "y": 1, "z": 2}
# Rotation sweeps: angles (degrees) within +-MAX_SWEEP_DEGREES, at most MAX_SWEEP_ANGLES per sweep axis.
MAX_SWEEP_DEGREES = 3600.0
MAX_SWEEP_ANGLES = 3600
# [accuracy]: error against the float64 reference renderer on `pixels` sampled visible pixels
# (fixed `seed`) of the first `views` views of each scene, the reference marched at `reference_step`.
# Per key: (test, allowed range as the error states it).
ACCURACY_LIMITS = {
    "pixels": (lambda v: _integer(v) and 0 <= v <= 1 << 20, "an integer in [0, 1048576]"),
    "views": (lambda v: _integer(v) and 0 <= v <= 10000, "an integer in [0, 10000]"),
    "reference_step": (lambda v: _number(v) and 2**-10 <= v <= 8, "a number of voxels in [2^-10, 8]"),
    "seed": (lambda v: _integer(v) and v >= 0, "a non-negative integer"),
}
ACCURACY_KEYS = tuple(ACCURACY_LIMITS)
# [report]: views per scene shown in the gallery, difference images kept, and the accuracy study's files.
REPORT_LIMITS = {
    "gallery_views": (lambda v: _integer(v) and 0 <= v <= 1000, "an integer in [0, 1000]"),
    "max_difference_images": (lambda v: _integer(v) and 0 <= v <= 10000, "an integer in [0, 10000]"),
    "accuracy_sweep": (lambda v: isinstance(v, str) and v != "", "a file path (string)"),
    "stability": (lambda v: isinstance(v, str) and v != "", "a file path (string)"),
}
# Builder-axis entries without a classification mode: naive marching and the external reference renderer.
MODELESS_BUILDERS = ("naive", VTK_FIXED_POINT)


@dataclass(frozen=True)
class BuilderSpec:
    """A builder as the suite names it: registry name, label shown in reports, build options."""

    name: str
    label: str
    options: tuple = ()

    def options_dict(self) -> dict:
        """The build options as keyword arguments."""
        return dict(self.options)


@dataclass(frozen=True)
class Configuration:
    """One measured scenario: a volume, transfer function, builder, backend, mode and view."""

    dataset: str
    size: int
    dtype: str
    seed: int
    tf: str
    builder: BuilderSpec
    backend: str
    mode: str | None
    brick_size: int
    step: float
    ert: float
    width: int
    height: int
    camera: str
    rotation: tuple
    classification: str = engine.DEFAULT_CLASSIFICATION

    def fields(self) -> dict:
        """Flat dict of the configuration's axis values, as stored in result rows (IDENTITY_AXES)."""
        rx, ry, rz = self.rotation
        values = (
            self.dataset,
            self.size,
            self.dtype,
            self.seed,
            self.tf,
            self.builder.label,
            self.builder.name,
            json.dumps(self.builder.options_dict(), sort_keys=True),
            self.backend,
            self.mode or "-",
            self.brick_size,
            self.step,
            self.ert,
            self.width,
            self.height,
            self.camera,
            float(rx),
            float(ry),
            float(rz),
            self.classification,
        )
        return dict(zip(IDENTITY_AXES, values, strict=True))

    @property
    def key(self) -> str:
        """Stable identity of the configuration (independent of machine and commit); a point-classified
        configuration keeps the key it had before the classification axis existed."""
        fields = self.fields()
        if fields["classification"] == engine.DEFAULT_CLASSIFICATION:
            del fields["classification"]
        return _digest(fields)

    @property
    def volume_key(self) -> tuple:
        """What selects the voxel array (generation is shared by every configuration on it)."""
        return (self.dataset, self.size, self.dtype, self.seed)

    @property
    def view_key(self) -> tuple:
        """Everything but builder and mode: configurations with one view_key share a naive reference image."""
        return (
            self.volume_key,
            self.backend,
            self.brick_size,
            self.tf,
            self.step,
            self.ert,
            self.width,
            self.height,
            self.camera,
            tuple(self.rotation),
            self.classification,
        )

    @property
    def label(self) -> str:
        """Short human-readable description for progress bars and logs."""
        rx, ry, rz = self.rotation
        mode = f"/{self.mode}" if self.mode else ""
        mode += "" if self.classification == engine.DEFAULT_CLASSIFICATION else f" {self.classification}"
        return (
            f"{self.dataset}{self.size} {self.tf} {self.builder.label}{mode} {self.backend} "
            f"{self.width}x{self.height} step {self.step:g} ert {self.ert:g} rot({rx:g},{ry:g},{rz:g})"
        )


@dataclass
class Suite:
    """A parsed suite: its configurations' axes per group, timing policy and report settings."""

    name: str
    description: str
    groups: list
    timing: TimingPolicy
    report: dict = field(default_factory=dict)
    accuracy: dict = field(default_factory=dict)
    source: str = ""

    def configurations(self, stride: int = 1, backends: list[str] | None = None) -> list[Configuration]:
        """Every configuration of the suite, rotations thinned by `stride`; "auto" backends become `backends`."""
        if stride < 1:
            raise ValueError(f"stride must be at least 1, got {stride}")
        if backends is None:
            backends = engine.available_backends()
        seen, out = set(), []
        for group in self.groups:
            for config in _expand_group(group, stride, backends):
                if config.key not in seen:
                    seen.add(config.key)
                    out.append(config)
        return out


def _digest(fields: dict) -> str:
    """Short hex digest of a dict (sorted keys)."""
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def _builder_spec(value) -> BuilderSpec:
    """A BuilderSpec from a builder axis entry (a name or an inline table)."""
    if isinstance(value, str):
        return BuilderSpec(value, value)
    if isinstance(value, dict) and isinstance(value.get("name"), str):
        options = {k: v for k, v in value.items() if k not in ("name", "label")}
        return BuilderSpec(value["name"], str(value.get("label", value["name"])), tuple(sorted(options.items())))
    raise ValueError(f"builder entry must be a name or a table with 'name', got {value!r}")


def sweep_rotations(sweep: dict) -> list[tuple]:
    """Rotation triples of a sweep table: each named axis from start to stop (exclusive) by step."""
    unknown = set(sweep) - {"axes", "start", "stop", "step"}
    if unknown:
        raise ValueError(f"rotation_sweep has unknown keys {sorted(unknown)}")
    step = float(sweep.get("step", 2))
    start, stop = float(sweep.get("start", 0)), float(sweep.get("stop", 360))
    if step <= 0 or stop <= start:
        raise ValueError(f"rotation_sweep needs step > 0 and stop > start, got {sweep}")
    count = int(round((stop - start) / step))
    angles = [start + i * step for i in range(count) if start + i * step < stop]
    out = []
    for axis in sweep.get("axes", ["x", "y", "z"]):
        if axis not in SWEEP_AXES:
            raise ValueError(f"rotation_sweep axis must be x, y or z, got {axis!r}")
        for angle in angles:
            rotation = [0.0, 0.0, 0.0]
            rotation[SWEEP_AXES[axis]] = angle
            out.append(tuple(rotation))
    return out


def _rotations(axes: dict, stride: int) -> list[tuple]:
    """The group's rotations (explicit list, then sweep), every stride-th kept."""
    rotations = []
    for triple in axes.get("rotations", []):
        if len(triple) != 3:
            raise ValueError(f"a rotation is [rx, ry, rz] in degrees, got {triple!r}")
        rotations.append(tuple(float(a) for a in triple))
    sweep = axes.get("rotation_sweep")
    if sweep:
        rotations.extend(sweep_rotations(sweep))
    if not rotations:
        rotations = [(0.0, 0.0, 0.0)]
    unique = list(dict.fromkeys(rotations))
    return unique[::stride]


def _backends(values: list, available: list[str]) -> list[str]:
    """Backend axis values with "auto" replaced by the available backends; unavailable ones dropped."""
    out = []
    for value in values:
        names = available if value == "auto" else [value]
        out.extend(name for name in names if name in available and name not in out)
    return out


def _expand_group(axes: dict, stride: int, available_backends: list[str]) -> list[Configuration]:
    """The cross product of one group's axes."""
    builders = [_builder_spec(b) for b in axes["builder"]]
    images = []
    for image in axes["image"]:
        if len(image) != 2 or int(image[0]) < 1 or int(image[1]) < 1:
            raise ValueError(f"an image size is [width, height], got {image!r}")
        images.append((int(image[0]), int(image[1])))
    for camera in axes["camera"]:
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
    rotations = _rotations(axes, stride)
    out = []
    for (
        dataset,
        size,
        dtype,
        seed,
        tf,
        backend,
        brick_size,
        step,
        ert,
        classification,
        image,
        camera,
        builder,
    ) in itertools.product(  # noqa: E501
        axes["dataset"],
        axes["size"],
        axes["dtype"],
        axes["seed"],
        axes["tf"],
        _backends(axes["backend"], available_backends),
        axes["brick_size"],
        axes["step"],
        axes["ert"],
        axes["classification"],
        images,
        axes["camera"],
        builders,
    ):
        modes = [None] if builder.name in MODELESS_BUILDERS else axes["mode"]
        for mode, rotation in itertools.product(modes, rotations):
            out.append(
                Configuration(
                    str(dataset),
                    int(size),
                    str(dtype),
                    int(seed),
                    str(tf),
                    builder,
                    backend,
                    mode,
                    int(brick_size),
                    float(step),
                    float(ert),
                    image[0],
                    image[1],
                    camera,
                    rotation,
                    str(classification),
                )
            )
    return out


class SuiteError(ValueError):
    """A suite file that does not parse or names a bad key or value; the message is one line naming both."""


def _integer(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _image(v) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(_integer(n) and 1 <= n <= 65536 for n in v)


def _rotation(v) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(_number(a) for a in v)


def _builder(v) -> bool:
    return isinstance(v, str) or (
        isinstance(v, dict) and isinstance(v.get("name"), str) and isinstance(v.get("label", ""), str)
    )


# Per axis: (test of one list entry, what the entry must be).
AXIS_CHECKS = {
    "dataset": (lambda v: isinstance(v, str) and v != "", "a dataset name"),
    "size": (lambda v: _integer(v) and 1 <= v <= MAX_SIZE, f"an integer edge length in [1, {MAX_SIZE}]"),
    "dtype": (lambda v: v in DTYPES, f"one of {', '.join(DTYPES)}"),
    "seed": (lambda v: _integer(v) and v >= 0, "a non-negative integer"),
    "tf": (lambda v: isinstance(v, str) and v != "", "a transfer-function preset name"),
    "builder": (_builder, "a builder name or a table with a string 'name'"),
    "backend": (lambda v: v in ("cpu", "cuda", "auto"), "one of cpu, cuda, auto"),
    "mode": (lambda v: v in MODES, f"one of {', '.join(MODES)}"),
    "brick_size": (lambda v: _integer(v) and v in BRICK_SIZES, f"one of {', '.join(map(str, BRICK_SIZES))}"),
    "step": (lambda v: _number(v) and v > 0, "a positive number (voxels)"),
    "ert": (lambda v: _number(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "image": (_image, "a [width, height] pair of integers in [1, 65536]"),
    "camera": (lambda v: v in CAMERAS, f"one of {', '.join(CAMERAS)}"),
    "classification": (lambda v: v in engine.CLASSIFICATIONS, f"one of {', '.join(engine.CLASSIFICATIONS)}"),
    "rotations": (_rotation, "an [rx, ry, rz] triple of finite numbers (degrees)"),
}
SWEEP_KEYS = {
    "axes": lambda v: isinstance(v, list) and all(a in SWEEP_AXES for a in v) and v != [],
    "start": lambda v: _number(v) and abs(v) <= MAX_SWEEP_DEGREES,
    "stop": lambda v: _number(v) and abs(v) <= MAX_SWEEP_DEGREES,
    "step": lambda v: _number(v) and v > 0,
}
SWEEP_EXPECTED = (
    f"keys: axes = subset of [x, y, z], start and stop in [-{MAX_SWEEP_DEGREES:g}, {MAX_SWEEP_DEGREES:g}] "
    f"degrees, step > 0 with at most {MAX_SWEEP_ANGLES} angles from start to stop"
)


def _check_sweep(sweep: dict, where: str) -> None:
    """Rejects unknown or bad rotation_sweep keys and sweeps of more than MAX_SWEEP_ANGLES angles."""
    for key, entry in sweep.items():
        if key not in SWEEP_KEYS or not SWEEP_KEYS[key](entry):
            raise SuiteError(f"{where}: rotation_sweep key {key!r} has bad value {entry!r} ({SWEEP_EXPECTED})")
    start, stop, step = (float(sweep.get(k, d)) for k, d in (("start", 0), ("stop", 360), ("step", 2)))
    if (stop - start) / step > MAX_SWEEP_ANGLES:
        raise SuiteError(
            f"{where}: rotation_sweep step {sweep.get('step', 2)!r} gives {(stop - start) / step:.3g} angles from "
            f"{start:g} to {stop:g} ({SWEEP_EXPECTED})"
        )


def _check_table(table: dict, limits: dict, where: str) -> None:
    """Rejects unknown keys of a table and values outside the range its limits state."""
    for key, value in table.items():
        if key not in limits:
            raise SuiteError(f"{where}: unknown key {key!r}; known: {', '.join(limits)}")
        test, expected = limits[key]
        if not test(value):
            raise SuiteError(f"{where}: key {key!r} value {value!r} is not {expected}")


def _check_axes(axes: dict, where: str) -> None:
    """Rejects unknown axis names, values that are not lists, and entries of the wrong type or range."""
    for name, value in axes.items():
        if name not in AXES:
            raise SuiteError(f"{where}: unknown axis {name!r}; axes are {', '.join(AXES)}")
        if name == "rotation_sweep":
            if not isinstance(value, dict):
                raise SuiteError(f"{where}: axis 'rotation_sweep' must be a table, got {value!r}")
            _check_sweep(value, where)
            continue
        if not isinstance(value, list):
            raise SuiteError(f"{where}: axis {name!r} must be a list, got {value!r}")
        if not value and name in REQUIRED_AXES:
            raise SuiteError(f"{where}: axis {name!r} is empty")
        test, expected = AXIS_CHECKS[name]
        for entry in value:
            if not test(entry):
                raise SuiteError(f"{where}: axis {name!r} value {entry!r} is not {expected}")


def _table(data: dict, key: str, source: str) -> dict:
    """A top-level table of the suite file ({} if absent), or a SuiteError if it is another type."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SuiteError(f"{source}: [{key}] must be a table, got {value!r}")
    return value


def _timing(table: dict, source: str) -> TimingPolicy:
    """The [timing] table as a TimingPolicy, with unknown keys and wrong types named."""
    fields = {f.name: f.type for f in dataclasses.fields(TimingPolicy)}
    for key, value in table.items():
        if key not in fields:
            raise SuiteError(f"{source} [timing]: unknown key {key!r}; known: {', '.join(fields)}")
        expected = str if key == "key" else (int if key in ("warmup", "min_repeats", "max_repeats") else float)
        ok = isinstance(value, str) if expected is str else (_integer(value) if expected is int else _number(value))
        if not ok:
            raise SuiteError(f"{source} [timing]: key {key!r} value {value!r} must be {expected.__name__}")
    try:
        return TimingPolicy(**table)
    except ValueError as err:
        raise SuiteError(f"{source} [timing]: {err}") from None


def parse_suite(text: str, source: str = "<string>") -> Suite:
    """Parses suite TOML text into a Suite; any problem is a one-line SuiteError naming source, key and value."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SuiteError(f"{source}: not valid TOML ({err})") from None
    except RecursionError:
        raise SuiteError(f"{source}: not valid TOML (arrays or tables nested too deeply)") from None
    unknown = set(data) - {"name", "description", "timing", "report", "accuracy", "axes", "group"}
    if unknown:
        raise SuiteError(f"{source}: unknown top-level keys {sorted(unknown)}")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise SuiteError(f"{source}: key {key!r} value {data[key]!r} must be a string")
    defaults = dict(_table(data, "axes", source))
    _check_axes(defaults, f"{source} [axes]")
    groups_in = data.get("group", [{}])
    if not isinstance(groups_in, list) or not all(isinstance(g, dict) for g in groups_in):
        raise SuiteError(f"{source}: 'group' must be an array of tables ([[group]]), got {groups_in!r}")
    groups = []
    for i, group in enumerate(groups_in):
        group = dict(group)
        name = group.pop("name", f"group {i + 1}")
        _check_axes(group, f"{source} group {name!r}")
        axes = {**AXIS_DEFAULTS, **defaults, **group}
        missing = [a for a in REQUIRED_AXES if a not in axes]
        if missing:
            raise SuiteError(f"{source} group {name!r}: missing axes {missing}")
        groups.append(axes)
    timing = _timing(_table(data, "timing", source), source)
    accuracy = dict(_table(data, "accuracy", source))
    _check_table(accuracy, ACCURACY_LIMITS, f"{source} [accuracy]")
    report = dict(_table(data, "report", source))
    _check_table(report, REPORT_LIMITS, f"{source} [report]")
    return Suite(
        str(data.get("name", Path(source).stem)),
        str(data.get("description", "")),
        groups,
        timing,
        report,
        accuracy,
        source,
    )


def suite_path(name_or_path: str) -> Path:
    """The TOML file of a named suite (harness/suites/NAME.toml) or the given path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise FileNotFoundError(f"suite file {path} not found")
        return path
    named = SUITES_DIR / f"{name_or_path}.toml"
    if not named.is_file():
        known = ", ".join(sorted(p.stem for p in SUITES_DIR.glob("*.toml")))
        raise FileNotFoundError(f"no suite named {name_or_path!r} (known: {known}) and no such file")
    return named


def load_suite(name_or_path: str) -> Suite:
    """Loads a named suite or a suite file."""
    path = suite_path(name_or_path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise SuiteError(f"{path}: cannot read the suite file ({err})") from None
    return parse_suite(text, str(path))
