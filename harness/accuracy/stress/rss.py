"""Peak and current resident set size, and a large render measured in a fresh interpreter (its peak memory is
its own): the measurement behind the memory stress cases."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[3]

_MEMORY_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import engine
    from engine.scenes import blob_volume, ramp_tf
    from harness.accuracy.stress.rss import peak_rss_bytes, current_rss_bytes
    size = int(sys.argv[1])
    arr = blob_volume((32, 32, 32), seed=16, count=5, radius=4.0)
    tf = ramp_tf(30)
    vol = engine.Volume(arr)
    tree, _ = engine.build_lbvh(vol, tf, cache=False)
    cam = engine.OrthoCamera.fit(vol, size, size, (20, 30, 0))
    warm = engine.render(vol, tf, engine.OrthoCamera.fit(vol, 8, 8, (20, 30, 0)))
    before_peak, before_rss = peak_rss_bytes(), current_rss_bytes()
    naive, ni = engine.render(vol, tf, cam, ert=None)
    after_naive = peak_rss_bytes()
    rows = np.arange(0, size, max(1, size // 64))
    pick = (rows[:, None] * size + rows[None, :]).ravel()
    naive_pick = naive.reshape(-1, 4)[pick].copy()
    naive_hit = float(naive[..., 3].max())
    del naive
    bvh, bi = engine.render(vol, tf, cam, tree, ert=None)
    equal = bool(np.array_equal(bvh.reshape(-1, 4)[pick], naive_pick))
    after = peak_rss_bytes()
    np.save(sys.argv[2], naive_pick)
    print(json.dumps({"size": size, "before_peak": before_peak, "before_rss": before_rss, "after_naive": after_naive,
                      "after": after, "naive_ms": ni.ms, "bvh_ms": bi.ms, "equal_on_subset": equal,
                      "max_alpha": naive_hit, "pick": pick.tolist()}))
""")


def peak_rss_bytes() -> int:
    """Peak resident set size of this process (VmHWM of /proc/self/status), in bytes."""
    return _proc_status("VmHWM")


def current_rss_bytes() -> int:
    """Current resident set size of this process (VmRSS), in bytes."""
    return _proc_status("VmRSS")


def _proc_status(key):
    """A size field of /proc/self/status (kB there), in bytes."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"{key} not in /proc/self/status")


def render_in_subprocess(size: int) -> tuple[dict, np.ndarray]:
    """Renders a size x size image of the memory scene naive and with the LBVH in a fresh interpreter; returns
    its measurements (peak RSS before and after, times, equality on a pixel subset, the subset `pick`) and the
    naive image on that subset. Raises RuntimeError with the end of its stderr if it fails."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory() as tmp:
        out_path = os.path.join(tmp, "pick.npy")
        proc = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT, str(size), out_path],
            capture_output=True,
            text=True,
            env=env,
            timeout=1800,
        )
        if proc.returncode != 0:
            raise RuntimeError(proc.stderr.strip()[-400:])
        return json.loads(proc.stdout.strip().splitlines()[-1]), np.load(out_path)
