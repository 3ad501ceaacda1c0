"""Where the spin-averaged flight model holds: a spin sweep against the time-accurate one.

The averaged model (`SimulationOptions(model="averaged")`) replaces the blade loads by
their revolution means and the attitude by the Sec. III gyroscope ``H = I33 omega d3``;
that needs the spin fast against everything else that moves. This study measures how
far its flights fall from the time-accurate BET-6DOF (`model="time-accurate"`) as the
release spin drops, and which indicator, read off the averaged flight's own series,
tells the good flights from the bad.

Cases: the V-boomerang and the tri-blade, each on the paper's Fig. 42 throw (60 mph,
30 deg up, 5 mph crosswind) and on the README's 25 m/s throw (0.2 rad up, from 1.8 m,
calm); and, as a diagnostic only (not used for the thresholds), the V on the paper's
throw with its inertia made axisymmetric (I11 = I22, Eqn 8). For each, the release
tip-speed ratio chi_0 is swept log-evenly from 0.011 (1 rad/s on the paper's throw) to
3.4 (300 rad/s there), everything else fixed. Each spin is flown averaged, and
time-accurate at ``N_PHASE`` release phases (the averaged model cannot see the phase;
the time-accurate spread over it is recorded). Both models are vmapped over the throws
and compiled once per model and design structure.

Discrepancy of the averaged flight from each time-accurate one: landing-point distance,
max-height and max-distance differences, each also over the time-accurate max distance
(the flight's size, D); the median over the phases is the number classified. "extent"
is max(|max-height diff|, |max-distance diff|) / D, a measure less sensitive to where
on a curving path the flight ends. Also recorded: how far the averaged landing moves
for a 5% larger spin (the flight's own sensitivity, which amplifies any model error).

Indicators from the averaged flight's series (``valid`` points only; spin
``omega = chi |v_air| / R_ref``): min chi; max |phi_dot| / omega (radians of
precession per radian of spin, the gyroscopic ratio); max |theta_dot| / omega;
max |d d3/dt| / omega (the spin axis's whole turn rate); max |d v_air/dt| /
(|v_air| omega) (relative change of the air velocity per radian of spin). A flight is
"bad" where either model did not land or the discrepancy exceeds the tolerance (10% of
D, and 20% to show the dependence); for each indicator, and for the pair "min chi >= X
and max |phi_dot| / omega <= Y", the threshold misclassifying the fewest flights is
found, pooled over the four real cases and per design.

Writes ``averaged_validity.json`` (every number per case and spin, the thresholds and
their misclassification counts) and ``averaged_validity.png`` (discrepancy against each
indicator, log axes, tolerance and threshold lines) to
``experiments/out/averaged_validity/`` (docs/experiments.md: its run time;
docs/simulator.md: its results).

Run from the repository root::

    python experiments/averaged_validity.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.options import SimulationOptions  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    figure,
    save_figure,
    write_json,
)
from boomerang_jax.throw import Throw, paper_throw  # noqa: E402
from boomerang_jax.trajectory import simulate  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402

MODELS = ("time-accurate", "averaged")
CHI = np.geomspace(0.011, 3.4, 16)  # release chi_0; 1 to 300 rad/s on the paper's throw
N_PHASE = 4  # time-accurate release phases, evenly over a revolution
SENSITIVITY_STEP = 1.05  # averaged flight also at 5% more spin
TOLERANCES = (0.10, 0.20)  # discrepancy / time-accurate max distance counted as agreement
TOLERANCE = TOLERANCES[0]  # the one the thresholds are read at
METRICS = {
    "landing": "landing gap / time-accurate max distance",
    "extent": "max(|max height diff|, |max distance diff|) / time-accurate max distance",
}
INDICATORS = {
    "min_chi": ("min chi", "ge"),
    "max_precession_per_spin": ("max |phi_dot| / omega", "le"),
    "max_theta_rate_per_spin": ("max |theta_dot| / omega", "le"),
    "max_axis_rate_per_spin": ("max |d d3/dt| / omega", "le"),
    "max_air_velocity_change_per_spin": ("max |d v_air/dt| / (|v_air| omega)", "le"),
}
PAIR = ("min_chi", "max_precession_per_spin")


def slow_throw(design):
    """The README's slower throw: 25 m/s, 0.2 rad up, from 1.8 m, calm (spin set later)."""
    return Throw.from_chi(design, speed=25.0, chi=1.0, elevation=0.2, release_height=1.8)


