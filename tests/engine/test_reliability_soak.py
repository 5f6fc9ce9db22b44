"""Soak (issue 16): 200 build + render cycles in one process keep the resident set flat within 5 %.
Slow: run with --runslow. Runs in a fresh interpreter so that pytest's own allocations do not count."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from tests.helpers import REPO_ROOT as ROOT


SOAK = """
import gc, os, engine, numpy as np
from engine.scenes import blobs, threshold_tf

def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

arrays = [blobs((48, 40, 44), count=8, seed=s) for s in range(3)]
tfs = [threshold_tf(40 + 20 * i) for i in range(4)]

def cycle(i):
    vol = engine.Volume(arrays[i % 3], brick_size=(4, 8)[i % 2])
    tf = tfs[i % 4]
    tree, _ = engine.build_lbvh(vol, tf, mode=("range", "vote", "paper")[i % 3], cache=bool(i % 2))
    cam = engine.OrthoCamera.fit(vol, 48, 40, (i % 360, 2 * i % 360, 0))
    img, _ = engine.render(vol, tf, cam, accel=tree)
    engine.BrickSequence(np.zeros(48 * 40 + 1, np.int64), np.zeros(0, np.int32), tree.bricks)
    return float(img[..., 3].sum())

for i in range(20):  # warm-up: allocator pools, OpenMP threads, imports
    cycle(i)
gc.collect()
before = rss_bytes()
for i in range(200):
    cycle(i)
gc.collect()
after = rss_bytes()
print(f"rss before {before} after {after} ratio {after / before:.4f}")
"""


@pytest.mark.slow
def test_200_build_render_cycles_keep_rss_flat():
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SOAK)], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert out.returncode == 0, out.stderr
    ratio = float(out.stdout.split("ratio")[1])
    print(out.stdout.strip())
    assert ratio <= 1.05, out.stdout
