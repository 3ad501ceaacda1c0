"""A design's theory numbers in one place (what ``boomerang theory`` prints).

Combines a `boomerang_jax.Design` with the paper's closed forms
(`boomerang_jax.theory`) and with the planform-aware revolution average
(`boomerang_jax.averaging`), which sees the design's real taper, sweep and offset.
"""

import jax
import jax.numpy as jnp
import numpy as np

from . import theory
from .averaging import averaged_coefficients
from .stored_programs import stored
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


def _trim_and_stability(coefficients, target) -> dict:
    """The trim of ``coefficients(alpha) -> (C_L bar, C_M bar)`` at the ratio ``target``
    (`theory.trim`) and Eqn 69's stability slope (1/rad) there, or at ``alpha = 0`` when
    there is no trim (arrays: ``exists``, ``alpha`` (rad), ``slope``)."""
    solution = theory.trim(coefficients, target)
    alpha = jnp.where(solution.found, solution.alpha, 0.0)
    slope = theory.stability_slope(coefficients, alpha)
    return {"exists": solution.found, "alpha": solution.alpha, "slope": slope}


MASS_KEYS = ("mass_kg", "cg_m", "inertia_kg_m2", "derived_mass_kg", "derived_cg_m",
             "derived_inertia_kg_m2", "reference_radius_m", "reference_area_m2",
             "reference_chord_m", "cl0", "cl_alpha_per_rad")  # fmt: skip
RADIUS_KEYS = ("flight_path_radius_m", "flight_path_radius_chi_m",
               "flight_path_radius_gyroscopic_m")  # fmt: skip


def _mass_and_reference(design) -> dict:
    """The design's mass properties (used and derived from geometry), reference
    quantities and airfoil lift (SI arrays)."""
    props = design.mass_properties()
    ref = design.reference_quantities()
    derived = design.derived_mass_properties()
    return {
        "mass_kg": props.mass,
        "cg_m": props.cg,
        "inertia_kg_m2": props.inertia,
        "derived_mass_kg": derived.mass,
        "derived_cg_m": derived.cg,
        "derived_inertia_kg_m2": derived.inertia,
        "reference_radius_m": ref.radius,
        "reference_area_m2": ref.area,
        "reference_chord_m": ref.chord,
        "cl0": design.airfoil.cl0,
        "cl_alpha_per_rad": design.airfoil.cl_alpha,
    }


def _path_radii(design, theta, chi, cm_bar, air) -> dict:
    """The flight-path radius (m) of Eqn 63 at ``theta``, of Eqn 67 at ``chi``, and with
    the real spin inertia and the rolling moment ``cm_bar`` (`theory`'s
    ``flight_path_radius_gyroscopic``), at air density ``air`` (kg/m^3)."""
    props = design.mass_properties()
    ref = design.reference_quantities()
    cl0 = design.airfoil.cl0
    return {
        "flight_path_radius_m": theory.flight_path_radius(props.mass, theta, cl0, ref.area, air),
        "flight_path_radius_chi_m": theory.flight_path_radius_chi(
            props.mass, chi, cl0, ref.area, air
        ),
        "flight_path_radius_gyroscopic_m": theory.flight_path_radius_gyroscopic(
            props.inertia[2, 2], theta, chi, cm_bar, ref.area, ref.radius, air
        ),
    }


@stored
def _numbers(design, theta, chi, air_density, n_per_blade: int) -> dict:
    """Every number of `theory_summary`, as arrays, in one compiled program (one compile,
    which the commands' cache keeps, instead of one per operation)."""
    props = design.mass_properties()
    ref = design.reference_quantities()
    airfoil = design.airfoil
    target = theory.trim_ratio(props.inertia[2, 2], props.mass, ref.radius, theta, chi)

    closed = theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha)
    cl_bar, cm_bar = closed(0.0)

    @jax.jit  # one trace for its seven uses (the trim's bracket and loop, the slope)
    def planform(alpha):
        c = averaged_coefficients(design, chi, alpha, n_per_blade)
        return c.lift, c.rolling

    cl_planform, cm_planform = planform(0.0)
    return {
        "mass": _mass_and_reference(design),
        "radii": _path_radii(design, theta, chi, cm_bar, air_density),
        "equilibrium_inclination": theory.equilibrium_inclination(chi),
        "cl_bar": cl_bar,
        "cm_bar": cm_bar,
        "trim_ratio": target,
        "closed": _trim_and_stability(closed, target),
        "cl_bar_planform": cl_planform,
        "cm_bar_planform": cm_planform,
        "planform": _trim_and_stability(planform, target),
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
    # Arrays, not Python floats: a float would be compiled in as a constant.
    flight = [jnp.asarray(x, dtype=float) for x in (theta, chi, air_density)]
    numbers = jax.tree_util.tree_map(np.asarray, _numbers(design, *flight, n_per_blade))
    mass = {k: numbers["mass"][k] for k in MASS_KEYS}  # JAX returns dicts sorted by key
    mass = {k: v.tolist() if v.ndim else float(v) for k, v in mass.items()}
    closed, planform = numbers["closed"], numbers["planform"]
    return {
        "design": design.name,
        "theta_deg": float(theta / DEGREE),
        "chi": float(chi),
        "mass_source": "override" if design.mass_override is not None else "derived",
        **mass,
        "air_density_kg_m3": air_density,
        **{k: float(numbers["radii"][k]) for k in RADIUS_KEYS},
        "equilibrium_inclination_deg": _maybe(numbers["equilibrium_inclination"] / DEGREE),
        "chi_min": theory.CHI_MIN,
        "cl_bar": float(numbers["cl_bar"]),
        "cm_bar": float(numbers["cm_bar"]),
        "trim_ratio": float(numbers["trim_ratio"]),
        "trim_exists": bool(closed["exists"]),
        "trim_alpha_deg": _maybe(closed["alpha"] / DEGREE),
        "stability_slope_per_rad": float(closed["slope"]),
        "stable": bool(closed["slope"] < 0),
        "cl_bar_planform": float(numbers["cl_bar_planform"]),
        "cm_bar_planform": float(numbers["cm_bar_planform"]),
        "trim_exists_planform": bool(planform["exists"]),
        "trim_alpha_planform_deg": _maybe(planform["alpha"] / DEGREE),
        "stability_slope_planform_per_rad": float(planform["slope"]),
        "stable_planform": bool(planform["slope"] < 0),
    }
