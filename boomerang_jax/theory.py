"""The paper's closed-form theory (Sections III-VIII), as differentiable JAX functions.

Blade element theory (BET) for the idealised blade (untapered, radial, zero offset,
linear lift, Eqns 26-58), Hess's model (Eqns 23, 25), gyroscopic precession (Eqns
13-14), the bounce (Eqns 20-22), the flight-path radius and equilibrium inclination
(Eqns 59-67), static trim (Eqn 68) and dynamic stability (Eqns 69-73).

Coefficients are per blade and nondimensionalised as the paper does: lift by ``q S``,
rolling moment by ``q S R``, with ``S = R C`` the blade's area and ``q = rho V^2 / 2``;
``alpha`` in radians, ``chi = omega R / V``. Where the paper gives an exact result and an
approximation (Eqns 41 vs 43, 55 vs 56), the exact one is the default and
``approximate=True`` selects the paper's. Functions broadcast over array inputs and
have finite gradients everywhere in ``chi > 0`` (the chi < 1 and chi >= 1 branches are
guarded with the double-``where`` trick).
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, Float

from .units import DEGREE

CHI_MIN = 0.5 * 2.0**0.5  # Eqn 65: the least tip-speed ratio with an equilibrium (0.707)


def _branches(chi):
    """Safe copies of ``chi`` for the ``chi < 1`` and ``chi >= 1`` branches."""
    chi = jnp.asarray(chi, dtype=float)
    below = chi < 1.0
    return below, jnp.where(below, chi, 0.5), jnp.where(below, 2.0, chi)


def _cutoff(chi_below):
    """Eqn 42's cut-off angle ``psi_c = arccos(-chi)`` for ``chi < 1``."""
    return jnp.arccos(-chi_below)


# --- cyclic loads over one revolution (per blade) --------------------------------------
def _abs_linear_integral(a, b):
    """``int_0^1 |a + b eta| d eta`` for ``b > 0`` (Eqn 34 and its one-signed cases)."""
    crossing = (a < 0.0) & (a + b > 0.0)
    return jnp.where(a >= 0.0, a + b / 2, jnp.where(crossing, a * a / b + a + b / 2, -a - b / 2))


def _abs_quadratic_integral(a, b):
    """``int_0^1 |a eta + b eta^2| d eta`` for ``b > 0`` (Eqn 48 and one-signed cases)."""
    crossing = (a < 0.0) & (a + b > 0.0)
    return jnp.where(
        a >= 0.0,
        a / 2 + b / 3,
        jnp.where(crossing, -(a**3) / (3 * b * b) + a / 2 + b / 3, -a / 2 - b / 3),
    )


def cyclic_basic_lift(psi, chi):
    """Basic lift over a revolution, ``L_0(psi) / (q S C_l0)`` (Eqn 32)."""
    c = jnp.cos(psi)
    return c * c + chi * c + chi * chi / 3.0


def cyclic_alpha_lift(psi, chi):
    """Lift due to angle of attack, ``L_alpha(psi) / (q S alpha C_la)`` (Eqns 35-39)."""
    return _abs_linear_integral(jnp.cos(psi), chi)


def cyclic_basic_rolling(psi, chi):
    """Basic rolling moment, ``M_0(psi) / (q S R C_l0)`` (Eqn 46)."""
    c = jnp.cos(psi)
    return 0.5 * c**3 + (2.0 / 3.0) * chi * c * c + 0.25 * chi * chi * c


def cyclic_alpha_rolling(psi, chi):
    """Rolling moment due to alpha, ``M_alpha(psi) / (q S R alpha C_la)`` (Eqns 49-53)."""
    c = jnp.cos(psi)
    return c * _abs_quadratic_integral(c, chi)


# --- revolution averages -----------------------------------------------------------------
def basic_lift_average(chi):
    """``L_0 bar / (q S C_l0) = 1/2 + chi^2/3`` (Eqn 33)."""
    return 0.5 + chi * chi / 3.0


