"""Off-screen figures of a shell on the substrate: top, side, section and bottom views (pyvista).

One PNG, four panels side by side, as in the publication's figures of shell states:

* top view, from +z looking down;
* side view, from -y, with the substrate plane z = 0 drawn as a grey slab and the height
  of the wall minimum 2^(2/9) sigma as a thin line (where contact beads sit);
* section: the far half of the shell (y >= the centre), cut by the vertical mid-plane
  through the centre of its bounding box and seen from -y, with the cut drawn as a
  thick black line. From outside, a mirror-buckled (inverted) bottom looks merely
  flattened; the section shows it curving up into the shell;
* bottom view, from -z looking up through the substrate (x is mirrored with respect to
  the top view, as it must be when a surface is seen from the other side).

All four use parallel projection, the same focal point (the centre of the shell's
bounding box, in the side and section views lowered to show the substrate) and the same
scale, so lengths compare across panels. One colour map with one colour bar serves all
panels. Both models use it: the FEM passes its surface of revolution, triangulated.

Rendering needs no display: pyvista is switched to off-screen mode, and on a headless
Linux machine with libEGL VTK is pointed at its EGL (surfaceless) window, which avoids a
failed X connection. If no OpenGL context can be made, :func:`render_views` raises
:class:`RuntimeError` with what it tried.
"""
from __future__ import annotations

import ctypes.util
import os
import sys

import numpy as np

from adhesion_common.potential import Z_MIN

__all__ = ["render_views", "PANELS"]

#: panel names, left to right
PANELS = ("top", "side", "section", "bottom")
#: default window (pixels): four views of 600 x 520 between a title and a colour-bar strip
DEFAULT_WINDOW = (2400, 680)
_SECTION_LINE = "#000000"
#: relative heights of the title strip, the views and the colour-bar strip
_ROW_WEIGHTS = (1, 13, 3)
_SUBSTRATE = "#b0b0b0"
_WALL_LINE = "#7a9cc6"
#: meshes up to this many triangles are drawn with their edges (denser edges turn black)
EDGES_MAX_FACES = 6000


def _prepare_headless() -> None:
    """Choose an off-screen OpenGL window before VTK makes one.

    Why: without a DISPLAY VTK first tries X, prints a warning and only then falls back; and
    selecting OSMesa when libOSMesa is missing crashes the process (segfault) instead of
    raising, so we never pick it blindly. The user's own choice always wins.
    """
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    if not sys.platform.startswith("linux") or "VTK_DEFAULT_OPENGL_WINDOW" in os.environ:
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    if ctypes.util.find_library("EGL"):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    elif ctypes.util.find_library("OSMesa"):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkOSOpenGLRenderWindow"
    else:
        raise RuntimeError(
            "cannot render off-screen: no DISPLAY, and neither libEGL nor libOSMesa was found; "
            "install an EGL or OSMesa OpenGL library (e.g. Debian: libegl1, or libosmesa6), "
            "or set VTK_DEFAULT_OPENGL_WINDOW")


#: VTK's built-in fonts have no Greek glyphs; these are spelled out so labels stay legible
_GREEK = {"σ": "sigma", "ε": "eps", "κ": "kappa", "ν": "nu", "Δ": "Delta", "Γ": "Gamma", "τ": "tau"}


def _ascii(text: str) -> str:
    for g, name in _GREEK.items():
        text = text.replace(g, name)
    return text


def _import_pyvista():
    _prepare_headless()
    try:
        import pyvista as pv
    except Exception as exc:  # ImportError, or a VTK shared-library error
        raise RuntimeError(f"cannot render: pyvista/VTK failed to import ({type(exc).__name__}: {exc})") from None
    pv.OFF_SCREEN = True
    return pv


