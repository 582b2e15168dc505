"""Pictures: rendered offscreen for real, then read back pixel by pixel.

Every picture is rendered unlit where colours are checked, so a pixel inside a surface of one
colour has exactly that colour; 3-D points are mapped to pixels with the picture's own camera.
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest

from edgelbp.mesh import topology
from edgelbp.rings import edge_lbp, ring_geometry
from edgelbp.synthetic import grid_mesh
from edgelbp.viz import colors as C
from edgelbp.viz import plots, render, scene

SIZE = (320, 240)
TOP = {"direction": (0.0, 0.0, -1.0), "up": (0.0, 1.0, 0.0)}


def _stripes(v: np.ndarray, period: float = 6.0) -> np.ndarray:
    return (np.sin(2 * np.pi * v[:, 0] / period) > 0).astype(float)


@pytest.fixture(scope="module")
def grid():
    """A flat 36 x 36 grid (a boundary: its rim is not admissible) with a stripe pattern."""
    v, f = grid_mesh(36, 36)
    grey = 0.15 + 0.7 * _stripes(v)
    colors = np.column_stack([grey, grey, grey])
    h = grey * 100
    result = edge_lbp(v, f, h, radius=2.5, rings=3, samples=12)
    assert 0 < result.n_admissible < len(v)
    return v, f, colors, h, result


def _neighbours(n: int, faces: np.ndarray) -> list[set[int]]:
    out: list[set[int]] = [set() for _ in range(n)]
    for a, b, c in faces:
        out[a] |= {b, c}
        out[b] |= {a, c}
        out[c] |= {a, b}
    return out


def _pixels(picture, points) -> np.ndarray:
    pix, depth = picture.panels[0].project(points)
    assert np.all(depth > 0)
    return np.rint(pix).astype(int)


def _present(image: np.ndarray, rgb, tol: int = 2) -> int:
    target = C.to_uint8(rgb)
    return int(np.all(np.abs(image.astype(int) - target) <= tol, axis=-1).sum())


# --- colours -------------------------------------------------------------------------------


def test_code_table_samples_the_perceptual_colormap():
    import matplotlib

    table = C.code_table(15)
    assert table.shape == (16, 3)
    expected = np.asarray(matplotlib.colormaps["viridis"](np.arange(16) / 15))[:, :3]
    np.testing.assert_allclose(table, expected)
    # Distinct colours, none of them the grey of the non-admissible vertices.
    assert len(np.unique(C.to_uint8(table), axis=0)) == 16
    assert np.min(np.abs(table - np.array(C.NOT_ADMISSIBLE_GREY)).max(axis=1)) > 0.1


def test_code_colors_grey_for_not_admissible_and_errors():
    out = C.code_colors(np.array([-1, 0, 15]), 15)
    np.testing.assert_allclose(out[0], C.NOT_ADMISSIBLE_GREY)
    np.testing.assert_allclose(out[1:], C.code_table(15)[[0, 15]])
    with pytest.raises(ValueError, match="outside -1..15"):
        C.code_colors(np.array([16]), 15)
    with pytest.raises(ValueError, match="perceptual"):
        C.code_table(15, "jet")


# --- the codes picture ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def codes_picture(grid):
    v, f, _, _, result = grid
    return render.render_codes(
        v, f, result, ring=3, size=SIZE, shading="unlit", legend=False, **TOP
    )


def test_codes_picture_size_and_not_blank(codes_picture):
    assert codes_picture.size == SIZE
    assert codes_picture.image.shape == (SIZE[1], SIZE[0], 3)
    assert codes_picture.image.std() > 20


def test_codes_picture_shows_the_colormap_where_there_are_codes_and_grey_elsewhere(
    grid, codes_picture
):
    v, f, _, _, result = grid
    codes = result.values[:, 2]
    table = C.to_uint8(C.code_table(12))
    grey = C.to_uint8(C.NOT_ADMISSIBLE_GREY)
    nbrs = _neighbours(len(v), f)
    # Vertices whose whole neighbourhood has their code: the pixel on them has its colour.
    uniform = np.array([all(codes[j] == codes[i] for j in nbrs[i]) for i in range(len(v))])
    topo = topology(v, f)
    rim = np.zeros(len(v), bool)
    rim[topo.edges[topo.boundary_edges].ravel()] = True  # on the silhouette: mixed pixels
    uniform &= ~rim
    pix = _pixels(codes_picture, v)
    image = codes_picture.image.astype(int)
    checked = {"code": 0, "grey": 0}
    for i in np.flatnonzero(uniform):
        col, row = pix[i]
        if not (0 <= row < SIZE[1] and 0 <= col < SIZE[0]):
            continue
        expected = grey if codes[i] < 0 else table[codes[i]]
        assert np.abs(image[row, col] - expected).max() <= 2, (i, codes[i], image[row, col])
        checked["grey" if codes[i] < 0 else "code"] += 1
    assert checked["code"] > 50 and checked["grey"] > 50
    # Every code that covers a neighbourhood appears in the picture.
    for m in np.unique(codes[uniform & (codes >= 0)]):
        assert _present(codes_picture.image, C.code_table(12)[m]) > 0


def test_codes_picture_with_legend_keeps_the_size(grid):
    v, f, _, _, result = grid
    picture = render.render_codes(v, f, result, size=(300, 200), shading="lit", **TOP)
    assert picture.size == (300, 200)
    legend = picture.image[:, picture.panels[0].width :]
    for rgb in C.code_table(12):  # every swatch of the legend
        assert _present(legend, rgb, tol=3) > 0
    assert _present(legend, C.NOT_ADMISSIBLE_GREY, tol=3) > 0


# --- the rings picture ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def rings_case(grid):
    v, f, colors, h, _ = grid
    centre = 18 * 36 + 18
    geometry = ring_geometry(v, f, h + 0.01 * v[:, 1], centre, radius=4.0, rings=3, samples=12)
    assert geometry.admissible and geometry.bits.any() and (~geometry.bits).any()
    s = scene.rings_scene(v, f, geometry, colors)
    picture = render.render_scene(s, SIZE, shading="unlit")
    return geometry, s, picture


def test_rings_scene_holds_every_ring_sample_and_start(rings_case):
    geometry, s, _ = rings_case
    per_sphere = scene.spheres(np.zeros((1, 3)), 1.0, (0, 0, 0)).n_faces
    for k in range(3):
        ring = s.shapes[f"ring{k + 1}"]
        line = np.asarray(geometry.polylines[k])
        segments = np.linalg.norm(np.roll(line, -1, axis=0) - line, axis=1) > 1e-9
        assert ring.n_faces == 2 * 8 * segments.sum()  # one tube per (non-empty) segment
        samples = s.shapes[f"samples{k + 1}"]
        assert samples.n_faces == 12 * per_sphere
        bit_colours = samples.colors.reshape(12, -1, 3)[:, 0]
        np.testing.assert_allclose(bit_colours, C.bit_colors(geometry.bits[k]))
    assert s.shapes["start"].n_faces == 3 * per_sphere


def test_rings_picture_shows_bits_start_and_rings(rings_case):
    geometry, s, picture = rings_case
    assert picture.size == SIZE and picture.image.std() > 20
    assert _present(picture.image, C.BIT_COLORS[0]) > 20
    assert _present(picture.image, C.BIT_COLORS[1]) > 20
    assert _present(picture.image, C.RING_COLOR, tol=3) > 100
    # The start marker sits at the first point of the largest ring, in red.
    start = np.asarray(geometry.polylines[-1][0]) + geometry.normal * geometry.radii[-1] / 75
    col, row = _pixels(picture, start[None])[0]
    patch = picture.image[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3).astype(int)
    assert np.abs(patch - C.to_uint8(C.START_COLOR)).max(axis=1).min() <= 2


def test_rings_scene_refuses_a_vertex_that_is_not_admissible(grid):
    v, f, colors, h, _ = grid
    geometry = ring_geometry(v, f, h, 0, radius=4.0, rings=3, samples=12)
    with pytest.raises(ValueError, match="not admissible"):
        scene.rings_scene(v, f, geometry, colors)


# --- the start-point field -----------------------------------------------------------------


def test_arrow_field_one_arrow_per_admissible_vertex_toward_its_start(grid):
    v, f, _, _, result = grid
    field = scene.arrow_field(v, f, result.start, result.admissible)
    assert field.n_arrows == result.n_admissible
    assert field.shape.n_faces == 3 * field.n_arrows
    assert field.shape.n_vertices == 7 * field.n_arrows
    np.testing.assert_array_equal(field.vertices, np.flatnonzero(result.admissible))
    towards = result.start[field.vertices] - v[field.vertices]
    assert np.all(np.sum(field.directions * towards, axis=1) > 0)
    np.testing.assert_allclose(np.linalg.norm(field.directions, axis=1), 1.0)
    # Each glyph's tip is ``length`` along its direction from its tail.
    tips = field.shape.vertices.reshape(-1, 7, 3)[:, 6]
    tails = 0.5 * (
        field.shape.vertices.reshape(-1, 7, 3)[:, 0] + field.shape.vertices.reshape(-1, 7, 3)[:, 1]
    )
    np.testing.assert_allclose(
        np.sum((tips - tails) * field.directions, axis=1), field.length, rtol=1e-9
    )


def test_field_picture_of_a_mesh_and_two_simplified_copies(grid):
    v, f, colors, h, result = grid
    meshes, results = [(v, f, colors)], [result]
    for n in (520, 260):
        sv, sf, sc = render.simplify(v, f, colors, n)
        assert abs(len(sv) - n) < 0.2 * n
        assert sc is not None and sc.shape == (len(sv), 4)
        sh = 100 * (sc[:, 0] > 0.5)
        meshes.append((sv, sf, sc))
        results.append(edge_lbp(sv, sf, sh, radius=2.5, rings=3, samples=12))
    picture = render.render_field(meshes, results, size=(480, 200), shading="unlit")
    assert picture.size == (480, 200) and len(picture.panels) == 3
    for info, res, panel in zip(picture.info, results, picture.panels, strict=True):
        assert info["n_arrows"] == res.n_admissible > 0
        part = picture.image[panel.y : panel.y + panel.height, panel.x : panel.x + panel.width]
        assert _present(part, C.ARROW_COLOR) > 30
    caption = picture.image[: picture.panels[0].y]
    assert caption.min() < 128  # the vertex counts are written above the panels


# --- interactive viewer state --------------------------------------------------------------


def test_codes_keys_switch_ring_and_toggle_colours(grid):
    v, f, colors, _, result = grid
    keys = render.CodesKeys(result.values, result.samples, colors, ring=3)
    np.testing.assert_allclose(keys.colors(), C.code_colors(result.values[:, 2], 12))
    keys.step(1)
    assert keys.ring == 1
    keys.step(-1)
    assert keys.ring == 3
    keys.select(2)
    np.testing.assert_allclose(keys.colors(), C.code_colors(result.values[:, 1], 12))
    assert "original" in keys.toggle()
    np.testing.assert_allclose(keys.colors(), colors)
    keys.select(1)  # choosing a ring shows codes again
    np.testing.assert_allclose(keys.colors(), C.code_colors(result.values[:, 0], 12))


# --- the command ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def grid_ply(tmp_path_factory, grid):
    import plyfile

    v, f, colors, _, _ = grid
    vertex = np.empty(len(v), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("red", "u1"),
                                     ("green", "u1"), ("blue", "u1")])  # fmt: skip
    vertex["x"], vertex["y"], vertex["z"] = v.T
    rgb = C.to_uint8(colors)
    vertex["red"], vertex["green"], vertex["blue"] = rgb.T
    face = np.empty(len(f), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = f
    path = tmp_path_factory.mktemp("viz") / "grid.ply"
    plyfile.PlyData(
        [plyfile.PlyElement.describe(vertex, "vertex"), plyfile.PlyElement.describe(face, "face")]
    ).write(str(path))
    return path


@pytest.mark.parametrize("picture", ["codes", "rings", "field"])
def test_view_command_renders_each_picture(tmp_path, grid_ply, picture, capsys):
    from PIL import Image

    from edgelbp.cli import main

    out = tmp_path / f"{picture}.png"
    argv = ["view", str(grid_ply), "--picture", picture, "--png", str(out), "--size", "240x180"]
    argv += ["--radius", "2.5", "--rings", "3", "--samples", "12"]
    if picture == "field":
        argv += ["--targets", "600", "300"]
    assert main(argv) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out} (240x180)")
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (180, 240, 3) and image.std() > 10
    assert main(argv) == 2  # the PNG exists now: no silent overwrite
    assert "exists already" in capsys.readouterr().err


def test_view_command_without_a_display_says_to_use_png(grid_ply, monkeypatch, capsys):
    from edgelbp.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(grid_ply)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--png" in err[0]


# --- plots -----------------------------------------------------------------------------------


def _figure_pixels(fig) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(plots.figure_png(fig))).convert("RGB"))


@pytest.fixture(scope="module")
def retrieval_case():
    from edgelbp.retrieval import evaluate

    rng = np.random.default_rng(1)
    labels = np.repeat(["a", "b", "c"], 6)
    x = rng.normal(size=(18, 2)) + 3 * (np.arange(18) // 6)[:, None]
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    noisy = d + rng.random(d.shape)
    results = {"edgelbp": evaluate(d, labels), "meshlbp": evaluate(noisy, labels)}
    return results, {"edgelbp": d, "meshlbp": noisy}, labels


def test_plots_draw_in_the_method_colours(retrieval_case, tmp_path):
    results, distances, labels = retrieval_case
    fig = plots.plot_pr_curves(results, title="PR")
    lines = fig.axes[0].get_lines()
    assert [ln.get_color() for ln in lines] == [plots.METHOD_COLORS["edgelbp"],
                                                plots.METHOD_COLORS["meshlbp"]]  # fmt: skip
    np.testing.assert_allclose(lines[0].get_ydata(), results["edgelbp"].precision)
    out = plots.save_figure(plots.plot_results(results, distances, labels), tmp_path / "r.png")
    assert out.stat().st_size > 1000


def test_tier_image_black_red_blue(retrieval_case):
    from edgelbp.retrieval import tier_image

    _, distances, labels = retrieval_case
    pixels = _figure_pixels(plots.plot_tier_image(distances["edgelbp"], labels))
    for colour in plots.TIER_COLORS[1:]:
        rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
        assert np.all(np.abs(pixels.astype(int) - rgb) <= 3, axis=-1).sum() > 20, colour
    # A precomputed tier image draws the same.
    same = _figure_pixels(plots.plot_tier_image(tier_image(distances["edgelbp"], labels)))
    assert same.shape[0] > 100
    with pytest.raises(ValueError, match="0..3"):
        plots.plot_tier_image(distances["edgelbp"])


def test_confusion_and_robustness_plots(retrieval_case):
    results, _, _ = retrieval_case
    fig = plots.plot_confusion(results["meshlbp"], title="NN")
    shown = fig.axes[0].images[0].get_array()
    np.testing.assert_array_equal(shown, results["meshlbp"].confusion)
    d = {"edgelbp": np.array([[0.1, 0.2], [0.15, 0.3]]), "meshlbp": np.array([[0.3, 0.5]] * 2)}
    fig = plots.plot_robustness(["16K", "8K"], d)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), [0.125, 0.25])
    with pytest.raises(ValueError, match="levels"):
        plots.plot_robustness(["16K"], d)


def test_lit_shading_keeps_faces_towards_the_camera_bright():
    v, f = grid_mesh(4, 4)
    shape = scene.mesh_shape(v, f, (0.5, 0.5, 0.5))
    lit = render.shade(shape, (0, 0, -1), (0, 1, 0))
    assert np.all(lit.colors <= shape.colors + 1e-12)
    assert np.all(lit.colors >= 0.9 * shape.colors)


def test_pictures_never_overwrite_without_force(tmp_path, codes_picture):
    out = codes_picture.save(tmp_path / "a.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="exists already"):
        codes_picture.save(out)
    codes_picture.save(out, force=True)
    assert os.path.getsize(out) > 500
