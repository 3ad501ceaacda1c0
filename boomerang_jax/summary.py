"""A design's theory numbers in one place (what ``boomerang theory`` prints).

Combines a `boomerang_jax.Design` with the paper's closed forms
(`boomerang_jax.theory`) and with the planform-aware revolution average
(`boomerang_jax.averaging`), which sees the design's real taper, sweep and offset.
"""

import jax.numpy as jnp
import numpy as np

from . import theory
from .averaging import averaged_coefficients
from .units import DEGREE, SEA_LEVEL_AIR_DENSITY
from .validation import check_range


def check_flight_condition(theta, chi) -> None:
    """Validate an inclination (rad) and tip-speed ratio before anything is traced."""
    check_range(
        "theta", theta, low=0.0, high=90.0 * DEGREE, high_open=False, unit="deg", scale=DEGREE
    )
    check_range("chi", chi, low=0.0, high=20.0)


def _maybe(value):
    """``value`` as a float, or None where it is not finite."""
    value = float(value)
    return value if np.isfinite(value) else None


def _trim_and_stability(coefficients, target):
    """The trim of ``coefficients(alpha) -> (C_L bar, C_M bar)`` at the ratio ``target``
    (`theory.trim`) and Eqn 69's stability slope (1/rad) there, or at ``alpha = 0`` when
    there is no trim: ``(exists, alpha (rad), slope, stable)``."""
    solution = theory.trim(coefficients, target)
    alpha = jnp.where(solution.found, solution.alpha, 0.0)
    slope = theory.stability_slope(coefficients, alpha)
    return bool(solution.found), solution.alpha, float(slope), bool(slope < 0)


def _mass_and_reference(design) -> dict:
    """The design's mass properties (used and derived from geometry), reference
    quantities and airfoil lift, SI, JSON-ready."""
    props = design.mass_properties()
    ref = design.reference_quantities()
    derived = design.derived_mass_properties()
    return {
        "mass_source": "override" if design.mass_override is not None else "derived",
        "mass_kg": float(props.mass),
        "cg_m": np.asarray(props.cg).tolist(),
        "inertia_kg_m2": np.asarray(props.inertia).tolist(),
        "derived_mass_kg": float(derived.mass),
        "derived_cg_m": np.asarray(derived.cg).tolist(),
        "derived_inertia_kg_m2": np.asarray(derived.inertia).tolist(),
        "reference_radius_m": float(ref.radius),
        "reference_area_m2": float(ref.area),
        "reference_chord_m": float(ref.chord),
        "cl0": float(design.airfoil.cl0),
        "cl_alpha_per_rad": float(design.airfoil.cl_alpha),
    }


def _path_radii(design, theta, chi, cm_bar, air) -> dict:
    """The flight-path radius (m) of Eqn 63 at ``theta``, of Eqn 67 at ``chi``, and with
    the real spin inertia and the rolling moment ``cm_bar`` (`theory`'s
    ``flight_path_radius_gyroscopic``), at air density ``air`` (kg/m^3)."""
    props = design.mass_properties()
    ref = design.reference_quantities()
    cl0 = design.airfoil.cl0
    return {
        "flight_path_radius_m": float(
            theory.flight_path_radius(props.mass, theta, cl0, ref.area, air)
        ),
        "flight_path_radius_chi_m": float(
            theory.flight_path_radius_chi(props.mass, chi, cl0, ref.area, air)
        ),
        "flight_path_radius_gyroscopic_m": float(
            theory.flight_path_radius_gyroscopic(
                props.inertia[2, 2], theta, chi, cm_bar, ref.area, ref.radius, air
            )
        ),
    }


def theory_summary(
    design, theta, chi, air_density: float = SEA_LEVEL_AIR_DENSITY, n_per_blade: int = 16
) -> dict:
    """The design's Sec. VII-VIII numbers at inclination ``theta`` (rad) and ``chi``.

    Returns a JSON-ready dict of SI values (keys end in their unit). The paper's closed
    forms use the design's ``C_l0``, ``C_la``, mass, reference area and radius, and its
    real spin inertia ``I33`` in Eqn 68; ``*_planform`` values use the blade-element
    average of the actual planform instead of Eqns 44 and 57.
    """
    check_flight_condition(theta, chi)
    props = design.mass_properties()
    ref = design.reference_quantities()
    airfoil = design.airfoil
    target = theory.trim_ratio(props.inertia[2, 2], props.mass, ref.radius, theta, chi)

    closed = theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha)
    cl_bar, cm_bar = closed(0.0)
    trim_exists, trim_alpha, slope_closed, stable_closed = _trim_and_stability(closed, target)

    def planform(alpha):
        c = averaged_coefficients(design, chi, alpha, n_per_blade)
        return c.lift, c.rolling

    cl_planform, cm_planform = planform(0.0)
    exists_planform, alpha_planform, slope_planform, stable_planform = _trim_and_stability(
        planform, target
    )
    return {
        "design": design.name,
        "theta_deg": float(theta / DEGREE),
        "chi": float(chi),
        **_mass_and_reference(design),
        "air_density_kg_m3": air_density,
        **_path_radii(design, theta, chi, cm_bar, air_density),
        "equilibrium_inclination_deg": _maybe(theory.equilibrium_inclination(chi) / DEGREE),
        "chi_min": theory.CHI_MIN,
        "cl_bar": float(cl_bar),
        "cm_bar": float(cm_bar),
        "trim_ratio": float(target),
        "trim_exists": trim_exists,
        "trim_alpha_deg": _maybe(trim_alpha / DEGREE),
        "stability_slope_per_rad": slope_closed,
        "stable": stable_closed,
        "cl_bar_planform": float(cl_planform),
        "cm_bar_planform": float(cm_planform),
        "trim_exists_planform": exists_planform,
        "trim_alpha_planform_deg": _maybe(alpha_planform / DEGREE),
        "stability_slope_planform_per_rad": slope_planform,
        "stable_planform": stable_planform,
    }
