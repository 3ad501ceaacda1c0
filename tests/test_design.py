"""Designs as data: loading, SI conversion, validation errors, mass properties."""

import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax.cli import main as cli_main
from boomerang_jax.mass import point_mass_properties
from boomerang_jax.units import DEGREE, INCH, POUND_MASS, SLUG

SLUG_IN2 = SLUG * INCH**2


def test_vassberg_file_loads_in_si(vassberg):
    p = vassberg.planform
    np.testing.assert_allclose(p.span, 12 * INCH)
    np.testing.assert_allclose(p.root_chord * p.taper, 2.0 * INCH, rtol=1e-5)  # tip = C_ref
    np.testing.assert_allclose(p.sweep, [40 * DEGREE, -40 * DEGREE])
    np.testing.assert_allclose(vassberg.density, 0.0360 * POUND_MASS / INCH**3)
    props = vassberg.mass_properties()
    np.testing.assert_allclose(props.mass, 0.0207 * SLUG)
    np.testing.assert_allclose(jnp.diag(props.inertia), np.array([0.432, 0.102, 0.534]) * SLUG_IN2)
    np.testing.assert_allclose(props.cg, [3.178 * INCH, 0, 0])
    ref = vassberg.reference_quantities()
    np.testing.assert_allclose(
        [ref.chord, ref.radius, ref.area], [2 * INCH, 12 * INCH, 59.8 * INCH**2]
    )
    np.testing.assert_allclose(vassberg.planform_area(), 59.80 * INCH**2, rtol=5e-4)  # S_ref
    assert (vassberg.airfoil.cl0, vassberg.airfoil.cl_alpha) == (0.262, 3.056)


def test_coefficient_sets():
    two_d = bj.load_design("vassberg_v", "2d")
    assert (float(two_d.airfoil.cl0), float(two_d.airfoil.cl_alpha)) == (0.164, 4.433)
    with pytest.raises(bj.DesignError, match="coefficient set 'cfd'"):
        bj.load_design("vassberg_v", "cfd")


def test_table_ii_is_self_consistent():
    """Planar body: I33 = I11 + I22; R_g = sqrt(I33 / m) = 5.078 in; m / Volume is the
    density 0.0360 in lbm/in^3 (Table II's 'slugs/in^3' label is a misprint)."""
    m, i11, i22, i33 = 0.0207, 0.432, 0.102, 0.534
    np.testing.assert_allclose(i11 + i22, i33, rtol=1e-12)
    np.testing.assert_allclose(np.sqrt(i33 / m), 5.078, rtol=1.5e-3)  # m has 3 digits
    np.testing.assert_allclose(
        m * SLUG / (18.39 * INCH**3), 0.0360 * POUND_MASS / INCH**3, rtol=1e-2
    )


def _vassberg_text():
    return bj.design_path("vassberg_v").read_text()


BAD_EDITS = [
    (
        "root_chord = 2.98507",
        "root_chord = -1.0",
        r"blades\[0\]\.root_chord = -1 in \(-0\.0254 m\)",
    ),
    ("taper = 0.67", "taper = 1.2", r"blades\[0\]\.taper = 1\.2 is outside \(0, 1\]"),
    ("taper = 0.67", "taper = 0.0", r"blades\[0\]\.taper = 0 is outside"),
    ("span = 12.0", "span = nan", r"blades\[0\]\.span = nan is not a finite number"),
    ("sweep = 40.0", "sweep = 85.0", r"blades\[0\]\.sweep = 85 deg is outside \(-80, 80\) deg"),
    ("sweep = 40.0", "sweep = 40.0\nchord = 2", r"unknown key blades\[0\]\.chord"),
    ('length = "in"', 'length = "furlong"', r"unknown length unit 'furlong'"),
    ("inertia = [0.432, 0.102, 0.534]", "inertia = [0.1, 0.102, 0.534]", r"triangle inequality"),
    ("mass = 0.0207", "mass = 0.0", r"mass_override\.mass = 0"),
    ('handedness = "right"', 'handedness = "both"', r"handedness = 'both'"),
    ("cl0 = 0.262", 'cl0 = "high"', r'airfoil\.cl0 = "high" is a string; a number is expected'),
    ("thickness_ratio = 0.15", "thickness_ratio = -0.15", r"airfoil\.thickness_ratio = -0\.15"),
    ('name = "vassberg_v"', 'name = "vassberg_v"\ncolour = "red"', r"unknown key 'colour'"),
    (
        'density = { value = 0.0360, unit = "lbm/in^3" }',
        'density = { value = 0.0360, unit = "lb" }',
        r"material\.density has unknown unit 'lb'",
    ),
]


