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
    air = air_density
    airfoil = design.airfoil
    spin_inertia = props.inertia[2, 2]
    target = theory.trim_ratio(spin_inertia, props.mass, ref.radius, theta, chi)

    closed = theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha)
    trim = theory.trim(closed, target)
    cl_bar, cm_bar = closed(0.0)

    def planform(alpha):
        c = averaged_coefficients(design, chi, alpha, n_per_blade)
        return c.lift, c.rolling

    trim_planform = theory.trim(planform, target)
    cl_planform, cm_planform = planform(0.0)

    def stable(solution, coefficients):
        alpha = jnp.where(solution.found, solution.alpha, 0.0)
        slope = theory.stability_slope(coefficients, alpha)
        return bool(slope < 0), float(slope)

    stable_closed, slope_closed = stable(trim, closed)
    stable_planform, slope_planform = stable(trim_planform, planform)
    theta_eq = theory.equilibrium_inclination(chi)

    def maybe(value):
        value = float(value)
        return value if np.isfinite(value) else None

    derived = design.derived_mass_properties()
    return {
        "design": design.name,
        "theta_deg": float(theta / DEGREE),
        "chi": float(chi),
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
        "cl0": float(airfoil.cl0),
        "cl_alpha_per_rad": float(airfoil.cl_alpha),
        "air_density_kg_m3": air,
        "flight_path_radius_m": float(
            theory.flight_path_radius(props.mass, theta, airfoil.cl0, ref.area, air)
        ),
        "flight_path_radius_chi_m": float(
            theory.flight_path_radius_chi(props.mass, chi, airfoil.cl0, ref.area, air)
        ),
        "flight_path_radius_gyroscopic_m": float(
            theory.flight_path_radius_gyroscopic(
                spin_inertia, theta, chi, cm_bar, ref.area, ref.radius, air
            )
        ),
        "equilibrium_inclination_deg": maybe(theta_eq / DEGREE),
        "chi_min": theory.CHI_MIN,
        "cl_bar": float(cl_bar),
        "cm_bar": float(cm_bar),
        "trim_ratio": float(target),
        "trim_exists": bool(trim.found),
        "trim_alpha_deg": maybe(trim.alpha / DEGREE),
        "stability_slope_per_rad": slope_closed,
        "stable": stable_closed,
        "cl_bar_planform": float(cl_planform),
        "cm_bar_planform": float(cm_planform),
        "trim_exists_planform": bool(trim_planform.found),
        "trim_alpha_planform_deg": maybe(trim_planform.alpha / DEGREE),
        "stability_slope_planform_per_rad": slope_planform,
        "stable_planform": stable_planform,
    }
