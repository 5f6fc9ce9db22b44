"""What each transfer-function preset is, in a sentence a reader of a table needs (datasets_gen.presets)."""

from __future__ import annotations

from collections.abc import Iterable

from datasets_gen.presets import ANEURISM_NARROW_BAND, NBODY_NARROW_BAND

PRESET_NOTES = {
    "sparse": "sparse: the paper's preset, opaque above a threshold value and transparent below, so most bricks are "
    "empty.",
    "dense": "dense: every value gets a small opacity, so no brick is empty (the paper's no-empty-space case).",
    "narrow": (
        "narrow: opacity only in a thin band of values (uint8 values "
        f"{NBODY_NARROW_BAND[0]:g}–{NBODY_NARROW_BAND[1]:g} for n-body, "
        f"{ANEURISM_NARROW_BAND[0]:g}–{ANEURISM_NARROW_BAND[1]:g} for the aneurism-like volume), a thin iso-like shell "
        "and a stress case for the range rule. The shell is thinner than the default step of 0.5 voxel, so whether a "
        "sample lands in it depends on where the step puts it: at that step every builder, naive marching included, "
        "is far from the float64 reference taken at a much finer step (low PSNR, most pixels off by more than 1/255). "
        "That is the step's sampling error, the same for every structure; their images still equal naive bit for bit."
    ),
}


def preset_paragraph(presets: Iterable[str]) -> str | None:
    """The notes of the presets present (in the order of PRESET_NOTES), one paragraph; None when none is known."""
    present = set(presets)
    notes = [text for name, text in PRESET_NOTES.items() if name in present]
    return "Presets: " + " ".join(notes) if notes else None
