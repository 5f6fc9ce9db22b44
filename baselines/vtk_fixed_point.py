"""VTK's fixed-point CPU ray caster as an external reference renderer (not a builder: its image is not ours).

Source: VTK's ``vtkFixedPointVolumeRayCastMapper`` (Rendering/Volume/vtkFixedPointVolumeRayCastMapper.cxx,
vtkFixedPointVolumeRayCastHelper.h and vtkFixedPointVolumeRayCastCompositeHelper.cxx; Lisa Avila, Kitware), the
CPU path of pyvista's ``add_volume(mapper="fixed_point")`` and of ``vtkSmartVolumeMapper``. It keeps a min/max per
4^3 block, refilled on a transfer-function change, and on every sample position tests the block's flag, skipping
interpolation, lookup and compositing in empty blocks. Rays start on a grid anchored at the near plane, values are
interpolated trilinearly in 15-bit fixed point and looked up in 15-bit tables, and the image is drawn as a texture
into the render window, from which it is read back.

What is set to match the engine's render (``engine.render`` with an ``engine.OrthoCamera``):

- the same voxels (uint8, uint16 or float32: the engine's voxel types), spacing and origin; VTK puts point i at
  origin + i * spacing, the engine puts voxel i's centre at origin + (i + 1/2) * spacing, so VTK's origin is shifted
  by half a voxel;
- the transfer function as one colour point and one opacity point per table entry (entry j at value
  lo + j (hi - lo) / (N - 1), clamped outside the domain as the engine clamps);
- the same step: the engine steps ``step`` voxels of voxel-space arc length along the voxel-space direction, VTK
  steps ``SampleDistance`` world units; for parallel rays along ``forward`` one voxel-space unit is
  1 / |forward / spacing| world units (1 for unit spacing), which is both the sample distance's scale and the
  scalar opacity unit distance, so VTK's opacity correction 1 - (1 - a)^(SampleDistance / unit) is the engine's
  1 - (1 - a)^step;
- linear interpolation, shading and gradient opacity off, composite blending, image sample distance 1,
  AutoAdjustSampleDistances and LockSampleDistanceToInputSpacing off, the mapper's thread count set;
- the camera: parallel projection from the camera's eye along ``forward`` with its ``up``, parallel scale
  height * pixel_size / 2, a window of the camera's size, so pixel (i, j) is the engine's pixel (i, j) once the
  window's bottom-up rows are flipped; a transparent black background, so the read-back RGBA is premultiplied
  colour and opacity, the engine's image layout.

What still differs (so the image is compared by PSNR, never bit for bit): VTK's sample grid starts at the near plane,
not at each ray's entry into the volume; its volume box is half a voxel smaller on each side; it rounds the
interpolated value to a table entry where the engine interpolates between entries; it skips the opacity correction
of alphas at or below 1e-4; it stops a ray once its remaining transmittance falls under 255/32768 (opacity
0.992), the engine at its ``ert``; and its 15-bit image reaches us through an 8-bit framebuffer.

Timing: ``GetTimeToDraw()`` of the mapper, which VTK measures around its whole ``Render`` (tables, the min/max
refill when the transfer function changed, ray casting and drawing the texture).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import dataclass

import numpy as np

import engine
from engine.volume import VOXEL_DTYPES

NAME = "vtk-fixed-point"  # the harness row's builder name and the benchmarks' label
OFFSCREEN_WINDOW = "vtkEGLRenderWindow"  # VTK's offscreen window without a display (EGL; Mesa here)
PROBE_TIMEOUT_S = 60.0
PROBE_OK = "offscreen window ok"
PROBE_NOT_INSTALLED_EXIT = 3  # the probe's exit code when vtk, or its offscreen window class, is not installed
_PROBE = f"""
import sys
from baselines.vtk_fixed_point import VtkNotInstalledError, probe_in_process
try:
    probe_in_process()
except VtkNotInstalledError as err:
    print(f"{{type(err).__name__}}: {{err}}", file=sys.stderr)
    sys.exit({PROBE_NOT_INSTALLED_EXIT})
