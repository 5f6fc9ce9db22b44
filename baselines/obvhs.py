"""obvhs baseline: runs the ``obvhs_bvh`` Rust binary and imports its Bvh2 as an ``engine.Tree``.

Algorithm (in the binary, obvhs 0.4.0): PLOC (Meister & Bittner, "Parallel Locally-Ordered
Clustering for Bounding Volume Hierarchy Construction", IEEE TVCG 24(3), 2018), then
obvhs's parallel reinsertion (Meister & Bittner, "Parallel Reinsertion for Bounding Volume
Hierarchy Optimization", CGF 37(2), 2018) and leaf collapse, with the crate's presets.

The crate lives in ``baselines/obvhs_bvh``; ``ensure_binary`` builds it with
``cargo build --release`` on first use (or when its sources are newer than the binary). The
binary is never committed. ``BVHBENCH_OBVHS_BINARY=/path/to/obvhs_bvh`` uses a binary built
elsewhere (a machine without cargo) and skips the build.

File formats (little-endian, no padding), also documented at the top of ``src/main.rs``:

- boxes, input: ``b"BVHB"``, u32 version = 1, u32 count, count x 6 f32
  (lo.x, lo.y, lo.z, hi.x, hi.y, hi.z);
- tree, output: ``b"BVHT"``, u32 version = 1, u32 node_count, u32 index_count,
  node_count x (6 f32 min.xyz max.xyz, u32 prim_count, u32 first_index), index_count x u32.
  obvhs's ``Bvh2::nodes`` and ``Bvh2::primitive_indices``: node 0 is the root;
  ``prim_count == 0`` is an inner node with children ``first_index`` and ``first_index + 1``;
  ``prim_count > 0`` is a leaf over ``indices[first_index : first_index + prim_count]``;
- rays, input of ``traverse``: ``b"BVHR"``, u32 version = 1, u32 count,
  count x 7 f32 (origin.xyz, dir.xyz, tmax);
- hits, output of ``traverse``: ``b"BVHH"``, u32 version = 1, u32 count, count x u32.

The binary prints one JSON object; ``build_ms`` is the builder call alone (Instant around
``build_bvh2``), file I/O is reported apart from it.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import engine

CRATE_DIR = Path(__file__).resolve().parent / "obvhs_bvh"
BINARY_NAME = "obvhs_bvh"
FORMAT_VERSION = 1
# obvhs 0.4.0 BvhBuildParams presets, by the names the binary takes.
PRESETS = ("fastest", "very-fast", "fast", "medium", "slow", "very-slow")

_BOX_DTYPE = np.dtype("<f4")
_NODE_DTYPE = np.dtype([("min", "<f4", (3,)), ("max", "<f4", (3,)), ("prim_count", "<u4"), ("first_index", "<u4")])
_build_lock = threading.Lock()


def _cargo() -> str:
    found = shutil.which("cargo")
    if found:
        return found
    home_cargo = Path.home() / ".cargo" / "bin" / "cargo"
    if home_cargo.is_file():
        return str(home_cargo)
    raise RuntimeError(
        "the obvhs baseline needs cargo (Rust) to build baselines/obvhs_bvh; install Rust "
        "(rustup or your package manager) and retry"
    )


def binary_path() -> Path:
    """Return where ``cargo build --release`` puts the binary (it may not exist yet)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", CRATE_DIR / "target"))
    return target / "release" / BINARY_NAME


def _sources() -> list[Path]:
    return [CRATE_DIR / "Cargo.toml", CRATE_DIR / "Cargo.lock", *sorted((CRATE_DIR / "src").rglob("*.rs"))]


def needs_build() -> bool:
    """True when ensure_binary would run cargo: no BVHBENCH_OBVHS_BINARY, and the binary is missing or older than
    its sources."""
    if os.environ.get("BVHBENCH_OBVHS_BINARY"):
        return False
    path = binary_path()
    return not path.is_file() or path.stat().st_mtime < max(p.stat().st_mtime for p in _sources())


def ensure_binary(rebuild: bool = False) -> Path:
    """Return the binary's path, building it with cargo first if it is missing or older than its sources.

    Raises RuntimeError if cargo is missing or the build fails (with cargo's output).
    """
    prebuilt = os.environ.get("BVHBENCH_OBVHS_BINARY")
    if prebuilt:
        if not Path(prebuilt).is_file():
            raise RuntimeError(f"BVHBENCH_OBVHS_BINARY={prebuilt} is not a file")
        return Path(prebuilt)
    path = binary_path()
    with _build_lock:
        if not rebuild and not needs_build():
            return path
        command = [_cargo(), "build", "--release", "--manifest-path", str(CRATE_DIR / "Cargo.toml")]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"building the obvhs binary failed ({' '.join(command)}):\n{done.stderr[-4000:]}")
        if not path.is_file():
            raise RuntimeError(f"cargo finished but {path} does not exist")
        path.touch()
        return path


