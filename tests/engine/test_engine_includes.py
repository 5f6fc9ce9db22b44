"""The engine's headers by role (docs/ARCHITECTURE.md, "Inside engine/"): every header of engine/include/bvh sits
in a role folder (or is one of the top's), includes only headers of the folders its own may use, by their full
"bvh/..." path, and the cpu backend's own headers (cpu/) are included only where nvcc does not compile."""

from __future__ import annotations

import re

import pytest

from tests.helpers import REPO_ROOT as ROOT

INCLUDE = ROOT / "engine" / "include"
BVH = INCLUDE / "bvh"

# a role folder (or a header at the top) -> the folders and top headers its headers may include
MAY_INCLUDE = {
    "core": {"core"},
    "build": {"core", "build"},
    "render": {"core", "render"},
    "cpu": {"core", "build", "cpu", "interrupt.h"},
    "backend": {"core", "cpu", "backend"},
    "interrupt.h": set(),
    "api.h": {"core", "interrupt.h"},
    "state": {"core", "build", "render", "cpu", "backend", "state", "api.h"},
    "core_impl.h": {"backend", "state", "api.h"},
}

_QUOTED = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def _role(header: str) -> str:
    """The role of a header named by its path under engine/include ("bvh/core/vec.h" -> "core")."""
    parts = header.split("/")
    return parts[1]


def _headers():
    return sorted(p.relative_to(INCLUDE).as_posix() for p in BVH.rglob("*.h"))


def include_violations(header: str, text: str) -> list[str]:
    """The quoted includes of `header` (its path under engine/include) that break the folder rule."""
    own = _role(header)
    bad = []
    for target in _QUOTED.findall(text):
        if not target.startswith("bvh/"):
            bad.append(f'{header} includes "{target}": not a full "bvh/..." path')
        elif not (INCLUDE / target).is_file():
            bad.append(f'{header} includes "{target}": no such header')
        elif _role(target) not in MAY_INCLUDE[own] and _role(target) != own:
            bad.append(f'{header} ({own}) includes "{target}" ({_role(target)})')
    return bad


_NOT_CUDA = {"#if!defined(__CUDACC__)", "#ifndef__CUDACC__"}
_CUDA = {"#ifdefined(__CUDACC__)", "#ifdef__CUDACC__"}


def unguarded_cpu_includes(text: str) -> list[int]:
    """Lines (1-based) that include a cpu/ header outside an `#if !defined(__CUDACC__)` block (or the `#else`
    of an `#if defined(__CUDACC__)`): nvcc would compile it there."""
    branches = []  # per open #if: is nvcc kept out of the branch we are in?
    bad = []
    for number, line in enumerate(text.splitlines(), 1):
        directive = line.strip().replace(" ", "")
        if directive.startswith("#if"):
            branches.append([directive in _NOT_CUDA, directive in _CUDA])  # [this branch hidden, #else hidden]
        elif directive.startswith(("#else", "#elif")) and branches:
            branches[-1] = [branches[-1][1] and directive == "#else", False]
        elif directive.startswith("#endif") and branches:
            branches.pop()
        elif directive.startswith('#include"bvh/cpu/') and not any(hidden for hidden, _ in branches):
            bad.append(number)
    return bad


def test_every_header_sits_in_a_role_folder():
    roles = {_role(h) for h in _headers()}
    assert roles <= set(MAY_INCLUDE), sorted(roles - set(MAY_INCLUDE))
    assert not [h for h in _headers() if h.count("/") > 2], "one folder level under bvh/"


@pytest.mark.parametrize("header", _headers())
def test_header_includes_only_what_its_folder_may_use(header):
    assert include_violations(header, (INCLUDE / header).read_text()) == []


def test_a_planted_upward_include_is_found():
    planted = '#include "bvh/core/vec.h"\n#include "bvh/render/marcher.h"\n#include "records.h"\n'
    found = include_violations("bvh/core/records.h", planted)
    assert len(found) == 2 and "(render)" in found[0] and "full" in found[1]


def test_cpu_headers_are_hidden_from_nvcc():
    sources = [*BVH.rglob("*.h"), *(ROOT / "engine" / "src").glob("*.cu"), *(ROOT / "engine" / "bindings").glob("*")]
    bad = [f"{p.relative_to(ROOT)}:{n}" for p in sources if p.is_file() for n in unguarded_cpu_includes(p.read_text())]
    assert bad == []
    assert unguarded_cpu_includes('#include "bvh/cpu/build_cpu.h"\n') == [1]
    guarded = '#if defined(__CUDACC__)\n#include <cub/cub.cuh>\n#else\n#include "bvh/cpu/build_cpu.h"\n#endif\n'
    assert unguarded_cpu_includes(guarded) == []