print({PROBE_OK!r})
"""


class VtkUnavailableError(RuntimeError):
    """vtk cannot be imported here, or cannot open an offscreen render window."""


class VtkNotInstalledError(VtkUnavailableError):
    """vtk is not installed here (not importable), or its wheel lacks the offscreen window class: the reference is not
    available on this machine, which is no failure of it (VTK is optional)."""


@dataclass(frozen=True)
class OffscreenProbe:
    """What the offscreen probe found: `reason` is None where VTK's offscreen window renders here, else why not in
    one line; `installed` is False where vtk (or its offscreen window class) is not installed at all."""

    reason: str | None
    installed: bool = True

    @property
    def ok(self) -> bool:
        return self.reason is None


@dataclass(frozen=True)
class VtkRender:
    """One VTK render: its time (GetTimeToDraw) and, when read back, the float32 RGBA image (H, W, 4)."""

    ms: float
    image: np.ndarray | None
    threads: int


def _vtk():
    """The vtk classes this module uses (imported on first use), or VtkUnavailableError."""
    try:
        # VTK is optional (the reference renderer only): imported on first use, so the harness runs without it
        import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401  (the ray-cast image display helper)
        from vtkmodules import vtkRenderingOpenGL2
        from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
        from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
        from vtkmodules.vtkRenderingCore import (
            vtkColorTransferFunction,
            vtkRenderer,
            vtkVolume,
            vtkVolumeProperty,
            vtkWindowToImageFilter,
        )
        from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper
    except ImportError as err:
        raise VtkNotInstalledError(f"vtk is not importable: {err}") from None
    window = getattr(vtkRenderingOpenGL2, OFFSCREEN_WINDOW, None)
    if window is None:
        raise VtkNotInstalledError(f"the installed vtk wheel has no {OFFSCREEN_WINDOW}")
    return dict(
        window=window,
        numpy_to_vtk=numpy_to_vtk,
        vtk_to_numpy=vtk_to_numpy,
        vtkImageData=vtkImageData,
        vtkPiecewiseFunction=vtkPiecewiseFunction,
        vtkColorTransferFunction=vtkColorTransferFunction,
        vtkRenderer=vtkRenderer,
        vtkVolume=vtkVolume,
        vtkVolumeProperty=vtkVolumeProperty,
        vtkWindowToImageFilter=vtkWindowToImageFilter,
        mapper=vtkFixedPointVolumeRayCastMapper,
    )


def probe_in_process() -> None:
    """Opens an offscreen window and renders one tiny volume with the fixed-point mapper in this process; raises
    VtkUnavailableError when vtk or its window is missing, or the read-back is not the expected image."""
    array = np.zeros((4, 4, 4), dtype=np.uint8)
    array[1:3, 1:3, 1:3] = 255
    volume = engine.Volume(array)
    tf = engine.TransferFunction([[1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0]], (0.0, 255.0))
    camera = engine.OrthoCamera.fit(volume, 8, 8)
    renderer = FixedPointRenderer(array, tf, step=0.5, threads=1)
    try:
        image = renderer.render(camera, read_image=True).image
    finally:
        renderer.close()
    if image is None or image.shape != (8, 8, 4) or not image[..., 3].max() > 0.5:
        raise VtkUnavailableError(f"{OFFSCREEN_WINDOW} rendered no visible volume (read back {image!r})")


def offscreen_unavailable_reason(timeout_s: float = PROBE_TIMEOUT_S) -> str | None:
    """None if VTK's offscreen window renders here, else the reason in one line (probe_offscreen's)."""
    return probe_offscreen(timeout_s).reason


def probe_offscreen(timeout_s: float = PROBE_TIMEOUT_S) -> OffscreenProbe:
    """Whether VTK's offscreen window renders here, why not, and whether vtk is installed at all. The probe runs in a
    child process, so a driver that aborts or hangs instead of failing cleanly cannot take this process with it."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=dict(os.environ),
        )
    except subprocess.TimeoutExpired:
        return OffscreenProbe(f"{OFFSCREEN_WINDOW} probe did not finish within {timeout_s:g} s")
    if done.returncode == 0 and PROBE_OK in done.stdout:
        return OffscreenProbe(None)
    lines = [line for line in (done.stderr or done.stdout).strip().splitlines() if line.strip()]
    last = lines[-1] if lines else "no output"
    if done.returncode == PROBE_NOT_INSTALLED_EXIT:
        return OffscreenProbe(f"VTK is not installed here ({last})", installed=False)
    return OffscreenProbe(f"{OFFSCREEN_WINDOW} probe failed (exit {done.returncode}): {last}")


