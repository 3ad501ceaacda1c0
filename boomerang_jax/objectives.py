"""Differentiable flight objectives and design constraints (JAX scalars, SI).

Outcomes of a simulated flight (`boomerang_jax.trajectory.Trajectory`): `catch_error`,
`landing_distance`, `time_aloft`, `max_distance`, `max_height`, `lateral_drift`, and the
flight-path radius measured from the simulated ground track by a differentiable circle
fit (`track_radius`). From the theory: the path radius of Eqns 63 and 67
(`theory_radius`, `theory_radius_chi`).

Constraints are written ``g <= 0`` (each function returns ``g``, in the unit named):
`span_excess`, `mass_excess` / `mass_deficit`, `speed_excess`, `spin_excess`,
`inclination_outside` (Eqn 16's experience range), `release_geometry_deficit` (the
disk must contain the velocity), `trim_deficit` (Eqn 65: trim needs
``chi >= 0.707``), `stability_slope` (Eqn 69: stable when negative), and
`ground_clearance_deficit` (never below ground before the catch).
"""

import jax.numpy as jnp

from . import theory
from .averaging import averaged_coefficients
from .geometry import blade_lines
from .throw import tip_speed_ratio
from .units import DEGREE, SEA_LEVEL_AIR_DENSITY


# -- flight outcomes --------------------------------------------------------------------
def catch_error(flight):
    """Distance (m) from the catch point (chest height) at the closest approach on the
    return leg (the catch event, when the simulation stops there)."""
    return flight.catch_error


def landing_distance(flight):
    """Horizontal distance (m) of the end point (ground contact) from the thrower."""
    end = flight.end_position
    return jnp.sqrt(end[0] ** 2 + end[1] ** 2 + 1e-30)


def time_aloft(flight):
    """Flight time (s)."""
    return flight.flight_time


def max_distance(flight):
    """Largest horizontal distance (m) from the thrower."""
    return flight.max_distance


def max_height(flight):
    """Largest CG height (m)."""
    return flight.max_height


def lateral_drift(flight, throw):
    """How far downwind (m) the flight ends: the end point along the wind's horizontal
    direction at the release height (0 in calm air)."""
    wind = throw.wind.at(throw.release_height)[:2]
    speed = jnp.sqrt(jnp.sum(wind**2) + 1e-30)
    return jnp.where(speed > 1e-9, jnp.dot(flight.end_position[:2], wind) / speed, 0.0)


def circle_fit(points, weights):
    """Least-squares circle through 2D ``points`` (Kasa's algebraic fit: minimise
    ``sum w (x^2 + y^2 + D x + E y + F)^2``, a 3x3 linear solve). Returns
    ``(centre, radius)``; smooth in the points, so its gradients are exact."""
    x, y = points[:, 0], points[:, 1]
    w = weights / jnp.sum(weights)
    mx, my = jnp.sum(w * x), jnp.sum(w * y)  # centre the data: better conditioning
    u, v = x - mx, y - my
    basis = jnp.stack([u, v, jnp.ones_like(u)], axis=-1)
    target = -(u * u + v * v)
    normal = basis.T @ (w[:, None] * basis)
    rhs = basis.T @ (w * target)
    d, e, f = jnp.linalg.solve(normal, rhs)
    centre = jnp.stack([mx - d / 2.0, my - e / 2.0])
    return centre, jnp.sqrt(jnp.maximum(d * d / 4.0 + e * e / 4.0 - f, 1e-30))


def track_radius(flight):
    """Flight-path radius (m) measured from the simulated ground track: the circle fit
    to every saved point of the flight."""
    points = jnp.where(flight.valid[:, None], flight.position[:, :2], 0.0)
    return circle_fit(points, flight.valid.astype(float))[1]


