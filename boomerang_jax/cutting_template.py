"""Cutting templates: a boomerang's planform at true scale (1:1, millimetres).

A boomerang maker prints the template at 100% and cuts the blank along its outline.
`template_geometry` turns a `boomerang_jax.Design` into a `TemplateGeometry`: every line,
mark and label of the template in millimetres, in the planform frame of
`boomerang_jax.geometry` (x along the centreline b1, y spanwise b2, origin at the hub)
seen from the upper (curved) surface, +z toward the viewer: a right-handed boomerang spins
counter-clockwise on the page, a left-handed one (its mirror image) clockwise.
`write_template` writes it as SVG (``width`` and ``height`` in mm, the page's physical
size, so that printing at 100% gives 1:1), DXF (`ezdxf`; ``$INSUNITS`` = 4, mm; the cut
line is the closed polyline on layer ``OUTLINE``) and a PNG preview.

The outline is the planform the model flies, `boomerang_jax.geometry`'s blade strips
(each blade's mid-chord line from its root to `geometry.blade_tips`, the chord
`geometry.local_chord` normal to it, straight leading and trailing edges), joined into
one closed shape:

- each tip's two corners are rounded with radius half the tip chord, tangent to the tip
  edge and the side edges (a semicircle on an untapered tip); the tip point of the
  reference line stays on the outline, so the span is the model's;
- the elbow (or hub) is filled with the convex hull of all blades' root edges: a
  chamfered elbow for a V, a polygonal hub for a three-blader. A real V's curved inner
  edge is not modelled (`boomerang_jax.mass`) and not drawn.

Every blade element lies on a mid-chord line strictly inside its strip, so inside the
outline. The outline's area differs from `Design.planform_area` by the tip corners cut
off (at most ``(1 - pi/4) c_tip^2 / 2`` per blade) and, at the roots, by the hub fill
added and the strips' overlap (counted twice in ``planform_area``) counted once. An arm
with dihedral is drawn in plan view (its projection, as the model's elements); the
template's notes give how much longer its flat blank is.
"""

import dataclasses
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from . import geometry
from .outputs import atomic_path
from .validation import DesignError

FORMATS = ("svg", "dxf", "png")
MM_PER_M = 1000.0
MM_PER_INCH = 25.4
MM_PER_POINT = MM_PER_INCH / 72.0
SCALE_BAR_MM = 100.0

_FILLET_SEGMENTS = 16  # per rounded tip corner: a chord error of r (1 - cos(pi/64)) ~ 1e-3 r
_PROBE_MM = 1e-5  # how far off an edge the union probes for the inside of other pieces
_MARGIN_MM = 12.0  # around the drawing and the notes
_BODY_PT, _TITLE_PT, _LABEL_PT = 8.5, 12.0, 7.0  # printed font sizes
_PREVIEW_PIXELS = 2400  # the PNG preview's longest side (at most 150 dpi)


@dataclasses.dataclass(frozen=True)
class Label:
    """A text of the template: ``text`` anchored at ``(x, y)`` (mm) by ``ha``
    (left/center/right) and ``va`` (bottom/center/top), printed ``size`` points high,
    turned ``rotation`` degrees counter-clockwise about its anchor."""

    text: str
    x: float
    y: float
    size: float = _LABEL_PT
    rotation: float = 0.0
    ha: str = "center"
    va: str = "center"
    bold: bool = False
    colour: str = "black"
    boxed: bool = False  # on a background patch (over a line)


@dataclasses.dataclass(frozen=True)
class TemplateGeometry:
    """A cutting template, every coordinate in mm in the planform frame (seen from the
    upper surface; see the module notes).

    ``outline``: the cut line, a closed counter-clockwise polygon ``(n, 2)`` (first point
    not repeated); ``holes``: any inner loops of the union (clockwise; none for the
    built-in designs); ``pieces``: the convex polygons whose union ``outline`` bounds (the
    blades with rounded tips, then the elbow fill). Per arm (the design file's
    ``[[blades]]`` order): ``reference_lines`` ``(blades, 2, 2)``, mid-chord line from
    root to tip; ``leading_edges`` and ``trailing_edges``, the parts of the outline on that
    arm's leading (the edge that meets the air first as it spins: it gets the rounded
    nose) and trailing edge, ``(k, 2, 2)`` segments each; ``tip_radius`` ``(blades,)``.
    ``cg`` ``(2,)``: the centre of mass (`Design.mass_properties`); ``ballast`` ``(k, 2)``
    the ballast points and ``ballast_mass`` ``(k,)`` their masses (kg). ``spin_arc``
    ``(m, 2)`` and ``spin_head`` ``(3, 2)``: an arrow about the CG in the spin's sense.
    ``scale_bar`` ``(2, 2)``: a 100 mm bar, ``scale_ticks`` ``(k, 2, 2)`` its ticks.
    ``section`` ``(m, 2)``: the section sketch at 1:1, a closed polygon. ``labels``: the
    texts. ``page``: ``(x0, y0, x1, y1)``, the page's extent.
    """

    name: str
    handedness: int
    outline: np.ndarray
    holes: tuple[np.ndarray, ...]
    pieces: tuple[np.ndarray, ...]
    reference_lines: np.ndarray
    leading_edges: tuple[np.ndarray, ...]
    trailing_edges: tuple[np.ndarray, ...]
    tip_radius: np.ndarray
    cg: np.ndarray
    ballast: np.ndarray
    ballast_mass: np.ndarray
    spin_arc: np.ndarray
    spin_head: np.ndarray
    scale_bar: np.ndarray
    scale_ticks: np.ndarray
    section: np.ndarray
    labels: tuple[Label, ...]
    page: tuple[float, float, float, float]

    @property
    def page_size(self) -> tuple[float, float]:
        """The page's width and height (mm)."""
        x0, y0, x1, y1 = self.page
        return x1 - x0, y1 - y0


