"""Paper Figs 39-41 (BET lines): C_M/C_L, C_L and C_M against alpha, trim and stability.

Vassberg (2012), Secs VIII and XI: the V-boomerang at chi = 1 over alpha in [-4, 10] deg,
for both coefficient sets (Eqn 74, "2d"; Eqn 75, "3d"), each as

(a) the paper's closed forms, Eqns 44 and 57 (`theory.lift_coefficient`,
    `theory.rolling_moment_coefficient`; exact chi < 1 forms, irrelevant at chi >= 1);
(b) the planform blade-element average of the real V (`averaged_coefficients`).

The Fig 39 panel carries the trim ratio Eqn 68 requires with Table II's I33, m and
R_ref, at the paper's example chi = 1.2, theta = 70 deg (the paper prints 0.202; Eqn 68
gives 0.190, and 0.202 is what sin(theta) in place of sin^2(theta) gives), and at chi = 1,
theta = 75 deg. A fourth panel shows C_M/C_L at chi = 1.2, where the example's trim is
solved. The JSON records Eqn 69's stability slope at alpha = 0 (chi = 1) and the trim
(`theory.trim`, at each condition's own chi) for every line.

Run from the repository root::

    python experiments/trim_stability.py [--out DIR]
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
from boomerang_jax.units import DEGREE  # noqa: E402

CHI = 1.0
ALPHA_DEG = np.arange(-4.0, 10.0 + 1e-9, 0.25)
SCAN_DEG = np.linspace(-20.0, 20.0, 161)  # for the reason when there is no trim
N_PER_BLADE = 16
EXAMPLE = "paper example chi=1.2 theta=70"
CONDITIONS = {EXAMPLE: (1.2, 70.0), "chi=1 theta=75": (1.0, 75.0)}  # (chi, theta in deg)
PAPER_TRIM_RATIO = 0.202  # Sec. XI, for chi = 1.2, theta = 70 deg
PAPER_TRIM_ALPHA_DEG = 2.5  # Sec. XI, read from the CFD of Fig 39
COLOURS = {"2d": "tab:blue", "3d": "tab:red"}
STYLES = {"closed form": "-", "planform": "--"}


def models(design, chi):
    """``{"closed form": f, "planform": f}``, each ``alpha -> (C_L bar, C_M bar)``."""
    airfoil = design.airfoil

    def planform(alpha):
        c = averaged_coefficients(design, chi, alpha, N_PER_BLADE)
        return c.lift, c.rolling

    return {
        "closed form": theory.paper_coefficients(chi, airfoil.cl0, airfoil.cl_alpha),
        "planform": planform,
    }


def trim_record(coefficients, target):
    """`theory.trim` as JSON; when there is no trim, the ratio's range where C_L > 0."""
    solution = theory.trim(coefficients, target)
    record = {
        "target": float(target),
        "found": bool(solution.found),
        "alpha_deg": float(solution.alpha / DEGREE),
    }
    if solution.found:
        record.update(
            cl=float(solution.lift),
            cm=float(solution.rolling),
            ratio_slope_per_rad=float(solution.ratio_slope),
        )
    else:
        cl, cm = jax.vmap(coefficients)(jnp.asarray(SCAN_DEG * DEGREE))
        ratio = np.where(np.asarray(cl) > 0, np.asarray(cm / cl), np.nan)
        low, high = np.nanmin(ratio), np.nanmax(ratio)
        record["ratio_range_cl_positive_abs_alpha_le_20deg"] = [low, high]
        record["reason"] = (
            f"C_M/C_L stays in [{low:.4f}, {high:.4f}] wherever C_L > 0 and |alpha| <= 20 deg, "
            f"never reaching {float(target):.4f}"
        )
    return record


