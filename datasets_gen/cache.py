"""Content-hash keyed cache of generated volumes, with atomic writes.

An entry is `<name>-<size>-<dtype>-seed<seed>[-gpu]-<key>.npy` plus a `.json` record in the
cache directory (BVHBENCH_CACHE, default ~/.cache/bvhbench/datasets); key is a hash of
(generator name, generator version, parameters). The parameters name the device only for a
GPU-generated volume (marked `-gpu`), so CPU keys are unchanged and a GPU volume, which
differs from the CPU one by float rounding, is never served for a CPU request or the other
way round. The volume is generated straight into a memory-mapped temporary `.npy` in the
same directory (`.<entry>.npy.tmp-<pid>-<token>`), flushed, fsync'ed and renamed into place
with os.replace; the record is written the same way afterwards and names the key, shape,
dtype and byte size. Only an entry whose record exists, matches the key and agrees with the
.npy header and file size is trusted, so an interrupted or failed generation is regenerated,
never read. Temporaries whose process is gone (or that are older than a day) are deleted on
every access.

Integrity: the record holds the SHA-256 of the .npy file; the first load of an entry in a
process verifies it (a mismatch deletes the entry, which is then regenerated), and a record
from before checksums gains one on that first load. Before generating, the free space is
checked and the temporary's blocks are reserved with posix_fallocate, so a full disk is an
OSError (CacheError), never a SIGBUS in the memory-mapped write; the temporary is removed. A
cache directory that cannot be created or written (read-only, or BVHBENCH_CACHE naming a
file) is a CacheError with one line naming it.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from datasets_gen.deposit_gpu import require_gpu
from datasets_gen.generators import get_generator, resolve_device
from datasets_gen.loaders.npy import read_header
from datasets_gen.volume import VolumeData

ENV_VAR = "BVHBENCH_CACHE"
MMAP_THRESHOLD_BYTES = 64 * 2**20
STALE_TEMP_SECONDS = 24 * 3600
TEMP_MARKER = ".tmp-"
FREE_SPACE_MARGIN_BYTES = 64 * 2**20
HASH_CHUNK_BYTES = 16 * 2**20
_VERIFIED: dict[str, tuple[int, int]] = {}  # data path -> (size, mtime_ns) verified in this process


class CacheError(RuntimeError):
    """The cache directory is unusable (not a directory, not writable, or the disk is full)."""


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """The cache directory: override, else $BVHBENCH_CACHE, else ~/.cache/bvhbench/datasets (created)."""
    path = Path(override or os.environ.get(ENV_VAR) or Path.home() / ".cache" / "bvhbench" / "datasets")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CacheError(
            f"dataset cache directory {path} cannot be created ({err.strerror or err}); "
            f"set {ENV_VAR} to a writable directory"
        ) from None
    if not path.is_dir():
        raise CacheError(f"dataset cache directory {path} is not a directory; set {ENV_VAR} to a directory")
    return path


def _require_writable(directory: Path, need_bytes: int) -> None:
    """CacheError unless a file can be created in directory and need_bytes (plus a margin) are free."""
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as err:
        raise CacheError(
            f"dataset cache directory {directory} is not writable ({err.strerror or err}); "
            f"set {ENV_VAR} to a writable directory"
        ) from None
    free = shutil.disk_usage(directory).free
    if free < need_bytes + FREE_SPACE_MARGIN_BYTES:
        raise CacheError(
            f"dataset cache directory {directory} has {free / 2**20:.0f} MiB free, generating needs "
            f"{(need_bytes + FREE_SPACE_MARGIN_BYTES) / 2**20:.0f} MiB"
        )


def file_sha256(path: Path) -> str:
    """SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(HASH_CHUNK_BYTES):
            digest.update(chunk)
    return digest.hexdigest()


def _verified(record_path: Path, record: dict[str, Any]) -> bool:
    """Whether the entry's .npy matches its recorded checksum (checked once per process and file state).

    A record without a checksum (written before checksums) gains one, if the directory is writable.
    """
    data_path = record_path.with_suffix(".npy")
    stat = data_path.stat()
    state = (stat.st_size, stat.st_mtime_ns)
    if _VERIFIED.get(str(data_path)) == state:
        return True
    digest = file_sha256(data_path)
    if "sha256" not in record:
        record["sha256"] = digest
        try:
            write_json_atomic(record_path, record)
        except OSError:
            pass
    elif record["sha256"] != digest:
        return False
    _VERIFIED[str(data_path)] = state
    return True