# --- plane geometry ----------------------------------------------------------------------
def polygon_area(points) -> float:
    """Signed area of the polygon ``points`` ``(n, 2)`` (shoelace; positive when
    counter-clockwise), in the square of the points' unit."""
    x, y = np.asarray(points, dtype=float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _unit(v):
    return v / np.linalg.norm(v)


def _left(v):
    return np.array([-v[1], v[0]])


def _inside(polygon, point, margin: float) -> bool:
    """Whether ``point`` is inside the convex counter-clockwise ``polygon`` by more than
    ``margin`` (distance from every edge's line)."""
    edge = np.roll(polygon, -1, axis=0) - polygon
    rel = point - polygon
    distance = (edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / np.linalg.norm(edge, axis=1)
    return bool(np.all(distance > margin))


def _clip(a, b, polygon):
    """The parameters ``(t0, t1)`` of the part of the segment ``a + t (b - a)``,
    ``0 <= t <= 1``, inside the convex counter-clockwise ``polygon`` (Cyrus-Beck), or
    ``None``."""
    t0, t1, d = 0.0, 1.0, b - a
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        normal = _left(q - p)  # points inside
        distance, rate = float(np.dot(normal, a - p)), float(np.dot(normal, d))
        if abs(rate) < 1e-14 * np.dot(normal, normal):
            if distance < 0.0:
                return None
            continue
        t = -distance / rate
        if rate > 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return t0, t1


def _convex_hull(points):
    """Convex hull of ``points`` ``(n, 2)``, counter-clockwise (`scipy.spatial.ConvexHull`,
    whose 2D vertices are in that order), or ``None`` if it has no area."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.unique(np.round(np.asarray(points, dtype=float), 9), axis=0)
    try:
        hull = points[ConvexHull(points).vertices]
    except (QhullError, ValueError):  # fewer than 3 points, or all on one line
        return None
    return hull if polygon_area(hull) >= 1e-6 else None


def _fillet(before, corner, after, radius: float, segments: int):
    """Points of the arc of ``radius`` tangent to the edges ``before -> corner`` and
    ``corner -> after`` of a convex counter-clockwise polygon, replacing ``corner``."""
    d1, d2 = _unit(corner - before), _unit(after - corner)
    turn = math.acos(float(np.clip(np.dot(d1, d2), -1.0, 1.0)))  # exterior angle
    start = corner - radius / math.tan((math.pi - turn) / 2.0) * d1
    centre = start + radius * _left(d1)
    angle0 = math.atan2(*(start - centre)[::-1])
    angles = angle0 + np.linspace(0.0, turn, segments + 1)
    return centre + radius * np.stack([np.cos(angles), np.sin(angles)], -1)


def _drop_repeats(points, labels):
    """``points`` and their edges' ``labels`` without zero-length edges."""
    keep = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1) > 1e-9
    return points[keep], [label for label, k in zip(labels, keep, strict=True) if k]


def _blade_piece(root, t, tip, root_chord, tip_chord, blade: int):
    """A blade strip with rounded tip corners: its counter-clockwise vertices (mm) and the
    label of the edge from each vertex, ``("le" | "te" | "tip" | "root", blade)``; and the
    tip radius used."""
    corners = [root - root_chord / 2 * t, tip - tip_chord / 2 * t]
    corners += [tip + tip_chord / 2 * t, root + root_chord / 2 * t]
    kinds = ["te", "tip", "le", "root"]
    if polygon_area(np.array(corners)) < 0.0:  # mirrored (left-handed): t is right of u
        corners = [corners[3], corners[2], corners[1], corners[0]]
        kinds = ["le", "tip", "te", "root"]
    # Half the tip chord, unless a span shorter than that leaves no room for the arc.
    side, tip_edge = corners[1] - corners[0], corners[2] - corners[1]
    turn = math.acos(float(np.clip(np.dot(_unit(side), _unit(tip_edge)), -1.0, 1.0)))
    room = 0.999 * float(np.linalg.norm(side)) * math.tan((math.pi - turn) / 2.0)
    radius = min(tip_chord / 2.0, room)
    arc1 = _fillet(corners[0], corners[1], corners[2], radius, _FILLET_SEGMENTS)
    arc2 = _fillet(corners[1], corners[2], corners[3], radius, _FILLET_SEGMENTS)
    points = np.vstack([corners[0], arc1, arc2, corners[3]])
    labels = [kinds[0]] + ["tip"] * (len(arc1) + len(arc2) - 1) + [kinds[2], kinds[3]]
    points, labels = _drop_repeats(points, [(kind, blade) for kind in labels])
    return points, labels, radius


def _union_boundary(pieces):
    """The parts of the convex pieces' edges that bound their union: a list of
    ``(start, end, label)``.

    Each edge is split where it enters or leaves another piece; a part is kept if a point
    just outside it (off its piece) lies in no other piece. Of edges that coincide with
    the inside on the same side, the first piece's is kept; coinciding edges with the
    inside on opposite sides lie inside the union and both go.
    """
    kept = []
    for i, (polygon, labels) in enumerate(pieces):
        for a, b, label in zip(polygon, np.roll(polygon, -1, axis=0), labels, strict=True):
            cuts = [0.0, 1.0]
            for j, (other, _) in enumerate(pieces):
                span = None if j == i else _clip(a, b, other)
                cuts += [] if span is None else list(span)
            cuts = np.unique(np.clip(cuts, 0.0, 1.0))
            d = b - a
            length = float(np.linalg.norm(d))
            outward = -_left(d) / length
            runs = []
            for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
                if (t1 - t0) * length < 1e-7:
                    continue
                middle = a + 0.5 * (t0 + t1) * d
                outside, inside = middle + _PROBE_MM * outward, middle - _PROBE_MM * outward
                if any(
                    _inside(other, outside, _PROBE_MM / 2)
                    for j, (other, _) in enumerate(pieces)
                    if j != i
                ) or any(_inside(other, inside, _PROBE_MM / 2) for other, _ in pieces[:i]):
                    continue
                if runs and abs(runs[-1][1] - t0) < 1e-12:
                    runs[-1][1] = t1
                else:
                    runs.append([t0, t1])
            kept += [(a + t0 * d, a + t1 * d, label) for t0, t1 in runs]
    return kept


def _chain(segments, tolerance: float = 1e-4):
    """Closed loops (``(n, 2)`` each, collinear points dropped) from boundary segments
    that meet end to start (within ``tolerance``, mm)."""
    starts = np.array([s for s, _, _ in segments])
    ends = np.array([e for _, e, _ in segments])
    used = np.zeros(len(segments), dtype=bool)
    loops = []
    while not used.all():
        loop = [int(np.argmin(used))]
        used[loop[0]] = True
        while np.linalg.norm(ends[loop[-1]] - starts[loop[0]]) > tolerance:
            gap = np.linalg.norm(starts - ends[loop[-1]], axis=1)
            gap[used] = np.inf
            nearest = int(np.argmin(gap))
            if gap[nearest] > tolerance:
                raise RuntimeError("the template's outline does not close (a geometry bug)")
            loop.append(nearest)
            used[nearest] = True
        points = starts[loop]
        before, after = points - np.roll(points, 1, axis=0), np.roll(points, -1, axis=0) - points
        cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
        turning = np.abs(cross) > 1e-9 * np.linalg.norm(before, axis=1) * np.linalg.norm(
            after, axis=1
        )
        loops.append(points[turning | (np.sum(before * after, axis=1) < 0.0)])
    return loops


def section_shape(airfoil, chord: float, points: int = 81) -> np.ndarray:
    """The section of ``airfoil`` for a ``chord`` (any length unit): a closed polygon
    ``(points, 2)`` of ``(x, z)``, x from the leading edge (0) to the trailing edge
    (``chord``), z up from the flat lower surface. The upper surface is the one
    `boomerang_jax.mass` takes for the mass: ``z = t c g(x / c)``,
    ``g(x) = sqrt(x (1 - x)) (1 + b x) / g_max``, the thickness ``t c`` at
    ``max_thickness_x``; the closing edge is the flat lower surface."""
    x_max, ratio = float(airfoil.max_thickness_x), float(airfoil.thickness_ratio)
    gamma = (1.0 - 2.0 * x_max) / (2.0 * x_max * (1.0 - x_max))
    b = -gamma / (1.0 + gamma * x_max)
    g_max = math.sqrt(x_max * (1.0 - x_max)) * (1.0 + b * x_max)
    x = 0.5 * (1.0 + np.cos(np.linspace(0.0, np.pi, points)))  # trailing to leading edge
    z = ratio * np.sqrt(np.clip(x * (1.0 - x), 0.0, None)) * (1.0 + b * x) / g_max
    return chord * np.stack([x, z], -1)


# --- the template ------------------------------------------------------------------------
def _readable(angle_deg: float) -> float:
    """``angle_deg`` turned by 180 deg where needed so that text reads left to right."""
    angle = (angle_deg + 180.0) % 360.0 - 180.0
    if angle > 90.0:
        angle -= 180.0
    elif angle <= -90.0:
        angle += 180.0
    return angle


def _text_width(label: Label) -> float:
    """Rough printed width (mm) of a one-line label (DejaVu Sans averages about 0.55 em)."""
    return 0.55 * len(label.text) * label.size * MM_PER_POINT


def _label_corners(label: Label) -> np.ndarray:
    """Rough corners (mm) ``(4, 2)`` of a label's printed box (see `_text_width`)."""
    width, height = _text_width(label), 1.2 * label.size * MM_PER_POINT
    x = {"left": (0.0, width), "center": (-width / 2, width / 2), "right": (-width, 0.0)}
    y = {"bottom": (0.0, height), "center": (-height / 2, height / 2), "top": (-height, 0.0)}
    box = np.array([(a, b) for a in x[label.ha] for b in y[label.va]])
    c, s = math.cos(math.radians(label.rotation)), math.sin(math.radians(label.rotation))
    return np.array([label.x, label.y]) + box @ np.array([[c, s], [-s, c]])


def _arm_labels(i, root, u, t, tip, root_chord, tip_chord):
    """Labels along arm ``i``: its name on the reference line and its leading and trailing
    edges, inside the outline where the chord leaves room, else just outside."""
    length = float(np.linalg.norm(tip - root))
    rotation = _readable(math.degrees(math.atan2(u[1], u[0])))
    at = root + 0.3 * length * u
    labels = [Label(f"arm {i + 1}", *at, size=8.0, rotation=rotation, boxed=True)]
    half_chord = 0.5 * (root_chord + 0.6 * (tip_chord - root_chord))
    inset = 2.5 + 0.5 * _LABEL_PT * MM_PER_POINT
    offset = half_chord - inset if half_chord > 2.5 * inset else half_chord + inset
    for side, text, colour in [
        (1.0, "leading edge: rounded nose", "tab:red"),
        (-1.0, "trailing edge: thinned", "tab:blue"),
    ]:
        where = root + 0.6 * length * u + side * offset * t
        labels.append(Label(text, *where, rotation=rotation, colour=colour))
    return labels


def _outline(root, t, tip, chords):
    """The outline's pieces (the rounded blade strips, then the elbow fill), its loops
    (largest first) and its boundary segments with their labels, all in mm."""
    pieces, radii = [], []
    for i in range(len(root)):
        points, labels, radius = _blade_piece(root[i], t[i], tip[i], *chords[i], i)
        pieces.append((points, labels))
        radii.append(radius)
    root_edges = np.concatenate([root + 0.5 * chords[:, :1] * t, root - 0.5 * chords[:, :1] * t])
    hub = _convex_hull(root_edges) if len(root) > 1 else None
    if hub is not None:
        pieces.append((hub, [("hub", -1)] * len(hub)))
    boundary = _union_boundary(pieces)
    loops = sorted(_chain(boundary), key=polygon_area, reverse=True)
    return [piece for piece, _ in pieces], loops, boundary, np.array(radii)


def _spin_arrow(cg, hand: int, radius: float = 14.0):
    """An arc about ``cg`` (mm) in the spin's sense (counter-clockwise on the page for a
    right-handed design) and its arrowhead; the arc leaves the upper right (lower right
    for a left-handed design) free for the CG's label."""
    angles = np.radians(np.linspace(110.0, 330.0, 45))
    arc = cg + radius * np.stack([np.cos(angles), hand * np.sin(angles)], -1)
    ahead = _unit(arc[-1] - arc[-2])
    side = 1.3 * _left(ahead)
    head = np.array(
        [arc[-1] + 2.0 * ahead, arc[-1] - 1.5 * ahead + side, arc[-1] - 1.5 * ahead - side]
    )
    label_at = cg + (radius + 3.5) * np.array(
        [math.cos(math.radians(220)), hand * math.sin(math.radians(220))]
    )
    return arc, head, Label("spin", *label_at, colour="0.35")


def _ballast_labels(ballast, masses, root, u, t):
    """A label beside each ballast mark (mm), along the nearest arm (clear of the edge
    labels at 60% span) with its mass and any height off the body plane."""
    labels = []
    for (x, y, z), m in zip(ballast, masses, strict=True):
        along = np.clip(np.einsum("bi,bi->b", np.array([x, y]) - root, u), 0.0, None)
        nearest = int(np.argmin(np.linalg.norm(root + along[:, None] * u - [x, y], axis=1)))
        height = f", z = {z:+.1f} mm" if abs(z) > 0.05 else ""
        rotation = _readable(math.degrees(math.atan2(u[nearest, 1], u[nearest, 0])))
        where = np.array([x, y]) + 5.5 * t[nearest]
        labels.append(Label(f"ballast {m * 1e3:.1f} g{height}", *where, rotation=rotation))
    return labels


def _notes(design, mass: float, ballast_mass) -> list[str]:
    """The lines of notes under the drawing."""
    hand = design.handedness
    side = "Right" if hand > 0 else "Left"
    sense = "counter-clockwise" if hand > 0 else "clockwise"
    notes = [
        f"True scale 1:1, millimetres: print at 100% (no fit to page); check the "
        f"{SCALE_BAR_MM:.0f} mm bar.",
        f"Seen from the upper (curved) surface. {side}-handed: it spins {sense} seen from "
        "this side.",
        "Cut along the black line. Red: the leading edges, which meet the air first: round "
        "the nose.",
        "Blue: the trailing edges: thin them. Dash-dot: the blade reference (mid-chord) lines.",
        "Arms are numbered in the design file's [[blades]] order.",
        "Outline: the model's blade strips, tips rounded to half the tip chord, elbow filled.",
        f"CG: the centre of mass as modelled, {mass * 1e3:.0f} g in all"
        + (", ballast included." if len(ballast_mass) else "."),
    ]
    if len(ballast_mass):
        count = len(ballast_mass)
        notes.append(
            f"Ballast: {count} point mass{'es' * (count > 1)}, {ballast_mass.sum() * 1e3:.1f} g "
            "in all, centred on the grey marks."
        )
    span = np.asarray(design.planform.span, dtype=float)
    for i, gamma in enumerate(np.asarray(design.planform.dihedral_angles, dtype=float)):
        if abs(gamma) > 1e-9:
            longer = span[i] * (1.0 - math.cos(gamma)) * MM_PER_M
            notes.append(
                f"Arm {i + 1}: dihedral {math.degrees(gamma):.1f} deg, drawn in plan view; "
                f"its flat blank is {longer:.1f} mm longer along the arm."
            )
    return notes


def _panel(design, notes, chord: float, left: float, top: float):
    """The notes' panel below the drawing, from ``(left, top)`` (mm) down: title and
    notes, the scale bar and its ticks, the section sketch of ``chord`` (mm). Returns
    ``(labels, bar, ticks, section, bottom)``."""
    hand = "right" if design.handedness > 0 else "left"
    y = top
    labels = [
        Label(
            f"{design.name}: cutting template, {hand}-handed",
            left,
            y,
            size=_TITLE_PT,
            ha="left",
            va="top",
            bold=True,
        )
    ]
    y -= _TITLE_PT * MM_PER_POINT * 1.7
    for note in notes:
        labels.append(Label(note, left, y, size=_BODY_PT, ha="left", va="top"))
        y -= _BODY_PT * MM_PER_POINT * 1.5

    y -= 8.0
    bar = np.array([[left, y], [left + SCALE_BAR_MM, y]])
    ticks = np.array(
        [[[left + k, y], [left + k, y + (3.5 if k % 50 == 0 else 2.0)]] for k in range(0, 101, 10)],
        dtype=float,
    )
    labels += [Label(f"{k}", left + k, y - 1.5, va="top") for k in (0, 50)]
    labels.append(Label(f"{SCALE_BAR_MM:.0f} mm", left + SCALE_BAR_MM, y - 1.5, va="top"))
    labels.append(
        Label("scale bar: measure it on the print", left + SCALE_BAR_MM + 8.0, y, ha="left")
    )

    airfoil = design.airfoil
    ratio, x_max = float(airfoil.thickness_ratio), float(airfoil.max_thickness_x)
    y -= 10.0
    for line in [
        f"Section at the root of arm 1, 1:1, normal to its reference line: chord {chord:.1f} "
        f"mm, thickness {ratio * chord:.1f} mm",
        f"(t/c = {ratio:.0%}, thickest at {x_max:.0%} chord, as modelled; the thickness "
        "scales with the local chord).",
    ]:
        labels.append(Label(line, left, y, size=_BODY_PT, ha="left", va="top"))
        y -= _BODY_PT * MM_PER_POINT * 1.5
    nose = Label("leading edge (rounded nose)", 0.0, 0.0, ha="right", colour="tab:red")
    start = left + _text_width(nose) + 3.0
    y -= 3.0 + ratio * chord
    section = section_shape(airfoil, chord) + np.array([start, y])
    middle = y + 0.5 * ratio * chord
    labels.append(dataclasses.replace(nose, x=start - 2.0, y=middle))
    labels.append(Label("trailing edge", start + chord + 2.0, middle, ha="left", colour="tab:blue"))
    labels.append(Label("flat lower surface", start + 0.5 * chord, y - 1.5, va="top"))
    y -= 1.5 + _LABEL_PT * MM_PER_POINT * 1.2
    return labels, bar, ticks, section, y


def template_geometry(design) -> TemplateGeometry:
    """The cutting template of ``design`` (a `boomerang_jax.Design`): outline, reference
    lines, leading and trailing edges, CG, ballast, spin arrow, scale bar, section sketch
    and notes, in mm (see `TemplateGeometry` and the module notes)."""
    p, hand = design.planform, design.handedness
    lines = geometry.blade_lines(p, hand)
    root = np.asarray(lines.root, dtype=float) * MM_PER_M
    u = np.asarray(lines.direction, dtype=float)
    t = np.asarray(lines.chord_dir, dtype=float)
    tip = np.asarray(geometry.blade_tips(p, hand), dtype=float) * MM_PER_M
    span = np.asarray(p.span, dtype=float)
    chords = np.asarray(geometry.local_chord(p, np.stack([0.0 * span, span], -1))) * MM_PER_M
    pieces, loops, boundary, radii = _outline(root, t, tip, chords)

    def edges(kind, i):
        segments = [(start, end) for start, end, label in boundary if label == (kind, i)]
        return np.array(segments).reshape(-1, 2, 2)

    props = design.mass_properties()
    cg = np.asarray(props.cg, dtype=float)[:2] * MM_PER_M
    ballast = np.asarray(design.ballast.position, dtype=float).reshape(-1, 3) * MM_PER_M
    if hand < 0:  # the file holds the right-handed form (`Design.derived_mass_properties`)
        ballast = ballast * np.array([1.0, -1.0, 1.0])
    ballast_mass = np.asarray(design.ballast.mass, dtype=float).reshape(-1)
    arc, head, spin_label = _spin_arrow(cg, hand)

    labels = []
    for i in range(p.n_blades):
        labels += _arm_labels(i, root[i], u[i], t[i], tip[i], *chords[i])
    labels.append(
        Label(
            "CG",
            cg[0] + 4.5,
            cg[1] + 4.5 * hand,
            size=8.0,
            ha="left",
            va="bottom" if hand > 0 else "top",
            bold=True,
        )
    )
    labels.append(spin_label)
    labels += _ballast_labels(ballast, ballast_mass, root, u, t)

    corners = np.vstack([_label_corners(label) for label in labels])
    drawn = np.vstack([*loops, cg[None], ballast[:, :2], arc, corners])
    x0, y0 = drawn.min(axis=0) - _MARGIN_MM
    x1, y1 = drawn.max(axis=0) + _MARGIN_MM
    notes = _notes(design, float(props.mass), ballast_mass)
    panel, bar, ticks, section, y = _panel(design, notes, float(chords[0, 0]), x0 + _MARGIN_MM, y0)
    corners = np.vstack([section] + [_label_corners(label) for label in panel])
    x1 = max(x1, corners[:, 0].max() + _MARGIN_MM)
    bottom = min(y, corners[:, 1].min()) - _MARGIN_MM
    return TemplateGeometry(
        name=design.name,
        handedness=hand,
        outline=loops[0],
        holes=tuple(loops[1:]),
        pieces=tuple(pieces),
        reference_lines=np.stack([root, tip], axis=1),
        leading_edges=tuple(edges("le", i) for i in range(p.n_blades)),
        trailing_edges=tuple(edges("te", i) for i in range(p.n_blades)),
        tip_radius=radii,
        cg=cg,
        ballast=ballast[:, :2],
        ballast_mass=ballast_mass,
        spin_arc=arc,
        spin_head=head,
        scale_bar=bar,
        scale_ticks=ticks,
        section=section,
        labels=tuple(labels + panel),
        page=(float(x0), float(bottom), float(x1), float(y1)),
    )


# --- writing -----------------------------------------------------------------------------
def _check_formats(formats) -> tuple[str, ...]:
    """``formats`` (names, or one comma-separated string) as a tuple of known formats."""
    if isinstance(formats, str):
        formats = formats.split(",")
    names = tuple(dict.fromkeys(str(f).strip().lower().lstrip(".") for f in formats))
    names = tuple(name for name in names if name)
    allowed = ", ".join(FORMATS)
    for name in names:
        if name not in FORMATS:
            raise DesignError(f"unknown template format {name!r}; allowed: {allowed}")
    if not names:
        raise DesignError(f"no template format given; allowed: {allowed}")
    return names


def _file_name(name: str) -> str:
    """A design's name as a file name: ``"vassberg_v (3d)"`` -> ``"vassberg_v_3d"``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_.") or "design"


def _output_stem(out, design_name: str, formats) -> Path:
    """The path, less the format's suffix, of the files to write; their folder created.

    ``out`` is a folder if it is one already or ends with a path separator (the files are
    then named after the design), otherwise the files' stem (a suffix ``.svg``, ``.dxf``
    or ``.png`` is dropped)."""
    text = os.fspath(out)
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        folder, name = path, _file_name(design_name)
    else:
        folder, name = path.parent, path.name
        if Path(name).suffix.lower().lstrip(".") in FORMATS:
            name = Path(name).stem
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise DesignError(
            f"cannot create the template's folder {str(folder)!r}: {error.strerror or error}"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise DesignError(f"cannot write the template into {str(folder)!r}: permission denied")
    for fmt in formats:
        if (folder / f"{name}.{fmt}").is_dir():
            raise DesignError(f"cannot write {str(folder / f'{name}.{fmt}')!r}: it is a folder")
    return folder / name


def _figure(template: TemplateGeometry):
    """The template as a matplotlib figure of the page's physical size (1 mm of the page
    is 72 / 25.4 pt on both axes: the figure's shape is the page's)."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon

    from .plotting import plt

    x0, y0, x1, y1 = template.page
    width, height = template.page_size
    fig = plt.figure(figsize=(width / MM_PER_INCH, height / MM_PER_INCH), facecolor="white")
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    pt = 1.0 / MM_PER_POINT  # points per mm: marker sizes at true scale

    ax.add_patch(Polygon(template.outline, facecolor="0.93", edgecolor="none", zorder=0))
    for hole in template.holes:
        ax.add_patch(Polygon(hole, facecolor="white", edgecolor="none", zorder=0))
    for edges, colour in [
        (template.leading_edges, "tab:red"),
        (template.trailing_edges, "tab:blue"),
    ]:
        segments = np.concatenate(edges) if edges else np.zeros((0, 2, 2))
        ax.add_collection(
            LineCollection(
                segments, colors=colour, linewidths=4.0, alpha=0.5, zorder=1, capstyle="butt"
            )
        )
    ax.add_collection(
        LineCollection(
            template.reference_lines, colors="0.45", linewidths=0.6, linestyles="dashdot", zorder=2
        )
    )
    for k, loop in enumerate((template.outline, *template.holes)):
        closed = np.vstack([loop, loop[:1]])
        ax.plot(*closed.T, color="black", lw=0.7, zorder=3, gid="outline" if k == 0 else None)

    cx, cy = template.cg
    ax.plot([cx - 7, cx + 7], [cy, cy], color="black", lw=0.6, zorder=4)
    ax.plot([cx, cx], [cy - 7, cy + 7], color="black", lw=0.6, zorder=4)
    ax.plot([cx], [cy], marker="o", ms=8 * pt, mfc="none", mec="black", mew=0.9, zorder=4, gid="cg")
    if len(template.ballast):
        ax.plot(
            *template.ballast.T,
            ls="none",
            marker="o",
            ms=6 * pt,
            mfc="0.55",
            mec="black",
            mew=0.6,
            zorder=4,
            gid="ballast",
        )
    ax.plot(*template.spin_arc.T, color="0.35", lw=0.8, zorder=4)
    ax.add_patch(Polygon(template.spin_head, facecolor="0.35", edgecolor="none", zorder=4))

    ax.plot(
        *template.scale_bar.T,
        color="black",
        lw=1.2,
        solid_capstyle="butt",
        zorder=4,
        gid="scale_bar",
    )
    ax.add_collection(LineCollection(template.scale_ticks, colors="black", linewidths=0.6))
    ax.add_patch(Polygon(template.section, facecolor="0.8", edgecolor="black", lw=0.6))

    for label in template.labels:
        ax.text(
            label.x,
            label.y,
            label.text,
            fontsize=label.size,
            rotation=label.rotation,
            rotation_mode="anchor",
            ha=label.ha,
            va=label.va,
            color=label.colour,
            fontweight="bold" if label.bold else "normal",
            zorder=5,
            bbox=dict(facecolor="0.93", edgecolor="none", pad=0.6) if label.boxed else None,
        )
    return fig


