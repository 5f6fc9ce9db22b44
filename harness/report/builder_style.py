"""One colour and one marker per builder, the same in every figure; modes of one builder differ by fill.

Colours are Okabe-Ito (distinguishable with the common colour-vision deficiencies) plus grey and brown;
builders of one family share a colour and differ by marker. A builder not listed gets a fixed pair from its
name (a checksum), so it too looks the same in every figure.
"""

from __future__ import annotations

import zlib

BLACK, ORANGE, SKY, GREEN, BLUE, VERMILLION, PURPLE, GREY, BROWN = (
    "#000000",
    "#E69F00",
    "#56B4E9",
    "#009E73",
    "#0072B2",
    "#D55E00",
    "#CC79A7",
    "#999999",
    "#8C564B",
)
BUILDER_STYLES = {
    "naive": (BLACK, "o"),
    "lbvh": (BLUE, "o"),
    "lbvh-merged": (BLUE, "s"),
    "lbvh-wide8": (SKY, "^"),
    "lbvh-merged-wide4": (SKY, "v"),
    "lbvh-merged-wide8": (SKY, "D"),
    "lbvh-merged0.5-wide8": (SKY, "P"),
    "embree": (ORANGE, "X"),
    "embree-recast": (ORANGE, "X"),
    "embree-sah": (ORANGE, "s"),
    "obvhs-fastest": (GREEN, "v"),
    "obvhs-fast": (GREEN, "^"),
    "obvhs-medium": (GREEN, "s"),
    "obvhs-slow": (GREEN, "D"),
    "ploc-r8": (PURPLE, "<"),
    "ploc-r16": (PURPLE, ">"),
    "grid-dda": (GREY, "s"),
    "grid-distance": (BROWN, "D"),
    "grid-distance16": (BROWN, "d"),
    "vtk-fixed-point": (VERMILLION, "*"),
}
FALLBACK_COLOURS = (ORANGE, SKY, GREEN, BLUE, VERMILLION, PURPLE, GREY, BROWN)
FALLBACK_MARKERS = ("h", "8", "p", "H", "<", ">", "d", "P")


def builder_style(builder: str) -> tuple[str, str]:
    """(colour, marker) of a builder label; a 'builder/mode' series is styled by its builder."""
    name = builder.split("/")[0]
    if name in BUILDER_STYLES:
        return BUILDER_STYLES[name]
    code = zlib.crc32(name.encode())
    return FALLBACK_COLOURS[code % len(FALLBACK_COLOURS)], FALLBACK_MARKERS[(code // 8) % len(FALLBACK_MARKERS)]


def mode_fill(builder: str, colour: str) -> dict:
    """Scatter keywords of a 'builder/mode' series: filled for range (or no mode), hollow for vote, faint for
    paper, so the modes of one builder stay apart."""
    mode = builder.split("/")[1] if "/" in builder else "range"
    if mode == "vote":
        return {"facecolors": "none", "edgecolors": colour, "linewidths": 1.0}
    if mode == "paper":
        return {"color": colour, "alpha": 0.3, "edgecolors": colour, "linewidths": 1.0}
    return {"color": colour, "alpha": 0.85, "linewidths": 0}
