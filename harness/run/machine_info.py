"""Where a result came from: the machine (CPU, threads, GPU, driver) and the source commit (id, dirty flag)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import socket
import subprocess
from functools import lru_cache
from pathlib import Path

import engine
from harness.run.result_row import MACHINE_ID, MACHINE_IDENTITY

REPO_ROOT = Path(__file__).resolve().parents[2]
NOT_AVAILABLE = "none"


def _cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo, else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _nvidia_smi() -> tuple[str, str]:
    """(GPU names joined by '; ', driver version) from nvidia-smi, or ('none', 'none')."""
    exe = shutil.which("nvidia-smi")
    if not exe:
        return NOT_AVAILABLE, NOT_AVAILABLE
    try:
        out = subprocess.run(
            [exe, "--query-gpu=name,driver_version", "--format=csv,noheader"],
            capture_output=True,
            text=True,
            timeout=20,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return NOT_AVAILABLE, NOT_AVAILABLE
    rows = [line.split(",") for line in out.strip().splitlines() if line.strip()]
    if not rows:
        return NOT_AVAILABLE, NOT_AVAILABLE
    names = "; ".join(r[0].strip() for r in rows)
    drivers = "; ".join(sorted({r[1].strip() for r in rows if len(r) > 1}))
    return names, drivers or NOT_AVAILABLE


@lru_cache(maxsize=1)
def machine_info() -> dict:
    """Machine fields of every result row (MACHINE_FIELDS), plus machine_id, a digest of MACHINE_IDENTITY."""
    backends = engine.available_backends()
    cpu_threads = engine.device_info("cpu")["threads"] if "cpu" in backends else None
    gpu_name, driver = _nvidia_smi()
    if "cuda" in backends and gpu_name == NOT_AVAILABLE:
        gpu_name = engine.device_info("cuda")["device"]
    try:
        logical = len(os.sched_getaffinity(0))
    except AttributeError:
        logical = os.cpu_count() or 0
    info = {
        "hostname": socket.gethostname(),
        "cpu": _cpu_model(),
        "cpu_count": logical,
        "engine_threads": cpu_threads,
        "gpu": gpu_name,
        "gpu_driver": driver,
        "backends": ",".join(backends),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
    }
    identity = {k: info[k] for k in MACHINE_IDENTITY}
    info[MACHINE_ID] = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:12]
    return info


COMMIT_ENV = "BVHBENCH_COMMIT"  # names the commit of a checkout copied without .git (the GPU machine's)


def commit_info(repo: Path = REPO_ROOT) -> dict:
    """{'commit': HEAD id, else $BVHBENCH_COMMIT where git cannot tell (a copy without .git), else
    'unknown'; 'dirty': whether tracked or untracked, non-ignored files differ (True when unknown)}."""

    def git(*args):
        """Output of a git command in the repository."""
        return subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=30, check=True
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": os.environ.get(COMMIT_ENV) or "unknown", "dirty": True}
    return {"commit": commit, "dirty": dirty}
