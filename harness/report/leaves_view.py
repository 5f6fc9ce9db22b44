"""The 3-D view of a build: non-empty bricks (coloured by their order in the tree's leaves) and the boxes of
the tree's nodes at one depth, rendered off-screen with pyvista.

Rendering runs in a child process (``python -m harness.report.leaves_view NPZ PNG``) with
``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` unless the caller set it, so a machine where VTK
cannot open an off-screen context gives a reason, not a crash of the report. The .npz holds
``brick_lo``/``brick_hi`` (voxel-space boxes), ``dims`` and, for trees, ``node_lo``/``node_hi``/
``node_depth`` and ``leaf_order`` (each brick's position in leaf order).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

EGL_WINDOW = "vtkEGLRenderWindow"
NODE_DEPTH_SHOWN = 4
WINDOW = (900, 720)
# A vertical colour bar at the right edge, clear of the title (top left) and the orientation marker (lower
# left), with integer labels (leaf order is a brick index).
SCALAR_BAR = {
    "title": "brick order in the leaves",
    "color": "black",
    "vertical": True,
    "position_x": 0.86,
    "position_y": 0.12,
    "width": 0.05,
    "height": 0.7,
    "fmt": "%.0f",
    "n_labels": 5,
    "title_font_size": 14,
    "label_font_size": 12,
}


def render_leaves_view(
    npz_path: str | os.PathLike, png_path: str | os.PathLike, title: str = "", timeout_s: float = 180.0
) -> tuple[bool, str]:
    """Renders the view in a child process; returns (True, "") or (False, the reason it could not render)."""
    env = dict(os.environ)
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", EGL_WINDOW)
    cmd = [sys.executable, "-m", "harness.report.leaves_view", str(npz_path), str(png_path), "--title", title]
    try:
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=env,
            cwd=str(Path(__file__).resolve().parents[2]),  # the repository root
        )
    except subprocess.TimeoutExpired:
        return False, f"pyvista did not finish within {timeout_s:.0f} s"
    if proc.returncode == 0 and Path(png_path).is_file():
        return True, ""
    lines = [ln for ln in (proc.stderr or proc.stdout).strip().splitlines() if ln.strip()]
    reason = lines[-1] if lines else f"exit status {proc.returncode}"
    return False, f"pyvista could not render off-screen ({env['VTK_DEFAULT_OPENGL_WINDOW']}): {reason}"


def _boxes_grid(lo: np.ndarray, hi: np.ndarray):
    """An unstructured grid of hexahedra, one per box."""
    # pyvista loads VTK and its OpenGL libraries: imported on first use, so what needs no 3-D view runs without them
    import pyvista as pv

    n = lo.shape[0]
    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
    pts = lo[:, None, :] + corners[None, :, :] * (hi - lo)[:, None, :]
    cells = np.hstack([np.full((n, 1), 8), np.arange(8 * n).reshape(n, 8)]).ravel()
    types = np.full(n, pv.CellType.HEXAHEDRON, dtype=np.uint8)
    return pv.UnstructuredGrid(cells, types, pts.reshape(-1, 3).astype(np.float64))


def _box_edges(lo: np.ndarray, hi: np.ndarray):
    """PolyData of the 12 edges of every box."""
    # pyvista loads VTK and its OpenGL libraries: imported on first use, so what needs no 3-D view runs without them
    import pyvista as pv

    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]])
    n = lo.shape[0]
    pts = (lo[:, None, :] + corners[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    base = (np.arange(n) * 8)[:, None, None]
    segs = (edges[None] + base).reshape(-1, 2)
    lines = np.hstack([np.full((segs.shape[0], 1), 2), segs]).ravel()
    return pv.PolyData(pts.astype(np.float64), lines=lines)


def draw(npz_path: Path, png_path: Path, title: str) -> None:
    """Draws the bricks and node boxes of one .npz into png_path (off-screen)."""
    # pyvista loads VTK and its OpenGL libraries: imported on first use, so what needs no 3-D view runs without them
    import pyvista as pv

    data = np.load(npz_path)
    lo, hi = data["brick_lo"].astype(np.float64), data["brick_hi"].astype(np.float64)
    dims = data["dims"].astype(np.float64)
    plotter = pv.Plotter(off_screen=True, window_size=WINDOW)
    plotter.set_background("white")
    outline = pv.Box(bounds=(0, dims[0], 0, dims[1], 0, dims[2])).outline()
    plotter.add_mesh(outline, color="black", line_width=1.5)
    if lo.shape[0]:
        grid = _boxes_grid(lo, hi)
        order = data["leaf_order"] if "leaf_order" in data else np.arange(lo.shape[0])
        grid.cell_data["leaf order"] = order.astype(np.float64)
        surface = grid.clean().extract_surface()
        plotter.add_mesh(
            surface, scalars="leaf order", cmap="turbo", show_scalar_bar=True, opacity=1.0, scalar_bar_args=SCALAR_BAR
        )
    if "node_lo" in data and data["node_lo"].shape[0]:
        depth = data["node_depth"]
        shown = depth == min(NODE_DEPTH_SHOWN, int(depth.max()))
        plotter.add_mesh(
            _box_edges(data["node_lo"][shown].astype(np.float64), data["node_hi"][shown].astype(np.float64)),
            color="#222222",
            line_width=1.2,
        )
    if title:
        plotter.add_text(title, font_size=10, color="black")
    plotter.add_axes(color="black", xlabel="x", ylabel="y", zlabel="z")  # orientation marker, lower left
    plotter.camera_position = "iso"
    plotter.camera.azimuth = 30
    plotter.camera.elevation = 15
    plotter.reset_camera()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    plotter.screenshot(str(png_path))
    plotter.close()


def main(argv: list[str] | None = None) -> int:
    """Child-process entry point: draw NPZ into PNG."""
    parser = argparse.ArgumentParser(description="render the 3-D brick/leaf view of a saved build")
    parser.add_argument("npz", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--title", default="")
    args = parser.parse_args(argv)
    draw(args.npz, args.png, args.title)
    return 0


if __name__ == "__main__":
    sys.exit(main())
