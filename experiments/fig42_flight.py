"""Paper Fig. 42: the Sec. XII CFD-6DOF throw of the V-boomerang, flown with BET-6DOF.

Vassberg (2012), Sec. XII: the V-boomerang (Table II mass properties, Eqn 75 "3d"
coefficients) thrown right-handed from the origin at 60 mph, 88 rad/s (chi_0 = 1), 30 deg
up along +Y, theta_0 = 75 deg, into a 5 mph wind along +X (`throw.paper_throw`). Both
models (time-accurate and spin-averaged, default `SimulationOptions` otherwise) give

- ``fig42_four_view.png``: plan, side, front and oblique views in the paper's 2000-inch
  box (X in [-2000, 0], Y in [0, 2000], Z in [0, 2000] in; the paper's lone asterisk is
  its centre), with the Eqn 63 circle (R_p = 2783 in) tangent to the launch direction;
- ``fig42_time_series.png``: Euler angles, chi, alpha, precession rate, speed, height;
- ``fig42_flight.json``: each model's outcome numbers (SI and inches), Eqn 63's radius,
  `paper_vs_ours` records against the paper's flight ("reaches out almost 2,600
  inches", "climbs to a height of about 1,400 inches", "returns about half-way before
  making contact with the ground", and the launch path following the R_p circle), the
  numbers behind each reason, and the time-accurate vs averaged differences.

Run from the repository root::

    python experiments/fig42_flight.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from boomerang_jax import averaged_coefficients, load_design, theory  # noqa: E402
from boomerang_jax.options import SimulationOptions  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    figure,
    flight_path_circle,
    four_view,
    paper_vs_ours,
    save_figure,
    time_series,
    write_json,
)
from boomerang_jax.throw import paper_throw  # noqa: E402
from boomerang_jax.trajectory import simulate  # noqa: E402
from boomerang_jax.units import (  # noqa: E402
    DEGREE,
    INCH,
    MPH,
    SEA_LEVEL_AIR_DENSITY,
    SLUG,
    STANDARD_GRAVITY,
)

MODELS = ("time-accurate", "averaged")
BOX_IN = 2000.0
BOX = ((-BOX_IN, 0.0), (0.0, BOX_IN), (0.0, BOX_IN))  # centre (-1000, 1000, 1000) in
THETA_EQN63 = 75.0 * DEGREE
PAPER_RP_IN = 2783.0
PAPER_MAX_DISTANCE_IN = 2600.0  # "reaches out almost 2,600 inches"
PAPER_MAX_HEIGHT_IN = 1400.0  # "climbs to a height of about 1,400 inches"
PAPER_RETURN_FRACTION = 0.5  # "returns about half-way before making contact with the ground"
N_PER_BLADE = 16  # planform coefficient averages
SCAN_DEG = np.linspace(-20.0, 20.0, 161)


def outcomes(flight) -> dict:
    """A flight's outcome numbers, SI and inches."""
    record = {"status": flight.status_name(), "steps": int(flight.steps)}
    record["flight_time_s"] = float(flight.flight_time)
    lengths = {
        "landing_point": flight.landing_point,
        "max_distance": flight.max_distance,
        "max_height": flight.max_height,
        "closest_approach": flight.closest_approach,
        "catch_height": flight.catch_height,
        "catch_error": flight.catch_error,
        "launch_curvature_radius": flight.launch_curvature_radius,
    }
    for name, value in lengths.items():
        value = np.asarray(value, dtype=float)
        record[f"{name}_m"] = value
        record[f"{name}_in"] = value / INCH
    landing = np.asarray(flight.landing_point)
    record["landing_distance_in"] = float(np.hypot(*landing[:2]) / INCH)
    record["return_fraction"] = record["landing_distance_in"] / record["max_distance_in"]
    return record


def flight_diagnostics(flight) -> dict:
    """The numbers the paper-vs-ours reasons quote."""
    valid = np.asarray(flight.valid)
    t = np.asarray(flight.times)[valid]
    euler = np.asarray(flight.euler)[valid]
    height = np.asarray(flight.height)[valid]
    alpha = np.asarray(flight.alpha)[valid] / DEGREE
    velocity = np.asarray(flight.velocity)[valid]
    heading = np.unwrap(np.arctan2(velocity[:, 1], velocity[:, 0])) / DEGREE
    apex = int(np.argmax(height))
    return {
        "launch_alpha_deg": float(alpha[0]),
        "max_alpha_deg": float(np.max(alpha)),
        "mean_alpha_deg": float(np.trapezoid(alpha, t) / (t[-1] - t[0])),
        "theta_at_apex_deg": float(euler[apex, 1] / DEGREE),
        "max_theta_deg": float(np.max(euler[:, 1]) / DEGREE),
        "min_theta_deg": float(np.min(euler[:, 1]) / DEGREE),
        "phi_turn_deg": float((np.unwrap(euler[:, 0])[-1] - euler[0, 0]) / DEGREE),
        "ground_track_turn_deg": float(heading[-1] - heading[0]),
        "end_speed_m_s": float(np.asarray(flight.speed)[valid][-1]),
        "end_chi": float(np.asarray(flight.chi)[valid][-1]),
    }


