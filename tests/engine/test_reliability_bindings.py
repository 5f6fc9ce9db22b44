"""No crash through the extension (issue 29, class 1): every binding that takes arrays validates
indices, offsets, counts and lengths against what they index before any kernel runs, or keeps a
validated copy. Each binding is fuzzed in a child interpreter (fixed seeds), so that a SIGSEGV or a
hang fails the test instead of killing pytest; the issue's three crash cases are tested by name."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine import _backend
from tests.helpers.binding_fuzz import BINDINGS
from tests.helpers.processes import run_python

CASES = 200


@pytest.mark.parametrize("binding", sorted(BINDINGS))
def test_fuzzed_binding_raises_cleanly_or_succeeds(binding):
    """Every fuzz case either succeeds or raises ValueError/TypeError; both kinds of outcome occur."""
    out = run_python(
        f"import sys; from tests.helpers.binding_fuzz import main; sys.exit(main({[binding, '29', str(CASES)]!r}))"
    )
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    counts = dict(line.split() for line in out.stdout.splitlines())
    assert counts.pop("fuzzed") == str(CASES)
    assert "accepted" in counts and "ValueError" in counts, counts


def test_sequence_offsets_past_the_brick_array_are_refused(scene):
    volume, tf, cam = scene
    n = cam.width * cam.height
    offsets = np.zeros(n + 1, np.int64)
    offsets[-1] = 10**6
    with pytest.raises(ValueError, match="sequence offsets"):
        core = _backend.core("cpu")
        core.render(
            volume._core,
            tf.table,
            *tf.domain,
            camera=core.Camera(**cam.params()),
            path=core.RenderPath.sequence,
            step=0.5,
            ert=0.99,
            seq_offsets=offsets,
            seq_bricks=np.zeros(0, np.int32),
        )


def test_imported_tree_with_a_child_out_of_range_is_refused(scene):
    volume, tf, _ = scene
    tree, _ = engine.build_lbvh(volume, tf, cache=False, leaves="brick")
    a = {k: np.array(v) for k, v in tree.arrays.items()}
    a["right"][0] = len(a["right"]) + 5
    with pytest.raises(ValueError, match="child links"):
        _backend.core("cpu").TreeCore.from_host(a["lo"], a["hi"], a["left"], a["right"], a["prims"], tree.bricks.ids)


def test_rewritten_brick_sequence_cannot_reach_the_engine(scene):
    """Offsets made writable again and rewritten are caught by the binding's own validation."""
    volume, tf, cam = scene
    bricks = volume.classify(tf)
    seq = engine.BrickSequence(np.zeros(cam.width * cam.height + 1, np.int64), np.zeros(0, np.int32), bricks)
    seq.offsets.setflags(write=True)
    seq.offsets[5:] = 2**40
    with pytest.raises(ValueError, match="sequence offsets"):
        engine.render(volume, tf, cam, seq)


def test_volume_core_refuses_a_dtype_that_is_not_its_voxel_type():
    with pytest.raises(ValueError, match="dtype"):
        _backend.core("cpu").VolumeCore(np.zeros((4, 4, 4), np.uint8), 2, 4, [0, 0, 0], [1, 1, 1])