def cache_key(name: str, size: int, dtype: str, seed: int, device: str = "cpu") -> tuple[str, dict[str, Any]]:
    """(hex key, parameter record) for a generator run on device 'cpu' or 'gpu'; the key changes with the version."""
    generator = get_generator(name)
    if device not in ("cpu", "gpu"):
        raise ValueError(f"cache keys are for device 'cpu' or 'gpu', got {device!r}")
    params = {
        "generator": name,
        "version": generator.version,
        "size": int(size),
        "dtype": np.dtype(dtype).name,
        "seed": int(seed),
    }
    if device == "gpu":
        params["device"] = "gpu"
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    return digest, params


def entry_stem(params: dict[str, Any], key: str) -> str:
    """File name stem of a cache entry."""
    device = "-gpu" if params.get("device") == "gpu" else ""
    return f"{params['generator']}-{params['size']}-{params['dtype']}-seed{params['seed']}{device}-{key}"


def _fsync_dir(directory: Path) -> None:
    """fsync a directory so a rename in it is durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _temp_path(final: Path) -> Path:
    """A fresh temporary name next to final, tagged with this process id."""
    return final.with_name(f".{final.name}{TEMP_MARKER}{os.getpid()}-{secrets.token_hex(4)}")


def write_json_atomic(path: Path, record: dict[str, Any]) -> None:
    """Write a JSON file via temp + fsync + os.replace."""
    temp = _temp_path(path)
    try:
        with open(temp, "w") as f:
            json.dump(record, f, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, path)
    finally:
        if temp.exists():
            temp.unlink()
    _fsync_dir(path.parent)


def _process_alive(pid: int) -> bool:
    """Whether a process with this id exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_temps(directory: Path) -> list[Path]:
    """Delete temporaries left by dead processes or older than a day; return what was removed."""
    removed = []
    now = time.time()
    for temp in directory.glob(f".*{TEMP_MARKER}*"):
        try:
            pid = int(temp.name.rsplit(TEMP_MARKER, 1)[1].split("-", 1)[0])
        except ValueError:
            pid = -1
        try:
            old = now - temp.stat().st_mtime > STALE_TEMP_SECONDS
        except FileNotFoundError:
            continue
        if pid == os.getpid() and not old:
            continue
        if old or pid <= 0 or not _process_alive(pid):
            try:
                temp.unlink()
                removed.append(temp)
            except FileNotFoundError:
                pass
    return removed


def _npy_layout(path: Path) -> tuple[tuple[int, ...], np.dtype, int] | None:
    """(shape, dtype, data offset) from a .npy header, or None if it cannot be read."""
    try:
        with open(path, "rb") as f:
            shape, fortran, dtype = read_header(f)
            return (tuple(shape), dtype, f.tell()) if not fortran else None
    except (OSError, ValueError):
        return None


def read_record(record_path: Path) -> dict[str, Any] | None:
    """The trusted record of an entry, or None if the entry is missing, partial or inconsistent."""
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        return None
    data_path = record_path.with_suffix(".npy")
    layout = _npy_layout(data_path)
    if layout is None or not isinstance(record, dict) or record.get("complete") is not True:
        return None
    shape, dtype, offset = layout
    if list(shape) != record.get("shape") or dtype.name != record.get("dtype"):
        return None
    if data_path.stat().st_size != offset + int(np.prod(shape)) * dtype.itemsize:
        return None
    if record_path.stem.rsplit("-", 1)[-1] != record.get("key"):
        return None
    return record


def _open_entry(record_path: Path, record: dict[str, Any]) -> VolumeData:
    """VolumeData of a trusted entry: memory-mapped read-only when large."""
    data_path = record_path.with_suffix(".npy")
    big = record["bytes"] > MMAP_THRESHOLD_BYTES
    array = np.load(data_path, mmap_mode="r" if big else None, allow_pickle=False)
    meta = dict(record.get("meta", {}))
    meta.update({"cache_path": str(data_path), "cache_key": record["key"]})
    return VolumeData(array, tuple(record["spacing"]), tuple(record["origin"]), record["name"], meta)


def _locate(name: str, size: int | None, dtype: str, seed: int, directory, device: str):
    """(generator, size, dtype name, resolved device, key, params, record path) of a cache request (dir created)."""
    generator = get_generator(name)
    size = generator.default_size if size is None else size
    if isinstance(size, bool) or int(size) != size or size < 1:
        raise ValueError(f"volume size must be a positive integer (edge in voxels), got {size!r}")
    size = int(size)
    dtype = np.dtype(dtype).name
    if dtype not in generator.dtypes:
        raise ValueError(f"generator {name!r} makes {', '.join(generator.dtypes)}, not {dtype!r}")
    device = resolve_device(generator, device, size)
    directory = cache_dir(directory)
    clean_stale_temps(directory)
    key, params = cache_key(name, size, dtype, seed, device)
    return generator, size, dtype, device, key, params, directory / f"{entry_stem(params, key)}.json"


