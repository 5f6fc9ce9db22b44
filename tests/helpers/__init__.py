"""Helpers the test files import (plain functions and data, not fixtures; fixtures live in the conftest.py
files): `images` (bit-for-bit image equality with PNGs on a mismatch), `scenes` (the engine tests' named
volumes, cameras and brute-force references), `rows` (synthetic results-store rows)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