def write_boxes(path, lo: np.ndarray, hi: np.ndarray) -> None:
    """Write n boxes [lo, hi] ((n, 3) each) in the BVHB format."""
    lo = np.asarray(lo, dtype=np.float32).reshape(-1, 3)
    hi = np.asarray(hi, dtype=np.float32).reshape(-1, 3)
    if lo.shape != hi.shape:
        raise ValueError(f"lo {lo.shape} and hi {hi.shape} differ")
    records = np.concatenate([lo, hi], axis=1).astype(_BOX_DTYPE)
    with open(path, "wb") as f:
        f.write(b"BVHB" + struct.pack("<II", FORMAT_VERSION, records.shape[0]))
        f.write(records.tobytes())


def write_rays(path, origin: np.ndarray, direction: np.ndarray, tmax: np.ndarray) -> None:
    """Write rays (origin (R, 3), dir (R, 3), tmax (R,)) in the BVHR format."""
    origin = np.asarray(origin, dtype=np.float32).reshape(-1, 3)
    direction = np.asarray(direction, dtype=np.float32).reshape(-1, 3)
    tmax = np.asarray(tmax, dtype=np.float32).reshape(-1, 1)
    records = np.concatenate([origin, direction, tmax], axis=1).astype(_BOX_DTYPE)
    with open(path, "wb") as f:
        f.write(b"BVHR" + struct.pack("<II", FORMAT_VERSION, records.shape[0]))
        f.write(records.tobytes())


def _read_header(data: bytes, magic: bytes, path) -> None:
    if len(data) < 12 or data[:4] != magic:
        raise ValueError(f"{path}: not a {magic.decode()} file")
    (version,) = struct.unpack_from("<I", data, 4)
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: version {version}, expected {FORMAT_VERSION}")


@dataclass(frozen=True)
class Bvh2Nodes:
    """obvhs's Bvh2 as read from the BVHT file."""

    min: np.ndarray  # (M, 3) float32
    max: np.ndarray  # (M, 3) float32
    prim_count: np.ndarray  # (M,) uint32, 0 for inner nodes
    first_index: np.ndarray  # (M,) uint32
    primitive_indices: np.ndarray  # (P,) uint32


def read_tree(path) -> Bvh2Nodes:
    """Read a BVHT tree file."""
    data = Path(path).read_bytes()
    _read_header(data, b"BVHT", path)
    node_count, index_count = struct.unpack_from("<II", data, 8)
    expected = 16 + node_count * _NODE_DTYPE.itemsize + 4 * index_count
    if len(data) != expected:
        raise ValueError(f"{path}: {len(data)} bytes, expected {expected}")
    nodes = np.frombuffer(data, dtype=_NODE_DTYPE, count=node_count, offset=16)
    indices = np.frombuffer(data, dtype="<u4", count=index_count, offset=16 + node_count * _NODE_DTYPE.itemsize)
    return Bvh2Nodes(
        min=np.ascontiguousarray(nodes["min"], dtype=np.float32),
        max=np.ascontiguousarray(nodes["max"], dtype=np.float32),
        prim_count=nodes["prim_count"].astype(np.uint32),
        first_index=nodes["first_index"].astype(np.uint32),
        primitive_indices=indices.astype(np.uint32),
    )


def read_hits(path) -> np.ndarray:
    """Read a BVHH per-ray hit-count file, (R,) uint32."""
    data = Path(path).read_bytes()
    _read_header(data, b"BVHH", path)
    (count,) = struct.unpack_from("<I", data, 8)
    if len(data) != 12 + 4 * count:
        raise ValueError(f"{path}: {len(data)} bytes, expected {12 + 4 * count}")
    return np.frombuffer(data, dtype="<u4", count=count, offset=12).astype(np.uint32)


def to_tree_arrays(nodes: Bvh2Nodes) -> dict:
    """Convert obvhs Bvh2 nodes to the arrays ``engine.Tree.from_arrays`` takes (lo, hi, left, right,
    prims; same node numbering, root 0).

    Inner node: left = first_index, right = first_index + 1. Leaf: left = first_index,
    right = -prim_count, and ``prims`` is obvhs's primitive_indices.
    """
    m = nodes.prim_count.shape[0]
    if m and int(nodes.first_index.max()) >= 2**31 - 1:
        raise ValueError("obvhs tree index does not fit int32")
    if nodes.primitive_indices.size and int(nodes.primitive_indices.max()) >= 2**31:
        raise ValueError("obvhs primitive index does not fit int32")
    if m and np.any((nodes.prim_count & np.uint32(0x80000000)) != 0):
        raise ValueError("obvhs tree holds nodes marked invalid (partial rebuild state)")
    leaf = nodes.prim_count > 0
    first = nodes.first_index.astype(np.int64)
    left = first.astype(np.int32)
    right = np.where(leaf, -nodes.prim_count.astype(np.int64), first + 1).astype(np.int32)
    return {
        "lo": nodes.min,
        "hi": nodes.max,
        "left": left,
        "right": right,
        "prims": nodes.primitive_indices.astype(np.int32),
    }


