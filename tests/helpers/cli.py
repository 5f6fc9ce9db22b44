"""The `bvhbench` command run in a child process, and the text of small suites for it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.helpers import REPO_ROOT


def bvhbench(*args: str, cwd: Path = REPO_ROOT, timeout: float = 120) -> subprocess.CompletedProcess:
    """Runs `python -m harness.cli ARGS` and returns its exit status and output."""
    return subprocess.run(
        [sys.executable, "-m", "harness.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def suite_text(name: str, builders: str, extra: str = "", size: int = 48, image: tuple = (16, 16)) -> str:
    """A one-repeat suite of the aneurism-like volume at `size`^3 and `image` pixels; builders and extra axes
    as TOML."""
    return f"""
name = "{name}"
[timing]
warmup = 0
min_repeats = 1
max_repeats = 1
[axes]
dataset = ["aneurism"]
size = [{size}]
builder = {builders}
image = [[{image[0]}, {image[1]}]]
{extra}
"""