# -- theory -------------------------------------------------------------------------------
def theory_radius(design, throw, air_density=SEA_LEVEL_AIR_DENSITY):
    """Eqn 63's path radius (m) at the throw's inclination, with the design's mass,
    reference area and ``C_l0``."""
    ref = design.reference_quantities()
    return theory.flight_path_radius(
        design.mass_properties().mass, throw.inclination, design.airfoil.cl0, ref.area, air_density
    )


def spin_ratio(design, throw):
    """The throw's ``chi_0 = omega_0 R / V_0`` (Eqn 18) with the design's ``R``."""
    return tip_speed_ratio(throw.spin, design.reference_quantities().radius, throw.speed)


def theory_radius_chi(design, throw, air_density=SEA_LEVEL_AIR_DENSITY):
    """Eqn 67's path radius (m) at the throw's spin ratio."""
    ref = design.reference_quantities()
    return theory.flight_path_radius_chi(
        design.mass_properties().mass,
        spin_ratio(design, throw),
        design.airfoil.cl0,
        ref.area,
        air_density,
    )


# -- constraints (g <= 0) -------------------------------------------------------------------
def tip_span(design):
    """Largest distance (m) between blade tips (mid-chord points), or twice the tip
    radius for a single blade: the size that has to fit a rule or a hand."""
    lines = blade_lines(design.planform, design.handedness)
    tips = lines.root + design.planform.span[:, None] * lines.direction
    n = tips.shape[0]
    if n == 1:
        return 2.0 * jnp.sqrt(jnp.sum(tips[0] ** 2))
    gaps = [
        jnp.sqrt(jnp.sum((tips[i] - tips[j]) ** 2) + 1e-30)
        for i in range(n)
        for j in range(i + 1, n)
    ]
    return jnp.max(jnp.stack(gaps))


def span_excess(design, limit):
    """``tip_span - limit`` (m)."""
    return tip_span(design) - limit


def mass_excess(design, upper):
    """``mass - upper`` (kg)."""
    return design.mass_properties().mass - upper


def mass_deficit(design, lower):
    """``lower - mass`` (kg)."""
    return lower - design.mass_properties().mass


def speed_excess(throw, limit):
    """``speed - limit`` (m/s): what a person can throw."""
    return throw.speed - limit


def spin_excess(throw, limit):
    """``spin - limit`` (rad/s)."""
    return throw.spin - limit


def inclination_outside(throw, lower=70.0 * DEGREE, upper=80.0 * DEGREE):
    """Distance (rad) of the release inclination outside ``[lower, upper]`` (Eqn 16's
    70-80 deg by default); 0 inside."""
    return jnp.maximum(lower - throw.inclination, throw.inclination - upper)


def release_geometry_deficit(throw):
    """``|elevation| - inclination`` (rad): a disk containing the velocity needs its
    inclination at least the velocity's elevation (`boomerang_jax.throw.Throw` rejects
    such a throw; the release state would silently clip it)."""
    return jnp.abs(throw.elevation) - throw.inclination


def trim_deficit(design, throw, chi_min=theory.CHI_MIN):
    """``chi_min - chi_0`` (Eqn 65: an equilibrium inclination needs ``chi >= 0.707``)."""
    return chi_min - spin_ratio(design, throw)


def stability_slope(design, throw, alpha=0.0, n_per_blade: int = 6):
    """Eqn 69's ``d(C_M bar / C_L bar)/d alpha`` (1/rad) of the design's own
    revolution-averaged coefficients at the throw's ``chi_0``: stable when negative."""
    chi = spin_ratio(design, throw)

    def coefficients(a):
        c = averaged_coefficients(design, chi, a, n_per_blade)
        return c.lift, c.rolling

    return theory.stability_slope(coefficients, alpha)


def ground_clearance_deficit(flight, margin=0.5):
    """``margin - catch height`` (m): positive when the boomerang is lower than
    ``margin`` at its closest approach, i.e. it reached the ground (or nearly) before
    coming back to the thrower."""
    return margin - flight.catch_height