def alpha_lift_average(chi, approximate: bool = False):
    """``L_alpha bar / (q S alpha C_la)``: Eqn 40 for chi >= 1; Eqn 41 (exact) or Eqn 43
    (the paper's approximation, ``approximate=True``) for chi < 1."""
    below, lo, hi = _branches(chi)
    above_value = hi / 2 + 1 / (4 * hi)
    if approximate:
        below_value = (lo / 2 + 1 / (4 * lo)) * (
            1 - 2 * 2**0.5 / jnp.pi * jnp.sqrt(1 - lo)
        ) + 1.5 / jnp.pi * jnp.sqrt(1 - lo * lo)
    else:
        below_value = (
            1.5 * jnp.sqrt(1 - lo * lo) + (lo + 1 / (2 * lo)) * (_cutoff(lo) - jnp.pi / 2)
        ) / jnp.pi
    return jnp.where(below, below_value, above_value)


def basic_rolling_average(chi):
    """``M_0 bar / (q S R C_l0) = chi / 3`` (Eqn 47)."""
    return jnp.asarray(chi, dtype=float) / 3.0


def alpha_rolling_average(chi, approximate: bool = False):
    """``M_alpha bar / (q S R alpha C_la)``: Eqn 54 for chi >= 1; Eqn 55 (exact) or Eqn 56
    (``approximate=True``) for chi < 1."""
    below, lo, hi = _branches(chi)
    above_value = 0.25 - 1 / (16 * hi * hi)
    root = jnp.sqrt(1 - lo * lo)
    if approximate:
        below_value = (
            (0.25 - 1 / (16 * lo * lo))
            + 2**0.5 * jnp.sqrt(1 - lo) / (2 * jnp.pi) * (1 / (4 * lo * lo) - 1)
            + root / (4 * jnp.pi) * (1 / (2 * lo) + lo)
        )
    else:
        gap = jnp.pi - 2 * _cutoff(lo)
        below_value = (
            gap / (16 * jnp.pi * lo * lo)
            + root / (8 * jnp.pi * lo)
            - gap / (4 * jnp.pi)
            + lo * root / (4 * jnp.pi)
        )
    return jnp.where(below, below_value, above_value)


def lift_coefficient(chi, alpha, cl0, cl_alpha, approximate: bool = False):
    """Time-averaged lift coefficient ``C_L bar`` (Eqn 44; exact chi < 1 form by default)."""
    return cl0 * basic_lift_average(chi) + alpha * cl_alpha * alpha_lift_average(chi, approximate)


def rolling_moment_coefficient(chi, alpha, cl0, cl_alpha, approximate: bool = False):
    """Time-averaged rolling-moment coefficient ``C_M bar`` (Eqn 57; exact by default)."""
    return cl0 * basic_rolling_average(chi) + alpha * cl_alpha * alpha_rolling_average(
        chi, approximate
    )


# --- Hess's model (Sec. V) ----------------------------------------------------------------
def hess_loads(a, b, omega, speed):
    """Hess's time-averaged lift ``a omega^2`` and rolling moment ``b omega V`` (Eqn 23)."""
    return a * omega**2, b * omega * speed


def hess_loads_chi(a, b, chi, speed, radius):
    """Eqn 23 in terms of ``chi``: ``(a/R^2) chi^2 V^2`` and ``(b/R) chi V^2`` (Eqn 25)."""
    return (a / radius**2) * chi**2 * speed**2, (b / radius) * chi * speed**2


