"""The 1:1 cutting template (`boomerang_jax.cutting_template`): true scale, the model's planform,
the marks where the design puts them, SVG and DXF that agree, and clear errors.

Every check compares the template with the design's own numbers (planform area, blade
tips and elements, mass properties, ballast, section properties) or the written files
with each other; nothing here flies a boomerang."""

import math
import os
import re
import xml.etree.ElementTree as ET

import equinox as eqx
import ezdxf
import matplotlib.image
import numpy as np
import pytest
from ezdxf import bbox
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull, Delaunay

import boomerang_jax as bj
from boomerang_jax import cutting_template, geometry
from boomerang_jax.cutting_template import (
    SCALE_BAR_MM,
    polygon_area,
    section_shape,
    template_geometry,
    write_template,
)
from boomerang_jax.design_io import save_design
from boomerang_jax.mass import section_properties
from boomerang_jax.units import DEGREE
from boomerang_jax.validation import DesignError

BUILTIN = ["vassberg_v", "sport_twoarm", "tri_blade", "idealised_pair"]
DESIGNS = BUILTIN + ["tri_blade_left", "optimised"]
MIRROR = np.array([1.0, -1.0])
SVG = "{http://www.w3.org/2000/svg}"


def _optimised(folder):
    """A design as `boomerang optimize` leaves it: a changed planform (per-blade chords,
    tapers, sweeps, offsets, root radii, twist, dihedral) with ballast, written with
    `save_design` (the studies' writer) and read back with `load_design`."""
    base = bj.load_design("sport_twoarm")
    planform = bj.Planform(
        span=[0.28, 0.31],
        root_chord=[0.056, 0.047],
        taper=[0.72, 0.86],
        arm_angle=[88 * DEGREE, -93 * DEGREE],
        sweep=[31 * DEGREE, -43 * DEGREE],
        offset=[0.004, -0.003],
        root_radius=[0.006, 0.009],
        twist=[-1.5 * DEGREE, 0.5 * DEGREE],
        dihedral=[2.0 * DEGREE, 0.0],
    )
    ballast = bj.Ballast(mass=[0.004, 0.0025], position=[[0.12, 0.21, 0.0], [0.15, -0.19, 0.0]])
    design = eqx.tree_at(lambda d: (d.planform, d.ballast), base, (planform, ballast))
    path = save_design(design, folder / "optimised.toml", description="optimised (test)")
    return bj.load_design(path)


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    """Every design the template must draw: the built-ins, a left-handed one read from a
    file (``handedness = "left"``) and an optimised one read from a file."""
    folder = tmp_path_factory.mktemp("designs")
    found = {name: bj.load_design(name) for name in BUILTIN}
    left = save_design(found["tri_blade"].mirrored(), folder / "tri_blade_left.toml")
    found["tri_blade_left"] = bj.load_design(left)
    found["optimised"] = _optimised(folder)
    assert found["tri_blade_left"].handedness == -1
    return found


@pytest.fixture(scope="module")
def written(designs, tmp_path_factory):
    """Each design's files (svg, dxf, png), written once: ``written(name) -> {fmt: Path}``."""
    folder = tmp_path_factory.mktemp("templates")
    cache = {}

    def files(name):
        if name not in cache:
            paths = write_template(designs[name], folder / name)
            cache[name] = {p.suffix[1:]: p for p in paths}
        return cache[name]

    return files


# --- helpers: independent geometry ---------------------------------------------------------
def _distance_to_loop(points, loop):
    """Distance (mm) of each point ``(k, 2)`` from the closed polyline ``loop``."""
    a, b = loop, np.roll(loop, -1, axis=0)
    d = b - a
    rel = points[:, None, :] - a[None]
    t = np.clip(np.sum(rel * d, -1) / np.sum(d * d, -1), 0.0, 1.0)
    return np.min(np.linalg.norm(rel - t[..., None] * d, axis=-1), axis=1)


