"""Off-screen rendering of top, side, section and bottom views (discrete.render)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pyvista")

from discrete import render  # noqa: E402
from discrete.mesh import initial_positions  # noqa: E402
from discrete.render import DEFAULT_WINDOW, PANELS, render_views  # noqa: E402
from discrete.vtk import shell_fields  # noqa: E402


def _views(img: np.ndarray) -> dict[str, np.ndarray]:
    """Cut the image into its view panels (between title and colour-bar strips)."""
    h, w = img.shape[:2]
    wts = render._ROW_WEIGHTS
    r0 = round(h * wts[0] / sum(wts))
    r1 = round(h * (wts[0] + wts[1]) / sum(wts))
    c = w // len(PANELS)
    return {name: img[r0:r1, j * c:(j + 1) * c] for j, name in enumerate(PANELS)}


def _coloured(panel: np.ndarray) -> np.ndarray:
    """Mask of saturated pixels: the colour-mapped shell (background, substrate, edges
    and text are all grey)."""
    p = panel.astype(int)
    return (p.max(axis=2) - p.min(axis=2)) > 30


def _flatten_bottom(x: np.ndarray, depth: float) -> np.ndarray:
    """Cut the sphere flat ``depth`` (sigma) above its lowest bead and lower it back."""
    z0 = x[:, 2].min()
    xf = x.copy()
    xf[:, 2] = np.maximum(xf[:, 2], z0 + depth) - depth
    return xf


def _mirror_bottom(x: np.ndarray, depth: float) -> np.ndarray:
    """Mirror-buckle the sphere: reflect the cap below ``depth`` (sigma) above the lowest
    bead in the plane that cuts it off, and lower the shell back by ``depth``."""
    z0 = x[:, 2].min()
    xm = x.copy()
    zp = z0 + depth
    xm[:, 2] = np.where(x[:, 2] < zp, 2 * zp - x[:, 2], x[:, 2]) - depth
    return xm


@pytest.fixture(scope="module")
def rendered(tmp_path_factory, mesh812):
    out = tmp_path_factory.mktemp("render")
    x = initial_positions(mesh812)
    xf = _flatten_bottom(x, 0.3)
    imgs = {}
    for name, xx in (("sphere", x), ("flat", xf), ("inverted", _mirror_bottom(x, 0.3))):
        pd, _ = shell_fields(xx, mesh812, Cb=2.0)
        path = out / f"{name}.png"
        imgs[name] = (path, render_views(path, xx, mesh812.faces, pd["height"], "height (sigma)",
                                         title=f"N = 812, {name}"))
    return imgs


def test_png_written_with_expected_size(rendered):
    from PIL import Image

    path, img = rendered["sphere"]
    assert path.is_file() and path.stat().st_size > 10_000
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == DEFAULT_WINDOW
        file_img = np.asarray(im.convert("RGB"))
    assert img.shape == (DEFAULT_WINDOW[1], DEFAULT_WINDOW[0], 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(file_img, img)          # the array returned is what was saved


def test_image_not_blank_and_panels_differ(rendered):
    _, img = rendered["sphere"]
    assert img.astype(float).std() > 20.0
    views = _views(img)
    for name, panel in views.items():
        frac = _coloured(panel).mean()
        assert 0.05 < frac < 0.6, f"{name} view: {frac:.3f} of the panel is shell"
    # top (from +z) sees the high, bottom (from -z) the low end of the height colour map:
    # viridis is yellow at the top and purple at the bottom, so the red channel tells them apart
    top, bottom = views["top"], views["bottom"]
    red_top = top[..., 0][_coloured(top)].mean()
    red_bottom = bottom[..., 0][_coloured(bottom)].mean()
    assert red_top > red_bottom + 40
    side = views["side"]
    for other in (top, bottom):
        assert np.abs(side.astype(int) - other.astype(int)).mean() > 5


def _side_silhouette(panel: np.ndarray) -> np.ndarray:
    """Width in pixels of the shell in every row of the side panel above the wall line.

    The shell is every non-white pixel between the panel label (top rows) and the first
    row that is non-white across the whole panel (the wall-minimum line behind the shell,
    on which the shell rests); rows at and below that line are zeroed.
    """
    nonwhite = (panel < 235).any(axis=2)
    nonwhite[:30] = False                                  # the panel label
    full = np.flatnonzero(nonwhite.mean(axis=1) > 0.9)
    assert len(full), "no wall line / substrate found in the side view"
    nonwhite[full[0]:] = False
    return nonwhite.sum(axis=1)


def test_side_view_shows_substrate_and_flattening(rendered):
    side_s = _views(rendered["sphere"][1])["side"]
    side_f = _views(rendered["flat"][1])["side"]
    # the substrate slab: a grey band across the whole panel below the shell
    grey = (np.abs(side_s.astype(int) - 0xB0) < 12).all(axis=2)
    band = np.flatnonzero(grey.mean(axis=1) > 0.9)
    assert len(band) >= 3
    ws, wf = _side_silhouette(side_s), _side_silhouette(side_f)
    rows_s, rows_f = np.flatnonzero(ws), np.flatnonzero(wf)
    assert np.all(np.diff(rows_s) == 1) and np.all(np.diff(rows_f) == 1)   # one solid shape
    assert rows_s[-1] < band[0]                            # the shell floats above the slab
    # the sphere touches the plane z = z_min in a point, the flattened shell along a disk:
    # just above the line, the sphere's silhouette is narrow, the flattened one nearly as
    # wide as its disk (a 0.3 sigma deep cut of R = 0.75: disk diameter 0.92 * 2R)
    base_s = ws[rows_s[-1] - 2] / ws.max()
    base_f = wf[rows_f[-1] - 2] / wf.max()
    assert base_s < 0.3 and base_f > 0.75, (base_s, base_f)
    # and it is flatter: height / width of the silhouette (the sphere's is 1)
    assert len(rows_s) / ws.max() == pytest.approx(1.0, abs=0.05)
    assert len(rows_f) / wf.max() < 0.9


def _section_line(panel: np.ndarray) -> np.ndarray:
    """Mask of the black cut line of the section panel (the mesh edges are dark grey)."""
    return (panel.max(axis=2) < 20)


def test_section_shows_an_inverted_bottom(rendered):
    """From outside, the mirror-buckled and the flattened shells look alike; in the section
    the cut through the inverted bottom rises into the shell at the centre, while the
    flattened bottom stays at the contact plane."""
    drop = {}
    for name in ("sphere", "flat", "inverted"):
        line = _section_line(_views(rendered[name][1])["section"])
        line[:30] = False                                        # the panel label
        rows, cols = np.nonzero(line)
        assert len(rows) > 100, name
        mid = int(np.median(cols))
        centre_rows = np.flatnonzero(line[:, mid - 2:mid + 3].any(axis=1))
        # how far the lowest point of the cut lies below the cut at the centre line
        drop[name] = (rows.max() - centre_rows.max()) / (rows.max() - rows.min())
    assert drop["sphere"] < 0.03 and drop["flat"] < 0.03
    # the reflected cap rises 0.3 sigma above its rim in a shell 1.5 - 0.3 sigma high
    assert drop["inverted"] == pytest.approx(0.3 / 1.2, abs=0.05), drop
    # the outside views cannot tell the inverted from the flattened shell this well
    side_f = _side_silhouette(_views(rendered["flat"][1])["side"])
    side_i = _side_silhouette(_views(rendered["inverted"][1])["side"])
    assert abs(len(np.flatnonzero(side_f)) - len(np.flatnonzero(side_i))) <= 3


def test_camera_is_consistent_across_panels(rendered):
    """Same scale in every panel: the sphere is as wide seen from the side as from above."""
    views = _views(rendered["sphere"][1])
    width = {}
    for name in ("top", "bottom"):
        nonwhite = (views[name] < 235).any(axis=2)
        nonwhite[:30] = False
        cols = np.flatnonzero(nonwhite.any(axis=0))
        width[name] = cols[-1] - cols[0] + 1
    width["side"] = _side_silhouette(views["side"]).max()
    assert max(width.values()) - min(width.values()) <= 4, width


def test_views_look_from_the_right_sides(mesh812):
    """Colour the bottom cap of the sphere yellow (per-face scalar 1, elsewhere 0): the bottom
    view must show it as a central disk, the top view not at all, the side view only at
    the bottom of the silhouette."""
    x = initial_positions(mesh812)
    z0 = x[:, 2].min()
    cap = np.all(x[mesh812.faces, 2] < z0 + 0.4, axis=1).astype(float)
    img = render_views(None, x, mesh812.faces, cap, "bottom cap", show_edges=False)
    views = _views(img)

    def yellow(panel):
        p = panel.astype(int)
        # yellow, also where shaded: red and green well above blue (viridis' purple end
        # has blue above red)
        return (p[..., 0] - p[..., 2] > 40) & (p[..., 1] - p[..., 2] > 40)

    assert yellow(views["top"]).sum() == 0
    yb = yellow(views["bottom"])
    assert yb.sum() > 0.3 * _coloured(views["bottom"]).sum()
    rows, cols = np.nonzero(yb)
    h, w = yb.shape
    assert abs(rows.mean() - h / 2) < 0.05 * h and abs(cols.mean() - w / 2) < 0.05 * w
    ys = yellow(views["side"])
    rows_shell = np.flatnonzero(_coloured(views["side"]).any(axis=1))
    rows_y = np.flatnonzero(ys.any(axis=1))
    assert len(rows_y) > 0
    # the yellow rows are the lowest ~ 0.4 / 1.5 of the silhouette
    assert rows_y.min() > rows_shell.min() + 0.6 * (rows_shell.max() - rows_shell.min())


def test_per_face_scalars_and_no_file(tmp_path, mesh92):
    x = _flatten_bottom(initial_positions(mesh92), 0.2)
    _, cd = shell_fields(x, mesh92, Cb=1.0)
    img = render_views(None, x, mesh92.faces, cd["bending_energy"], "bending energy (eps)",
                       window_size=(600, 300))
    assert img.shape == (300, 600, 3)
    assert not list(tmp_path.iterdir())
    assert img.astype(float).std() > 10.0


def test_bad_input_shapes(mesh92):
    x = initial_positions(mesh92)
    with pytest.raises(ValueError, match="scalars must have N = 92"):
        render_views(None, x, mesh92.faces, np.zeros(7), "z")
    with pytest.raises(ValueError, match="positions"):
        render_views(None, x[:, :2], mesh92.faces, x[:, 2], "z")


def test_constant_and_nan_scalars_render(mesh92):
    x = initial_positions(mesh92)
    s = np.ones(mesh92.N)
    s[:5] = np.nan
    img = render_views(None, x, mesh92.faces, s, "constant", window_size=(600, 300))
    assert img.astype(float).std() > 5.0


def test_no_opengl_gives_clear_error(monkeypatch, mesh92):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("VTK_DEFAULT_OPENGL_WINDOW", raising=False)
    monkeypatch.setattr(render.sys, "platform", "linux")
    monkeypatch.setattr(render.ctypes.util, "find_library", lambda name: None)
    x = initial_positions(mesh92)
    with pytest.raises(RuntimeError, match="cannot render off-screen"):
        render_views(None, x, mesh92.faces, x[:, 2], "z")
