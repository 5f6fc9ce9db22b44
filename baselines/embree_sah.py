"""Embree's own SAH BVH over the brick boxes, measured as a tree: built by Embree's builder API
(``rtcNewBVH`` / ``rtcBuildBVH`` with node callbacks, in ``embree_sah_native/embree_sah.cpp``), imported
into the engine's common Tree and rendered by the engine's traversal like every other builder.

The native helper is compiled at first use with the host C++ compiler against the ``libembree4``
that the embreex wheel ships (``embreex.libs``) and loaded with ctypes; no Python runs inside the
timed build (``build_ms`` is ``rtcBuildBVH`` alone, timed in C++). Embree builds a binary tree with
binned SAH (build quality medium, no spatial splits: a brick may not be split across leaves) and
at most ``max_leaf`` bricks per leaf; one brick per leaf (the default) keeps leaves disjoint, which
the engine's ordered traversal needs for trees whose siblings overlap.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import engine

SOURCE = Path(__file__).resolve().parent / "embree_sah_native" / "embree_sah.cpp"
BUILD_DIR = SOURCE.parent / "build"
QUALITY = {"low": 0, "medium": 1}
_lock = threading.Lock()
_library = None


def embree_library_path() -> Path:
    """The libembree4 shared object inside the installed embreex wheel (RuntimeError if absent)."""
    # embreex (Embree) is imported on first use: where its wheel is missing, every other builder still runs
    import embreex

    libs = Path(embreex.__file__).resolve().parent.parent / "embreex.libs"
    found = sorted(libs.glob("libembree4*.so*"))
    if not found:
        raise RuntimeError(f"no libembree4 in {libs}: the embreex wheel is needed for Embree's builder API")
    return found[0]


def library_path() -> Path:
    """Where the compiled helper lives (named after the Embree library it links, so an upgrade rebuilds it)."""
    return BUILD_DIR / f"libembree_sah-{embree_library_path().name.split('.so')[0]}.so"


def ensure_library() -> ctypes.CDLL:
    """The loaded helper, compiling it with $CXX (default c++) first when missing or older than its source."""
    global _library
    with _lock:
        if _library is not None:
            return _library
        path, embree = library_path(), embree_library_path()
        if not path.is_file() or path.stat().st_mtime < SOURCE.stat().st_mtime:
            BUILD_DIR.mkdir(parents=True, exist_ok=True)
            temp = path.with_name(f".{path.name}.{os.getpid()}")
            command = [
                os.environ.get("CXX", "c++"),
                "-O2",
                "-std=c++17",
                "-shared",
                "-fPIC",
                str(SOURCE),
                str(embree),
                f"-Wl,-rpath,{embree.parent}",
                "-o",
                str(temp),
            ]
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"compiling the Embree helper failed ({' '.join(command)}):\n{done.stderr[-3000:]}")
            os.replace(temp, path)
        lib = ctypes.CDLL(str(path))
        f32, i32, i64, f64 = (
            np.ctypeslib.ndpointer(t, flags="C_CONTIGUOUS") for t in (np.float32, np.int32, np.int64, np.float64)
        )
        lib.embree_sah_build.argtypes = [
            f32,
            f32,
            ctypes.c_int64,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_float,
            ctypes.c_float,
            f32,
            f32,
            i32,
            i32,
            i32,
            i64,
            f64,
        ]
        lib.embree_sah_build.restype = ctypes.c_int
        _library = lib
        return lib


@dataclass(frozen=True)
class EmbreeSahBuild:
    """A build: the imported engine Tree and its timings (``builder``: rtcBuildBVH alone; ``call``: the ctypes
    call; ``import``: engine.Tree.from_arrays; ms)."""

    tree: engine.Tree
    timings_ms: dict


def build(
    bricks: engine.BrickSet,
    max_leaf: int = 1,
    quality: str = "medium",
    traversal_cost: float = 1.0,
    intersection_cost: float = 1.0,
    backend: str = "cpu",
) -> EmbreeSahBuild:
    """Embree's SAH BVH over the boxes of ``bricks``, flattened depth first and imported as an engine Tree on
    ``backend`` (RuntimeError if Embree fails, ValueError if the engine refuses the tree)."""
    if quality not in QUALITY:
        raise ValueError(f"quality must be one of {tuple(QUALITY)}, got {quality!r}")
    if max_leaf < 1:
        raise ValueError(f"max_leaf must be at least 1, got {max_leaf}")
    lib = ensure_library()
    lo, hi = (np.ascontiguousarray(v) for v in bricks.boxes())
    n = lo.shape[0]
    cap = max(1, 2 * n - 1)
    out_lo, out_hi = np.zeros((cap, 3), np.float32), np.zeros((cap, 3), np.float32)
    left, right, prims = np.zeros(cap, np.int32), np.zeros(cap, np.int32), np.zeros(max(1, n), np.int32)
    nodes, ms = np.zeros(1, np.int64), np.zeros(1, np.float64)
    start = time.perf_counter()
    code = lib.embree_sah_build(
        lo,
        hi,
        n,
        int(max_leaf),
        QUALITY[quality],
        float(traversal_cost),
        float(intersection_cost),
        out_lo,
        out_hi,
        left,
        right,
        prims,
        nodes,
        ms,
    )
    call_ms = (time.perf_counter() - start) * 1e3
    if code != 0:
        raise RuntimeError(f"Embree's rtcBuildBVH failed (error {code}) over {n} boxes")
    m = int(nodes[0])
    start = time.perf_counter()
    tree = engine.Tree.from_arrays(
        out_lo[:m],
        out_hi[:m],
        left[:m],
        right[:m],
        prims[:n] if m else prims[:0],
        bricks=bricks,
        backend=backend,
        builder="embree-sah",
    )
    import_ms = (time.perf_counter() - start) * 1e3
    return EmbreeSahBuild(tree, {"builder": float(ms[0]), "call": call_ms, "import": import_ms})