def main():
    out = experiment_output_dir("trim_stability", __doc__.splitlines()[0])
    alphas = jnp.asarray(ALPHA_DEG * DEGREE)
    fig, axes = subplots(2, 2, figsize=(12, 9))
    ax_ratio, ax_lift, ax_moment, ax_ratio12 = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    design = load_design("vassberg_v")  # Table II mass properties, either set
    props, ref = design.mass_properties(), design.reference_quantities()
    inertia_ratio = float(props.inertia[2, 2] / (props.mass * ref.radius**2))
    targets = {
        key: float(theory.trim_ratio(props.inertia[2, 2], props.mass, ref.radius, t * DEGREE, chi))
        for key, (chi, t) in CONDITIONS.items()
    }
    example_chi, example_theta = CONDITIONS[EXAMPLE]
    results = {}
    for name in ("2d", "3d"):
        design = load_design("vassberg_v", name)
        entry = {"cl0": float(design.airfoil.cl0), "cl_alpha": float(design.airfoil.cl_alpha)}
        at_chi = {chi: models(design, chi) for chi, _ in CONDITIONS.values()} | {
            CHI: models(design, CHI)
        }
        for model, f in at_chi[CHI].items():
            cl, cm = (np.asarray(v) for v in jax.jit(jax.vmap(f))(alphas))
            ratio = np.where(cl > 0, cm / cl, np.nan)
            record = {
                "stability_slope_at_alpha0_per_rad": float(theory.stability_slope(f, 0.0)),
                "cl_at_alpha0": float(f(0.0)[0]),
                "cm_at_alpha0": float(f(0.0)[1]),
                "curves": {"cl": cl, "cm": cm, "cm_over_cl": ratio},
                "trim": {},
            }
            if model == "closed form":
                airfoil = design.airfoil
                record["stability_slope_eqn72_per_rad"] = float(
                    theory.stability_slope_closed_form(CHI, 0.0, airfoil.cl0, airfoil.cl_alpha)
                )
            for key, (chi, _) in CONDITIONS.items():
                record["trim"][key] = trim_record(at_chi[chi][model], targets[key])
            record["trim"]["paper example, printed target 0.202"] = trim_record(
                at_chi[example_chi][model], PAPER_TRIM_RATIO
            )
            entry[model] = record

            label = f"BET-{name.upper()} {model}"
            style = dict(color=COLOURS[name], ls=STYLES[model], lw=1.8)
            ax_ratio.plot(ALPHA_DEG, ratio, label=label, **style)
            ax_lift.plot(ALPHA_DEG, cl, label=label, **style)
            ax_moment.plot(ALPHA_DEG, cm, label=label, **style)
            trim = record["trim"]["chi=1 theta=75"]
            if trim["found"]:
                ax_ratio.plot(trim["alpha_deg"], trim["target"], "o", color=COLOURS[name])

            cl12, cm12 = (
                np.asarray(v) for v in jax.jit(jax.vmap(at_chi[example_chi][model]))(alphas)
            )
            ax_ratio12.plot(ALPHA_DEG, np.where(cl12 > 0, cm12 / cl12, np.nan), **style)
            for key, marker in (
                (EXAMPLE, "o"),
                ("paper example, printed target 0.202", "s"),
            ):
                trim = record["trim"][key]
                if trim["found"] and trim["alpha_deg"] <= ALPHA_DEG[-1]:
                    ax_ratio12.plot(trim["alpha_deg"], trim["target"], marker, color=COLOURS[name])
        results[name] = entry

    for ax in (ax_ratio, ax_ratio12):
        ax.axhline(
            targets[EXAMPLE],
            color="k",
            lw=1.0,
            label=f"Eqn 68, $\\chi$=1.2, θ=70°: {targets[EXAMPLE]:.3f}",
        )
        ax.axhline(PAPER_TRIM_RATIO, color="k", ls=":", lw=1.0, label="paper's printed 0.202")
    ax_ratio.axhline(
        targets["chi=1 theta=75"],
        color="0.5",
        lw=1.0,
        label=f"Eqn 68, $\\chi$=1, θ=75°: {targets['chi=1 theta=75']:.3f}",
    )
    ax_ratio12.plot(
        PAPER_TRIM_ALPHA_DEG, PAPER_TRIM_RATIO, "k*", ms=12, label="paper (CFD): α ≈ 2.5°"
    )
    ax_ratio.set_title(f"Fig. 39: $\\bar C_M / \\bar C_L$, $\\chi$ = {CHI:g} (dots: trim at θ=75°)")
    ax_lift.set_title(f"Fig. 40: $\\bar C_L$, $\\chi$ = {CHI:g}")
    ax_moment.set_title(f"Fig. 41: $\\bar C_M$, $\\chi$ = {CHI:g}")
    ax_ratio12.set_title(
        "$\\bar C_M / \\bar C_L$ at $\\chi$ = 1.2 (dots: trim at 0.190, squares: at 0.202)"
    )
    for ax, ylabel in (
        (ax_ratio, "$\\bar C_M / \\bar C_L$"),
        (ax_lift, "$\\bar C_L$ = L / (q $S_{ref}$)"),
        (ax_moment, "$\\bar C_M$ = M / (q $S_{ref}$ $R_{ref}$)"),
        (ax_ratio12, "$\\bar C_M / \\bar C_L$"),
    ):
        ax.set_xlabel("angle of attack α (deg)")
        ax.set_ylabel(ylabel)
        ax.set_xlim(ALPHA_DEG[0], ALPHA_DEG[-1])
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.6", lw=0.6)
    for ax in (ax_ratio, ax_ratio12):
        ax.set_ylim(0.1, 0.6)
        ax.legend(fontsize=7.5, loc="upper right")
    ax_lift.legend(fontsize=8)
    figure = save_figure(fig, out / "trim_stability.png").name

    summary = {
        "reproduces": "Vassberg (2012) Figs 39-41 BET lines; Eqns 44, 57, 68, 69",
        "chi": CHI,
        "alpha_deg": ALPHA_DEG,
        "n_per_blade": N_PER_BLADE,
        "trim_inertia": "Table II I33 = design.mass_properties().inertia[2, 2], m, R_ref",
        "trim_ratio_eqn68": targets,
        "trim_ratio_paper_example": paper_vs_ours(
            PAPER_TRIM_RATIO,
            targets[EXAMPLE],
            0.0005,
            reason=(
                f"Eqn 68 has sin^2(theta): {inertia_ratio:.4f} x "
                f"{np.sin(example_theta * DEGREE) ** 2:.4f} x {example_chi:g} = "
                f"{targets[EXAMPLE]:.3f}; the printed 0.202 is {inertia_ratio:.4f} x "
                f"sin(70 deg) x {example_chi:g} = "
                f"{targets[EXAMPLE] / np.sin(example_theta * DEGREE):.3f}"
            ),
        ),
        "trim_note": "each condition's trim is solved at its own chi (1.2 or 1), not at chi = 1",
        "figure": figure,
        "coefficient_sets": results,
    }
    write_json(summary, out / "trim_stability.json")

    print(f"Figs 39-41 (BET lines), V-boomerang, chi = {CHI:g}")
    t = summary["trim_ratio_paper_example"]
    print(f"  Eqn 68 trim ratio, chi=1.2 theta=70: ours {t['ours']:.4f}, paper {t['paper']}")
    print(f"  Eqn 68 trim ratio, chi=1 theta=75: {targets['chi=1 theta=75']:.4f}")
    for name, entry in results.items():
        for model in STYLES:
            r = entry[model]
            print(
                f"  {name} {model}: C_L(0) {r['cl_at_alpha0']:.4f}, C_M(0) {r['cm_at_alpha0']:.4f},"
                f" d(C_M/C_L)/d alpha at 0: {r['stability_slope_at_alpha0_per_rad']:.4f} /rad"
            )
            for key, trim in r["trim"].items():
                where = f"alpha = {trim['alpha_deg']:.2f} deg" if trim["found"] else "no trim"
                print(f"      trim, {key} (target {trim['target']:.4f}): {where}")
    print(f"wrote {figure} and trim_stability.json to {out}")


if __name__ == "__main__":
    main()
