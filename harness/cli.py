"""The `bvhbench` command: one argparse program whose subcommands are registered by modules.

Each module that adds subcommands exposes `register(subparsers)`; this module only
collects them, so a command can grow without touching the others. They sit at the top of the
harness, never in the layers they drive: `bvhbench generate` and `bvhbench datasets` are
`harness.datasets_cli`, so datasets_gen imports no harness module. The benchmarks, a floor
above, are not among them: each runs as `python -m benchmarks.NAME` (`benchmarks.gpu` too).
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import PackageNotFoundError, version

from harness import datasets_cli, demo, run_cli

COMMAND_MODULES = (demo, run_cli, datasets_cli)  # the modules that contribute subcommands, in help order


DESCRIPTION = (
    "Benchmark and validate BVH builders for empty-space skipping in direct volume rendering: "
    "generate sparse test volumes, measure every builder's construction and render time against naive "
    "ray marching (checking each image bit for bit), and write an HTML/Markdown report."
)
EPILOG = (
    "Start with `bvhbench demo` (a 10-second install check), then `bvhbench run` (the quick suite and its "
    "report in reports/latest). `bvhbench COMMAND --help` describes each command."
)


def _version() -> str:
    """The installed bvhbench version (the source tree's pyproject version when installed editable)."""
    try:
        return version("bvhbench")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="bvhbench", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `bvhbench` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C outside a run's own handling (while the report is written, ...)
        print(f"bvhbench {args.command}: interrupted; stored rows are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
