"""Dataset-cache integrity and failure handling (issue 16, class 5): a damaged entry is detected and
regenerated, a full disk is a clear error with no temporary left (never SIGBUS), and an unusable
cache directory is one line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from datasets_gen import aneurism, cache
from tests.helpers import REPO_ROOT as ROOT

SIZE = 40


def test_flipped_byte_is_detected_and_regenerated(tmp_path, monkeypatch):
    first = cache.get_or_generate("aneurism", SIZE, "uint8", seed=5, directory=tmp_path)
    clean = np.array(first.array)
    path = Path(first.meta["cache_path"])
    record = cache.read_record(path.with_suffix(".json"))
    assert record["sha256"] == cache.file_sha256(path)
    data = bytearray(path.read_bytes())
    data[-100] ^= 0x10
    path.write_bytes(bytes(data))
    monkeypatch.setattr(cache, "_VERIFIED", {})  # a new process
    again = cache.get_or_generate("aneurism", SIZE, "uint8", seed=5, directory=tmp_path)
    np.testing.assert_array_equal(again.array, clean)
    np.testing.assert_array_equal(clean, aneurism.generate(SIZE, seed=5).array)


def test_record_without_checksum_gains_one(tmp_path, monkeypatch):
    first = cache.get_or_generate("aneurism", SIZE, "uint8", seed=6, directory=tmp_path)
    record_path = Path(first.meta["cache_path"]).with_suffix(".json")
    record = cache.read_record(record_path)
    del record["sha256"]
    cache.write_json_atomic(record_path, record)
    monkeypatch.setattr(cache, "_VERIFIED", {})
    cache.get_or_generate("aneurism", SIZE, "uint8", seed=6, directory=tmp_path)
    assert "sha256" in cache.read_record(record_path)


def test_low_free_space_is_refused_before_writing(tmp_path, monkeypatch):
    real = shutil.disk_usage
    monkeypatch.setattr(cache.shutil, "disk_usage", lambda p: real(p)._replace(free=1000))
    with pytest.raises(cache.CacheError, match="MiB free"):
        cache.get_or_generate("aneurism", SIZE, "uint8", seed=7, directory=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_full_disk_during_generation_is_an_error_not_sigbus(tmp_path):
    """RLIMIT_FSIZE makes the kernel refuse blocks past 64 KiB, as a full disk would (subprocess)."""
    code = textwrap.dedent(f"""
        import resource, signal, sys
        from datasets_gen import cache
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))
        try:
            cache.get_or_generate("aneurism", 64, "uint8", seed=1, directory={str(tmp_path)!r})
        except cache.CacheError as err:
            print("refused:", err)
            sys.exit(3)
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, (out.returncode, out.stderr)
    assert "partial file was removed" in out.stdout
    assert [p.name for p in tmp_path.iterdir()] == []


def test_cache_env_naming_a_file_is_one_line(tmp_path):
    target = tmp_path / "a-file"
    target.write_text("x")
    with pytest.raises(cache.CacheError, match="not a directory|cannot be created"):
        cache.cache_dir(target)
    env = {**os.environ, "BVHBENCH_CACHE": str(target)}
    out = subprocess.run(
        [sys.executable, "-m", "harness.cli", "generate", "aneurism", "--size", "32"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert out.stderr.count("bvhbench generate:") == 1 and f"cache directory {target}" in out.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_cache_directory_is_a_clear_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(cache.CacheError, match="not writable"):
            cache.get_or_generate("aneurism", SIZE, "uint8", seed=8, directory=ro)
    finally:
        ro.chmod(0o700)


def test_unwritable_directory_check(tmp_path, monkeypatch):
    """The writability probe itself (also under root, where chmod does not bite)."""

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cache.tempfile, "TemporaryFile", refuse)
    with pytest.raises(cache.CacheError, match="not writable"):
        cache.get_or_generate("aneurism", SIZE, "uint8", seed=9, directory=tmp_path)