def render_views(path_png: str | os.PathLike | None, x: np.ndarray, faces: np.ndarray,
                 scalars: np.ndarray, scalar_name: str, title: str | None = None, *,
                 cmap: str = "viridis", clim: tuple[float, float] | None = None,
                 show_edges: bool | None = None,
                 window_size: tuple[int, int] = DEFAULT_WINDOW) -> np.ndarray:
    """Render top, side, section and bottom views of a shell into one PNG.

    Parameters
    ----------
    path_png : path-like or None
        Output PNG; ``None`` renders without writing (the image is still returned).
    x : (N, 3) float array
        Bead positions (sigma); the substrate is the plane z = 0.
    faces : (F, 3) int array
        Triangles (any orientation; shading does not depend on it).
    scalars : (N,) or (F,) float array
        Colour quantity per bead or per triangle, e.g. ``height`` (sigma) or bending
        energy (eps). Non-finite values are drawn in the NaN colour (grey).
    scalar_name : str
        Title of the colour bar, with units, e.g. ``"height (sigma)"``.
    title : str, optional
        Figure title, written above the middle panel.
    cmap : str
        Matplotlib colour map name.
    clim : (float, float), optional
        Colour range; default: the finite range of ``scalars``.
    show_edges : bool, optional
        Draw the triangle edges; default: only when F <= 6000 (N <= ~3000), where they
        help to see the lattice rather than turning the surface black.
    window_size : (int, int)
        Image width and height in pixels (the width holds the four panels).

    Returns
    -------
    (height, width, 3) uint8 array
        The rendered image (what was written to ``path_png``).

    Raises
    ------
    ValueError
        If array shapes do not fit together.
    RuntimeError
        If VTK cannot make an off-screen OpenGL context or renders an empty image.
    """
    x = np.asarray(x, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    s = np.asarray(scalars, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {x.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    if s.shape == (len(x),):
        on_points = True
    elif s.shape == (len(faces),):
        on_points = False
    else:
        raise ValueError(f"scalars must have N = {len(x)} (per bead) or F = {len(faces)} (per triangle) "
                         f"entries, got shape {s.shape}")
    finite = s[np.isfinite(s)]
    if clim is None:
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if hi <= lo:  # a constant field still needs a non-empty colour range
            hi = lo + max(abs(lo), 1.0) * 1e-6
        clim = (lo, hi)
    if show_edges is None:
        show_edges = len(faces) <= EDGES_MAX_FACES

    pv = _import_pyvista()
    surf = pv.PolyData(x, np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    if on_points:
        surf.point_data[scalar_name] = s
    else:
        surf.cell_data[scalar_name] = s

    # geometry of the scene: one scale for all panels, large enough for the side view,
    # which must reach down to the substrate at z = 0
    lo_b, hi_b = x.min(axis=0), x.max(axis=0)
    centre = 0.5 * (lo_b + hi_b)
    half_w = 0.5 * float(max(hi_b[0] - lo_b[0], hi_b[1] - lo_b[1]))
    slab = 0.04 * max(half_w, 1e-12) + 0.02           # substrate slab thickness (sigma)
    z_bottom = min(0.0, float(lo_b[2])) - slab
    z_top = float(hi_b[2])
    panel_aspect = (window_size[0] / len(PANELS)) / (window_size[1] * _ROW_WEIGHTS[1] / sum(_ROW_WEIGHTS))
    scale = 1.12 * max(0.5 * (z_top - z_bottom), half_w / panel_aspect, 1e-12)
    dist = 10.0 * (scale + float(np.abs(x).max()))     # far enough never to clip
    side_focus = np.array([centre[0], centre[1], 0.5 * (z_top + z_bottom)])
    cams = {
        "top": ([centre[0], centre[1], centre[2] + dist], centre, (0.0, 1.0, 0.0)),
        "side": ([side_focus[0], side_focus[1] - dist, side_focus[2]], side_focus, (0.0, 0.0, 1.0)),
        "section": ([side_focus[0], side_focus[1] - dist, side_focus[2]], side_focus, (0.0, 0.0, 1.0)),
        "bottom": ([centre[0], centre[1], centre[2] - dist], centre, (0.0, 1.0, 0.0)),
    }
    labels = {"top": "top (from +z)", "side": "side (from -y)",
              "section": "section through the centre (from -y)", "bottom": "bottom (from -z)"}

    try:
        # three rows: title strip, the three views, colour-bar strip; the strips span all
        # columns so that neither text nor colour bar covers a view of the shell
        pl = pv.Plotter(shape=(3, len(PANELS)), groups=[(0, np.s_[:]), (2, np.s_[:])],
                        row_weights=list(_ROW_WEIGHTS), off_screen=True,
                        window_size=list(window_size), border=False)
        pl.set_background("white", all_renderers=True)
        mesh_kw = dict(scalars=scalar_name, cmap=cmap, clim=clim, show_edges=show_edges,
                       edge_color="#303030", line_width=0.5, nan_color="lightgrey",
                       show_scalar_bar=False, preference="point" if on_points else "cell")
        actor = None
        for j, name in enumerate(PANELS):
            pl.subplot(1, j)
            if name == "section":
                # the far half: its inside faces the camera, the cut outlines the wall
                half = surf.clip(normal=(0.0, -1.0, 0.0), origin=centre)
                if half.n_cells:
                    pl.add_mesh(half, **mesh_kw)
                cut = surf.slice(normal=(0.0, 1.0, 0.0), origin=centre)
                if cut.n_points:
                    # just in front of the half shell, so that no face hides the line
                    cut.points[:, 1] = centre[1] - 1e-3 * scale
                    pl.add_mesh(cut, color=_SECTION_LINE, line_width=3.0, lighting=False)
            else:
                actor = pl.add_mesh(surf, **mesh_kw)
            if name in ("side", "section"):
                ext = max(half_w * 1.6, scale * panel_aspect * 1.2)
                sub = pv.Box(bounds=(centre[0] - ext, centre[0] + ext, centre[1] - ext, centre[1] + ext,
                                     z_bottom, 0.0))
                pl.add_mesh(sub, color=_SUBSTRATE, lighting=False)
                # behind the shell, so the shell hides it where the two overlap
                y_back = centre[1] + 2.0 * half_w + 0.1
                wall = pv.Line((centre[0] - ext, y_back, Z_MIN), (centre[0] + ext, y_back, Z_MIN))
                pl.add_mesh(wall, color=_WALL_LINE, line_width=1.5)
                # 2-D labels anchored at world points (pyvista's point labels proved
                # unreliable off-screen): "z = 0" just above the slab, the wall minimum just
                # below its line, short and at the panel's left edge, so that no label lies
                # on the shell, which rests on that line and may dip a little below it
                x_lab = centre[0] - 0.97 * scale * panel_aspect   # left edge of the panel
                sigma_per_px = 2.0 * scale / (window_size[1] * _ROW_WEIGHTS[1] / sum(_ROW_WEIGHTS))
                for z_lab, text in ((0.0 + 4 * sigma_per_px, "z = 0 (substrate)"),
                                    (Z_MIN - 40 * sigma_per_px, f"wall min.\nz = {Z_MIN:.4g}")):
                    lab = pl.add_text(text, position=(0, 0), font_size=9, color="#404040")
                    coord = lab.GetPositionCoordinate()
                    coord.SetCoordinateSystemToWorld()
                    coord.SetValue(x_lab, y_back, z_lab)
            pl.add_text(labels[name], position="upper_left", font_size=10, color="black")
            pl.camera_position = cams[name]
            pl.enable_parallel_projection()
            pl.camera.parallel_scale = scale
        pl.subplot(0, 0)
        if title:
            pl.add_text(_ascii(title), position="upper_edge", font_size=13, color="black")
        pl.subplot(2, 0)
        # the bar's own title would overlap its tick labels; write it underneath instead
        pl.add_scalar_bar(title="", mapper=actor.mapper, vertical=False, n_labels=5,
                          position_x=0.3, position_y=0.45, width=0.4, height=0.5,
                          color="black", label_font_size=14, fmt="%.3g", unconstrained_font_size=True)
        pl.add_text(_ascii(scalar_name), position="lower_edge", font_size=11, color="black")
        img = pl.screenshot(None if path_png is None else str(path_png), return_img=True)
    except RuntimeError:
        raise
    except Exception as exc:
        raise RuntimeError(f"VTK could not render the shell off-screen ({type(exc).__name__}: {exc})") from None
    finally:
        try:
            pl.close()
        except Exception:  # nothing left to clean up if the plotter was never made
            pass
    if img is None or np.ptp(np.asarray(img)) == 0:
        raise RuntimeError("VTK rendered an empty image (no working OpenGL context?)")
    return np.asarray(img)[..., :3]