def _arms_mm(design):
    """Per blade, in mm: root, unit direction, unit chord direction (leading edge first),
    tip, plan length, root and tip chords, from `boomerang_jax.geometry` and the planform."""
    p = design.planform
    lines = geometry.blade_lines(p, design.handedness)
    root = np.asarray(lines.root) * 1e3
    tip = np.asarray(geometry.blade_tips(p, design.handedness)) * 1e3
    root_chord = np.asarray(p.root_chord) * 1e3
    return (
        root,
        np.asarray(lines.direction),
        np.asarray(lines.chord_dir),
        tip,
        np.linalg.norm(tip - root, axis=1),
        root_chord,
        root_chord * np.asarray(p.taper),
    )


def _corners_lost(root_chord, tip_chord, length):
    """Area (mm^2) a tapered strip's tip loses when its two corners, of interior angle
    ``theta = pi/2 + atan((c_root - c_tip) / (2 L))``, are rounded with radius
    ``r = c_tip / 2``: ``2 r^2 (cot(theta/2) - (pi - theta) / 2)`` (a square tip:
    ``(1 - pi/4) c_tip^2 / 2``)."""
    theta = np.pi / 2 + np.arctan((root_chord - tip_chord) / (2.0 * length))
    return 2.0 * (tip_chord / 2) ** 2 * (1.0 / np.tan(theta / 2) - (np.pi - theta) / 2)


# --- the outline ------------------------------------------------------------------------------
def test_idealised_pair_outline_area_is_true_scale(designs):
    """Two untapered radial blades, 2 x 12 in by 2 in: the outline is that stick with a
    semicircle on each end, S - (1 - pi/4) C^2 with S = design.planform_area() = 48 in^2.
    Tolerance: each quarter-circle is drawn as 16 chords, which cut off
    16 r^2 (theta - sin theta) / 2 with theta = pi/32: 3.3 mm^2 for the four of them."""
    design = designs["idealised_pair"]
    g = template_geometry(design)
    chord = float(design.planform.root_chord[0]) * 1e3
    expected = float(design.planform_area()) * 1e6 - (1.0 - math.pi / 4.0) * chord**2
    theta = math.pi / 32
    chords_cut = 4 * 16 * (chord / 2) ** 2 * (theta - math.sin(theta)) / 2
    assert polygon_area(g.outline) == pytest.approx(expected - chords_cut, abs=0.1)
    assert abs(polygon_area(g.outline) - expected) < 4.0
    assert float(design.planform_area()) * 1e6 == pytest.approx(48 * 25.4**2)