def _write_svg(fig, template: TemplateGeometry, path: Path) -> None:
    """Save ``fig`` as SVG with ``width``/``height`` in mm (matplotlib writes points:
    the same physical size, in the unit a print dialogue shows)."""
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg", metadata={"Date": None})
    width, height = template.page_size
    svg, count = re.subn(
        r'(<svg\b[^>]*?)\swidth="[^"]*"\s+height="[^"]*"',
        rf'\1 width="{width:.4f}mm" height="{height:.4f}mm"',
        buffer.getvalue(),
        count=1,
    )
    if count != 1:
        raise RuntimeError("matplotlib's SVG header has no width/height to set in mm")
    path.write_text(svg, encoding="utf-8")


_DXF_LAYERS = {  # name: (AutoCAD colour index, line type)
    "OUTLINE": (7, "Continuous"),
    "LEADING_EDGE": (1, "Continuous"),
    "TRAILING_EDGE": (5, "Continuous"),
    "REFERENCE": (8, "DASHDOT"),
    "CG": (3, "Continuous"),
    "BALLAST": (6, "Continuous"),
    "SPIN": (8, "Continuous"),
    "SCALE_BAR": (7, "Continuous"),
    "SECTION": (7, "Continuous"),
    "TEXT": (7, "Continuous"),
}


