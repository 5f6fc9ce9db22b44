"""Volume cache: hits, keys, atomic writes that survive interruption, stale temporaries, and the CLI."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from datasets_gen import aneurism, cache
from datasets_gen.generators import GENERATORS, Generator
from harness import datasets_cli as cli
from tests.helpers import REPO_ROOT

SIZE = 48


def entries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_cache_dir_from_env(tmp_path, monkeypatch):
    monkeypatch.setenv("BVHBENCH_CACHE", str(tmp_path / "c"))
    assert cache.cache_dir() == tmp_path / "c" and (tmp_path / "c").is_dir()


def test_generate_then_hit(tmp_path, monkeypatch):
    first = cache.get_or_generate("aneurism", SIZE, "uint8", seed=3, directory=tmp_path)
    np.testing.assert_array_equal(first.array, aneurism.generate(SIZE, seed=3).array)
    assert first.spacing == (1.0, 1.0, 1.0) and first.meta["bifurcations"] >= 20
    names = entries(tmp_path)
    assert len(names) == 2 and all(not n.startswith(".") for n in names)

    def refuse(*args):
        raise AssertionError("a cached volume was generated again")

    original = GENERATORS["aneurism"]
    monkeypatch.setitem(
        GENERATORS,
        "aneurism",
        Generator(
            original.name, original.version, original.dtypes, original.default_size, refuse, original.description
        ),
    )
    second = cache.get_or_generate("aneurism", SIZE, "uint8", seed=3, directory=tmp_path)
    assert second.array.tobytes() == first.array.tobytes()


def test_key_covers_parameters_and_version(monkeypatch):
    base, _ = cache.cache_key("aneurism", 48, "uint8", 0)
    assert base == cache.cache_key("aneurism", 48, "uint8", 0)[0]
    assert (
        len(
            {
                base,
                cache.cache_key("aneurism", 64, "uint8", 0)[0],
                cache.cache_key("aneurism", 48, "float32", 0)[0],
                cache.cache_key("aneurism", 48, "uint8", 1)[0],
                cache.cache_key("nbody", 48, "uint8", 0)[0],
            }
        )
        == 5
    )
    original = GENERATORS["aneurism"]
    monkeypatch.setitem(
        GENERATORS,
        "aneurism",
        Generator(
            original.name,
            original.version + 1,
            original.dtypes,
            original.default_size,
            original.run,
            original.description,
        ),
    )
    assert cache.cache_key("aneurism", 48, "uint8", 0)[0] != base


def test_big_volumes_are_memory_mapped(tmp_path, monkeypatch):
    monkeypatch.setattr(cache, "MMAP_THRESHOLD_BYTES", 1000)
    volume = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    assert isinstance(volume.array, np.memmap) and not volume.array.flags.writeable


def test_failure_mid_write_leaves_nothing_trusted(tmp_path):
    def explode(fraction):
        if fraction > 0.5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, progress=explode, directory=tmp_path)
    assert entries(tmp_path) == []
    volume = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    np.testing.assert_array_equal(volume.array, aneurism.generate(SIZE, seed=0).array)


def test_killed_process_mid_write_is_regenerated(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal
        from datasets_gen import cache
        def die(fraction):
            if fraction > 0.5:
                os.kill(os.getpid(), signal.SIGKILL)
        cache.get_or_generate("aneurism", {SIZE}, "uint8", 0, progress=die, directory={str(tmp_path)!r})
    """)
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO_ROOT)
    assert done.returncode == -signal.SIGKILL
    leftovers = entries(tmp_path)
    assert len(leftovers) == 1 and leftovers[0].startswith(".") and ".tmp-" in leftovers[0]
    assert cache.list_entries(tmp_path) == []
    volume = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    np.testing.assert_array_equal(volume.array, aneurism.generate(SIZE, seed=0).array)
    assert not any(name.startswith(".") for name in entries(tmp_path))


def test_half_written_entry_is_not_trusted(tmp_path):
    volume = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    data_path = Path(volume.meta["cache_path"])
    record_path = data_path.with_suffix(".json")
    good = data_path.read_bytes()
    del volume

    data_path.write_bytes(good[: len(good) // 2])
    assert cache.read_record(record_path) is None
    again = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    assert data_path.read_bytes() == good
    del again

    record_path.unlink()
    assert cache.list_entries(tmp_path) == []
    assert cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path).array.tobytes() == good[128:]

    record_path.write_text(record_path.read_text()[:40])
    assert cache.read_record(record_path) is None
    cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    assert json.loads(record_path.read_text())["complete"] is True


def test_live_temporaries_are_kept_and_dead_ones_removed(tmp_path):
    mine = tmp_path / f".x.npy.tmp-{os.getpid()}-abcd"
    mine.write_bytes(b"partial")
    dead = tmp_path / ".y.npy.tmp-999999999-abcd"
    dead.write_bytes(b"partial")
    removed = cache.clean_stale_temps(tmp_path)
    assert removed == [dead] and mine.exists()
    old = os.path.getmtime(mine) - 2 * cache.STALE_TEMP_SECONDS
    os.utime(mine, (old, old))
    assert cache.clean_stale_temps(tmp_path) == [mine]


def test_record_stat(tmp_path):
    volume = cache.get_or_generate("aneurism", SIZE, "uint8", seed=0, directory=tmp_path)
    cache.record_stat(volume, "answer", 42)
    assert cache.list_entries(tmp_path)[0]["stats"]["answer"] == 42


def test_unknown_generator_and_dtype(tmp_path):
    with pytest.raises(ValueError, match="unknown dataset generator"):
        cache.get_or_generate("teapot", 32, directory=tmp_path)
    with pytest.raises(ValueError, match="makes uint8, float32"):
        cache.get_or_generate("aneurism", 32, "uint16", directory=tmp_path)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="bvhbench")
    cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_generate_preview_and_list(tmp_path, capsys):
    assert (
        run_cli(["generate", "aneurism", "--size", str(SIZE), "--seed", "2", "--preview", "--cache-dir", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert "non-empty 8^3 bricks under the 'sparse' preset" in out
    pngs = list(tmp_path.glob("*.mip.png"))
    assert len(pngs) == 1
    assert Image.open(pngs[0]).size == (SIZE, SIZE)
    assert run_cli(["datasets", "--cache-dir", str(tmp_path)]) == 0
    listing = capsys.readouterr().out
    assert "aneurism" in listing and f"{SIZE}x{SIZE}x{SIZE}" in listing and "uint8" in listing and "%" in listing


def test_cli_lists_empty_cache(tmp_path, capsys):
    assert run_cli(["datasets", "--cache-dir", str(tmp_path)]) == 0
    assert "no cached volumes" in capsys.readouterr().out
