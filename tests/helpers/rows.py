"""Synthetic result rows in the results store's schema, for report, compare and store tests (fixed values,
no timing)."""

from __future__ import annotations

import pandas as pd

from harness.run.suite import BuilderSpec, Configuration


def config(
    builder: str = "lbvh", mode: str | None = "range", rotation=(0.0, 0.0, 0.0), dataset: str = "nbody", size: int = 64
) -> Configuration:
    """A CPU configuration of the given builder, mode and view."""
    return Configuration(
        dataset=dataset,
        size=size,
        dtype="uint8",
        seed=0,
        tf="sparse",
        builder=BuilderSpec(builder, builder),
        backend="cpu",
        mode=mode,
        brick_size=8,
        step=0.5,
        ert=0.99,
        width=64,
        height=64,
        camera="ortho",
        rotation=tuple(rotation),
    )


def rows_of(
    cfg: Configuration, frame_ms: list[float], run_id: str = "run-a", stop_reason: str = "spread", **per_repeat
) -> list[dict]:
    """One ok row per repeat of cfg with these frame times (build = 10 % of the frame) and extra columns
    (a list per column, one value per repeat)."""
    out = []
    for i, ms in enumerate(frame_ms):
        extra = {k: v[i] for k, v in per_repeat.items()}
        out.append(
            {
                "run_id": run_id,
                "suite": "synthetic",
                "config_key": cfg.key,
                **cfg.fields(),
                "dims": f"{cfg.size}x{cfg.size}x{cfg.size}",
                "commit": "c0ffee",
                "dirty": False,
                "hostname": "host",
                "gpu": "none",
                "machine_id": "m",
                "repeat": i,
                "repeats": len(frame_ms),
                "status": "ok",
                "error": None,
                "measured_at": f"2026-01-01T00:00:{i:02d}",
                "stop_reason": stop_reason,
                "build_ms": 0.1 * ms,
                "render_ms": 0.9 * ms,
                "enumerate_ms": float("nan"),
                "frame_ms": ms,
                "image_equal": True,
                "max_abs_diff": 0.0,
                "differing_pixels": 0,
                "bricks_nonempty": 10,
                "bricks_total": 100,
                "render_path": "bvh",
                **extra,
            }
        )
    return out


def frame(*row_lists) -> pd.DataFrame:
    """A DataFrame of several rows_of lists."""
    return pd.DataFrame([r for rows in row_lists for r in rows])


def store_row(key, run, repeat, frame_ms, commit="c1", machine="m1", status="ok", at="2026-01-01T00:00:00"):
    """A minimal results-store row (key, run, repeat, frame time; status and provenance columns)."""
    return {
        "config_key": key,
        "run_id": run,
        "repeat": repeat,
        "frame_ms": frame_ms,
        "build_ms": 0.0,
        "render_ms": frame_ms,
        "commit": commit,
        "dirty": False,
        "machine_id": machine,
        "status": status,
        "measured_at": at,
        "dataset": "nbody",
        "size": 32,
        "tf": "sparse",
        "builder": "lbvh",
        "mode": "range",
        "backend": "cpu",
        "image_w": 8,
        "image_h": 8,
        "step": 0.5,
        "ert": 0.99,
        "rot_x": 0.0,
        "rot_y": 0.0,
        "rot_z": 0.0,
        "hostname": "h",
        "gpu": "none",
    }
