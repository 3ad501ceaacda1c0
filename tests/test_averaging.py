"""Revolution-averaged loads for any planform: exact per-element averages, checked against
brute-force azimuth quadrature, the paper's closed forms, and the direction physics says."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import central_difference

import boomerang_jax as bj
from boomerang_jax import averaging as av
from boomerang_jax import theory as th
from boomerang_jax.units import DEGREE


def test_basis_moments_equal_dense_numerical_averages():
    phi = (np.arange(200_000) + 0.5) / 200_000 * np.pi  # midpoint rule on [0, pi]
    cases = [
        (1.0, 0.3),
        (1.0, -0.3),
        (1.0, 1.5),
        (1.0, -1.5),
        (2.0, 2.0),
        (0.0, 0.7),
        (0.0, -0.7),
        (0.5, 0.0),
    ]
    for a, b in cases:
        x = a * np.cos(phi) + b
        funcs = [x**2, np.abs(x), x * np.abs(x), x, np.sign(x)]
        moments = av.basis_moments(a, b)
        for k in range(4):
            expected = [(f * np.cos(phi) ** k).mean() for f in funcs]
            np.testing.assert_allclose(moments[k], expected, atol=2e-5)


@pytest.mark.slow
def test_element_moments_are_the_section_polynomials_contracted_with_the_basis(tri_blade):
    """`element_moments` writes out the sparse sectional-load polynomials: it equals the
    dense contraction ``sum_f P_l[m, f] <f cos^k>`` of `aero.section_load_polynomial`
    with `basis_moments`, element by element (twisted elements, reverse flow included)."""
    from boomerang_jax.aero import section_load_polynomial

    elements = tri_blade.elements(4)
    twist = jnp.linspace(-0.1, 0.15, elements.twist.size).reshape(elements.twist.shape)
    elements = eqx.tree_at(lambda e: e.twist, elements, twist)
    geometry = av.disk_geometry(elements, tri_blade.airfoil)
    for speed, omega in [(25.0, 80.0), (10.0, -90.0)]:
        moments = av.element_moments(geometry, speed, omega)
        basis = av.basis_moments(speed + 0.0 * geometry.p_n, -omega * geometry.p_n)
        for l, polynomial in enumerate(section_load_polynomial(tri_blade.airfoil, geometry.twist)):
            dense = jnp.einsum("mnf,nkf->mkn", polynomial, basis)
            for m in range(3):
                for k in range(4):
                    np.testing.assert_allclose(
                        moments[l][m][k] + 0.0 * geometry.p_n, dense[m, k], rtol=1e-12, atol=1e-12
                    )


@pytest.mark.slow
@pytest.mark.parametrize("name", ["vassberg_v", "tri_blade"])
def test_exact_average_equals_brute_force_quadrature(name):
    """With a transverse (precession) rate the elements are put in the CG plane: the
    average neglects the rate's small in-plane effect through their height above it."""
    design = bj.load_design(name)
    elements = design.elements(6)
    in_plane = eqx.tree_at(lambda e: e.position, elements, elements.position.at[..., 2].set(0.0))
    cases = [
        (elements, 25.0, 1.5, 80.0, (0.0, 0.0)),
        (in_plane, 25.0, -2.0, 20.0, (3.0, -5.0)),
        (in_plane, 10.0, 0.0, 300.0, (-8.0, 2.0)),
    ]
    for elements, speed, upflow, omega, transverse in cases:
        omega = omega * design.handedness
        args = (elements, design.airfoil, speed, upflow, omega, 1.225, jnp.array(transverse))
        exact = av.averaged_loads(*args)
        brute = av.revolution_average_by_quadrature(*args, n_azimuth=4000)
        for e, b in [(exact.force, brute.force), (exact.moment, brute.moment)]:
            np.testing.assert_allclose(e, b, atol=2e-5 * float(jnp.max(jnp.abs(e))))