def _voxel_array(array) -> np.ndarray:
    """The array as a C-contiguous (nz, ny, nx) array of an engine voxel type with finite values, or ValueError."""
    arr = np.asarray(array)
    if arr.ndim != 3 or min(arr.shape) < 2:
        raise ValueError(f"volume array must be 3-D (nz, ny, nx) with every axis >= 2, got shape {arr.shape}")
    if arr.dtype not in VOXEL_DTYPES:
        raise ValueError(f"unsupported voxel dtype {arr.dtype}: expected one of {sorted(map(str, VOXEL_DTYPES))}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError("volume array has NaN or Inf voxels; VTK's ray caster has no replacement rule")
    return np.ascontiguousarray(arr)


def _vector3(value, name: str, positive: bool) -> np.ndarray:
    """A finite float64 3-vector (positive components when asked), or ValueError naming it."""
    vec = np.asarray(value, dtype=np.float64).reshape(-1)
    if vec.size == 1:
        vec = np.repeat(vec, 3)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or (positive and not np.all(vec > 0)):
        raise ValueError(f"{name} must be 3 finite{' positive' if positive else ''} numbers, got {value!r}")
    return vec


def voxel_unit_world_length(forward, spacing) -> float:
    """World length of one voxel-space unit along a parallel ray's direction: 1 / |forward / spacing| (forward a
    unit vector), the factor from the engine's voxel-space step to VTK's world sample distance."""
    f = np.asarray(forward, dtype=np.float64)
    return float(1.0 / np.linalg.norm(f / np.asarray(spacing, dtype=np.float64)))


class FixedPointRenderer:
    """One volume and transfer function in VTK's fixed-point ray caster, rendering engine.OrthoCamera views into an
    offscreen window; reuse it across views (the voxels are copied into VTK once)."""

    def __init__(self, array, tf, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), step: float = 0.5, threads: int = 1):
        if not isinstance(tf, engine.TransferFunction):
            raise TypeError(f"expected an engine.TransferFunction, got {type(tf).__name__}")
        if isinstance(threads, bool) or int(threads) != threads or int(threads) < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        step = float(step)
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"step must be positive and finite, got {step!r}")
        arr = _voxel_array(array)
        self.spacing = _vector3(spacing, "spacing", positive=True)
        self.origin = _vector3(origin, "origin", positive=False)
        self.step, self.threads, self.shape = step, int(threads), arr.shape
        vtk = _vtk()
        self._vtk = vtk
        image = vtk["vtkImageData"]()
        nz, ny, nx = arr.shape
        image.SetDimensions(nx, ny, nz)
        image.SetSpacing(*self.spacing)
        image.SetOrigin(*(self.origin + 0.5 * self.spacing))
        image.GetPointData().SetScalars(vtk["numpy_to_vtk"](arr.ravel(), deep=True))
        self._colour, self._opacity = vtk["vtkColorTransferFunction"](), vtk["vtkPiecewiseFunction"]()
        lo, hi = tf.domain
        n = tf.size
        for j, (r, g, b, a) in enumerate(tf.table.astype(np.float64)):
            value = lo + j * (hi - lo) / (n - 1)
            self._colour.AddRGBPoint(value, r, g, b)
            self._opacity.AddPoint(value, a)
        self._property = vtk["vtkVolumeProperty"]()
        self._property.SetColor(self._colour)
        self._property.SetScalarOpacity(self._opacity)
        self._property.SetInterpolationTypeToLinear()
        self._property.ShadeOff()
        self._property.DisableGradientOpacityOn()
        self._mapper = vtk["mapper"]()
        self._mapper.SetInputData(image)
        self._mapper.SetBlendModeToComposite()
        self._mapper.AutoAdjustSampleDistancesOff()
        self._mapper.LockSampleDistanceToInputSpacingOff()
        self._mapper.IntermixIntersectingGeometryOff()
        self._mapper.SetImageSampleDistance(1.0)
        self._mapper.SetNumberOfThreads(self.threads)
        self._volume = vtk["vtkVolume"]()
        self._volume.SetMapper(self._mapper)
        self._volume.SetProperty(self._property)
        self._renderer = vtk["vtkRenderer"]()
        self._renderer.AddVolume(self._volume)
        self._renderer.SetBackground(0.0, 0.0, 0.0)
        self._renderer.SetBackgroundAlpha(0.0)
        self._window = vtk["window"]()
        self._window.SetOffScreenRendering(1)
        self._window.SetAlphaBitPlanes(1)
        self._window.SetMultiSamples(0)
        self._window.AddRenderer(self._renderer)
        self._size = None

    def _frame(self, camera) -> None:
        """Window size, parallel camera, sample distance and opacity unit distance of an engine.OrthoCamera view."""
        if not isinstance(camera, engine.OrthoCamera):
            raise TypeError(f"VTK's reference render needs an engine.OrthoCamera, got {type(camera).__name__}")
        if (camera.width, camera.height) != self._size:
            self._window.SetSize(camera.width, camera.height)
            self._size = (camera.width, camera.height)
        unit = voxel_unit_world_length(camera.forward, self.spacing)
        self._mapper.SetSampleDistance(self.step * unit)
        self._property.SetScalarOpacityUnitDistance(unit)
        vcam = self._renderer.GetActiveCamera()
        vcam.ParallelProjectionOn()
        vcam.SetPosition(*camera.eye)
        vcam.SetFocalPoint(*(camera.eye + camera.forward))
        vcam.SetViewUp(*camera.up)
        vcam.SetParallelScale(camera.height * camera.pixel_size / 2.0)
        self._renderer.ResetCameraClippingRange()

    def render(self, camera, read_image: bool = False, tf_changed: bool = False) -> VtkRender:
        """Renders the view of `camera`; returns GetTimeToDraw in ms and, with read_image, the float32 RGBA image
        (H, W, 4), row 0 at the top as in the engine's images. tf_changed marks the transfer function modified
        first, so VTK redoes what it does on a transfer-function change (tables, the min/max block flags)."""
        self._frame(camera)
        if tf_changed:
            self._opacity.Modified()
        self._window.Render()
        ms = float(self._mapper.GetTimeToDraw()) * 1e3
        return VtkRender(ms, self._read_image() if read_image else None, self.threads)

    def _read_image(self) -> np.ndarray:
        """The window's RGBA as float32 in [0, 1], rows flipped to top-first."""
        grab = self._vtk["vtkWindowToImageFilter"]()
        grab.SetInput(self._window)
        grab.SetInputBufferTypeToRGBA()
        grab.ReadFrontBufferOff()
        grab.Update()
        width, height = self._size
        pixels = self._vtk["vtk_to_numpy"](grab.GetOutput().GetPointData().GetScalars())
        return (pixels.reshape(height, width, 4)[::-1].astype(np.float32) / np.float32(255.0)).copy()

    def close(self) -> None:
        """Releases the window's graphics resources."""
        self._window.Finalize()


def render_image(array, tf, camera, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), step=0.5, threads=1):
    """One VTK render of `camera`'s view after a warm-up render: (float32 RGBA image (H, W, 4), VtkRender)."""
    renderer = FixedPointRenderer(array, tf, spacing, origin, step, threads)
    try:
        renderer.render(camera)
        result = renderer.render(camera, read_image=True)
    finally:
        renderer.close()
    return result.image, result