@pytest.mark.parametrize("name", DESIGNS)
def test_outline_is_the_models_strips_with_rounded_tips(designs, name):
    """On a 0.4 mm grid, against strips built here from the planform's definition and
    the convex hull of the root edges (scipy): the outline holds nothing outside them and
    misses of them only the tip corners, as much area as rounding both corners of each
    tip with radius c_tip/2 takes (`_corners_lost`; to 3%, the grid's resolution of those
    slivers). Its area then accounts for `Design.planform_area` S exactly: S - (the
    strips' overlap, counted twice in S) + (the hub fill) - (the tip corners) is the
    outline's area, to 0.1% of S (the grid's resolution of those small regions; 0.03%
    seen)."""
    design = designs[name]
    g = template_geometry(design)
    root, u, t, tip, length, c_root, c_tip = _arms_mm(design)
    h = 0.4
    corners = np.concatenate(
        [
            end + sign * c[:, None] / 2 * t
            for end, c in [(root, c_root), (tip, c_tip)]
            for sign in (-1, 1)
        ]
    )
    lo, hi = corners.min(axis=0) - 2.0, corners.max(axis=0) + 2.0
    xs = np.arange(lo[0], hi[0], h) + h * 0.3183
    ys = np.arange(lo[1], hi[1], h) + h * 0.2718
    points = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    in_outline = MplPath(g.outline).contains_points(points)

    rel = points[None] - root[:, None]
    s = np.einsum("bni,bi->bn", rel, u)
    n = np.einsum("bni,bi->bn", rel, t)
    chord = c_root[:, None] + (c_tip - c_root)[:, None] * s / length[:, None]
    in_strip = (s >= 0) & (s <= length[:, None]) & (np.abs(n) <= chord / 2)
    ends = np.concatenate([root + c_root[:, None] / 2 * t, root - c_root[:, None] / 2 * t])
    in_hub = np.zeros(len(points), dtype=bool)
    if np.linalg.matrix_rank(ends[1:] - ends[0], tol=1e-6) == 2:  # not a line (the stick)
        hull = ConvexHull(ends)
        in_hub = Delaunay(ends[hull.vertices]).find_simplex(points) >= 0
    in_model = in_strip.any(axis=0) | in_hub

    assert not np.any(in_outline & ~in_model)
    cut = in_model & ~in_outline
    tip_zone = in_strip & (s > length[:, None] - c_tip[:, None] / 2 - h)
    assert np.all(tip_zone.any(axis=0)[cut])
    cut_area = cut.sum() * h * h
    assert cut_area == pytest.approx(np.sum(_corners_lost(c_root, c_tip, length)), rel=0.03)

    overlap = np.clip(in_strip.sum(axis=0) - 1, 0, None).sum() * h * h
    hub_fill = (in_hub & ~in_strip.any(axis=0)).sum() * h * h
    S = float(design.planform_area()) * 1e6
    assert polygon_area(g.outline) == pytest.approx(S - overlap + hub_fill - cut_area, rel=1e-3)
    assert g.holes == ()


@pytest.mark.parametrize("name", DESIGNS)
def test_outline_reaches_the_blade_tips(designs, name):
    """Each tip of `geometry.blade_tips` (m -> mm) lies on the outline and nothing of the
    outline reaches further along that arm: the span is the model's, at true scale."""
    design = designs[name]
    g = template_geometry(design)
    root, u, _, tip, *_ = _arms_mm(design)
    assert np.all(_distance_to_loop(tip, g.outline) < 1e-6)
    reach = g.outline @ u.T  # (vertices, blades)
    np.testing.assert_allclose(reach.max(axis=0), np.einsum("bi,bi->b", tip, u), atol=1e-6)


@pytest.mark.parametrize("name", DESIGNS)
def test_blade_elements_lie_inside_the_outline(designs, name):
    """Every blade element the model flies (`Design.elements`, from the CG) lies inside
    the outline (the outermost, at 0.995 of the span for 16 elements, 0.5 mm from the
    rounded tip)."""
    design = designs[name]
    g = template_geometry(design)
    cg = np.asarray(design.mass_properties().cg)
    for n in (4, 8, 16):
        position = (np.asarray(design.elements(n).position) + cg)[..., :2].reshape(-1, 2) * 1e3
        assert MplPath(g.outline).contains_points(position).all()
        assert _distance_to_loop(position, g.outline).min() > 0.1


@pytest.mark.parametrize("name", DESIGNS)
def test_leading_edges_meet_the_air_first(designs, name):
    """Each arm's leading-edge segments lie on the side its reference line moves toward
    as the boomerang spins about its CG (counter-clockwise seen from the upper surface,
    +z, if right-handed; clockwise if left-handed), the trailing edges on the other; both
    are parts of the outline, and long: most of each side of the strip."""
    design = designs[name]
    g = template_geometry(design)
    root, u, _, tip, length, *_ = _arms_mm(design)
    cg = np.asarray(design.mass_properties().cg)[:2] * 1e3
    for i in range(design.planform.n_blades):
        for edges, sign in [(g.leading_edges[i], 1.0), (g.trailing_edges[i], -1.0)]:
            assert np.sum(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)) > 0.5 * length[i]
            middle = edges.mean(axis=1)
            assert np.all(_distance_to_loop(middle, g.outline) < 1e-6)
            on_line = root[i] + np.clip((middle - root[i]) @ u[i], 0, None)[:, None] * u[i]
            arm = on_line - cg
            velocity = design.handedness * np.stack([-arm[:, 1], arm[:, 0]], -1)  # omega z x r
            far = np.linalg.norm(arm, axis=1) > 5.0
            side = np.einsum("ki,ki->k", middle - on_line, velocity)
            assert far.any() and np.all(sign * side[far] > 0)