@pytest.mark.slow
@pytest.mark.parametrize("chi", [0.6, 0.9, 1.0, 1.5, 3.0])
def test_planform_average_equals_closed_form_for_idealised_blade(idealised, chi):
    """At alpha = 0 exactly; d/d alpha at 0 to the span quadrature's accuracy (the per-
    element average has a square-root kink at eta = 1/chi)."""
    c = av.averaged_coefficients(idealised, chi, 0.0, n_per_blade=32)
    cl0, cla = idealised.airfoil.cl0, idealised.airfoil.cl_alpha
    np.testing.assert_allclose(c.lift, th.lift_coefficient(chi, 0.0, cl0, cla), rtol=1e-12)
    np.testing.assert_allclose(
        c.rolling, th.rolling_moment_coefficient(chi, 0.0, cl0, cla), rtol=1e-12
    )
    slope = jax.jacobian(lambda a: av.averaged_coefficients(idealised, chi, a, n_per_blade=32))(0.0)
    np.testing.assert_allclose(slope.lift, cla * th.alpha_lift_average(chi), rtol=1e-4)
    np.testing.assert_allclose(slope.rolling, cla * th.alpha_rolling_average(chi), rtol=1e-4)
    # Eqn 58: no mean pitching moment, no side force for the idealised blade.
    assert abs(float(c.pitching)) < 1e-12 and abs(float(c.side)) < 1e-12


def _with_reference(design):
    """Freeze the reference quantities so geometry changes do not rescale coefficients."""
    ref = design.reference_quantities()
    return eqx.tree_at(lambda d: d.reference, design, ref, is_leaf=lambda x: x is None)


@pytest.mark.slow
def test_taper_at_fixed_area_moves_load_inboard(idealised):
    """Same span and area, tapered: the chord moves toward the hub where the rotational
    speed is lower, so the mean lift and (more so) the rolling moment fall."""
    base = _with_reference(idealised)
    chord = base.planform.root_chord
    tapered = eqx.tree_at(
        lambda d: (d.planform.taper, d.planform.root_chord), base, (jnp.full(2, 0.5), chord / 0.75)
    )
    np.testing.assert_allclose(tapered.planform_area(), base.planform_area(), rtol=1e-12)
    c0, c1 = av.averaged_coefficients(base, 1.0, 0.0), av.averaged_coefficients(tapered, 1.0, 0.0)
    assert c1.lift < c0.lift and c1.rolling < c0.rolling
    assert c1.rolling / c0.rolling < c1.lift / c0.lift


def test_sweep_reduces_the_rotational_onset(idealised):
    """Blades rooted on a hub and swept back see the rotation at ``cos(sweep)`` of the hub
    radius (V_n = omega (p . u)), so lift and rolling moment fall with sweep."""
    base = eqx.tree_at(lambda d: d.planform.root_radius, idealised, jnp.full(2, 0.05))
    base = _with_reference(base)
    lifts, rollings = [], []
    for sweep in [0.0, 20.0, 40.0]:
        swept = eqx.tree_at(lambda d: d.planform.sweep, base, jnp.array([sweep, sweep]) * DEGREE)
        c = av.averaged_coefficients(swept, 1.0, 0.0)
        lifts.append(float(c.lift))
        rollings.append(float(c.rolling))
    assert lifts[0] > lifts[1] > lifts[2] and rollings[0] > rollings[1] > rollings[2]


def test_offset_toward_leading_edge_gives_nose_up_pitch_only(idealised):
    """Shifting a blade line by ``d`` toward its leading edge leaves V_n and the rolling arm
    unchanged; the advancing blade's extra lift then acts ``d`` ahead of the CG, a nose-up
    mean pitching moment linear in ``d``. (The paper's Eqn 58 holds for its radial
    blades; it does not hold for offset ones.) The offset-free pitch is not zero here: the
    section's centroid sits above the chord plane, so in-plane loads have an arm."""
    base = _with_reference(idealised)

    def at(offset):
        d = eqx.tree_at(lambda d: d.planform.offset, base, jnp.full(2, offset))
        return av.averaged_coefficients(d, 1.0, 0.02)

    c0, c1, c2 = at(0.0), at(0.01), at(0.02)
    np.testing.assert_allclose([c1.lift, c2.lift], c0.lift, rtol=1e-12)
    np.testing.assert_allclose([c1.rolling, c2.rolling], c0.rolling, rtol=1e-12)
    assert c1.pitching - c0.pitching > 0
    np.testing.assert_allclose(
        c2.pitching - c0.pitching, 2 * (c1.pitching - c0.pitching), rtol=1e-10
    )


def test_left_handed_mirror_has_the_same_coefficients(vassberg):
    mirror = vassberg.mirrored()
    assert mirror.handedness == -1
    for chi, alpha in [(0.85, 0.0), (1.2, 0.05)]:
        right = av.averaged_coefficients(vassberg, chi, alpha)
        left = av.averaged_coefficients(mirror, chi, alpha)
        for field in ["lift", "drag", "rolling", "pitching", "spin"]:
            np.testing.assert_allclose(getattr(left, field), getattr(right, field), atol=1e-12)