@pytest.mark.parametrize("old,new,message", BAD_EDITS)
def test_bad_design_files_raise_one_clear_error(tmp_path, old, new, message):
    text = _vassberg_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(bj.DesignError) as error:
        bj.load_design(path)
    text = str(error.value)
    assert text.startswith("bad.toml: ") and "\n" not in text
    assert re.search(message, text), text


CG = "cg = [3.178, 0.0, 0.0]"
INERTIA = "inertia = [0.432, 0.102, 0.534]"
POSITION = "position = [0.0993, -0.0325, 0.0]"
UNITS = '[units]\nlength = "in"\nmass = "slug"\nangle = "deg"'
NUMBER = "; a number is expected"
NUMBER_OR_UNIT = '; a number or { value = ..., unit = "..." } is expected'
THREE = "; 3 numbers are expected"
INERTIA_SHAPES = "; 3 numbers or 3 lists of 3 numbers are expected"
STRING = "; a string is expected"
# (design, text in the file, its replacement, the whole message after "bad.toml: " with
# @ standing for the replacement's value as written, after its "key = ")
BAD_TYPES = [
    ("vassberg_v", "taper = 0.67", 'taper = "0.67"', "blades[0].taper = @ is a string" + NUMBER),
    ("vassberg_v", "span = 12.0", "span = [12.0, 3.0]", "blades[0].span = @ is a list" + NUMBER),
    ("vassberg_v", "taper = 0.67", "taper = true", "blades[0].taper = @ is a boolean" + NUMBER),
    ("vassberg_v", "sweep = 40.0", "sweep = 1979-05-27", "blades[0].sweep = @ is a date" + NUMBER),
    (
        "vassberg_v",
        "span = 12.0",
        "span = { length = 12.0 }",
        "blades[0].span = @ is a table" + NUMBER_OR_UNIT,
    ),
    (
        "vassberg_v",
        "span = 12.0",
        'span = { value = 12.0, unit = "in", of = "oak" }',
        "blades[0].span = @ is a table" + NUMBER_OR_UNIT,
    ),
    (
        "vassberg_v",
        "span = 12.0",
        'span = { value = "12", unit = "in" }',
        'blades[0].span.value = "12" is a string' + NUMBER,
    ),
    (
        "vassberg_v",
        "span = 12.0",
        'span = { value = [12.0], unit = "in" }',
        "blades[0].span.value = [12.0] is a list" + NUMBER,
    ),
    (
        "vassberg_v",
        "span = 12.0",
        "span = { value = 12.0, unit = 1 }",
        "blades[0].span.unit = 1 is a number" + STRING,
    ),
    (
        "vassberg_v",
        "span = 12.0",
        'span = { value = 12.0, unit = ["in"] }',
        'blades[0].span.unit = ["in"] is a list' + STRING,
    ),
    (
        "vassberg_v",
        "chord = 2.00",
        'chord = { value = { value = 2.0 }, unit = "in" }',
        "reference.chord.value = { value = 2.0 } is a table" + NUMBER,
    ),
    ("vassberg_v", "mass = 0.0207", "mass = false", "mass_override.mass = @ is a boolean" + NUMBER),
    ("vassberg_v", CG, "cg = 3.178", "mass_override.cg = @ is a number" + THREE),
    ("vassberg_v", CG, 'cg = "3.178, 0, 0"', "mass_override.cg = @ is a string" + THREE),
    ("vassberg_v", CG, "cg = [3.178, 0.0]", "mass_override.cg = @ is a list of 2 numbers" + THREE),
    ("vassberg_v", CG, "cg = []", "mass_override.cg = @ is an empty list" + THREE),
    ("vassberg_v", CG, "cg = [[3.178, 0.0, 0.0]]", "mass_override.cg = @ is a nested list" + THREE),
    (
        "vassberg_v",
        CG,
        'cg = [3.178, "0.0", 0.0]',
        'mass_override.cg[1] = "0.0" is a string' + NUMBER,
    ),
    (
        "vassberg_v",
        CG,
        "cg = [3.178, true, 0.0]",
        "mass_override.cg[1] = true is a boolean" + NUMBER,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = 0.534",
        "mass_override.inertia = @ is a number" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = [0.432, 0.102]",
        "mass_override.inertia = @ is a list of 2 numbers" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = [[0.432, 0.0], [0.0, 0.102]]",
        "mass_override.inertia = @ is a list of 2 lists of 2 numbers" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = [[0.432, 0, 0], [0, 0.102], [0, 0, 0.534]]",
        "mass_override.inertia = @ is a list of lists of different lengths" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = [[0.432, 0, 0], 0.102, 0.534]",
        "mass_override.inertia = @ is a list mixing numbers and lists" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        "inertia = [[[0.432]], [0.102], [0.534]]",
        "mass_override.inertia = @ is a list nested more than 2 deep" + INERTIA_SHAPES,
    ),
    (
        "vassberg_v",
        INERTIA,
        'inertia = [[0.432, 0, 0], [0, 0.102, "0"], [0, 0, 0.534]]',
        'mass_override.inertia[1][2] = "0" is a string' + NUMBER,
    ),
    (
        "tri_blade",
        POSITION,
        "position = [0.0993, -0.0325]",
        "ballast[0].position = @ is a list of 2 numbers" + THREE,
    ),
    (
        "tri_blade",
        POSITION,
        'position = { value = 9.93, unit = "cm" }',
        "ballast[0].position.value = 9.93 is a number" + THREE,
    ),
    (
        "tri_blade",
        "density = 680.0",
        'density = "680"',
        "material.density = @ is a string" + NUMBER,
    ),
    ("tri_blade", 'length = "m"', "length = 1", "units.length = @ is a number" + STRING),
    ("tri_blade", 'angle = "deg"', 'angle = ["deg"]', "units.angle = @ is a list" + STRING),
    ("vassberg_v", UNITS, 'units = "in"', "units = @ is a string; a table is expected"),
    ("vassberg_v", 'handedness = "right"', "handedness = 1", "handedness = @ is a number" + STRING),
    ("vassberg_v", 'name = "vassberg_v"', "name = 12", "name = @ is a number" + STRING),
    (
        "vassberg_v",
        'coefficient_set = "3d"',
        "coefficient_set = 3",
        "airfoil.coefficient_set = @ is a number" + STRING,
    ),
]
TOP = 'handedness = "right"'
REFERENCE = "[reference]                   # Table I\nchord = 2.00\nradius = 12.00\narea = 59.80\n"
MATERIAL = "[material]\ndensity = 680.0"
PAIR = (  # idealised_pair's two blades, the end of its file
    "[[blades]]\nspan = 12.0\nroot_chord = 2.0\narm_angle = 90.0\n\n"
    "[[blades]]\nspan = 12.0\nroot_chord = 2.0\narm_angle = -90.0\n"
)
LIST_OF_TABLES = "; a list of tables ([[{}]] entries) is expected"
# Several edits: a value where a table (or [[array]] of tables) is expected, with the
# file's own [section] of that name removed.
BAD_TABLES = [
    (
        "tri_blade",
        [(TOP, TOP + "\nmaterial = 680.0"), (MATERIAL, "")],
        "material = 680.0 is a number; a table is expected",
    ),
    (
        "vassberg_v",
        [(TOP, TOP + "\nreference = [2.0, 12.0]"), (REFERENCE, "")],
        "reference = [2.0, 12.0] is a list; a table is expected",
    ),
    (
        "idealised_pair",
        [(TOP, TOP + "\nblades = 2"), (PAIR, "")],
        "blades = 2 is a number" + LIST_OF_TABLES.format("blades"),
    ),
    (
        "idealised_pair",
        [(TOP, TOP + "\nblades = [12.0, 12.0]"), (PAIR, "")],
        "blades[0] = 12.0 is a number; a table is expected",
    ),
    (
        "vassberg_v",
        [(TOP, TOP + '\nballast = "none"')],
        'ballast = "none" is a string' + LIST_OF_TABLES.format("ballast"),
    ),
    (
        "vassberg_v",
        [(TOP, TOP + "\nballast = [0.002]")],
        "ballast[0] = 0.002 is a number; a table is expected",
    ),
]