@pytest.mark.parametrize("name", ["vassberg_v", "tri_blade", "optimised"])
def test_left_handed_outline_is_the_mirror_image(designs, name):
    """The mirrored design's outline, edges, CG and ballast are the right-handed ones with
    y -> -y (as point sets: the mirror reverses the loop's sense)."""
    right = template_geometry(designs[name])
    left = template_geometry(designs[name].mirrored())
    assert left.handedness == -right.handedness
    assert polygon_area(left.outline) == pytest.approx(polygon_area(right.outline), rel=1e-9)
    assert np.all(_distance_to_loop(right.outline * MIRROR, left.outline) < 1e-6)
    assert np.all(_distance_to_loop(left.outline * MIRROR, right.outline) < 1e-6)
    for a, b in [
        (left.leading_edges, right.leading_edges),
        (left.trailing_edges, right.trailing_edges),
    ]:
        for mine, theirs in zip(a, b, strict=True):
            np.testing.assert_allclose(
                np.sort((mine * MIRROR).reshape(-1, 2), axis=0),
                np.sort(theirs.reshape(-1, 2), axis=0),
                atol=1e-9,
            )
    np.testing.assert_allclose(left.cg, right.cg * MIRROR, atol=1e-9)
    np.testing.assert_allclose(left.ballast, right.ballast * MIRROR, atol=1e-9)


@pytest.mark.parametrize("name", BUILTIN)
def test_section_sketch_is_the_modelled_section(designs, name):
    """The section sketch is the flat-bottomed section the mass model integrates: its area
    is `mass.section_properties`' closed form ``area_ratio * t c^2``, it is ``t c`` thick
    at ``max_thickness_x``; on the template it is drawn at 1:1 for arm 1's root chord."""
    design = designs[name]
    airfoil = design.airfoil
    ratio, x_max = float(airfoil.thickness_ratio), float(airfoil.max_thickness_x)
    shape = section_shape(airfoil, 1.0, points=801)
    expected = float(section_properties(airfoil).area_ratio) * ratio
    assert polygon_area(shape) == pytest.approx(expected, rel=1e-5)
    assert shape[:, 1].min() == 0.0
    assert shape[:, 1].max() == pytest.approx(ratio, rel=1e-5)
    assert shape[np.argmax(shape[:, 1]), 0] == pytest.approx(x_max, abs=3e-3)
    sketch = template_geometry(design).section
    chord = float(design.planform.root_chord[0]) * 1e3
    np.testing.assert_allclose(np.ptp(sketch, axis=0), [chord, ratio * chord], rtol=1e-3)


# --- the files ------------------------------------------------------------------------------
def _svg(path):
    """``(width_mm, height_mm, mm per SVG unit, {id: element})`` of a written SVG."""
    root = ET.parse(path).getroot()
    width, height = root.get("width"), root.get("height")
    assert width.endswith("mm") and height.endswith("mm")
    _, _, view_width, view_height = (float(v) for v in root.get("viewBox").split())
    width, height = float(width[:-2]), float(height[:-2])
    scale = width / view_width
    assert height / view_height == pytest.approx(scale, rel=1e-6)  # the same on both axes
    return width, height, scale, {g.get("id"): g for g in root.iter(f"{SVG}g") if g.get("id")}