def coefficient_diagnostics(design, throw, launch_alpha) -> dict:
    """Planform and closed-form C_L, C_M at the launch chi, Eqn 68 and the trim check."""
    props, ref = design.mass_properties(), design.reference_quantities()
    chi = float(throw.spin * ref.radius / throw.speed)
    airfoil = design.airfoil
    closed = theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha)

    def planform(alpha):
        c = averaged_coefficients(design, chi, alpha, N_PER_BLADE)
        return c.lift, c.rolling, c.pitching

    cl_scan, cm_scan, _ = jax.jit(jax.vmap(planform))(jnp.asarray(SCAN_DEG * DEGREE))
    cl_scan, cm_scan = np.asarray(cl_scan), np.asarray(cm_scan)
    ratio = np.where(cl_scan > 0, cm_scan / np.where(cl_scan > 0, cl_scan, 1.0), np.nan)
    target = float(
        theory.trim_ratio(props.inertia[2, 2], props.mass, ref.radius, throw.inclination, chi)
    )
    cl0, cm0, cy0 = (float(x) for x in planform(0.0))
    cl_launch, cm_launch, _ = (float(x) for x in planform(launch_alpha * DEGREE))
    closed_cl0, closed_cm0 = (float(x) for x in closed(0.0))
    closed_cl_launch = float(closed(launch_alpha * DEGREE)[0])
    rho, sin_theta = SEA_LEVEL_AIR_DENSITY, float(jnp.sin(throw.inclination))
    return {
        "chi_0": chi,
        "planform_cl_alpha0": cl0,
        "planform_cm_alpha0": cm0,
        "planform_pitching_alpha0": cy0,
        "planform_cl_launch_alpha": cl_launch,
        "planform_cm_launch_alpha": cm_launch,
        "closed_form_cl_alpha0": closed_cl0,
        "closed_form_cm_alpha0": closed_cm0,
        "closed_form_cl_launch_alpha": closed_cl_launch,
        "planform_cm_over_cl_min": float(np.nanmin(ratio)),
        "planform_cm_over_cl_min_alpha_deg": float(SCAN_DEG[np.nanargmin(ratio)]),
        "trim_ratio_eqn68": target,
        "planform_trim_exists": bool(np.nanmin(ratio) <= target),
        "lift_balance_radius_alpha0_in": float(
            2 * props.mass / (rho * ref.area * cl0 * sin_theta) / INCH
        ),
        "lift_balance_radius_launch_alpha_in": float(
            2 * props.mass / (rho * ref.area * cl_launch * sin_theta) / INCH
        ),
    }


def ballistic(throw) -> dict:
    """The drag- and lift-free hop of the same release: apex height and time aloft."""
    vertical = float(throw.speed * jnp.sin(throw.elevation))
    return {
        "apex_height_in": vertical**2 / (2 * STANDARD_GRAVITY) / INCH,
        "flight_time_s": 2 * vertical / STANDARD_GRAVITY,
    }


