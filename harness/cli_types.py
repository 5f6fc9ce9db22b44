"""argparse helpers shared by the bvhbench subcommands: typed arguments that fail as usage errors (one line,
exit status 2) before any work starts, and the up-front backend check."""

from __future__ import annotations

import argparse

import engine


def int_at_least(minimum: int):
    """An argparse type: an integer >= minimum (else a usage error naming the bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def float_between(low: float, high: float, open_low: bool = True, open_high: bool = True):
    """An argparse type: a number within (low, high) (ends excluded unless open_low/open_high is False)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        above = value > low if open_low else value >= low
        below = value < high if open_high else value <= high
        if not (above and below):
            lo, hi = ("(" if open_low else "["), (")" if open_high else "]")
            raise argparse.ArgumentTypeError(f"must be in {lo}{low:g}, {high:g}{hi}, got {text}")
        return value

    parse.__name__ = "number"
    return parse


def add_backend_option(parser: argparse.ArgumentParser, default: str, help: str) -> None:
    """A `--backend` option taking one of the engine's backends (engine.BACKENDS)."""
    parser.add_argument("--backend", default=default, choices=engine.BACKENDS, help=help)


def unavailable_backends(requested) -> list[str]:
    """The requested engine backends that are not built or have no device here (empty when all are usable)."""
    available = set(engine.available_backends())
    return [b for b in (requested or []) if b not in available]


def backend_problem(requested) -> str | None:
    """One line saying which requested backends cannot run here and which can, or None when all can."""
    missing = unavailable_backends(requested)
    if not missing:
        return None
    return (
        f"backend {', '.join(missing)} is not available on this machine (no CUDA build or no GPU); "
        f"available: {', '.join(engine.available_backends()) or 'none'}"
    )