def axisymmetric_v():
    """The V with I11 = I22 = (I11 + I22) / 2 (I33 kept): the same blades and loads with
    the inertia the Sec. III gyroscope assumes (Eqn 8)."""
    design = bj.load_design("vassberg_v")
    inertia = np.asarray(design.mass_properties().inertia)
    mean = 0.5 * (inertia[0, 0] + inertia[1, 1])
    symmetric = jnp.asarray(np.diag([mean, mean, inertia[2, 2]]))
    return eqx.tree_at(lambda d: d.mass_override.inertia, design, symmetric)


def builtin(name):
    return lambda: bj.load_design(name)


# (label, design key, design factory, throw factory, used for the thresholds)
CASES = (
    ("vassberg_v, paper throw", "vassberg_v", builtin("vassberg_v"), paper_throw, True),
    ("vassberg_v, 25 m/s throw", "vassberg_v", builtin("vassberg_v"), slow_throw, True),
    ("tri_blade, paper throw", "tri_blade", builtin("tri_blade"), paper_throw, True),
    ("tri_blade, 25 m/s throw", "tri_blade", builtin("tri_blade"), slow_throw, True),
    ("vassberg_v with I11 = I22, paper throw", "vassberg_v", axisymmetric_v, paper_throw, False),
)
STYLE = {
    "vassberg_v, paper throw": ("C0", "o"),
    "vassberg_v, 25 m/s throw": ("C1", "s"),
    "tri_blade, paper throw": ("C2", "^"),
    "tri_blade, 25 m/s throw": ("C3", "v"),
    "vassberg_v with I11 = I22, paper throw": ("C4", "D"),
}


def batched(options):
    """One compiled flight function per model, vmapped over throws; designs of the same
    structure (the V and its axisymmetric-inertia twin) share the compilation."""
    return eqx.filter_jit(
        eqx.filter_vmap(lambda design, throw: simulate(design, throw, options), in_axes=(None, 0))
    )


def stacked_throws(base, design, chis, phases):
    """``base`` at each chi_0 (spin = chi_0 V / R_ref) and release phase, as one batch."""
    radius = design.reference_quantities().radius
    spin, phase = jnp.meshgrid(jnp.asarray(chis) * base.speed / radius, jnp.asarray(phases))
    spin, phase = spin.T.ravel(), phase.T.ravel()  # chi-major
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, spin.shape + x.shape), base)
    return eqx.tree_at(lambda t: (t.spin, t.release_phase), batch, (spin, phase))