def comparisons(result, diag, coeffs, hop) -> dict:
    """`paper_vs_ours` records for one model, each with its one-line reason."""
    no_layover = (
        f"the disk rolls up to theta = {diag['max_theta_deg']:.0f} deg "
        f"({diag['theta_at_apex_deg']:.0f} deg at the apex) so the lift stays nearly "
        "horizontal: with no trim (planform C_M/C_L >= "
        f"{coeffs['planform_cm_over_cl_min']:.3f} > Eqn 68's {coeffs['trim_ratio_eqn68']:.3f})"
        f" alpha runs up to {diag['max_alpha_deg']:.0f} deg and the rolling moment precesses "
        "the axis back and down, and BET has no pitching moment (Eqn 58; planform C_Y = "
        f"{coeffs['planform_pitching_alpha0']:.0e}) to lay it over"
    )
    return {
        "max_distance": paper_vs_ours(
            PAPER_MAX_DISTANCE_IN,
            result["max_distance_in"],
            100.0,
            unit="in",
            reason=(
                f"a near-ballistic {result['flight_time_s']:.2f} s hop (lift- and drag-free: "
                f"{hop['flight_time_s']:.2f} s) leaves no time to reach out: {no_layover}"
            ),
        ),
        "max_height": paper_vs_ours(
            PAPER_MAX_HEIGHT_IN,
            result["max_height_in"],
            100.0,
            unit="in",
            reason=(
                f"the 30-deg, 60-mph release alone reaches {hop['apex_height_in']:.0f} in and "
                f"lift adds only {result['max_height_in'] - hop['apex_height_in']:.0f} in: "
                f"{no_layover}"
            ),
        ),
        "return_fraction": paper_vs_ours(
            PAPER_RETURN_FRACTION,
            result["return_fraction"],
            0.1,
            unit="landing distance / max distance",
            reason=(
                f"it lands at its farthest point ({result['landing_distance_in']:.0f} of "
                f"{result['max_distance_in']:.0f} in out) after {result['flight_time_s']:.2f} s, "
                f"the ground track having turned only {diag['ground_track_turn_deg']:.0f} deg of "
                "the circle: without layover lift it reaches the ground before the return leg"
            ),
        ),
        "launch_radius_vs_eqn63": paper_vs_ours(
            PAPER_RP_IN,
            result["launch_curvature_radius_in"],
            0.1 * PAPER_RP_IN,
            unit="in (paper: the CFD path follows the R_p circle at launch)",
            reason=(
                "the crosswind puts the air on the disk's upper side at launch (alpha = "
                f"{diag['launch_alpha_deg']:.1f} deg), where planform BET C_L is "
                f"{coeffs['planform_cl_launch_alpha']:.3f} against "
                f"{coeffs['planform_cl_alpha0']:.3f} at the alpha = 0 Eqn 63 assumes (the "
                "lift-balance radius at alpha = 0 would be "
                f"{coeffs['lift_balance_radius_alpha0_in']:.0f} in), so the path starts nearly "
                "straight"
            ),
        ),
    }


def model_differences(results, diags, design) -> dict:
    """Averaged minus time-accurate, for the outcome numbers and the diagnostics."""
    a, b = results["time-accurate"], results["averaged"]
    keys = ("flight_time_s", "max_distance_in", "max_height_in", "landing_distance_in")
    record = {f"{key} (averaged - time-accurate)": b[key] - a[key] for key in keys} | {
        "landing_point_gap_in": float(
            np.linalg.norm(np.asarray(b["landing_point_in"]) - np.asarray(a["landing_point_in"]))
        ),
        "steps": {"time-accurate": a["steps"], "averaged": b["steps"]},
    }
    for key in ("ground_track_turn_deg", "phi_turn_deg", "mean_alpha_deg", "end_speed_m_s"):
        record[key] = {model: diags[model][key] for model in MODELS}
    inertia = np.diag(np.asarray(design.mass_properties().inertia)) / (SLUG * INCH**2)
    ta, av = diags["time-accurate"], diags["averaged"]
    record["note"] = (
        f"the averaged model reaches {b['max_distance_in'] - a['max_distance_in']:.0f} in "
        f"farther: the time-accurate flight precesses faster (ground track turns "
        f"{ta['ground_track_turn_deg']:.0f} vs {av['ground_track_turn_deg']:.0f} deg) at "
        f"higher alpha (mean {ta['mean_alpha_deg']:.1f} vs {av['mean_alpha_deg']:.1f} deg, so "
        f"more drag: end speed {ta['end_speed_m_s']:.1f} vs {av['end_speed_m_s']:.1f} m/s); "
        "the averaged model keeps only I33 and the revolution-mean loads, while the real V "
        f"(I11, I22, I33 = {inertia[0]:.3f}, {inertia[1]:.3f}, {inertia[2]:.3f} slug in^2) "
        "wobbles twice per revolution under its two-bladed loads"
    )
    return record


