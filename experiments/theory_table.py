"""The paper's Sec. IV-VIII numbers and Table II, each printed value beside ours.

Vassberg (2012): the flight-path radius (Eqn 63, and with the real spin inertia), the
equilibrium inclination (Eqn 64) and chi_min (Eqn 65), the bounce (Eqns 20-22), the
trim ratio (Eqn 68) and trim angle of the Sec. XI example, dynamic stability (Eqn 73);
the error of the paper's approximations Eqns 43/44 and 56/57 against the exact Eqns
41/55 over 0.7 <= chi < 1 (with a plot); and the V-boomerang's mass properties computed
from its geometry against Table II.

Run from the repository root::

    python experiments/theory_table.py [--out DIR]
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from boomerang_jax import averaged_coefficients, load_design, theory  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    paper_vs_ours,
    save_figure,
    subplots,
    write_json,
)
from boomerang_jax.units import DEGREE, INCH, MPH, POUND_MASS, SLUG  # noqa: E402

# The paper's numbers (inch, slug), converted to SI where they enter the library.
MASS = 0.0207 * SLUG  # Table II
SPIN_INERTIA = 0.534 * SLUG * INCH**2  # Table II I33
RADIUS = 12.0 * INCH  # Table I R_ref
AREA = 59.80 * INCH**2  # Table I S_ref
AIR_DENSITY = 1.3755e-6 * SLUG / INCH**3  # Sec. XI
CL0_3D = 0.262  # Eqn 75
SLUG_IN2 = SLUG * INCH**2
TABLE_II = {  # value, unit
    "mass": (0.0207, "slug"),
    "x_cg": (3.178, "in"),
    "I11": (0.432, "slug in^2"),
    "I22": (0.102, "slug in^2"),
    "I33": (0.534, "slug in^2"),
    "volume": (18.39, "in^3"),
    "radius_of_gyration": (5.078, "in"),
}
CHI_APPROX = np.linspace(0.7, 1.0, 3001)[:-1]  # Eqns 43 and 56 are for 0.7 < chi < 1


def approximation_errors():
    """Eqns 43 and 56 (``approximate=True``) against the exact Eqns 41 and 55."""
    out = {}
    for name, f in (
        ("alpha_lift_average", theory.alpha_lift_average),
        ("alpha_rolling_average", theory.alpha_rolling_average),
    ):
        exact = np.asarray(f(CHI_APPROX))
        error = np.asarray(f(CHI_APPROX, approximate=True)) - exact
        relative = error / exact
        out[name] = {
            "max_abs_error": np.abs(error).max(),
            "chi_at_max_abs_error": CHI_APPROX[np.abs(error).argmax()],
            "max_rel_error": np.abs(relative).max(),
            "chi_at_max_rel_error": CHI_APPROX[np.abs(relative).argmax()],
            "sign": "approximation above exact" if error.min() >= 0 else "mixed/below",
            "relative_error": relative,
        }
    return out


def brute_force_alpha_averages(chi, n=1500):
    """Independent midpoint-rule double integrals (psi, eta) of Eqns 35 and 49."""
    psi = (np.arange(2 * n) + 0.5) * np.pi / n
    eta = (np.arange(n) + 0.5) / n
    c = np.cos(psi)[:, None]
    onset = np.abs(c + chi * eta[None, :])
    return onset.mean(), (c * onset * eta[None, :]).mean()


def flight_path_radius_rows():
    """Eqn 63's radius (Sec. XII's arc) against the paper; beside it the radius with the
    real spin inertia (Eqn 63 assumes a disk's ``I33 = m R^2 / 2``). Returns the table
    rows and the extra numbers."""
    theta = 75.0 * DEGREE
    r_p = theory.flight_path_radius(MASS, theta, CL0_3D, AREA, AIR_DENSITY) / INCH
    rows = {"R_p, Eqn 63 (theta=75 deg, C_l0=0.262), in": paper_vs_ours(2783.0, r_p, 0.5, "in")}
    cm_bar = CL0_3D * theory.basic_rolling_average(1.0)  # C_M = C_l0 chi / 3 at chi = 1
    r_p_real = theory.flight_path_radius_gyroscopic(
        SPIN_INERTIA, theta, 1.0, cm_bar, AREA, RADIUS, AIR_DENSITY
    )
    disk_inertia = 0.5 * MASS * RADIUS**2
    extra = {
        "R_p_real_spin_inertia_in": r_p_real / INCH,
        "R_p_real_spin_inertia_formula": "6 I33 sin(theta) / (rho S R^2 C_l0), I33 = 0.534",
        "R_p_eqn63_over_real": r_p / (r_p_real / INCH),
        "eqn63_implied_I33_slug_in2": disk_inertia / SLUG_IN2,
        "eqn63_implied_I33_over_table_II": disk_inertia / SPIN_INERTIA,
    }
    return rows, extra


def inclination_rows():
    """The equilibrium inclination (Eqns 64, 66) and ``chi_min`` (Eqn 65) against the
    paper; and the inclination just below ``chi_min`` (NaN: no equilibrium)."""
    rows = {
        "theta_0 at chi=0.85, Eqn 64/66, deg": paper_vs_ours(
            71.6, theory.equilibrium_inclination(0.85) / DEGREE, 0.05, "deg"
        ),
        "theta_1 at chi=3, Eqn 64, deg": paper_vs_ours(
            25.9, theory.equilibrium_inclination(3.0) / DEGREE, 0.05, "deg"
        ),
        "chi_min, Eqn 65": paper_vs_ours(0.707, theory.CHI_MIN, 0.0005),
    }
    below = float(theory.equilibrium_inclination(theory.CHI_MIN - 1e-6))
    return rows, below


def bounce_rows():
    """The bounce (Eqns 20-22) with ``V_1 = V_0 / 2`` against the paper."""
    spin_ratio = theory.bounce_spin_ratio(0.5, 0.85)
    chi_1 = theory.bounce_chi(0.5, 0.85)
    return {
        "bounce omega_1/omega_0 (V_1=V_0/2), Eqn 21": paper_vs_ours(1.75, spin_ratio, 0.01),
        "bounce chi_1/chi_0, Eqn 22": paper_vs_ours(3.5, chi_1 / 0.85, 0.05),
        "bounce chi_1": paper_vs_ours(3.0, chi_1, 0.05),
    }


def launch_rows():
    """The tip-speed ratios of the launch conditions quoted in the text."""
    return {
        "chi_0 of the 6DOF launch (88 rad/s, 60 mph), Sec. XII": paper_vs_ours(
            1.0, 88.0 * RADIUS / (60 * MPH), 0.005
        ),
        "chi of a 'typical throw' (60 mph, 10 Hz), Sec. IV": paper_vs_ours(
            0.85,
            2 * np.pi * 10.0 * RADIUS / (60 * MPH),
            0.05,
            reason="10 Hz at 60 mph is chi = 0.71; chi_0 = 0.85 (Eqn 18) needs 11.9 Hz: both "
            "are the paper's 'about' figures",
        ),
    }


def trim_rows():
    """The trim ratio (Eqn 68) and the trim angle of the Sec. XI example (chi = 1.2,
    theta = 70 deg) from the closed forms and from the planform, with both coefficient
    sets (BET-3D, BET-2D), against the paper."""
    chi, theta = 1.2, 70.0 * DEGREE
    target = theory.trim_ratio(SPIN_INERTIA, MASS, RADIUS, theta, chi)
    with_sin = SPIN_INERTIA / (MASS * RADIUS**2) * jnp.sin(theta) * chi
    reason = f"Eqn 68 has sin^2(theta); the printed 0.202 is sin(theta): {float(with_sin):.4f}"
    rows = {
        "trim ratio C_M/C_L, chi=1.2 theta=70, Eqn 68": paper_vs_ours(
            0.202, target, 0.0005, reason=reason
        )
    }
    for name in ("3d", "2d"):
        design = load_design("vassberg_v", name)
        airfoil = design.airfoil

        def planform(alpha, design=design):
            c = averaged_coefficients(design, chi, alpha)
            return c.lift, c.rolling

        closed = theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha)
        for model, f in (("closed form", closed), ("planform", planform)):
            key = f"trim alpha, chi=1.2 theta=70, BET-{name.upper()} {model}, deg"
            rows[key] = trim_row(f, target, _trim_reason(model, closed, chi))
    return rows


def _trim_reason(model, closed, chi):
    """Why the ``model`` ("closed form" or "planform") trim angle differs from 2.5 deg."""
    if model == "closed form":
        # Eqn 70: for alpha >= 0 the ratio falls from a/c toward b/d, both > target.
        a_c = float(closed(0.0)[1] / closed(0.0)[0])
        b_d = float(theory.alpha_rolling_average(chi) / theory.alpha_lift_average(chi))
        return (
            f"no trim: Eqns 44/57 give C_M/C_L = {a_c:.3f} at alpha = 0, falling only "
            f"to b/d = {b_d:.3f} as alpha -> inf (Eqn 70); for alpha < 0 it rises "
            f"until C_L = 0; 0.190 (or 0.202) is never reached"
        )
    return (
        "the paper's 2.5 deg is read off its CFD curve (Fig 39); BET on the real "
        "planform (no wake, downwash or stall) trims higher"
    )


def trim_row(coefficients, target, reason):
    """The trim angle of ``coefficients(alpha) -> (C_L, C_M)`` at ``target`` against the
    paper's 2.5 deg; also the angle at the printed target 0.202 and the stability slope
    (1/rad) at trim."""
    solution = theory.trim(coefficients, target)
    printed = theory.trim(coefficients, 0.202)
    row = paper_vs_ours(
        2.5,
        solution.alpha / DEGREE if solution.found else np.nan,
        0.25,
        "deg",
        reason=reason,
    )
    row["found"] = bool(solution.found)
    row["alpha_deg_at_printed_target_0.202"] = (
        float(printed.alpha / DEGREE) if printed.found else None
    )
    if solution.found:
        row["stability_slope_at_trim_per_rad"] = float(solution.ratio_slope)
    return row


def dynamic_stability():
    """Eqn 73's polynomial over chi (its minimum on chi >= 1 and on all chi >= 0), the
    identity ``bc - ad = -C_l0 C_la chi^2 P(chi)`` (Eqns 70-73) and the autodiff
    stability slope against Eqn 72."""
    chis = np.linspace(1.0, 10.0, 9001)
    poly = np.asarray(theory.stability_polynomial(chis))
    all_chi = np.linspace(0.0, 10.0, 100001)
    poly_all = np.asarray(theory.stability_polynomial(all_chi))
    cl0, cla = 0.262, 3.056
    a, b = 16 * cl0 * chis**3, cla * (12 * chis**2 - 3)
    c, d = cl0 * (24 * chis**2 + 16 * chis**4), cla * (24 * chis**3 + 12 * chis)
    bc_ad = b * c - a * d
    identity_error = np.abs(bc_ad + cl0 * cla * chis**2 * poly).max() / np.abs(bc_ad).max()
    slope_ad = jax.vmap(
        lambda x: theory.stability_slope(theory.paper_coefficients(x, cl0, cla), 0.02)
    )(jnp.asarray(chis[::500]))
    slope_eqn72 = theory.stability_slope_closed_form(chis[::500], 0.02, cl0, cla)
    return {
        "eqn73_min_over_chi_ge_1": poly.min(),
        "chi_at_min_over_chi_ge_1": chis[poly.argmin()],
        "eqn73_min_over_all_chi": poly_all.min(),
        "chi_at_min_over_all_chi": all_chi[poly_all.argmin()],
        "analytic_min": "69 at chi = 1/sqrt(8) = 0.354 (d/dchi = 0); on chi >= 1: 216 at chi = 1",
        "bc_minus_ad_equals_minus_cl0_cla_chi2_poly_max_rel_error": identity_error,
        "autodiff_slope_vs_eqn72_max_abs_diff": np.abs(np.asarray(slope_ad - slope_eqn72)).max(),
        "paper": "Eqn 73 'always holds true' for C_l0, C_la > 0 (chi >= 1)",
    }


def brute_force_checks(check_chis=(0.7, 0.85, 0.99, 1.0, 1.5, 3.0)):
    """The exact Eqns 41 and 55 minus `brute_force_alpha_averages`, at ``check_chis``."""
    brute = {}
    for x in check_chis:
        lift, rolling = brute_force_alpha_averages(x)
        brute[f"chi={x:g}"] = {
            "lift_exact_minus_quadrature": float(theory.alpha_lift_average(x)) - lift,
            "rolling_exact_minus_quadrature": float(theory.alpha_rolling_average(x)) - rolling,
        }
    return brute


def plot_approximation_errors(approx, out):
    """The relative error (%) of Eqns 43 and 56 over 0.7 <= chi < 1, written as
    ``approximation_error.png`` in ``out``; returns the file name."""
    fig, ax = subplots(figsize=(7, 4.2))
    for name, label in (
        ("alpha_lift_average", "lift due to α: Eqn 43 vs Eqn 41"),
        ("alpha_rolling_average", "rolling moment due to α: Eqn 56 vs Eqn 55"),
    ):
        ax.plot(CHI_APPROX, 100 * approx[name]["relative_error"], lw=1.8, label=label)
    ax.set_xlabel("tip-speed ratio χ")
    ax.set_ylabel("(approximate − exact) / exact  (%)")
    ax.set_title("Error of the paper's approximations (Eqns 43/44, 56/57), 0.7 ≤ χ < 1")
    ax.set_xlim(0.7, 1.0)
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, out / "approximation_error.png").name


def mass_properties():
    """The V-boomerang's mass properties computed from its geometry against Table II,
    and Table II's own consistency (radius of gyration, density, volume). Returns the
    per-quantity rows and the whole record."""
    design = load_design("vassberg_v")
    derived = design.derived_mass_properties()
    moments, axes = np.linalg.eigh(np.asarray(derived.inertia))
    principal = moments[np.argmax(np.abs(axes), axis=1)]  # moment whose axis is nearest b_i
    density = float(design.density)
    ours = {
        "mass": float(derived.mass) / SLUG,
        "x_cg": float(derived.cg[0]) / INCH,
        "I11": principal[0] / SLUG_IN2,
        "I22": principal[1] / SLUG_IN2,
        "I33": principal[2] / SLUG_IN2,
        "volume": float(derived.mass) / density / INCH**3,
        "radius_of_gyration": np.sqrt(principal[2] / float(derived.mass)) / INCH,
    }
    strip_model = (
        "blade strips (library model): no curved inner planform, the apex overlap counted "
        "twice, an analytic flat-bottomed 15% section"
    )
    mass_rows = {}
    for key, (paper, unit) in TABLE_II.items():
        row = paper_vs_ours(paper, ours[key], 0.02 * paper, unit, reason=strip_model)  # 2%
        row["abs_diff"] = ours[key] - paper
        row["rel_diff"] = ours[key] / paper - 1.0
        mass_rows[key] = row
    mass = {
        "derived_from_geometry": mass_rows,
        "derived_cg_in": np.asarray(derived.cg) / INCH,
        "derived_inertia_planform_axes_slug_in2": np.asarray(derived.inertia) / SLUG_IN2,
        "planform_area_in2": paper_vs_ours(59.80, design.planform_area() / INCH**2, 0.05, "in^2"),
    }
    return mass_rows, mass | table_ii_consistency(density)


def table_ii_consistency(density):
    """Table II's printed radius of gyration, density and volume against its own mass
    and I33 (``density``: the design's, kg/m^3)."""
    return {
        "table_II_radius_of_gyration_from_its_m_and_I33": paper_vs_ours(
            5.078,
            np.sqrt(0.534 / 0.0207),
            0.0005,
            "in",
            reason="rounding: m = 0.0207 slug has 3 digits (0.02065-0.02075 gives 5.073-5.085)",
        ),
        "table_II_density": paper_vs_ours(
            0.0360,
            0.0207 / 18.39,
            0.00005,
            "slug/in^3",
            reason=(
                f"Table II's m / Volume is {0.0207 / 18.39:.4e} slug/in^3 = "
                f"{0.0207 / 18.39 * SLUG / POUND_MASS:.4f} lbm/in^3: the printed unit "
                "should be lbm/in^3"
            ),
        ),
        "table_II_volume_from_m_and_printed_density_in3": paper_vs_ours(
            18.39,
            MASS / density / INCH**3,
            0.005,
            "in^3",
            reason="the printed density 0.0360 lbm/in^3 is rounded (m / V = 0.03622)",
        ),
    }


def _show(value):
    return "-" if value is None or not np.isfinite(value) else f"{value:.5g}"


def print_table(rows, extra, stability):
    """Print the paper's values beside ours, the real-I33 radius and Eqn 73's minima."""
    print("Vassberg (2012): printed values against ours")
    print(f"  {'quantity':<58} {'paper':>8} {'ours':>10}  agrees")
    for key, row in rows.items():
        print(f"  {key:<58} {_show(row['paper']):>8} {_show(row['ours']):>10}  {row['agrees']}")
        if not row["agrees"]:
            print(f"      reason: {row['reason']}")
        if "alpha_deg_at_printed_target_0.202" in row:
            print(
                f"      (at the printed 0.202: {_show(row['alpha_deg_at_printed_target_0.202'])})"
            )
    print(
        f"  R_p with the real I33 = 0.534 slug in^2: {extra['R_p_real_spin_inertia_in']:.0f} in; "
        f"Eqn 63 assumes I33 = m R^2/2 = {extra['eqn63_implied_I33_slug_in2']:.3f} slug in^2 "
        f"({extra['eqn63_implied_I33_over_table_II']:.2f}x Table II)"
    )
    print(
        f"  Eqn 73: min {stability['eqn73_min_over_chi_ge_1']:.4g} over chi >= 1 (at chi = "
        f"{stability['chi_at_min_over_chi_ge_1']:.3f}); min "
        f"{stability['eqn73_min_over_all_chi']:.4g} over all chi (at "
        f"{stability['chi_at_min_over_all_chi']:.4f}): always positive"
    )


def print_checks(approx, brute, mass_rows, mass):
    """Print the approximations' errors, the quadrature check and the mass properties."""
    for name, e in approx.items():
        print(
            f"  {name}: approx - exact max abs {e['max_abs_error']:.3e}, max rel "
            f"{100 * e['max_rel_error']:.3f}% (at chi = {e['chi_at_max_rel_error']:.3f})"
        )
    worst = max(abs(v) for b in brute.values() for v in b.values())
    print(f"  exact Eqns 40/41, 54/55 vs brute-force double quadrature: max |diff| {worst:.1e}")
    print("  mass properties from geometry vs Table II:")
    for key, row in mass_rows.items():
        print(
            f"    {key:<20} Table II {row['paper']:<7g} ours {row['ours']:<8.4f} {row['unit']:<10}"
            f"({100 * row['rel_diff']:+.1f}%)"
        )
    area = mass["planform_area_in2"]
    print(f"    planform area {area['ours']:.2f} in^2 vs S_ref {area['paper']:.2f} in^2")
    for key in ("table_II_density", "table_II_radius_of_gyration_from_its_m_and_I33"):
        row = mass[key]
        print(f"    {key}: printed {row['paper']}, ours {row['ours']:.5g}: {row['reason']}")


def main():
    out = experiment_output_dir("theory_table", __doc__.splitlines()[0])
    rows, extra = flight_path_radius_rows()
    inclination, extra["theta_eq_just_below_chi_min"] = inclination_rows()
    rows |= inclination | bounce_rows() | launch_rows() | trim_rows()
    stability = dynamic_stability()
    approx = approximation_errors()
    brute = brute_force_checks()
    figure = plot_approximation_errors(approx, out)
    mass_rows, mass = mass_properties()

    summary = {
        "reproduces": "Vassberg (2012) Secs IV, VII, VIII, XI, XII and Table II",
        "inputs": {
            "mass_slug": 0.0207,
            "I33_slug_in2": 0.534,
            "R_in": 12.0,
            "S_in2": 59.80,
            "rho_slug_in3": 1.3755e-6,
            "cl0_3d": CL0_3D,
        },
        "table": rows,
        "flight_path_radius": extra,
        "dynamic_stability": stability,
        "approximations_eqns_43_56": {
            k: {kk: vv for kk, vv in v.items() if kk != "relative_error"} for k, v in approx.items()
        }
        | {"chi_range": [0.7, 1.0], "figure": figure, "exact_vs_brute_force_quadrature": brute},
        "mass_properties": mass,
    }
    write_json(summary, out / "theory_table.json")
    print_table(rows, extra, stability)
    print_checks(approx, brute, mass_rows, mass)
    print(f"wrote {figure} and theory_table.json to {out}")


if __name__ == "__main__":
    main()