def _svg_path_points(group):
    d = group.find(f"{SVG}path").get("d")
    return np.array([float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", d)]).reshape(
        -1, 2
    )


def _svg_marks(group):
    return np.array([[float(u.get("x")), float(u.get("y"))] for u in group.iter(f"{SVG}use")])


@pytest.mark.parametrize("name", DESIGNS)
def test_svg_and_dxf_agree_at_true_scale(designs, written, name):
    """The DXF is in mm ($INSUNITS = 4) with one closed outline; the SVG's width and
    height are in mm, one SVG unit is a point (25.4/72 mm) on both axes and the page
    equals the DXF's extent to 1 mm, with everything drawn inside it; the outline's
    bounding box is the same in both files (SVG y runs down from the page's top); the
    scale bar is 100 mm long in both; the PNG preview has the page's shape."""
    files = written(name)
    doc = ezdxf.readfile(files["dxf"])
    assert doc.header["$INSUNITS"] == 4
    x0, y0, _ = doc.header["$EXTMIN"]
    x1, y1, _ = doc.header["$EXTMAX"]
    msp = doc.modelspace()
    (outline,) = msp.query('LWPOLYLINE[layer=="OUTLINE"]')
    assert outline.closed
    dxf_outline = np.array(outline.get_points("xy"))
    drawn = bbox.extents(e for e in msp if e.dxftype() != "TEXT")
    assert x0 <= drawn.extmin.x and drawn.extmax.x <= x1
    assert y0 <= drawn.extmin.y and drawn.extmax.y <= y1

    width, height, scale, groups = _svg(files["svg"])
    assert scale == pytest.approx(25.4 / 72.0, rel=1e-6)
    assert abs(width - (x1 - x0)) < 1.0 and abs(height - (y1 - y0)) < 1.0
    to_mm = lambda p: np.stack([x0 + p[:, 0] * scale, y1 - p[:, 1] * scale], -1)  # noqa: E731
    svg_outline = to_mm(_svg_path_points(groups["outline"]))
    for axis in (0, 1):
        assert svg_outline[:, axis].min() == pytest.approx(dxf_outline[:, axis].min(), abs=0.01)
        assert svg_outline[:, axis].max() == pytest.approx(dxf_outline[:, axis].max(), abs=0.01)

    bar = to_mm(_svg_path_points(groups["scale_bar"]))
    assert np.linalg.norm(bar[-1] - bar[0]) == pytest.approx(SCALE_BAR_MM, abs=0.01)
    lengths = [
        math.dist(line.dxf.start, line.dxf.end) for line in msp.query('LINE[layer=="SCALE_BAR"]')
    ]
    assert max(lengths) == pytest.approx(100.0, abs=1e-9)

    pixels = matplotlib.image.imread(files["png"]).shape
    assert pixels[1] / pixels[0] == pytest.approx(width / height, abs=2.0 / min(pixels[:2]))


@pytest.mark.parametrize("name", DESIGNS)
def test_cg_and_ballast_marks_are_where_the_design_puts_them(designs, written, name):
    """The CG mark is at `Design.mass_properties().cg` and a ballast mark at each ballast
    position (mirrored for a left-handed design, as the mass model does), in the DXF
    (mm) and the SVG (to its 6 printed decimals of a point)."""
    design = designs[name]
    files = written(name)
    cg = np.asarray(design.mass_properties().cg)[:2] * 1e3
    ballast = np.asarray(design.ballast.position)[:, :2] * 1e3
    if design.handedness < 0:
        ballast = ballast * MIRROR
    msp = ezdxf.readfile(files["dxf"]).modelspace()
    (cg_mark,) = msp.query('CIRCLE[layer=="CG"]')
    np.testing.assert_allclose(np.array(cg_mark.dxf.center)[:2], cg, atol=1e-9)
    marks = np.array([np.array(c.dxf.center)[:2] for c in msp.query('CIRCLE[layer=="BALLAST"]')])
    np.testing.assert_allclose(marks.reshape(-1, 2), ballast, atol=1e-9)

    x0, _, _ = ezdxf.readfile(files["dxf"]).header["$EXTMIN"]
    _, y1, _ = ezdxf.readfile(files["dxf"]).header["$EXTMAX"]
    _, _, scale, groups = _svg(files["svg"])
    to_mm = lambda p: np.stack([x0 + p[:, 0] * scale, y1 - p[:, 1] * scale], -1)  # noqa: E731
    np.testing.assert_allclose(to_mm(_svg_marks(groups["cg"]))[0], cg, atol=1e-3)
    if len(ballast):
        np.testing.assert_allclose(to_mm(_svg_marks(groups["ballast"])), ballast, atol=1e-3)
    else:
        assert "ballast" not in groups


def test_optimised_design_notes_its_dihedral(designs):
    """The optimised design's arm 1 has 2 deg dihedral: drawn in plan view (its tip at
    span cos(dihedral)), and the notes say how much longer its flat blank is."""
    g = template_geometry(designs["optimised"])
    longer = 0.28 * (1 - math.cos(2 * DEGREE)) * 1e3
    notes = [label.text for label in g.labels]
    assert any("Arm 1: dihedral 2.0 deg" in n and f"{longer:.1f} mm longer" in n for n in notes)
    assert not any("Arm 2: dihedral" in n for n in notes)


# --- names and bad input --------------------------------------------------------------------
def test_file_names(designs, tmp_path):
    """A folder gets files named after the design; a stem (a format's suffix dropped)
    gets its own name; the paths come back in the order of ``formats``."""
    design = designs["vassberg_v"]
    paths = write_template(design, tmp_path, formats=("png", "svg"))
    assert [p.name for p in paths] == ["vassberg_v_3d.png", "vassberg_v_3d.svg"]
    assert write_template(design, tmp_path / "new" / "plan.svg", formats="dxf") == [
        tmp_path / "new" / "plan.dxf"
    ]
    assert all(p.is_file() for p in paths)


@pytest.fixture
def no_drawing(monkeypatch):
    """Fail if the template is drawn at all."""

    def refuse(design):
        raise AssertionError("drew the template before checking the output")

    monkeypatch.setattr(cutting_template, "template_geometry", refuse)


@pytest.mark.parametrize(
    ("formats", "message"),
    [
        (("svg", "pdf"), "unknown template format 'pdf'; allowed: svg, dxf, png"),
        ((), "no template format given; allowed: svg, dxf, png"),
        ("", "no template format given; allowed: svg, dxf, png"),
    ],
)
def test_bad_format_is_refused_before_drawing(designs, tmp_path, no_drawing, formats, message):
    with pytest.raises(DesignError) as error:
        write_template(designs["tri_blade"], tmp_path / "out" / "plan", formats=formats)
    assert str(error.value) == message
    assert not (tmp_path / "out").exists()


def test_unwritable_folder_is_refused_before_drawing(designs, tmp_path, no_drawing):
    """Under a file (no folder can be made there), or a target that is a folder."""
    (tmp_path / "notes.txt").write_text("a file, not a folder")
    with pytest.raises(DesignError, match=r"^cannot create the template's folder .*notes\.txt"):
        write_template(designs["tri_blade"], tmp_path / "notes.txt" / "sub" / "plan")
    (tmp_path / "plan.dxf").mkdir()
    with pytest.raises(DesignError, match=r"^cannot write .*plan\.dxf.*: it is a folder$"):
        write_template(designs["tri_blade"], tmp_path / "plan")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "plan.dxf"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_folder_is_refused_before_drawing(designs, tmp_path, no_drawing):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(DesignError, match=r"^cannot write the template into .*locked"):
            write_template(designs["tri_blade"], folder)
    finally:
        folder.chmod(0o755)
