"""Repository hygiene: no tracked file is ignored by .gitignore, the kernels the profiling script tells a
profiler to catch exist in the engine's sources."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.helpers import REPO_ROOT as ROOT


def test_gitignore_lists_no_tracked_file():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    done = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "--cached", "--ignored", "--exclude-standard"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.split() == []


def test_profiled_kernel_names_exist():
    doc = (ROOT / "benchmarks" / "profile_kernels.py").read_text()
    names = re.search(r"--kernel-name regex:'([^']+)'", doc).group(1).split("|")
    sources = "".join(p.read_text() for p in (ROOT / "engine" / "src").glob("*.cu"))
    # a kernel's name may follow __global__ and its attributes on the next line (clang-format)
    missing = [n for n in names if not re.search(rf"__global__[^;{{}}]*\b{n}\b|\bstruct {n}\b", sources)]
    assert names and not missing, missing
