"""`bvhbench generate` and `bvhbench datasets`: build cached volumes and list what the cache holds."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from datasets_gen import cache, presets, sparsity
from datasets_gen.generators import GENERATORS
from datasets_gen.preview import write_mip_png
from harness.cli_types import int_at_least

SPARSE_STAT = "sparse_nonempty_fraction"
CHEAP_LISTING_BYTES = 64 * 2**20
NOT_COMPUTED = "not computed"


class _ProgressBar:
    """A tqdm bar over 0..100 % driven by fraction callbacks."""

    def __init__(self, label: str) -> None:
        self.bar = tqdm(total=100, desc=label, unit="%", bar_format="{l_bar}{bar}| {n}/100% [{elapsed}]")

    def __call__(self, fraction: float) -> None:
        percent = int(min(max(fraction, 0.0), 1.0) * 100.0 + 1e-9)  # whole percent, never backwards
        if percent > self.bar.n:
            self.bar.update(percent - self.bar.n)

    def close(self, finished: bool = False) -> None:
        """Finish the bar (at 100 % when the work finished)."""
        if finished:
            self(1.0)
        self.bar.close()


def _generate(args: argparse.Namespace) -> int:
    """Handler of `bvhbench generate`."""
    device = getattr(args, "device", "cpu")
    minimum = GENERATORS[args.name].min_size
    if args.size < minimum:
        args.parser.error(f"argument --size: {args.name} volumes are at least {minimum}^3, got {args.size}")
    bar = _ProgressBar(f"{args.name} {args.size}^3 {args.dtype}" + ("" if device == "cpu" else f" ({device})"))
    started = time.perf_counter()
    finished = False
    try:
        volume = cache.get_or_generate(
            args.name, args.size, args.dtype, args.seed, progress=bar, directory=args.cache_dir, device=device
        )
        finished = True
    except (ValueError, RuntimeError) as err:
        print(f"bvhbench generate: {err}", file=sys.stderr)
        return 2
    finally:
        bar.close(finished)
    elapsed = time.perf_counter() - started
    path = Path(volume.meta["cache_path"])
    on_gpu = " on the GPU" if volume.meta.get("device") == "gpu" else ""
    print(
        f"{volume.name} {volume.dims[0]}x{volume.dims[1]}x{volume.dims[2]} {volume.array.dtype}{on_gpu} "
        f"-> {path} ({elapsed:.1f} s)"
    )
    entry = cache.read_record(path.with_suffix(".json")) or {}
    fraction = entry.get("stats", {}).get(SPARSE_STAT)
    if fraction is None:
        fraction = sparsity.nonempty_brick_fraction(volume.array, presets.get(args.name, "sparse", args.dtype))
        cache.record_stat(volume, SPARSE_STAT, fraction)
    print(f"non-empty 8^3 bricks under the 'sparse' preset: {100 * fraction:.2f} %")
    if args.preview:
        png = write_mip_png(volume.array, path.with_suffix(".mip.png"))
        print(f"preview (maximum-intensity projection along z): {png}")
    return 0


def _human_bytes(count: int) -> str:
    """Byte count in binary units."""
    value = float(count)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{value:.1f} GiB"


def _datasets(args: argparse.Namespace) -> int:
    """Handler of `bvhbench datasets`."""
    directory = cache.cache_dir(args.cache_dir)
    entries = cache.list_entries(directory)
    print(f"cache: {directory}")
    if not entries:
        print("no cached volumes (make one with `bvhbench generate NAME --size N`)")
        return 0
    rows = [("name", "size", "dtype", "bytes", "sparse non-empty", "path")]
    entries = sorted(
        entries,
        key=lambda e: (
            e["params"]["generator"],
            [int(d) for d in e["shape"]],
            e["dtype"],
            e["params"]["seed"],
            e["params"].get("device", "cpu"),
        ),
    )
    for entry in entries:
        fraction = entry.get("stats", {}).get(SPARSE_STAT)
        name = entry["params"]["generator"]
        if fraction is None and entry["bytes"] <= CHEAP_LISTING_BYTES:
            volume = cache.get_or_generate(
                name,
                entry["params"]["size"],
                entry["dtype"],
                entry["params"]["seed"],
                directory=directory,
                device=entry["params"].get("device", "cpu"),
            )
            fraction = sparsity.nonempty_brick_fraction(volume.array, presets.get(name, "sparse", entry["dtype"]))
            cache.record_stat(entry["path"], SPARSE_STAT, fraction)
        size = "x".join(str(d) for d in entry["shape"][::-1])
        rows.append(
            (
                name,
                size,
                entry["dtype"],
                _human_bytes(entry["bytes"]),
                NOT_COMPUTED if fraction is None else f"{100 * fraction:.2f} %",
                entry["path"],
            )
        )
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip())
    if any(row[4] == NOT_COMPUTED for row in rows[1:]):
        print(
            f"{NOT_COMPUTED}: the sparse fraction is skipped for volumes over {CHEAP_LISTING_BYTES // 2**20} MiB to keep this "
            "listing fast; `bvhbench generate NAME --size N` computes and records it"
        )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `generate` and `datasets` subcommands to the bvhbench parser."""
    generate = subparsers.add_parser(
        "generate",
        help="generate a synthetic volume into the cache",
        description="Generate a synthetic volume (cached by content hash).",
    )
    generate.add_argument("name", choices=sorted(GENERATORS), help="dataset generator")
    generate.add_argument(
        "--size",
        type=int_at_least(min(g.min_size for g in GENERATORS.values())),  # _generate checks each one's own floor
        default=256,
        help="grid size N (an N^3 volume; default 256; n-body at least 8, aneurism at least 32)",
    )
    generate.add_argument("--dtype", choices=("uint8", "float32"), default="uint8", help="voxel type (default uint8)")
    generate.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
    generate.add_argument(
        "--device",
        choices=("cpu", "gpu", "auto"),
        default="cpu",
        help="where the n-body deposit runs: cpu (default), gpu (CuPy + CUDA GPU) or auto "
        "(the GPU when present and size >= 512); a GPU volume is cached separately",
    )
    generate.add_argument(
        "--preview", action="store_true", help="also write a PNG maximum-intensity projection next to the volume"
    )
    generate.add_argument(
        "--cache-dir", default=None, help="cache directory (default $BVHBENCH_CACHE or ~/.cache/bvhbench/datasets)"
    )
    generate.set_defaults(func=_generate, parser=generate)
    datasets = subparsers.add_parser(
        "datasets",
        help="list the cached volumes",
        description="List cached volumes: name, size, dtype, bytes, "
        "non-empty brick fraction of the sparse preset, path.",
    )
    datasets.add_argument(
        "--cache-dir", default=None, help="cache directory (default $BVHBENCH_CACHE or ~/.cache/bvhbench/datasets)"
    )
    datasets.set_defaults(func=_datasets)
