"""The `bvhbench` command: one argparse program whose subcommands are registered by the packages.

Each package that adds subcommands exposes `register(subparsers)`; this module only
collects them, so a package can grow its own commands without touching the others.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Modules that contribute subcommands, in help order. A module missing here is skipped
# only if it does not exist yet; any other import error is raised.
COMMAND_MODULES = (
    "harness.demo",
    "harness.run_cli",
    "harness.bench_gpu",
    "datasets_gen.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="bvhbench", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `bvhbench` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