def pick(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def outcome(flight) -> dict:
    return {
        "status": flight.status_name(),
        "steps": int(flight.steps),
        "flight_time_s": float(flight.flight_time),
        "landing_point_m": np.asarray(flight.landing_point, dtype=float),
        "max_height_m": float(flight.max_height),
        "max_distance_m": float(flight.max_distance),
    }


def indicators(flight, throw, radius) -> dict:
    """Validity indicators from one averaged flight's own series (valid points only)."""
    valid = np.asarray(flight.valid)
    t = np.asarray(flight.times)[valid]
    if t.size < 3:  # ended within two save intervals: nothing to difference
        return {key: float("nan") for key in INDICATORS} | {"save_points": int(t.size)}
    chi = np.asarray(flight.chi)[valid]
    position = np.asarray(flight.position)[valid]
    air = np.asarray(flight.velocity)[valid] - np.asarray(
        jax.vmap(throw.wind.at)(jnp.asarray(position[:, 2]))
    )
    airspeed = np.linalg.norm(air, axis=-1)
    omega = chi * airspeed / radius
    euler = np.asarray(flight.euler)[valid]
    phi, theta = np.unwrap(euler[:, 0]), euler[:, 1]
    axis = np.stack([np.sin(theta) * np.sin(phi), -np.sin(theta) * np.cos(phi), np.cos(theta)], -1)
    phi_dot = np.asarray(flight.precession_rate)[valid]
    axis_rate = np.linalg.norm(np.gradient(axis, t, axis=0), axis=-1)
    air_rate = np.linalg.norm(np.gradient(air, t, axis=0), axis=-1)
    return {
        "min_chi": float(np.min(chi)),
        "max_precession_per_spin": float(np.max(np.abs(phi_dot) / omega)),
        "max_theta_rate_per_spin": float(np.max(np.abs(np.gradient(theta, t)) / omega)),
        "max_axis_rate_per_spin": float(np.max(axis_rate / omega)),
        "max_air_velocity_change_per_spin": float(np.max(air_rate / (airspeed * omega))),
        "min_omega_rad_s": float(np.min(omega)),
        "end_omega_rad_s": float(omega[-1]),
        "end_chi": float(chi[-1]),
        "save_points": int(t.size),
    }


def discrepancy(av: dict, ta: dict) -> dict:
    """Averaged minus time-accurate, in m and over the time-accurate max distance."""
    size = ta["max_distance_m"]
    gap = float(np.linalg.norm(av["landing_point_m"][:2] - ta["landing_point_m"][:2]))
    height = av["max_height_m"] - ta["max_height_m"]
    distance = av["max_distance_m"] - ta["max_distance_m"]
    return {
        "landing_gap_m": gap,
        "max_height_diff_m": height,
        "max_distance_diff_m": distance,
        "landing": gap / size,
        "max_height_diff_rel": abs(height) / size,
        "max_distance_diff_rel": abs(distance) / size,
        "extent": max(abs(height), abs(distance)) / size,
    }


def run_case(label, key, design, make_throw, functions, phases) -> dict:
    """Fly one case's sweep with both models; the per-spin record."""
    base = make_throw(design)
    radius = float(design.reference_quantities().radius)
    ta_throws = stacked_throws(base, design, CHI, phases)
    av_throws = stacked_throws(base, design, np.concatenate([CHI, CHI * SENSITIVITY_STEP]), [0.0])
    ta = jax.block_until_ready(functions["time-accurate"](design, ta_throws))
    av = jax.block_until_ready(functions["averaged"](design, av_throws))
    n, m = CHI.size, len(phases)
    rows = []
    for i, chi0 in enumerate(CHI):
        throw = pick(av_throws, i)
        av_out, av_nudged = outcome(pick(av, i)), outcome(pick(av, n + i))
        ta_flights = [pick(ta, i * m + j) for j in range(m)]
        ta_outs = [outcome(f) for f in ta_flights]
        gaps = [discrepancy(av_out, ta_out) for ta_out in ta_outs]
        median = {k: float(np.median([g[k] for g in gaps])) for k in gaps[0]}
        size = float(np.median([o["max_distance_m"] for o in ta_outs]))
        points = np.array([o["landing_point_m"][:2] for o in ta_outs])
        spread = float(np.max(np.linalg.norm(points[:, None] - points[None], axis=-1)))
        shift = float(
            np.linalg.norm(av_nudged["landing_point_m"][:2] - av_out["landing_point_m"][:2])
        )
        landed = av_out["status"] == "landed" and all(o["status"] == "landed" for o in ta_outs)
        rows.append(
            {
                "chi_0": float(chi0),
                "spin_0_rad_s": float(throw.spin),
                "both_landed": landed,
                "averaged": av_out,
                "time_accurate_by_phase": ta_outs,
                "discrepancy_by_phase": gaps,
                "discrepancy": median,
                # What no phase-free model can follow: the largest landing-point distance
                # between two release phases of the time-accurate flight.
                "time_accurate_phase_spread_rel": spread / size,
                "averaged_landing_shift_5pct_spin_rel": shift / size,
                "indicators": indicators(pick(av, i), throw, radius),
                # The library's own check (`Trajectory.within_validity`), at the nodes.
                "library_within_validity": bool(pick(av, i).within_validity),
                "time_accurate_min_chi": min(float(np.nanmin(f.chi)) for f in ta_flights),
            }
        )
    return {
        "label": label,
        "design": key,
        "design_name": design.name,
        "speed_m_s": float(base.speed),
        "inclination_deg": float(base.inclination / DEGREE),
        "elevation_deg": float(base.elevation / DEGREE),
        "release_height_m": float(base.release_height),
        "wind_m_s": np.asarray(base.wind.velocity),
        "reference_radius_m": radius,
        "inertia_diag_kg_m2": np.diag(np.asarray(design.mass_properties().inertia)),
        "rows": rows,
    }


def is_bad(row, metric, tolerance):
    """Disagreement: a model did not land, or the discrepancy exceeds the tolerance."""
    return not (row["both_landed"] and row["discrepancy"][metric] <= tolerance)


def candidates(values):
    order = np.unique(values)
    return np.concatenate([[order[0] / 2], np.sqrt(order[:-1] * order[1:]), [order[-1] * 2]])


def score(good_called, bad):
    """(misclassified, of those called valid but bad, called invalid but good)."""
    wrong_good = int(np.sum(good_called & bad))
    wrong_bad = int(np.sum(~good_called & ~bad))
    return wrong_good + wrong_bad, wrong_good, wrong_bad


def best_threshold(values, bad, direction):
    """The threshold misclassifying the fewest flights (ties: fewer called valid but bad),
    halfway (geometrically) between neighbouring values; flights with no indicator (an
    averaged flight shorter than three save points) are left out and counted."""
    values, bad = np.asarray(values, dtype=float), np.asarray(bad)
    ok = np.isfinite(values)
    best = None
    for c in candidates(values[ok]):
        called = values[ok] >= c if direction == "ge" else values[ok] <= c
        s = score(called, bad[ok])
        if best is None or s[:2] < best[0][:2]:
            best = (s, c)
    (wrong, wrong_good, wrong_bad), c = best
    return {
        "threshold": float(c),
        "direction": direction,
        "misclassified": wrong,
        "called_valid_but_bad": wrong_good,
        "called_invalid_but_good": wrong_bad,
        "n": int(np.sum(ok)),
        "n_bad": int(np.sum(bad[ok])),
        "left_out_no_indicator": int(np.sum(~ok)),
    }


def best_pair(chi, rate, bad):
    """The best "min chi >= X and max |phi_dot| / omega <= Y"."""
    chi, rate, bad = (np.asarray(x, dtype=float) for x in (chi, rate, bad))
    ok = np.isfinite(chi) & np.isfinite(rate)
    chi, rate, bad = chi[ok], rate[ok], bad[ok].astype(bool)
    best = None
    for x in candidates(chi):
        for y in candidates(rate):
            s = score((chi >= x) & (rate <= y), bad)
            if best is None or s[:2] < best[0][:2]:
                best = (s, x, y)
    (wrong, wrong_good, wrong_bad), x, y = best
    return {
        "min_chi_at_least": float(x),
        "max_precession_per_spin_at_most": float(y),
        "misclassified": wrong,
        "called_valid_but_bad": wrong_good,
        "called_invalid_but_good": wrong_bad,
        "n": int(chi.size),
        "n_bad": int(np.sum(bad)),
    }


def classify(rows, metric, tolerance) -> dict:
    bad = [is_bad(r, metric, tolerance) for r in rows]
    single = {
        key: best_threshold([r["indicators"][key] for r in rows], bad, direction)
        for key, (_, direction) in INDICATORS.items()
    }
    pair = best_pair(*([r["indicators"][k] for r in rows] for k in PAIR), bad)
    return single | {"pair": pair}


def threshold_sets(cases) -> dict:
    """Thresholds per metric and tolerance: pooled over the real cases and per design."""
    groups = {"pooled": [c for c in cases if c["fit"]]}
    for case in cases:
        if case["fit"]:
            groups.setdefault(case["design"], []).append(case)
    groups["vassberg_v with I11 = I22 (diagnostic)"] = [c for c in cases if not c["fit"]]
    return {
        metric: {
            f"{tolerance:g}": {
                name: classify([r for c in group for r in c["rows"]], metric, tolerance)
                for name, group in groups.items()
            }
            for tolerance in TOLERANCES
        }
        for metric in METRICS
    }


def library_score(cases) -> dict:
    """How the library's flag (min chi and spin-axis turn rate at the solver's nodes,
    `boomerang_jax.models.spin_averaged.AVERAGING_MIN_CHI` / `AVERAGING_MAX_TURN`) classifies the
    real cases' flights, per tolerance on the landing gap."""
    rows = [r for c in cases if c["fit"] for r in c["rows"]]
    called = np.array([r["library_within_validity"] for r in rows])
    result = {}
    for tolerance in TOLERANCES:
        bad = np.array([is_bad(r, "landing", tolerance) for r in rows])
        wrong, wrong_good, wrong_bad = score(called, bad)
        result[f"{tolerance:g}"] = {
            "misclassified": wrong,
            "called_valid_but_bad": wrong_good,
            "called_invalid_but_good": wrong_bad,
            "n": len(rows),
            "n_bad": int(bad.sum()),
        }
    return result


def plot(cases, thresholds, out):
    """Landing discrepancy against each indicator; the discrepancies against chi_0."""
    fig = figure(figsize=(18, 11))
    axes = fig.subplots(2, 3).ravel()
    landing = thresholds["landing"]
    # (tolerance, group, colour, style): pooled at both tolerances, per design at 10%.
    lines = [(TOLERANCE, "pooled", "r", ":"), (TOLERANCES[1], "pooled", "m", ":")] + [
        (TOLERANCE, group, colour, "-.")
        for group, colour in (("vassberg_v", "C0"), ("tri_blade", "C2"))
    ]
    did_not_land = 3.0  # plotted there
    for ax, (key, (label, _)) in zip(axes, INDICATORS.items(), strict=False):
        for case in cases:
            colour, marker = STYLE[case["label"]]
            rows = case["rows"]
            x = np.array([r["indicators"][key] for r in rows])
            y = np.array([r["discrepancy"]["landing"] for r in rows])
            landed = np.array([r["both_landed"] for r in rows])
            face = colour if case["fit"] else "none"
            ax.plot(
                x[landed],
                y[landed],
                marker=marker,
                color=colour,
                mfc=face,
                ls="-",
                lw=0.7,
                label=case["label"],
            )
            ax.plot(
                x[~landed],
                np.full((~landed).sum(), did_not_land),
                marker="x",
                color=colour,
                ls="none",
            )
        for tolerance, shade in zip(TOLERANCES, ("k", "m"), strict=True):
            ax.axhline(
                tolerance, color=shade, ls="--", lw=1, label=f"tolerance {tolerance:.0%} of D"
            )
        for tolerance, group, colour, style in lines:
            th = landing[f"{tolerance:g}"][group][key]
            ax.axvline(
                th["threshold"],
                color=colour,
                ls=style,
                lw=1.4,
                label=f"{group} at {tolerance:.0%}: {th['threshold']:.3g} "
                f"({th['misclassified']}/{th['n']} wrong)",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"{label} along the averaged flight (dimensionless)")
        ax.set_ylabel("landing gap / time-accurate max distance D")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5, loc="lower right" if key != "min_chi" else "lower left")
    ax = axes[-1]
    for case in cases:
        colour, marker = STYLE[case["label"]]
        rows = case["rows"]
        chi0 = [r["chi_0"] for r in rows]
        for name, style in (("landing", "-"), ("extent", ":")):
            y = [r["discrepancy"][name] if r["both_landed"] else np.nan for r in rows]
            ax.plot(
                chi0,
                y,
                marker=marker,
                color=colour,
                ls=style,
                lw=0.8,
                ms=4,
                mfc=colour if case["fit"] else "none",
            )
        spread = [max(r["time_accurate_phase_spread_rel"], 1e-4) for r in rows]
        ax.plot(chi0, spread, color=colour, ls="--", lw=0.6, alpha=0.6)
    for tolerance, shade in zip(TOLERANCES, ("k", "m"), strict=True):
        ax.axhline(tolerance, color=shade, ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("release tip-speed ratio chi_0 = omega_0 R_ref / V_0")
    ax.set_ylabel("/ time-accurate max distance D")
    ax.set_title(
        "solid: landing gap; dotted: extent (max |dH|, |dD|); thin dashed: time-accurate\n"
        "landing spread over the release phase (floored at 1e-4); gaps: a model did not land",
        fontsize=8,
    )
    ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(
        "Spin-averaged vs time-accurate BET-6DOF (median over 4 release phases): landing "
        f"discrepancy against indicators of the averaged flight; x at {did_not_land:g}: a "
        "model did not land; hollow: diagnostic case, not fitted"
    )
    return save_figure(fig, out / "averaged_validity.png").name


def print_case(case):
    print(
        f"\n{case['label']} ({case['speed_m_s']:.1f} m/s, R_ref {case['reference_radius_m']:.3f} m)"
    )
    print(
        "  chi_0  spin0 av/ta status          gap m  gap/D ext/D sprd/D shft/D"
        "  minchi phi'/w  th'/w  d3'/w  v'/vw"
    )
    for r in case["rows"]:
        d, ind = r["discrepancy"], r["indicators"]
        ta_status = {o["status"] for o in r["time_accurate_by_phase"]}
        statuses = f"{r['averaged']['status']}/{','.join(sorted(ta_status))}"
        print(
            f"  {r['chi_0']:5.3f} {r['spin_0_rad_s']:6.1f} {statuses:22s}"
            f" {d['landing_gap_m']:5.1f} {d['landing']:6.3f} {d['extent']:5.3f}"
            f" {r['time_accurate_phase_spread_rel']:6.3f}"
            f" {r['averaged_landing_shift_5pct_spin_rel']:6.3f}"
            f"  {ind['min_chi']:6.3f} {ind['max_precession_per_spin']:6.4f}"
            f" {ind['max_theta_rate_per_spin']:6.4f} {ind['max_axis_rate_per_spin']:6.4f}"
            f" {ind['max_air_velocity_change_per_spin']:6.4f}"
        )


def print_thresholds(thresholds):
    for metric in METRICS:
        for tolerance, groups in thresholds[metric].items():
            print(f"\nthresholds, {metric} discrepancy <= {float(tolerance):.0%} of D:")
            for group, found in groups.items():
                print(f"  {group}:")
                for key, th in found.items():
                    if key == "pair":
                        name = (
                            f"min chi >= {th['min_chi_at_least']:.3g} and max |phi_dot|/omega"
                            f" <= {th['max_precession_per_spin_at_most']:.3g}"
                        )
                    else:
                        sign = ">=" if th["direction"] == "ge" else "<="
                        name = f"{INDICATORS[key][0]} {sign} {th['threshold']:.3g}"
                    print(
                        f"    {name:62s} {th['misclassified']:2d}/{th['n']} wrong "
                        f"({th['called_valid_but_bad']} valid-but-bad, "
                        f"{th['called_invalid_but_good']} invalid-but-good; "
                        f"{th['n_bad']} bad)"
                    )


def main():
    out = experiment_output_dir("averaged_validity", __doc__.splitlines()[0])
    start = time.perf_counter()
    phases = 2 * np.pi * np.arange(N_PHASE) / N_PHASE
    functions = {model: batched(SimulationOptions(model=model)) for model in MODELS}
    cases = []
    for label, key, make_design, make_throw, fit in CASES:
        t0 = time.perf_counter()
        case = run_case(label, key, make_design(), make_throw, functions, phases)
        case["fit"] = fit
        cases.append(case)
        print(f"{label}: {time.perf_counter() - t0:.1f} s")
    thresholds = threshold_sets(cases)
    library = library_score(cases)
    figure_name = plot(cases, thresholds, out)
    elapsed = time.perf_counter() - start

    write_json(
        {
            "measures": __doc__.splitlines()[0],
            "chi_0": CHI,
            "release_phases_deg": phases / DEGREE,
            "tolerances": TOLERANCES,
            "metrics": METRICS,
            "indicators": {k: v[0] for k, v in INDICATORS.items()},
            "bad_means": "a model did not land, or the median-over-phase discrepancy > tolerance",
            "thresholds": thresholds,
            "library_within_validity": library,
            "cases": cases,
            "figure": figure_name,
            "run_time_s": elapsed,
        },
        out / "averaged_validity.json",
    )
    for case in cases:
        print_case(case)
    print_thresholds(thresholds)
    for tolerance, s in library.items():
        print(
            f"library's within_validity at {float(tolerance):.0%} of D (real cases): "
            f"{s['misclassified']}/{s['n']} wrong ({s['called_valid_but_bad']} called valid "
            f"but bad, {s['called_invalid_but_good']} called invalid but good)"
        )
    print(f"\nwrote {figure_name} and averaged_validity.json to {out} ({elapsed:.1f} s)")


if __name__ == "__main__":
    main()