@dataclass(frozen=True)
class ObvhsBuild:
    """Result of one obvhs build: the imported engine Tree, the binary's report and host-side timings (ms)."""

    tree: engine.Tree
    nodes: Bvh2Nodes
    report: dict
    timings_ms: dict  # builder (binary's build_ms), write_boxes, process (binary wall), read_tree, convert, import


def _run_binary(args: list[str]) -> dict:
    command = [str(ensure_binary()), *args]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"obvhs_bvh failed ({' '.join(args[:1])}): {done.stderr.strip()}")
    return json.loads(done.stdout)


def _binary_args(command: str, boxes_path, preset: str, repeats: int, max_prims_per_leaf, *more) -> list[str]:
    """The binary's arguments for `command` over the boxes file: the preset, the repeats (at least 1),
    the preset's leaf size overridden unless `max_prims_per_leaf` is None, and the command's own `more`."""
    args = [command, "--boxes", str(boxes_path), "--preset", preset, "--repeats", str(max(1, repeats)), *map(str, more)]
    if max_prims_per_leaf is not None:
        args += ["--max-prims-per-leaf", str(int(max_prims_per_leaf))]
    return args


def _check_preset(preset: str) -> None:
    if preset not in PRESETS:
        raise ValueError(f"unknown obvhs preset {preset!r}; one of {', '.join(PRESETS)}")


def build(
    bricks: engine.BrickSet,
    preset: str = "medium",
    max_prims_per_leaf: int | None = None,
    repeats: int = 1,
    backend: str = "cpu",
) -> ObvhsBuild:
    """Build an obvhs Bvh2 over the boxes of ``bricks`` with ``preset``, imported as an engine Tree on ``backend``
    (validated by ``engine.Tree.from_arrays``: ValueError if malformed).

    ``max_prims_per_leaf`` overrides the preset's leaf size (1: one brick per leaf).
    ``repeats`` builds that many times in the binary; ``timings_ms["builder"]`` is their median.
    """
    _check_preset(preset)
    lo, hi = bricks.boxes()
    with tempfile.TemporaryDirectory(prefix="obvhs_") as tmp:
        boxes_path = os.path.join(tmp, "boxes.bin")
        tree_path = os.path.join(tmp, "tree.bin")
        start = time.perf_counter()
        write_boxes(boxes_path, lo, hi)
        write_ms = (time.perf_counter() - start) * 1e3
        args = _binary_args("build", boxes_path, preset, repeats, max_prims_per_leaf, "--tree-out", tree_path)
        start = time.perf_counter()
        report = _run_binary(args)
        process_ms = (time.perf_counter() - start) * 1e3
        start = time.perf_counter()
        nodes = read_tree(tree_path)
        read_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    arrays = to_tree_arrays(nodes)
    convert_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    tree = engine.Tree.from_arrays(**arrays, bricks=bricks, backend=backend, builder=f"obvhs-{preset}")
    import_ms = (time.perf_counter() - start) * 1e3
    timings = {
        "builder": float(report["build_ms"]),
        "write_boxes": write_ms,
        "process": process_ms,
        "read_tree": read_ms,
        "convert": convert_ms,
        "import": import_ms,
    }
    return ObvhsBuild(tree=tree, nodes=nodes, report=report, timings_ms=timings)


@dataclass(frozen=True)
class ObvhsTraversal:
    """Result of obvhs's own any-hit traversal over rays."""

    traverse_ms: float  # median over repeats, all rays, on ``threads`` threads
    hits: np.ndarray  # (R,) uint32 boxes entered before tmax, per ray
    report: dict


def traverse_any_hit(
    lo,
    hi,
    origin,
    direction,
    tmax,
    preset: str = "medium",
    max_prims_per_leaf: int | None = None,
    repeats: int = 1,
    threads: int | None = None,
) -> ObvhsTraversal:
    """Build with ``preset`` and time obvhs's ``Bvh2::ray_traverse_anyhit`` over the rays.

    A box counts as hit when obvhs's slab test puts its entry before ``tmax`` (and its exit
    at or after 0). Rays with ``tmax <= 0`` are passed as they are; callers usually drop
    missing rays first.
    """
    _check_preset(preset)
    with tempfile.TemporaryDirectory(prefix="obvhs_") as tmp:
        boxes_path = os.path.join(tmp, "boxes.bin")
        rays_path = os.path.join(tmp, "rays.bin")
        hits_path = os.path.join(tmp, "hits.bin")
        write_boxes(boxes_path, lo, hi)
        write_rays(rays_path, origin, direction, tmax)
        more = ("--rays", rays_path, "--hits-out", hits_path)
        args = _binary_args("traverse", boxes_path, preset, repeats, max_prims_per_leaf, *more)
        if threads is not None:
            args += ["--threads", str(int(threads))]
        report = _run_binary(args)
        hits = read_hits(hits_path)
    return ObvhsTraversal(traverse_ms=float(report["traverse_ms"]), hits=hits, report=report)