# --- gyroscope (Sec. III) -----------------------------------------------------------------
def precession_rate(moment, theta, mass, radius, psi_dot):
    """Steady precession rate ``phi_dot`` of a disk (``I33 = m R^2 / 2``) under a moment
    about the node, positive branch of Eqn 13 (rad/s)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return (-psi_dot + jnp.sqrt(psi_dot**2 + 4 * c * moment / (s * mass * radius**2))) / c


def precession_rate_gyroscopic(moment, theta, spin_inertia, psi_dot):
    """Eqn 14: ``phi_dot = M_n / (sin(theta) I33 psi_dot)``, for ``phi_dot << psi_dot``."""
    return moment / (jnp.sin(theta) * spin_inertia * psi_dot)


# --- the bounce (Sec. IV) -----------------------------------------------------------------
def bounce_spin_ratio(speed_ratio, chi0=0.85):
    """``omega_1 / omega_0`` after a bounce that conserves kinetic energy and leaves
    ``V_1 = speed_ratio V_0`` (Eqn 20, disk inertia; Eqn 21 is ``chi0 = 0.85``)."""
    return jnp.sqrt(1.0 + 2.0 / chi0**2 * (1.0 - speed_ratio**2))


def bounce_chi(speed_ratio, chi0=0.85):
    """Tip-speed ratio after the bounce, ``chi_1`` (Eqn 22 times ``chi0``)."""
    return chi0 * bounce_spin_ratio(speed_ratio, chi0) / speed_ratio


# --- flight path (Sec. VII) ---------------------------------------------------------------
def flight_path_radius(mass, theta, cl0, area, air_density):
    """Radius of the circular flight path, ``3 m sin(theta) / (rho S C_l0)`` (Eqn 63, m).

    Assumes disk inertia ``I33 = m R^2 / 2`` and trim at ``alpha = 0``; see
    `flight_path_radius_gyroscopic` for a real spin inertia.
    """
    return 3.0 * mass * jnp.sin(theta) / (air_density * area * cl0)


def flight_path_radius_chi(mass, chi, cl0, area, air_density):
    """Eqn 67: ``6 m / (rho S C_l0 sqrt(3 + 2 chi^2))`` (Eqn 63 at the Eqn 64 inclination)."""
    return 6.0 * mass / (air_density * area * cl0 * jnp.sqrt(3.0 + 2.0 * chi**2))


def flight_path_radius_gyroscopic(spin_inertia, theta, chi, cm_bar, area, radius, air_density):
    """Path radius from precession alone, for any spin inertia and rolling moment (m).

    Eqns 14 and 59 with ``M = q S R C_M bar``: ``R_p = 2 I33 sin(theta) chi /
    (rho S R^2 C_M bar)``. With ``I33 = m R^2 / 2`` and ``C_M bar = C_l0 chi / 3``
    (Eqn 47) it is Eqn 63.
    """
    return 2.0 * spin_inertia * jnp.sin(theta) * chi / (air_density * area * radius**2 * cm_bar)


def lift_balance_radius(mass, theta, cl_bar, area, air_density):
    """Path radius from the lift/centripetal balance ``L sin(theta) = m V^2 / R_p``
    (Eqn 60): ``2 m / (rho S C_L bar sin(theta))`` (m), independent of speed."""
    return 2.0 * mass / (air_density * area * cl_bar * jnp.sin(theta))


def equilibrium_inclination(chi):
    """Inclination of a level circular flight (Eqn 64), rad; NaN below ``CHI_MIN`` (Eqn 65),
    where no equilibrium exists (with a finite, zero gradient there)."""
    chi = jnp.asarray(chi, dtype=float)
    sin2 = 1.0 / (0.75 + 0.5 * chi * chi)
    exists = sin2 <= 1.0
    return jnp.where(exists, jnp.arcsin(jnp.sqrt(jnp.where(exists, sin2, 0.5))), jnp.nan)


# --- trim and stability (Sec. VIII) --------------------------------------------------------
def trim_ratio(spin_inertia, mass, radius, theta, chi):
    """Required ``C_M bar / C_L bar`` for static trim, ``[I/(m R^2)] sin^2(theta) chi``
    (Eqn 68)."""
    return spin_inertia / (mass * radius**2) * jnp.sin(theta) ** 2 * chi


class TrimSolution(eqx.Module):
    """Result of `trim`: the trim angle of attack and the state there.

    ``found`` is False when ``C_M - target C_L`` does not change sign on
    ``[-alpha_max, alpha_max]`` (no trim inside the linear model's range) or the root has
    ``C_L <= 0``; every other field is then NaN.
    """

    alpha: Float[Array, ""]
    lift: Float[Array, ""]
    rolling: Float[Array, ""]
    ratio_slope: Float[Array, ""]
    found: Float[Array, ""]


def trim(coefficients: Callable, target, alpha_max: float = 20.0 * DEGREE) -> TrimSolution:
    """Static trim: the ``alpha`` at which ``C_M bar / C_L bar`` equals ``target`` (Eqn 68).

    ``coefficients(alpha) -> (C_L bar, C_M bar)`` is any differentiable model (the
    closed forms, `paper_coefficients`, or a planform average). The root of
    ``C_M - target C_L`` is bracketed in ``[-alpha_max, alpha_max]`` and found by
    bisection (optimistix), so ``alpha`` has implicit-function gradients with respect to
    everything ``coefficients`` and ``target`` depend on. ``ratio_slope`` is Eqn 69's
    ``d(C_M/C_L)/d alpha`` at the trim.
    """

    def residual(alpha, target):
        cl, cm = coefficients(alpha)
        return cm - target * cl

    target = jnp.asarray(target, dtype=float)
    lower, upper = -alpha_max, alpha_max
    at_lower, at_upper = residual(lower, target), residual(upper, target)
    bracketed = at_lower * at_upper <= 0.0
    orientation = jax.lax.stop_gradient(jnp.where(at_upper >= at_lower, 1.0, -1.0))
    solution = optx.root_find(
        lambda alpha, args: args[1] * residual(alpha, args[0]),
        optx.Bisection(rtol=1e-14, atol=1e-14, flip=False),
        jnp.zeros(()),
        args=(target, orientation),
        options=dict(lower=lower, upper=upper),
        throw=False,
        max_steps=256,
    )
    alpha = solution.value
    cl, cm = coefficients(alpha)
    found = bracketed & (solution.result == optx.RESULTS.successful) & (cl > 0)

    def valid(x):
        return jnp.where(found, x, jnp.nan)

    return TrimSolution(
        alpha=valid(alpha),
        lift=valid(cl),
        rolling=valid(cm),
        ratio_slope=valid(stability_slope(coefficients, alpha)),
        found=found,
    )


def paper_coefficients(chi, cl0, cl_alpha, approximate: bool = False) -> Callable:
    """``alpha -> (C_L bar, C_M bar)`` from Eqns 44 and 57 at fixed ``chi``."""

    def coefficients(alpha):
        return (
            lift_coefficient(chi, alpha, cl0, cl_alpha, approximate),
            rolling_moment_coefficient(chi, alpha, cl0, cl_alpha, approximate),
        )

    return coefficients


def stability_slope(coefficients: Callable, alpha):
    """Eqn 69's ``d(C_M bar / C_L bar)/d alpha`` (by autodiff); negative is stable."""

    def ratio(a):
        cl, cm = coefficients(a)
        return cm / cl

    return jax.grad(ratio)(jnp.asarray(alpha, dtype=float))


def stability_slope_closed_form(chi, alpha, cl0, cl_alpha):
    """Eqns 70-72 for ``chi >= 1``: ``(b c - a d) / (c + d alpha)^2`` with
    ``a = 16 C_l0 chi^3``, ``b = C_la (12 chi^2 - 3)``, ``c = C_l0 (24 chi^2 + 16 chi^4)``,
    ``d = C_la (24 chi^3 + 12 chi)``."""
    a = 16 * cl0 * chi**3
    b = cl_alpha * (12 * chi**2 - 3)
    c = cl0 * (24 * chi**2 + 16 * chi**4)
    d = cl_alpha * (24 * chi**3 + 12 * chi)
    return (b * c - a * d) / (c + d * alpha) ** 2


def stability_polynomial(chi):
    """Eqn 73's ``192 chi^4 - 48 chi^2 + 72``: positive means stable (for chi >= 1)."""
    return 192 * chi**4 - 48 * chi**2 + 72