@pytest.mark.slow
def test_spin_torque_is_damping_at_zero_alpha(vassberg, tri_blade):
    for design in (vassberg, tri_blade):
        assert av.averaged_coefficients(design, 1.0, 0.0).spin < 0
        assert av.averaged_coefficients(design, 1.0, 0.0).drag > 0


@pytest.fixture(scope="module")
def derived_vassberg(vassberg):
    """The V with mass properties from geometry, so the CG moves with the planform."""
    return eqx.tree_at(lambda d: d.mass_override, vassberg, None)


@eqx.filter_jit
def _objective(design):
    c = av.averaged_coefficients(design, 0.9, 0.04, n_per_blade=8)
    return c.rolling / c.lift + c.spin


_gradient = eqx.filter_jit(jax.grad(_objective))


@pytest.mark.parametrize(
    "leaf",
    [
        lambda d: d.planform.root_chord,
        lambda d: d.planform.taper,
        lambda d: d.planform.sweep,
        lambda d: d.planform.offset,
        lambda d: d.planform.twist,
        lambda d: d.airfoil.cl0,
        lambda d: d.airfoil.cd0,
        lambda d: d.airfoil.max_thickness_x,
    ],
)
@pytest.mark.slow
def test_coefficient_gradients_match_finite_differences(derived_vassberg, leaf):
    grad = _gradient(derived_vassberg)
    scale = float(np.max(np.abs(np.asarray(leaf(derived_vassberg))))) or 1.0
    fd = central_difference(_objective, derived_vassberg, leaf, 1e-6 * scale)
    np.testing.assert_allclose(leaf(grad), fd, rtol=1e-5, atol=1e-8)


@pytest.mark.slow
def test_no_nan_gradients_over_the_chi_alpha_grid(vassberg, tri_blade):
    chis = jnp.linspace(0.5, 4.0, 15)
    alphas = jnp.linspace(-10.0, 10.0, 9) * DEGREE

    def coefficients(design, chi, alpha):
        c = av.averaged_coefficients(design, chi, alpha, n_per_blade=6)
        return c.lift + c.rolling + c.pitching + c.spin + c.drag

    grad = jax.vmap(jax.grad(coefficients, argnums=(0, 1, 2)), (None, 0, 0))
    chi_grid, alpha_grid = (x.ravel() for x in jnp.meshgrid(chis, alphas))
    for design in (vassberg, tri_blade):
        g = eqx.filter_jit(grad)(design, chi_grid, alpha_grid)
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(g))


@eqx.filter_jit
def _trim_and_radii(design):
    """Planform trim alpha (Eqn 68 target from the design's own inertia, theta = 60 deg,
    chi = 1.2) and the path radii of Eqn 63 and of the planform rolling moment."""
    theta, chi = 60 * DEGREE, 1.2
    props, ref = design.mass_properties(), design.reference_quantities()
    target = th.trim_ratio(props.inertia[2, 2], props.mass, ref.radius, theta, chi)

    def coefficients(alpha):
        c = av.averaged_coefficients(design, chi, alpha, n_per_blade=6)
        return c.lift, c.rolling

    solution = th.trim(coefficients, target)
    _, cm = coefficients(0.0)
    rp63 = th.flight_path_radius(props.mass, theta, design.airfoil.cl0, ref.area, 1.225)
    rp = th.flight_path_radius_gyroscopic(
        props.inertia[2, 2], theta, chi, cm, ref.area, ref.radius, 1.225
    )
    return jnp.stack([solution.alpha, rp63, rp])


_trim_and_radii_jacobian = eqx.filter_jit(jax.jacobian(_trim_and_radii))


@pytest.mark.parametrize(
    "leaf",
    [
        lambda d: d.planform.root_chord,
        lambda d: d.planform.sweep,
        lambda d: d.airfoil.cl0,
        lambda d: d.airfoil.thickness_ratio,
        lambda d: d.ballast.mass,
    ],
)
@pytest.mark.slow
def test_trim_and_radius_gradients_match_finite_differences(tri_blade, leaf):
    assert bool(jnp.isfinite(_trim_and_radii(tri_blade)[0]))  # this design trims
    jac = _trim_and_radii_jacobian(tri_blade)
    scale = float(np.max(np.abs(np.asarray(leaf(tri_blade)))))
    for k in range(3):
        fd = central_difference(lambda d, k=k: _trim_and_radii(d)[k], tri_blade, leaf, 1e-5 * scale)
        np.testing.assert_allclose(leaf(jac)[k], fd, rtol=1e-5, atol=1e-9)