def main():
    out = experiment_output_dir("fig42_flight", __doc__.splitlines()[0])
    start = time.perf_counter()
    design = load_design("vassberg_v")
    throw = paper_throw(design)
    props, ref = design.mass_properties(), design.reference_quantities()
    radius = float(
        theory.flight_path_radius(
            props.mass, THETA_EQN63, design.airfoil.cl0, ref.area, SEA_LEVEL_AIR_DENSITY
        )
    )
    flights = {model: simulate(design, throw, SimulationOptions(model=model)) for model in MODELS}
    results = {model: outcomes(flight) for model, flight in flights.items()}
    diags = {model: flight_diagnostics(flight) for model, flight in flights.items()}
    coeffs = coefficient_diagnostics(design, throw, diags["time-accurate"]["launch_alpha_deg"])
    hop = ballistic(throw)
    records = {model: comparisons(results[model], diags[model], coeffs, hop) for model in MODELS}
    differences = model_differences(results, diags, design)

    centre, circle_radius = flight_path_circle(design, throw)
    wind = np.asarray(throw.wind.velocity)[:2]
    fig = figure(figsize=(13, 12))
    four_view(fig, flights, box=BOX, circle=(centre, circle_radius), wind=wind)
    fig.suptitle(
        "Fig. 42: V-boomerang, $V_0$ = 60 mph, $\\chi_0$ = 1, θ₀ = 75°, 30° up along +Y, "
        "5 mph wind along +X; BET-6DOF in the paper's 2000-inch box"
    )
    four = save_figure(fig, out / "fig42_four_view.png").name

    fig = figure(figsize=(15, 10))
    time_series(fig, flights)
    fig.suptitle("Fig. 42 throw: attitude and flight state, both models")
    series = save_figure(fig, out / "fig42_time_series.png").name
    elapsed = time.perf_counter() - start

    summary = {
        "reproduces": "Vassberg (2012) Sec. XII, Fig. 42 (CFD-6DOF flight), with BET-6DOF",
        "design": design.name,
        "coefficient_set": {
            "cl0": float(design.airfoil.cl0),
            "cl_alpha": float(design.airfoil.cl_alpha),
        },
        "throw": {
            "speed_mph": float(throw.speed / MPH),
            "spin_rad_s": float(throw.spin),
            "inclination_deg": float(throw.inclination / DEGREE),
            "elevation_deg": float(throw.elevation / DEGREE),
            "aim_deg": float(throw.aim / DEGREE),
            "wind_m_s": np.asarray(throw.wind.velocity),
            "handedness": throw.handedness,
        },
        "options": "SimulationOptions(model=...) defaults",
        "flight_path_radius_eqn63": {
            "inputs": (
                "Table II mass, theta = 75 deg, design C_l0, reference area, "
                f"rho = {SEA_LEVEL_AIR_DENSITY}"
            ),
            "m": radius,
            "in": radius / INCH,
            "paper_in": PAPER_RP_IN,
            "circle_centre_in": np.asarray(centre) / INCH,
        },
        "box_in": BOX,
        "outcomes": results,
        "paper_vs_ours": records,
        "diagnostics": {"flights": diags, "coefficients": coeffs, "ballistic_hop": hop},
        "rolling_moment_note": (
            "Sec. XI says BET-3D over-predicts the rolling moment; its closed form has C_M = "
            f"{coeffs['closed_form_cm_alpha0']:.4f} at alpha = 0, but this simulator's planform "
            f"blade elements (taper, sweep) give {coeffs['planform_cm_alpha0']:.4f}, already about "
            "half, so that over-prediction is largely not in these flights; what remains is the "
            "missing trim (C_M/C_L above Eqn 68's ratio at every alpha)"
        ),
        "time_accurate_vs_averaged": differences,
        "figures": [four, series],
        "run_time_s": elapsed,
    }
    write_json(summary, out / "fig42_flight.json")

    print("Fig. 42 throw, V-boomerang (Eqn 75 coefficients, Table II mass), BET-6DOF")
    print(f"  Eqn 63 R_p (theta = 75 deg): {radius / INCH:.0f} in (paper {PAPER_RP_IN:.0f} in)")
    for model in MODELS:
        r = results[model]
        landing = ", ".join(f"{x:.0f}" for x in r["landing_point_in"])
        print(f"  {model}: {r['status']} after {r['steps']} steps, {r['flight_time_s']:.3f} s")
        print(
            f"    landing ({landing}) in, max distance {r['max_distance_in']:.0f} in, "
            f"max height {r['max_height_in']:.0f} in, closest approach "
            f"{r['closest_approach_in']:.0f} in at height {r['catch_height_in']:.1f} in"
        )
        print(
            f"    catch error {r['catch_error_in']:.0f} in, launch path radius "
            f"{r['launch_curvature_radius_in']:.0f} in, return fraction {r['return_fraction']:.2f}"
        )
        for name, rec in records[model].items():
            verdict = "agrees" if rec["agrees"] else "differs"
            print(f"    {name}: paper {rec['paper']:g}, ours {rec['ours']:.4g} ({verdict})")
    print(f"  averaged vs time-accurate: {differences['note']}")
    print(f"wrote {four}, {series} and fig42_flight.json to {out} ({elapsed:.1f} s)")


if __name__ == "__main__":
    main()