def _edited(design, edits):
    text = bj.design_path(design).read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize(
    "design,edits,message",
    [(d, [(old, new)], m.replace("@", new.partition(" = ")[2])) for d, old, new, m in BAD_TYPES]
    + BAD_TABLES,
)
def test_wrong_types_in_design_files_name_field_found_and_expected(
    tmp_path, design, edits, message
):
    path = tmp_path / "bad.toml"
    path.write_text(_edited(design, edits))
    with pytest.raises(bj.DesignError, match=f"^bad\\.toml: {re.escape(message)}$"):
        bj.load_design(path)


def test_wrong_type_in_a_design_file_is_one_line_from_the_cli(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_vassberg_text().replace("taper = 0.67", 'taper = "0.67"', 1))
    assert cli_main(["theory", "--design", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.err == (
        'boomerang theory: error: bad.toml: blades[0].taper = "0.67" is a string; '
        "a number is expected\n"
    )
    assert captured.out == ""


@pytest.mark.parametrize("name", bj.builtin_designs())
def test_every_built_in_design_loads(name):
    design = bj.load_design(name)
    assert design.planform.n_blades >= 2


def test_bad_values_raise_on_direct_construction(vassberg):
    with pytest.raises(bj.DesignError, match=r"airfoil\.max_thickness_x = 0\.9 is outside"):
        bj.Airfoil(cl0=0.2, cl_alpha=3.0, thickness_ratio=0.1, max_thickness_x=0.9)
    with pytest.raises(bj.DesignError, match="planform.taper has 1 entries but span has 2"):
        bj.Planform(
            span=[0.3, 0.3], root_chord=[0.05, 0.05], taper=[1.0], arm_angle=[0.0, 3.1],
            sweep=[0, 0], offset=[0, 0], root_radius=[0, 0], twist=[0, 0],
        )  # fmt: skip
    with pytest.raises(bj.DesignError, match=r"ballast\.mass\[0\] = -0\.01 kg"):
        bj.Ballast(mass=[-0.01], position=[[0.1, 0.0, 0.0]])


def test_validation_does_not_block_tracing(vassberg):
    """Inside jit the numbers are tracers: construction must not try to inspect them."""

    @jax.jit
    def area(chord):
        planform = eqx.tree_at(lambda p: p.root_chord, vassberg.planform, chord)
        rebuilt = bj.Planform(**{k: getattr(planform, k) for k in planform.__dataclass_fields__})
        return jnp.sum(rebuilt.span * rebuilt.root_chord * (1 + rebuilt.taper) / 2)

    np.testing.assert_allclose(area(vassberg.planform.root_chord), vassberg.planform_area())


def _independent_blade_integrals(design, n_span=400, n_chord=400):
    """Mass, first and second moments of the blades by brute-force midpoint sums over the
    solid (span x chord x thickness), with the thickness law rebuilt from its definition:
    round at both edges, maximum t c at max_thickness_x (found numerically here)."""
    af = design.airfoil
    x_max, t = float(af.max_thickness_x), float(af.thickness_ratio)
    xs = (np.arange(n_chord) + 0.5) / n_chord
    grid = np.linspace(0.0005, 0.9995, 20001)

    def shape(b, x):
        return np.sqrt(x * (1 - x)) * (1 + b * x)

    lo, hi = -0.99, 5.0
    for _ in range(200):  # bisection on b so that argmax(shape) = x_max
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if grid[np.argmax(shape(mid, grid))] < x_max else (lo, mid)
    b = 0.5 * (lo + hi)
    g = shape(b, xs) / shape(b, x_max)
    lines = bj.geometry.blade_lines(design.planform, design.handedness)
    p = design.planform
    rows = []
    for k in range(p.n_blades):
        span = float(p.span[k])
        s = (np.arange(n_span) + 0.5) / n_span * span
        c = float(p.root_chord[k]) * (1 - (1 - float(p.taper[k])) * s / span)
        u, tc, root = (np.asarray(v[k]) for v in (lines.direction, lines.chord_dir, lines.root))
        for si, ci in zip(s, c, strict=True):
            thickness = t * ci * g  # per chordwise strip
            dm = float(design.density) * thickness * (ci / n_chord) * (span / n_span)
            xy = root + si * u + ((0.5 - xs) * ci)[:, None] * tc
            # z distributed uniformly on [0, thickness]: mean T/2, second moment T^2/3.
            rows.append((dm, xy, thickness))
    mass = sum(r[0].sum() for r in rows)
    first = sum(
        np.concatenate([(r[0][:, None] * r[1]).sum(0), [(r[0] * r[2] / 2).sum()]]) for r in rows
    )
    cg = first / mass
    cov = np.zeros((3, 3))
    for dm, xy, thick in rows:
        d = xy - cg[:2]
        cov[:2, :2] += np.einsum("k,ki,kj->ij", dm, d, d)
        zmean = thick / 2 - cg[2]
        cov[:2, 2] += np.einsum("k,ki->i", dm * zmean, d)
        cov[2, 2] += np.sum(dm * (thick**2 / 3 - thick * cg[2] + cg[2] ** 2))
    cov[2, :2] = cov[:2, 2]
    return mass, cg, np.trace(cov) * np.eye(3) - cov


@pytest.mark.parametrize("name", ["vassberg_v", "tri_blade"])
def test_mass_properties_equal_brute_force_integration(name):
    design = bj.load_design(name)
    design = eqx.tree_at(lambda d: d.ballast, design, bj.design.no_ballast())
    blades = design.derived_mass_properties()
    mass, cg, inertia = _independent_blade_integrals(design)
    np.testing.assert_allclose(blades.mass, mass, rtol=2e-5)
    np.testing.assert_allclose(blades.cg, cg, atol=2e-5 * float(design.planform.span[0]))
    np.testing.assert_allclose(blades.inertia, inertia, atol=1e-4 * float(np.max(np.abs(inertia))))


def test_ballast_adds_by_the_parallel_axis_theorem(tri_blade):
    """Blades + ballast equals a direct sum of the ballast's point-mass second moments."""
    bare = eqx.tree_at(lambda d: d.ballast, tri_blade, bj.design.no_ballast())
    blades = bare.derived_mass_properties()
    total = tri_blade.derived_mass_properties()
    m, x = tri_blade.ballast.mass, tri_blade.ballast.position
    np.testing.assert_allclose(total.mass, blades.mass + jnp.sum(m))
    cg = (blades.mass * blades.cg + jnp.einsum("k,ki->i", m, x)) / total.mass
    np.testing.assert_allclose(total.cg, cg, atol=1e-15)
    d_blades = blades.cg - cg
    expected = blades.inertia + blades.mass * (
        d_blades @ d_blades * jnp.eye(3) - jnp.outer(d_blades, d_blades)
    )
    for mk, xk in zip(m, x, strict=True):
        d = xk - cg
        expected = expected + mk * (d @ d * jnp.eye(3) - jnp.outer(d, d))
    np.testing.assert_allclose(total.inertia, expected, atol=1e-15)
    one_point = point_mass_properties(m[:1], x[:1])
    np.testing.assert_allclose(one_point.inertia, 0.0, atol=1e-18)  # a point has no spread


def test_mirror_image_mass_properties(vassberg):
    derived = eqx.tree_at(lambda d: d.mass_override, vassberg, None)
    right, left = derived.mass_properties(), derived.mirrored().mass_properties()
    flip = jnp.diag(jnp.array([1.0, -1.0, 1.0]))
    np.testing.assert_allclose(left.cg, flip @ right.cg, atol=1e-15)
    np.testing.assert_allclose(left.inertia, flip @ right.inertia @ flip, atol=1e-15)
    np.testing.assert_allclose(left.principal_moments, right.principal_moments, rtol=1e-12)


@pytest.mark.slow
def test_mass_is_differentiable(tri_blade):
    mass = lambda d: d.mass_properties().mass  # noqa: E731
    grad = jax.grad(mass)(tri_blade)
    blades = tri_blade.derived_mass_properties().mass - jnp.sum(tri_blade.ballast.mass)
    np.testing.assert_allclose(grad.density, blades / tri_blade.density, rtol=1e-12)
    np.testing.assert_allclose(grad.ballast.mass, 1.0)
    # Mass scales with chord^2 (section area t c^2) at fixed taper.
    np.testing.assert_allclose(
        jnp.sum(grad.planform.root_chord * tri_blade.planform.root_chord), 2 * blades, rtol=1e-12
    )
