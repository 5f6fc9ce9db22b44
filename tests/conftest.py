"""Fixtures and options shared by every test package: backends (cpu always, cuda under the `gpu` marker)
and the slow-test switch. Helpers that tests import are in tests/helpers; fixtures of one package in its
own conftest.py (tests/harness/conftest.py: the dataset cache)."""

from __future__ import annotations

import pytest

import engine


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow") or "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow: use --runslow or -m slow")
    for item in items:
        if item.get_closest_marker("slow") is not None:
            item.add_marker(skip)


def _cuda_ready() -> bool:
    return "cuda" in engine.available_backends()


BACKENDS = ["cpu", pytest.param("cuda", marks=pytest.mark.gpu)]


@pytest.fixture(params=BACKENDS)
def backend(request):
    """Each engine backend; cuda is skipped where no GPU or no cuda build exists."""
    if request.param == "cuda" and not _cuda_ready():
        pytest.skip("no CUDA backend/GPU here")
    return request.param
