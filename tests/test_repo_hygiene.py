"""Repository hygiene: no tracked file is ignored by .gitignore, the kernels the profiling script tells a
profiler to catch exist in the engine's sources, and no module imports a layer above its own
(docs/ARCHITECTURE.md, "Layers")."""

from __future__ import annotations

import ast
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


# package (or sub-package) -> the packages it must never import (docs/ARCHITECTURE.md, "Layers")
FORBIDDEN = {
    "datasets_gen": ("engine", "baselines", "harness", "benchmarks"),
    "engine": ("datasets_gen", "baselines", "harness", "benchmarks"),
    "baselines": ("harness", "benchmarks"),
    "harness/accuracy": ("harness.run", "harness.report", "benchmarks"),
    "harness/run": ("harness.report", "benchmarks"),
    "harness/report": ("benchmarks",),
    "harness": ("benchmarks",),  # the CLI modules (harness/*.py) as well as the sub-packages
}

# calls that load a module named by a string: importlib.import_module("a.b"), __import__("a.b")
_LOADERS = {"import_module", "__import__"}


def _imported_modules(path):
    """Every module an `import` or `from ... import` statement of the file names (at any depth), and every
    module a loader call (`importlib.import_module`, `__import__`) names by a string, a string constant
    or a tuple or list of them that the call's argument iterates over."""
    tree = ast.parse(path.read_text(), str(path))
    constants = {
        target.id: node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign)
        for target in node.targets
        if isinstance(target, ast.Name)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            yield node.module
        elif isinstance(node, ast.Call) and _loader_name(node.func) in _LOADERS and node.args:
            yield from _strings(node.args[0], constants, tree)


def _loader_name(func) -> str | None:
    """The called name of `import_module(...)`, `importlib.import_module(...)` or `__import__(...)`."""
    if isinstance(func, ast.Name):
        return func.id
    return func.attr if isinstance(func, ast.Attribute) else None


def _strings(arg, constants, tree):
    """The module names a loader's argument can be: a string, a name bound to one, or the loop variable
    of a `for` over a tuple or list (literal or a module-level name) of strings."""
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        yield arg.value
    elif isinstance(arg, ast.Name):
        value = constants.get(arg.id)
        if value is not None:
            yield from _strings(value, constants, tree)
        for loop in ast.walk(tree):
            if isinstance(loop, ast.For) and isinstance(loop.target, ast.Name) and loop.target.id == arg.id:
                yield from _strings(loop.iter, constants, tree)
    elif isinstance(arg, (ast.Tuple, ast.List)):
        for element in arg.elts:
            yield from _strings(element, constants, tree)


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_layer_imports_one_above_it(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in files
        for name in _imported_modules(path)
        if any(name == top or name.startswith(top + ".") for top in FORBIDDEN[package])
    ]
    assert not bad, bad
