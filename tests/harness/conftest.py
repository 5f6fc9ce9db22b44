"""Fixtures of the harness tests."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="module")
def dataset_cache(tmp_path_factory):
    """A dataset cache (BVHBENCH_CACHE) shared by a module's runs, set before any cluster worker starts
    (generation is deterministic from the seed)."""
    path = tmp_path_factory.getbasetemp() / "bvhbench-datasets"
    path.mkdir(exist_ok=True)
    old = os.environ.get("BVHBENCH_CACHE")
    os.environ["BVHBENCH_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("BVHBENCH_CACHE", None)
    else:
        os.environ["BVHBENCH_CACHE"] = old