def _write_dxf(template: TemplateGeometry, path: Path) -> None:
    """The template as DXF R2010 in mm: the cut on layer ``OUTLINE`` (closed polylines),
    the rest on layers of their own (`_DXF_LAYERS`)."""
    import ezdxf
    from ezdxf.enums import TextEntityAlignment

    doc = ezdxf.new("R2010", setup=["linetypes"], units=ezdxf.units.MM)
    doc.header["$MEASUREMENT"] = 1  # metric
    msp = doc.modelspace()
    # The page as the extents and limits ($EXTMIN/$EXTMAX, $LIMMIN/$LIMMAX; ezdxf writes
    # the header's from the modelspace's), and the view opening on it.
    x0, y0, x1, y1 = template.page
    msp.dxf.extmin, msp.dxf.extmax = (x0, y0, 0.0), (x1, y1, 0.0)
    msp.dxf.limmin, msp.dxf.limmax = (x0, y0), (x1, y1)
    doc.set_modelspace_vport(height=y1 - y0, center=((x0 + x1) / 2, (y0 + y1) / 2))
    for name, (colour, linetype) in _DXF_LAYERS.items():
        doc.layers.add(name, color=colour, linetype=linetype)

    def lines(segments, layer):
        for start, end in np.asarray(segments).reshape(-1, 2, 2):
            msp.add_line(tuple(start), tuple(end), dxfattribs={"layer": layer})

    for loop in (template.outline, *template.holes):
        msp.add_lwpolyline(loop.tolist(), close=True, dxfattribs={"layer": "OUTLINE"})
    for edges in template.leading_edges:
        lines(edges, "LEADING_EDGE")
    for edges in template.trailing_edges:
        lines(edges, "TRAILING_EDGE")
    lines(template.reference_lines, "REFERENCE")
    cx, cy = template.cg
    msp.add_circle((cx, cy), 4.0, dxfattribs={"layer": "CG"})
    lines([[[cx - 7, cy], [cx + 7, cy]], [[cx, cy - 7], [cx, cy + 7]]], "CG")
    for x, y in template.ballast:
        msp.add_circle((x, y), 3.0, dxfattribs={"layer": "BALLAST"})
    msp.add_lwpolyline(template.spin_arc.tolist(), dxfattribs={"layer": "SPIN"})
    msp.add_lwpolyline(template.spin_head.tolist(), close=True, dxfattribs={"layer": "SPIN"})
    lines([template.scale_bar], "SCALE_BAR")
    lines(template.scale_ticks, "SCALE_BAR")
    msp.add_lwpolyline(template.section.tolist(), close=True, dxfattribs={"layer": "SECTION"})
    vertical = {"bottom": "BOTTOM", "center": "MIDDLE", "top": "TOP"}
    for label in template.labels:
        align = TextEntityAlignment[f"{vertical[label.va]}_{label.ha.upper()}"]
        cap_height = 0.72 * label.size * MM_PER_POINT  # DXF text height is the cap height
        text = msp.add_text(
            label.text,
            height=cap_height,
            rotation=label.rotation,
            dxfattribs={"layer": "TEXT"},
        )
        text.set_placement((label.x, label.y), align=align)
    doc.saveas(path)


