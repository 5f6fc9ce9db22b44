"""Stress cases of pre-integrated classification (engine/include/bvh/render/preintegration.h): near-constant
segments (the table's diagonal), a one-entry spike (the steepest TF), uint8 and float32 volumes, tables of
256 and 1024 entries. Each checks the LBVH (binary and sparse wide leaves, modes vote and range, early
termination off and on) against naive marching bit for bit with pre-integration on, and the pre-integrated
image against the fine float64 reference beside the point-sampled one at the same step."""

from __future__ import annotations

import numpy as np

import engine
from engine.scenes import blob_volume
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference
from harness.accuracy.stress.check import STRESS_REF_STEP, framing_views, outcome
from harness.accuracy.stress.registry import StressResult, case

PRE = "preintegrated"
SHAPES = {"binary": dict(leaves="brick"), "merged0.5-wide8": dict(leaves="merged", width=8, min_fill=0.5)}


def check_segments(name, expectation, array, tf, *, step=0.5, near_points=None, better_than_points=1.0):
    """Renders ``array`` through ``tf`` from the framing views with pre-integration: every tree shape of
    SHAPES in modes vote and range, early termination off and at 0.99, equal to naive bit for bit; the
    naive image (ert off) within ``near_points`` (max abs) of the point-sampled image at the same step if
    given, and its RMSE against the fine reference at most ``better_than_points`` times the point image's."""
    vol = engine.Volume(array)
    trees = {
        (shape, mode): engine.build_lbvh(vol, tf, mode=mode, cache=False, **opts)[0]
        for shape, opts in SHAPES.items()
        for mode in ("vote", "range")
    }
    failures, details = [], {"step": step, "table_entries": tf.size, "views": {}}
    for cam_name, cam in framing_views(array.shape).items():
        view = {}
        for ert in (None, 0.99):
            naive, info = engine.render(vol, tf, cam, None, step=step, ert=ert, classification=PRE)
            view["table_ms"] = max(view.get("table_ms", 0.0), info.preintegration_ms)
            for (shape, mode), tree in trees.items():
                img, _ = engine.render(vol, tf, cam, tree, step=step, ert=ert, path="bvh", classification=PRE)
                bad = int(np.count_nonzero(np.any(img != naive, axis=-1)))
                if bad:
                    failures.append(f"{cam_name} {shape}/{mode} ert={ert}: {bad} pixels differ from naive")
            if ert is None:
                segments = naive
        points, _ = engine.render(vol, tf, cam, None, step=step, ert=None)
        fine = render_reference(array, tf, cam, step=STRESS_REF_STEP)
        pre_err, point_err = image_error(segments, fine), image_error(points, fine)
        view.update(preintegrated=pre_err.as_dict(), point=point_err.as_dict())
        if not np.all(np.isfinite(segments)):
            failures.append(f"{cam_name}: non-finite pixels")
        apart = float(np.abs(segments - points).max())
        view["max_abs_from_points"] = apart
        if near_points is not None and apart > near_points:
            failures.append(f"{cam_name}: pre-integrated vs point samples max abs {apart:.3g} > {near_points:g}")
        if pre_err.rmse > better_than_points * point_err.rmse:
            failures.append(
                f"{cam_name}: pre-integrated RMSE {pre_err.rmse:.3g} > {better_than_points:g} x point {point_err.rmse:.3g}"
            )
        details["views"][cam_name] = view
    details["failures"] = failures
    worst = max(v["preintegrated"]["rmse"] for v in details["views"].values())
    points = max(v["point"]["rmse"] for v in details["views"].values())
    passed = (
        f"equal to naive ({len(trees)} trees x 2 ert x {len(details['views'])} views); RMSE vs fine reference "
        f"{worst:.2g} pre-integrated, {points:.2g} point samples (step {step:g})"
    )
    return outcome(name, expectation, failures, passed, details)


@case("pre-integration: near-constant segments (the table's diagonal)")
def near_constant_segments() -> StressResult:
    """A float32 volume varying by 0.02 value units per voxel under a ramp TF: front and back of every
    segment all but equal, so each lookup sits on the table's diagonal, where a segment is the point model."""
    z, y, x = np.indices((20, 22, 24), dtype=np.float32)
    array = (100.0 + 0.02 * (x + y + z)).astype(np.float32)
    tf = engine.TransferFunction.from_points([(0, 0, 0, 0, 0), (255, 1.0, 0.7, 0.3, 0.08)], (0.0, 255.0))
    return check_segments(
        "pre-integration: near-constant segments (the table's diagonal)",
        "BVH == naive with pre-integration; within 1e-3 of point samples (the diagonal is the point model) and as "
        "close to the fine reference",
        array,
        tf,
        near_points=1e-3,
        better_than_points=1.05,
    )


@case("pre-integration: one-entry spike (the steepest TF)")
def steep_spike() -> StressResult:
    """uint8 blobs through a 256-entry table of one non-zero entry: a band one value wide that point samples
    at step 1 alias; segments crossing it integrate it."""
    array = blob_volume((26, 24, 28), seed=31, count=6, radius=4.0)
    table = np.zeros((256, 4), np.float32)
    table[140] = (1.0, 0.5, 0.2, 0.9)
    tf = engine.TransferFunction(table, (0.0, 255.0))
    return check_segments(
        "pre-integration: one-entry spike (the steepest TF)",
        "BVH == naive with pre-integration; RMSE vs the fine reference at most half of point samples' at step 1",
        array,
        tf,
        step=1.0,
        better_than_points=0.5,
    )


@case("pre-integration: uint8 and float32 volumes, tables of 256 and 1024 entries")
def dtypes_and_table_sizes() -> StressResult:
    """The same blobs as uint8 and float32 through the same narrow band sampled at 256 and 1024 entries."""
    base = blob_volume((22, 25, 23), seed=32, count=5, radius=4.0, dtype=np.float32, peak=230.0)
    parts = []
    for dtype in (np.uint8, np.float32):
        array = base.astype(dtype)
        for n in (256, 1024):
            points = [(0, 0, 0, 0, 0), (118, 0.9, 0.4, 0.1, 0), (121, 1.0, 0.6, 0.2, 0.7), (124, 0.9, 0.4, 0.1, 0)]
            tf = engine.TransferFunction.from_points(points + [(255, 0, 0, 0, 0)], (0.0, 255.0), n=n)
            label = f"{np.dtype(dtype).name}, {n} entries"
            parts.append((label, check_segments(label, "", array, tf, better_than_points=0.5)))
    failures = [f"{label}: {f}" for label, r in parts for f in r.details["failures"]]
    return outcome(
        "pre-integration: uint8 and float32 volumes, tables of 256 and 1024 entries",
        "BVH == naive with pre-integration; RMSE vs the fine reference at most half of point samples' at step 0.5",
        failures,
        "; ".join(f"{label}: {r.result.split('; ')[-1]}" for label, r in parts),
        {label: r.details for label, r in parts},
    )
