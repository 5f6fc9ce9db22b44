"""The `vtk-fixed-point` row: VTK's fixed-point CPU ray caster (baselines.vtk_fixed_point) measured beside our
configurations of a view, in the same interleaved rounds. Its image is not ours, so the row carries its PSNR against
the view's naive image (harness.accuracy.image_metrics) instead of bit equality: ``image_check`` is
IMAGE_CHECK_PSNR and ``image_equal`` is empty, so it never counts as an equality failure.

A repeat is two VTK renders of the view: one after marking the transfer function modified (``frame_ms``: what VTK
spends on a transfer-function change, its tables and min/max block flags included, as our frame includes the
build) and one more with nothing changed (``render_ms``). Both are the mapper's GetTimeToDraw. VTK's rebuild is not
timed apart, so ``build_ms`` stays empty.
"""

from __future__ import annotations

import engine
from baselines.vtk_fixed_point import NAME, FixedPointRenderer
from harness.accuracy.image_metrics import image_error

IMAGE_CHECK_PSNR = "psnr"  # rows whose image is compared with naive by PSNR, not bit for bit
NAIVE_PSNR = "naive_psnr"  # the column of such a row's PSNR (dB) against naive marching of the same view


class VtkRows:
    """Frames of the vtk-fixed-point configurations; keeps one VTK renderer per volume, transfer function and step,
    so that a scene's views reuse the voxels VTK holds."""

    def __init__(self):
        self._key, self._renderer = None, None

    def _renderer_for(self, config, data, tf, threads: int) -> FixedPointRenderer:
        """The renderer of this configuration's scene (made on first use, the previous scene's closed)."""
        key = (config.volume_key, config.tf, config.step, threads)
        if key != self._key:
            self.close()
            self._renderer = FixedPointRenderer(data.array, tf, data.spacing, data.origin, config.step, threads)
            self._key = key
        return self._renderer

    def config_frame(self, config, data, tf, camera, ref) -> tuple:
        """(frame, state) of one vtk-fixed-point configuration: the measured frame function and the state the runner
        reads after the rounds (the first repeat's image, no build result, no difference image)."""
        threads = int(engine.device_info("cpu")["threads"] or 1)  # the engine's cpu threads, as our rows use
        renderer = self._renderer_for(config, data, tf, threads)
        state = {"image": None, "result": None, "diff_saved": None, "error": None}

        def frame() -> dict:
            """Two VTK renders (after a transfer-function change, then unchanged); PSNR of the first image."""
            changed = renderer.render(camera, tf_changed=True)
            drawn = renderer.render(camera, read_image=state["image"] is None)
            if state["image"] is None:
                state["image"] = drawn.image
                state["error"] = image_error(drawn.image, ref.image)
            error = state["error"]
            return {
                "build_ms": None,
                "render_ms": drawn.ms,
                "enumerate_ms": 0.0,
                "frame_ms": changed.ms,
                "render_path": NAME,
                "render_choice": "forced",
                "rays": camera.width * camera.height,
                "reference_threads": drawn.threads,
                "image_check": IMAGE_CHECK_PSNR,
                "image_equal": None,
                NAIVE_PSNR: error.psnr,
                "naive_rmse": error.rmse,
                "naive_max_abs": error.max_abs,
                "naive_frac_off": error.frac_off,
                "pixels": error.pixels,
            }

        return frame, state

    def close(self) -> None:
        """Releases the current renderer's window."""
        if self._renderer is not None:
            self._renderer.close()
        self._key, self._renderer = None, None