def write_template(design, out, formats=FORMATS) -> list[Path]:
    """Write the 1:1 cutting template of ``design`` (`template_geometry`) and return the
    files written, in the order of ``formats``.

    ``out``: a folder (one that exists, or a path ending with a separator: the files are
    named after the design, e.g. ``vassberg_v_3d.svg``) or the files' stem (``plan`` or
    ``plan.svg`` gives ``plan.svg``, ``plan.dxf``, ``plan.png``); missing folders are
    created. ``formats``: any of ``"svg"`` (width and height in mm: print at 100% for
    1:1), ``"dxf"`` (mm, ``$INSUNITS`` = 4; cut layer ``OUTLINE``) and ``"png"`` (a
    preview, at most 2400 pixels on its longer side), or one comma-separated string.
    An unknown format or a folder that cannot be written raises `DesignError` before
    anything is drawn.
    """
    formats = _check_formats(formats)
    stem = _output_stem(out, design.name, formats)
    template = template_geometry(design)
    paths = {fmt: stem.parent / f"{stem.name}.{fmt}" for fmt in formats}
    if "dxf" in paths:
        with atomic_path(paths["dxf"]) as partial:
            _write_dxf(template, partial)
    if {"svg", "png"} & set(paths):
        from .plotting import plt

        # No path simplification: the SVG keeps every vertex of the outline.
        with plt.rc_context({"path.simplify": False, "svg.hashsalt": template.name}):
            fig = _figure(template)
            try:
                if "svg" in paths:
                    with atomic_path(paths["svg"]) as partial:
                        _write_svg(fig, template, partial)
                if "png" in paths:
                    longest_inch = max(template.page_size) / MM_PER_INCH
                    with atomic_path(paths["png"]) as partial:
                        fig.savefig(partial, dpi=min(150.0, _PREVIEW_PIXELS / longest_inch))
            finally:
                plt.close(fig)
    return list(paths.values())
