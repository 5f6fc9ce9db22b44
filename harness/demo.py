"""`bvhbench demo`: a small end-to-end render (build an LBVH, render naive and BVH, check they
are equal bit for bit) that writes a PNG; the quickest check that an install works."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

import engine
from engine.scenes import clustered_standin
from harness.cli_types import add_backend_option, backend_problem, int_at_least


def register(subparsers) -> None:
    """Adds the `demo` subcommand."""
    p = subparsers.add_parser("demo", help="render a small synthetic volume naive and with the LBVH, write a PNG")
    p.add_argument("--size", type=int_at_least(16), default=128, help="volume edge in voxels (default 128)")
    p.add_argument("--image", type=int_at_least(1), default=256, help="image edge in pixels (default 256)")
    add_backend_option(
        p, "cpu", help="engine backend: cpu (Thrust/OpenMP, default) or cuda (needs the CUDA build and a GPU)"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("reports/latest/demo.png"),
        help="PNG to write (default reports/latest/demo.png)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    """Builds, renders both ways, compares, writes the PNG; returns 0 if the images are equal, 2 if the backend
    cannot run here."""
    problem = backend_problem([args.backend])
    if problem:
        print(f"bvhbench demo: {problem}", file=sys.stderr)
        return 2

    arr, tf = clustered_standin(args.size, seed=1)
    vol = engine.Volume(arr, backend=args.backend)
    tree, info = engine.build_lbvh(vol, tf, mode="range")
    cam = engine.OrthoCamera.fit(vol, args.image, args.image, (20, 30, 0))
    naive, ni = engine.render(vol, tf, cam)
    img, bi = engine.render(vol, tf, cam, tree)
    equal = bool(np.array_equal(img, naive))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rgb = np.clip(img[..., :3] + (1 - img[..., 3:4]) * 0.05, 0, 1)
    Image.fromarray((rgb * 255 + 0.5).astype(np.uint8)).save(args.out)
    print(
        f"volume {vol.dims} ({args.backend}): {info.bricks_nonempty}/{info.bricks_total} bricks non-empty, "
        f"build {info.total_ms:.2f} ms"
    )
    print(f"render {args.image}x{args.image}: naive {ni.ms:.2f} ms, bvh {bi.ms:.2f} ms, images equal: {equal}")
    print(f"wrote {args.out}")
    return 0 if equal else 1
