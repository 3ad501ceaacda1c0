"""The paper's closed forms (Sec. V-VIII) against direct quadrature and its own numbers."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from boomerang_jax import theory as th
from boomerang_jax.units import DEGREE, INCH, SLUG

CL0, CLA = 0.262, 3.056  # Eqn 75
RHO_PAPER = 1.3755e-6  # slug/in^3 (Nomenclature)
M, I33, R = 0.0207, 0.534, 12.0  # Table II, slug, slug in^2, in
S_REF = 59.80  # Table I, in^2

CHIS = [0.5, 0.7, 0.85, 0.95, 0.999, 1.0, 1.2, 2.0, 4.0]


def _gauss(a, b, n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def direct_quadrature(chi, alpha, cl0, cla, moment: bool):
    """(1/pi) int_0^pi int_0^1 [V_n^2 C_l0 + |V_n| V_z C_la] (eta cos psi) d eta d psi, with
    V = 1, V_n = cos psi + chi eta and V_z = alpha (Eqns 27-31, 45), by Gauss-Legendre
    split at every kink of |V_n|, so it converges to rounding error."""
    breaks = [0.0, np.pi / 2, np.pi] if chi >= 1 else [0.0, np.pi / 2, np.arccos(-chi), np.pi]
    total = 0.0
    for lo, hi in zip(breaks[:-1], breaks[1:], strict=True):
        for psi, w_psi in zip(*_gauss(lo, hi, 60), strict=True):
            c = np.cos(psi)
            kink = -c / chi
            cuts = [0.0, kink, 1.0] if 0.0 < kink < 1.0 else [0.0, 1.0]
            inner = 0.0
            for a, b in zip(cuts[:-1], cuts[1:], strict=True):
                eta, w_eta = _gauss(a, b, 8)
                v_n = c + chi * eta
                integrand = v_n**2 * cl0 + np.abs(v_n) * alpha * cla
                if moment:
                    integrand = integrand * eta * c
                inner += np.sum(integrand * w_eta)
            total += w_psi * inner
    return total / np.pi


@pytest.mark.parametrize("chi", CHIS)
@pytest.mark.parametrize("alpha", [0.0, 0.05, -0.08])
def test_closed_forms_equal_direct_quadrature(chi, alpha):
    cl = th.lift_coefficient(chi, alpha, CL0, CLA)
    cm = th.rolling_moment_coefficient(chi, alpha, CL0, CLA)
    np.testing.assert_allclose(cl, direct_quadrature(chi, alpha, CL0, CLA, False), rtol=1e-6)
    np.testing.assert_allclose(cm, direct_quadrature(chi, alpha, CL0, CLA, True), rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("chi", [0.6, 0.9, 1.0, 1.7])
def test_cyclic_forms_equal_spanwise_integrals(chi):
    """Eqns 32, 36-39, 46, 50-53 at every azimuth, against quadrature in span."""
    eta, w = _gauss(0.0, 1.0, 4000)  # kinked integrand: plain high-order is enough here
    for psi in np.linspace(0.0, 2 * np.pi, 37):
        v_n = np.cos(psi) + chi * eta
        np.testing.assert_allclose(th.cyclic_basic_lift(psi, chi), np.sum(v_n**2 * w), atol=1e-12)
        np.testing.assert_allclose(
            th.cyclic_alpha_lift(psi, chi), np.sum(np.abs(v_n) * w), atol=1e-6
        )
        rolling = np.sum(v_n**2 * eta * w) * np.cos(psi)
        np.testing.assert_allclose(th.cyclic_basic_rolling(psi, chi), rolling, atol=1e-12)
        alpha_rolling = np.sum(np.abs(v_n) * eta * w) * np.cos(psi)
        np.testing.assert_allclose(th.cyclic_alpha_rolling(psi, chi), alpha_rolling, atol=1e-6)


@pytest.mark.slow
def test_cyclic_forms_average_to_the_closed_forms():
    psi, w = _gauss(0.0, 2 * np.pi, 400)
    for chi in [0.8, 1.5]:
        mean = lambda f, chi=chi: np.sum(f(psi, chi) * w) / (2 * np.pi)  # noqa: E731
        np.testing.assert_allclose(
            mean(th.cyclic_basic_lift), th.basic_lift_average(chi), rtol=1e-10
        )
        np.testing.assert_allclose(
            mean(th.cyclic_alpha_lift), th.alpha_lift_average(chi), rtol=1e-4
        )
        np.testing.assert_allclose(
            mean(th.cyclic_basic_rolling), th.basic_rolling_average(chi), rtol=1e-10
        )
        np.testing.assert_allclose(
            mean(th.cyclic_alpha_rolling), th.alpha_rolling_average(chi), rtol=1e-4
        )


def test_approximations_agree_at_and_above_chi_one():
    """Eqns 43/56 reduce to Eqns 40/54 for chi >= 1 (the 'smooth transition' check)."""
    for chi in [1.0, 1.3, 3.0]:
        for approx in (th.alpha_lift_average, th.alpha_rolling_average):
            np.testing.assert_allclose(approx(chi, True), approx(chi, False), rtol=1e-14)
    # Exact forms are continuous across chi = 1 from below.
    np.testing.assert_allclose(
        th.alpha_lift_average(1 - 1e-9), th.alpha_lift_average(1.0), atol=1e-6
    )
    np.testing.assert_allclose(
        th.alpha_rolling_average(1 - 1e-9), th.alpha_rolling_average(1.0), atol=1e-6
    )


def test_hess_model_in_chi_form_is_the_same_model():
    a, b, omega, v, radius = 0.01, 0.02, 88.0, 26.8, 0.3
    np.testing.assert_allclose(
        th.hess_loads(a, b, omega, v),
        th.hess_loads_chi(a, b, omega * radius / v, v, radius),
        rtol=1e-14,
    )


def test_precession_rate_solves_eqn_12_and_tends_to_eqn_14():
    theta, m, radius, psi_dot, moment = 1.2, 0.3, 0.3, 88.0, 0.05
    phi_dot = th.precession_rate(moment, theta, m, radius, psi_dot)
    eqn12 = (
        0.25
        * m
        * radius**2
        * (phi_dot**2 * np.sin(theta) * np.cos(theta) + 2 * psi_dot * phi_dot * np.sin(theta))
    )
    np.testing.assert_allclose(eqn12, moment, rtol=1e-12)
    approx = th.precession_rate_gyroscopic(moment, theta, 0.5 * m * radius**2, psi_dot)
    np.testing.assert_allclose(phi_dot, approx, rtol=1e-2)  # phi_dot/psi_dot ~ 1e-3


def test_paper_flight_path_radius_2783_inches():
    """Sec. XII: R_p = 2,783 in from Eqn 63 with Table II, C_l0 = 0.262, theta = 75 deg."""
    rp = th.flight_path_radius(M, 75 * DEGREE, CL0, S_REF, RHO_PAPER)
    np.testing.assert_allclose(rp, 2783.0, atol=0.5)
    # Same in SI.
    rp_si = th.flight_path_radius(M * SLUG, 75 * DEGREE, CL0, S_REF * INCH**2, 1.225)
    np.testing.assert_allclose(rp_si / INCH, 2783.0, atol=1.0)


def test_eqn_63_is_the_gyroscopic_radius_with_disk_inertia():
    theta, chi = 1.3, 0.9
    disk = 0.5 * M * R**2
    rp = th.flight_path_radius_gyroscopic(disk, theta, chi, CL0 * chi / 3, S_REF, R, RHO_PAPER)
    np.testing.assert_allclose(
        rp, th.flight_path_radius(M, theta, CL0, S_REF, RHO_PAPER), rtol=1e-12
    )


def test_equilibrium_inclination_paper_numbers():
    """Eqn 66: 71.6 deg at chi = 0.85; Sec. VII: 25.9 deg at chi = 3; Eqn 65 bound."""
    np.testing.assert_allclose(th.equilibrium_inclination(0.85) / DEGREE, 71.6, atol=0.05)
    np.testing.assert_allclose(th.equilibrium_inclination(3.0) / DEGREE, 25.9, atol=0.05)
    assert np.isnan(th.equilibrium_inclination(th.CHI_MIN - 1e-3))
    np.testing.assert_allclose(th.equilibrium_inclination(th.CHI_MIN + 1e-12), np.pi / 2, atol=1e-5)
    assert np.isfinite(jax.grad(th.equilibrium_inclination)(0.6))  # no solution: zero, not NaN


def test_eqn_67_is_eqn_63_at_the_equilibrium_inclination():
    for chi in [0.8, 1.0, 2.5]:
        theta = th.equilibrium_inclination(chi)
        np.testing.assert_allclose(
            th.flight_path_radius_chi(M, chi, CL0, S_REF, RHO_PAPER),
            th.flight_path_radius(M, theta, CL0, S_REF, RHO_PAPER),
            rtol=1e-12,
        )


def test_eqn_60_lift_balance_equals_eqn_63_at_equilibrium():
    """With the basic lift (Eqn 33) at the Eqn 64 inclination, both radii agree."""
    chi = 1.1
    theta = th.equilibrium_inclination(chi)
    cl = th.lift_coefficient(chi, 0.0, CL0, CLA)
    np.testing.assert_allclose(
        th.lift_balance_radius(M, theta, cl, S_REF, RHO_PAPER),
        th.flight_path_radius(M, theta, CL0, S_REF, RHO_PAPER),
        rtol=1e-12,
    )


def test_bounce_paper_numbers():
    """Sec. IV: halving V raises omega by about 75% and gives chi_1 of about 3.0."""
    np.testing.assert_allclose(th.bounce_spin_ratio(0.5), 1.75, atol=0.01)
    np.testing.assert_allclose(th.bounce_chi(0.5) / 0.85, 3.5, atol=0.02)
    np.testing.assert_allclose(th.bounce_chi(0.5), 3.0, atol=0.02)
    # Eqn 20 conserves kinetic energy (disk inertia, per unit m/2).
    chi0, r = 0.85, 0.5
    before = 2 + chi0**2
    after = (2 + th.bounce_chi(r, chi0) ** 2) * r**2
    np.testing.assert_allclose(before, after, rtol=1e-12)


def test_trim_at_alpha_zero_on_the_equilibrium_inclination_with_disk_inertia():
    """Sec. VII and VIII agree: Eqn 68 with I = m R^2/2 at the Eqn 64 inclination is
    satisfied by the basic coefficients, so the trim angle of attack is zero."""
    for chi in [0.8, 1.0, 1.6]:
        theta = th.equilibrium_inclination(chi)
        target = th.trim_ratio(0.5 * M * R**2, M, R, theta, chi)
        solution = th.trim(th.paper_coefficients(chi, CL0, CLA), target)
        assert bool(solution.found)
        np.testing.assert_allclose(solution.alpha, 0.0, atol=1e-12)


@pytest.mark.slow
def test_trim_matches_the_linear_solution_and_its_gradient():
    """Eqns 44/57 are linear in alpha, so trim has a closed form to check the root solve
    and its implicit gradient against."""
    chi = 1.5

    def linear(target, cl0):
        cl0_, cla_ = cl0 * th.basic_lift_average(chi), CLA * th.alpha_lift_average(chi)
        cm0_, cma_ = cl0 * th.basic_rolling_average(chi), CLA * th.alpha_rolling_average(chi)
        return (target * cl0_ - cm0_) / (cma_ - target * cla_)

    def solved(target, cl0):
        return th.trim(th.paper_coefficients(chi, cl0, CLA), target).alpha

    target = 0.30
    np.testing.assert_allclose(solved(target, CL0), linear(target, CL0), rtol=1e-10)
    grads = jax.grad(solved, argnums=(0, 1))(target, CL0)
    h = 1e-6
    fd = [
        (solved(target + h, CL0) - solved(target - h, CL0)) / (2 * h),
        (solved(target, CL0 + h) - solved(target, CL0 - h)) / (2 * h),
    ]
    np.testing.assert_allclose(grads, fd, rtol=1e-6)


def test_trim_reports_no_solution_honestly():
    """Paper Sec. XI example: chi = 1.2, theta = 70 deg, Table II inertia. Eqn 68 gives
    0.190 (the paper prints 0.202, which is Eqn 68 with sin(theta) instead of
    sin^2(theta)); with the BET 3D coefficients the ratio C_M/C_L never falls below
    b/d = 0.256 for alpha > 0, so no trim exists (the paper's 2.5 deg is read off the CFD
    curve of Fig. 39)."""
    target = th.trim_ratio(I33, M, R, 70 * DEGREE, 1.2)
    np.testing.assert_allclose(target, 0.1898, atol=5e-5)
    np.testing.assert_allclose(I33 / (M * R**2) * np.sin(70 * DEGREE) * 1.2, 0.202, atol=5e-4)
    solution = th.trim(th.paper_coefficients(1.2, CL0, CLA), target)
    assert not bool(solution.found)
    assert np.isnan(solution.alpha)


def test_dynamic_stability_for_chi_at_least_one():
    """Eqn 73 holds for all chi; the autodiff slope of C_M/C_L equals Eqn 72 and is < 0."""
    chis = jnp.linspace(1.0, 4.0, 13)
    assert bool(jnp.all(th.stability_polynomial(chis) > 0))
    for chi in chis:
        for alpha in [-0.05, 0.0, 0.1]:
            slope = th.stability_slope(th.paper_coefficients(chi, CL0, CLA), alpha)
            np.testing.assert_allclose(
                slope, th.stability_slope_closed_form(chi, alpha, CL0, CLA), rtol=1e-10
            )
            assert slope < 0


@pytest.mark.slow
def test_no_nan_gradients_over_the_chi_alpha_grid():
    def outputs(chi, alpha, cl0, cla):
        return jnp.stack(
            [
                th.lift_coefficient(chi, alpha, cl0, cla),
                th.rolling_moment_coefficient(chi, alpha, cl0, cla),
                th.lift_coefficient(chi, alpha, cl0, cla, approximate=True),
                th.rolling_moment_coefficient(chi, alpha, cl0, cla, approximate=True),
                th.equilibrium_inclination(chi),
            ]
        )

    jac = jax.vmap(
        jax.vmap(jax.jacobian(outputs, argnums=(0, 1, 2, 3)), (None, 0, None, None)),
        (0, None, None, None),
    )
    chis = jnp.linspace(0.5, 4.0, 36)
    alphas = jnp.linspace(-10, 10, 21) * DEGREE
    grads = jac(chis, alphas, CL0, CLA)
    for g in grads:
        assert bool(jnp.all(jnp.isfinite(g)))
