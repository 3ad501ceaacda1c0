"""Instantaneous blade-element loads: the paper's cyclic forms, closed-form limits, signs."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from boomerang_jax import aero
from boomerang_jax import averaging as av
from boomerang_jax import theory as th


@pytest.fixture(scope="module")
def stick(idealised):
    """The idealised pair with many elements: its blade 2 starts along -b2 with its chord
    along +b1, so its own phase equals the body azimuth; blade 1 is half a turn behind.
    The paper's blade has its CG in the chord plane; ours sits above it (flat-bottomed
    section), so the elements are moved into the CG plane for the comparison."""
    elements = idealised.elements(128)
    return idealised, eqx.tree_at(
        lambda e: e.position, elements, elements.position.at[..., 2].set(0)
    )


@pytest.mark.slow
def test_cyclic_loads_are_eqns_32_36_to_39_46_50_to_53(stick):
    """Per-blade lift and rolling moment over a revolution with the paper's linearised onset
    (V_n = V cos(psi) + omega r, V_z = alpha V: in-plane speed 1, upflow alpha). Exact for
    alpha = 0; with alpha the span integrand has a |V_n| kink, which Gauss-Legendre nodes
    resolve to ~1e-5."""
    design, elements = stick
    ref = design.reference_quantities()
    radius, blade_area = ref.radius, ref.area / 2
    cl0, cla = design.airfoil.cl0, design.airfoil.cl_alpha
    psi = jnp.linspace(0.0, 2 * jnp.pi, 73)
    for chi, alpha in [(1.0, 0.0), (0.7, 0.05), (1.6, -0.04)]:
        sweep = av.azimuth_sweep(elements, design.airfoil, 1.0, alpha, chi / radius, 1.0, psi)
        q = 0.5
        lift = sweep.force[:, 1, 2] / (q * blade_area)  # blade 2 (phase = psi)
        # Paper Eqn 45's arm is y = r cos(psi) about the freestream axis, -d1 here.
        rolling = -sweep.moment[:, 1, 0] / (q * blade_area * radius)
        expected_lift = cl0 * th.cyclic_basic_lift(psi, chi) + alpha * cla * th.cyclic_alpha_lift(
            psi, chi
        )
        expected_rolling = cl0 * th.cyclic_basic_rolling(
            psi, chi
        ) + alpha * cla * th.cyclic_alpha_rolling(psi, chi)
        tolerance = 1e-12 if alpha == 0.0 else 3e-5
        np.testing.assert_allclose(lift, expected_lift, atol=tolerance)
        np.testing.assert_allclose(rolling, expected_rolling, atol=tolerance)
        # Blade 1 is the same curve half a revolution later.
        np.testing.assert_allclose(
            jnp.roll(sweep.force[:-1, 0, 2], 36), sweep.force[:-1, 1, 2], atol=1e-9
        )


def _loads(design, elements, vel, omega, **kw):
    return aero.element_loads(
        elements, design.airfoil, jnp.asarray(vel), jnp.asarray(omega), 1.225, **kw
    )


def test_pure_spin_drag_torque_closed_form(idealised):
    """Spinning in still air (hover): each section sees V_n = omega r, drag C_d0 (omega r)^2
    and camber lift C_l0 (omega r)^2, so the torque is -2 (rho/2) C_d0 C omega^2 R^4 / 4 and
    the lift 2 (rho/2) C_l0 C omega^2 R^3 / 3 (two untapered blades), exactly."""
    cd0, omega = 0.05, 90.0
    design = eqx.tree_at(lambda d: d.airfoil.cd0, idealised, jnp.asarray(cd0))
    elements = design.elements(4)
    force, moment = _loads(design, elements, [0.0, 0.0, 0.0], [0.0, 0.0, omega]).total()
    r, c = design.planform.span[0], design.planform.root_chord[0]
    expected = -2 * 0.5 * 1.225 * cd0 * c * omega**2 * r**4 / 4
    np.testing.assert_allclose(moment[2], expected, rtol=1e-12)
    cl0 = design.airfoil.cl0
    np.testing.assert_allclose(
        force[2], 2 * 0.5 * 1.225 * cl0 * c * omega**2 * r**3 / 3, rtol=1e-12
    )
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-12)


def test_upflow_through_a_spinning_disk_drives_the_spin(idealised):
    """Air rising through a spinning, drag-free disk tilts each section's lift forward
    (in-plane lift C_l0 V_n V_z): a spin-up torque 2 (rho/2) C_l0 C omega V_z R^3 / 3."""
    omega, v_z = 60.0, 2.0
    elements = idealised.elements(4)
    force, moment = _loads(idealised, elements, [0.0, 0.0, -v_z], [0.0, 0.0, omega]).total()
    r, c = idealised.planform.span[0], idealised.planform.root_chord[0]
    cl0, cla = idealised.airfoil.cl0, idealised.airfoil.cl_alpha
    np.testing.assert_allclose(
        moment[2], 2 * 0.5 * 1.225 * cl0 * c * omega * v_z * r**3 / 3, rtol=1e-12
    )
    # Normal force: C_l0 (omega r)^2 + C_la omega r V_z, integrated.
    expected_lift = 2 * 0.5 * 1.225 * c * (cl0 * omega**2 * r**3 / 3 + cla * omega * v_z * r**2 / 2)
    np.testing.assert_allclose(force[2], expected_lift, rtol=1e-12)


def test_translation_along_the_chord_gives_profile_drag_and_camber_lift(vassberg):
    """Not spinning, moving leading edge first along one blade's chord: that blade's drag
    opposes the motion and its camber lifts, both with the section dynamic pressure."""
    elements = vassberg.elements(4)
    t = elements.chord_dir[0, 0]
    loads = _loads(vassberg, elements, 20.0 * t, [0.0, 0.0, 0.0])
    blade_force = jnp.sum(loads.force[0], axis=0)
    q_area = 0.5 * 1.225 * 20.0**2 * jnp.sum(elements.chord[0] * elements.width[0])
    np.testing.assert_allclose(blade_force[:2], -vassberg.airfoil.cd0 * q_area * t[:2], rtol=1e-12)
    np.testing.assert_allclose(blade_force[2], vassberg.airfoil.cl0 * q_area, rtol=1e-12)


def test_loads_and_gradients_finite_where_v_n_crosses_zero(vassberg):
    """An element exactly at V_n = 0 (reversed-flow circle): finite loads and gradients,
    with and without smoothing; smoothing changes the loads by O(eps)."""
    elements = vassberg.elements(4)
    p, t = elements.position[0, 1], elements.chord_dir[0, 1]
    omega = jnp.array([0.0, 0.0, 80.0])
    # Choose the CG velocity so this element's chordwise velocity is exactly zero.
    v_el = jnp.cross(omega, p)
    vel = -jnp.dot(v_el, t) * t + jnp.array([0.0, 0.0, -1.0])

    def total(vel, omega, eps):
        f, m = _loads(vassberg, elements, vel, omega, abs_eps=eps).total()
        return jnp.sum(f) + jnp.sum(m)

    for eps in [0.0, 0.05]:
        value = total(vel, omega, eps)
        grads = jax.grad(total, argnums=(0, 1))(vel, omega, eps)
        assert np.isfinite(value) and all(bool(jnp.all(jnp.isfinite(g))) for g in grads)
    np.testing.assert_allclose(total(vel, omega, 1e-3), total(vel, omega, 0.0), rtol=1e-4)


def test_direct_sectional_loads_equal_the_polynomial_on_the_basis(vassberg):
    """`sectional_loads` (the simulator's hot path) and `section_load_polynomial` on
    `load_basis` (what the revolution average integrates) are the same model."""
    airfoil = eqx.tree_at(lambda a: a.cd_alpha2, vassberg.airfoil, jnp.asarray(1.3))
    v_n = jnp.linspace(-30.0, 30.0, 61)
    for v_z, twist, eps in [(0.0, 0.0, 0.0), (2.0, 0.05, 0.0), (-1.5, -0.04, 0.1)]:
        normal, inplane = aero.sectional_loads(airfoil, v_n, v_z, twist, eps)
        poly_n, poly_t = aero.section_load_polynomial(airfoil, jnp.full_like(v_n, twist))
        powers = jnp.array([1.0, v_z, v_z**2])
        basis = aero.load_basis(v_n, eps)
        np.testing.assert_allclose(
            normal, jnp.einsum("m,mnf,nf->n", powers, poly_n, basis), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            inplane, jnp.einsum("m,mnf,nf->n", powers, poly_t, basis), rtol=1e-12, atol=1e-12
        )


@pytest.mark.slow
def test_load_matrices_sum_the_element_loads(tri_blade):
    elements = tri_blade.elements(5)
    matrices = aero.load_matrices(elements)
    vel, omega = jnp.array([12.0, -3.0, 1.5]), jnp.array([0.7, -1.1, 95.0])
    force, moment = aero.total_loads(matrices, tri_blade.airfoil, vel, omega, 1.2, 0.05)
    expected = aero.element_loads(elements, tri_blade.airfoil, vel, omega, 1.2, 0.05).total()
    np.testing.assert_allclose(force, expected[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(moment, expected[1], rtol=1e-12, atol=1e-14)