def lookup(
    name: str,
    size: int | None = None,
    dtype: str = "uint8",
    seed: int = 0,
    directory: str | os.PathLike | None = None,
    device: str = "cpu",
) -> VolumeData | None:
    """The cached volume for (generator, size, dtype, seed, device), or None when it is not cached (never generates)."""
    *_, record_path = _locate(name, size, dtype, seed, directory, device)
    record = read_record(record_path)
    return None if record is None else _open_entry(record_path, record)


def get_or_generate(
    name: str,
    size: int | None = None,
    dtype: str = "uint8",
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    directory: str | os.PathLike | None = None,
    device: str = "cpu",
) -> VolumeData:
    """The cached volume for (generator, size, dtype, seed, device), generating and caching it atomically if needed.

    device: "cpu", "gpu" or "auto" (the GPU where the generator has a GPU path, one is
    usable and the size is large enough); GPU and CPU volumes are separate entries.
    """
    generator, size, dtype, device, key, params, record_path = _locate(name, size, dtype, seed, directory, device)
    directory, data_path = record_path.parent, record_path.with_suffix(".npy")
    record = read_record(record_path)
    if record is not None and not _verified(record_path, record):
        for stale in (record_path, data_path):  # corrupt: regenerate below
            stale.unlink(missing_ok=True)
        record = None
    if record is not None:
        if progress is not None:
            progress(1.0)
        return _open_entry(record_path, record)
    if device == "gpu":
        require_gpu()
    nbytes = size**3 * np.dtype(dtype).itemsize
    _require_writable(directory, nbytes)
    temp = _temp_path(data_path)
    started = time.perf_counter()
    try:
        out = np.lib.format.open_memmap(temp, mode="w+", dtype=dtype, shape=(size, size, size))
        with open(temp, "rb+") as f:  # reserve the blocks: a full disk fails here, not as SIGBUS in the map
            os.posix_fallocate(f.fileno(), 0, os.fstat(f.fileno()).st_size)
        if device == "cpu":
            volume = generator.run(size, dtype, seed, out, progress)
        else:
            volume = generator.run(size, dtype, seed, out, progress, device=device)
        out.flush()
        del out
        with open(temp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(temp, data_path)
    except OSError as err:
        raise CacheError(f"writing {data_path} failed ({err.strerror or err}); the partial file was removed") from None
    finally:
        out = None  # noqa: F841 (drops the memory map before the unlink)
        if temp.exists():
            temp.unlink()
    _fsync_dir(directory)
    record = {
        "complete": True,
        "key": key,
        "params": params,
        "name": volume.name,
        "shape": [size, size, size],
        "dtype": dtype,
        "bytes": size**3 * np.dtype(dtype).itemsize,
        "spacing": list(volume.spacing),
        "origin": list(volume.origin),
        "meta": volume.meta,
        "generated_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "generation_seconds": time.perf_counter() - started,
        "stats": {},
        "sha256": file_sha256(data_path),
    }
    _VERIFIED[str(data_path)] = (data_path.stat().st_size, data_path.stat().st_mtime_ns)
    write_json_atomic(record_path, record)
    return _open_entry(record_path, record)


def list_entries(directory: str | os.PathLike | None = None) -> list[dict[str, Any]]:
    """Records of every trusted cache entry (each with 'path' to its .npy and 'record_path')."""
    directory = cache_dir(directory)
    entries = []
    for record_path in sorted(directory.glob("*.json")):
        record = read_record(record_path)
        if record is not None:
            record["path"] = str(record_path.with_suffix(".npy"))
            record["record_path"] = str(record_path)
            entries.append(record)
    return entries


def record_stat(volume_or_path: VolumeData | str | os.PathLike, stat: str, value: Any) -> None:
    """Store a derived statistic (e.g. the sparse preset's non-empty brick fraction) in an entry's record."""
    if isinstance(volume_or_path, VolumeData):
        volume_or_path = volume_or_path.meta["cache_path"]
    record_path = Path(volume_or_path).with_suffix(".json")
    record = read_record(record_path)
    if record is None:
        raise ValueError(f"{record_path}: not a trusted cache entry")
    record.setdefault("stats", {})[stat] = value
    write_json_atomic(record_path, record)
