"""Paper Figs 24-25 (BET lines): cyclic lift and rolling moment per blade over a revolution.

Vassberg (2012), Sec. XI: the V-boomerang at chi = 1, alpha = 0, for both coefficient
sets (Eqn 74, "2d", and Eqn 75, "3d"). Two kinds of BET line, per blade, normalised by
``q S_blade`` and ``q S_blade R`` (``S_blade = S_ref / 2``, ``R = R_ref``):

(a) the paper's closed forms for the idealised radial blade, ``C_l0`` times Eqn 32 and
    Eqn 46 (the same for both blades);
(b) this library's blade elements on the real V planform (taper, sweep, spin about the
    centre of mass), from `boomerang_jax.averaging.azimuth_sweep`, each blade phase-aligned
    as the paper does: ``psi_blade = 0`` when that blade's mid-chord line is perpendicular
    to the freestream on the advancing side. The phase shifts come from the geometry.

Revolution means are checked against `boomerang_jax.averaged_coefficients` (exact
averages) and the closed-form means (Eqns 33, 47).

Run from the repository root::

    python experiments/cyclic_loads.py [--out DIR]
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from boomerang_jax import averaging, geometry, load_design, theory  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    paper_vs_ours,
    save_figure,
    subplots,
    write_json,
)
from boomerang_jax.units import DEGREE  # noqa: E402

CHI = 1.0
N_AZIMUTH = 360  # 1 deg steps
N_PER_BLADE = 16
BLADE_NAMES = ("right (lifting, +y)", "left (dingle, -y)")
PAPER_SHIFTS_DEG = (40.0, 140.0)  # Sec. XI: right and left blades
COLOURS = {"2d": "tab:blue", "3d": "tab:red"}

sweep = jax.jit(averaging.azimuth_sweep)


def phase_shifts(design):
    """Per-blade phase ``shift`` (rad) with ``psi_blade = psi_t + shift``: ``psi_t`` is the
    body's turn (in the sense of its spin) from the library's zero azimuth (b1 along the
    flight direction d1), and ``psi_blade = 0`` puts the blade's mid-chord line along
    ``-s d2``, the advancing side, perpendicular to the freestream."""
    s = design.handedness
    lines = geometry.blade_lines(design.planform, s)
    angle = jnp.arctan2(lines.direction[:, 1], lines.direction[:, 0])
    return jnp.mod(0.5 * jnp.pi + s * angle, 2 * jnp.pi), lines


def planform_cycle(design, psi):
    """Per-blade lift and rolling-moment coefficients at blade phases ``psi`` (rad):
    arrays ``(n_blades, n_psi)``, and the phase shifts."""
    s = design.handedness
    ref = design.reference_quantities()
    elements = design.elements(N_PER_BLADE)
    q, blade_area = 0.5, ref.area / design.planform.n_blades
    shift, lines = phase_shifts(design)
    lift, rolling = [], []
    for i, shift_i in enumerate(shift):
        azimuth = s * (psi - shift_i)
        # At psi_blade = 0 the blade's leading edge points along the flight direction.
        c, sn = jnp.cos(azimuth[0]), jnp.sin(azimuth[0])
        chord = jnp.array([[c, -sn], [sn, c]]) @ lines.chord_dir[i]
        assert np.allclose(chord, [1.0, 0.0]), chord
        loads = sweep(elements, design.airfoil, 1.0, 0.0, s * CHI / ref.radius, 1.0, azimuth)
        lift.append(loads.force[:, i, 2] / (q * blade_area))
        rolling.append(-s * loads.moment[:, i, 0] / (q * blade_area * ref.radius))
    return np.stack(lift), np.stack(rolling), np.asarray(shift)


def extremes(psi_deg, values):
    return {
        "max": float(values.max()),
        "psi_at_max_deg": float(psi_deg[values.argmax()]),
        "min": float(values.min()),
        "psi_at_min_deg": float(psi_deg[values.argmin()]),
    }


def main():
    out = experiment_output_dir("cyclic_loads", __doc__.splitlines()[0])
    psi = 2 * jnp.pi * jnp.arange(N_AZIMUTH + 1) / N_AZIMUTH  # closed for plotting
    psi_deg = np.asarray(psi / DEGREE)
    figs = {"lift": subplots(figsize=(8, 5)), "rolling": subplots(figsize=(8, 5))}
    results = {}
    for name in ("2d", "3d"):
        design = load_design("vassberg_v", name)
        cl0 = float(design.airfoil.cl0)
        closed = {
            "lift": cl0 * np.asarray(theory.cyclic_basic_lift(psi, CHI)),
            "rolling": cl0 * np.asarray(theory.cyclic_basic_rolling(psi, CHI)),
        }
        lift, rolling, shift = planform_cycle(design, psi)
        planform = {"lift": lift, "rolling": rolling}
        exact = averaging.averaged_coefficients(design, CHI, 0.0, N_PER_BLADE)
        exact = {"lift": float(exact.lift), "rolling": float(exact.rolling)}
        closed_mean = {
            "lift": cl0 * float(theory.basic_lift_average(CHI)),
            "rolling": cl0 * float(theory.basic_rolling_average(CHI)),
        }
        shift_deg = shift / DEGREE
        paper_shift_deg = np.mod(180.0 - shift_deg, 360.0)
        entry = {
            "cl0": cl0,
            "phase_shift_deg": {
                BLADE_NAMES[i]: {
                    "ours_from_library_azimuth_zero": shift_deg[i],
                    "paper_convention": paper_vs_ours(PAPER_SHIFTS_DEG[i], paper_shift_deg[i], 0.5),
                }
                for i in range(2)
            },
        }
        for quantity in ("lift", "rolling"):
            blade_means = planform[quantity][:, :-1].mean(axis=1)
            right, left = planform[quantity]
            entry[quantity] = {
                "closed_form_per_blade": extremes(psi_deg, closed[quantity]),
                "closed_form_mean_per_blade": closed[quantity][:-1].mean(),
                "closed_form_mean_eqn": closed_mean[quantity],
                "planform_mean_per_blade": dict(zip(BLADE_NAMES, blade_means, strict=True)),
                # Per-blade coefficients (S_blade) -> whole boomerang (S_ref = 2 S_blade).
                "planform_mean_whole": blade_means.mean(),
                "averaged_coefficients_whole": exact[quantity],
                "mean_vs_averaged_coefficients_abs_diff": abs(blade_means.mean() - exact[quantity]),
                "planform_per_blade": {
                    BLADE_NAMES[i]: extremes(psi_deg, planform[quantity][i]) for i in range(2)
                },
                # BET cannot tell the blades apart: both see the same V_n history, and
                # their chordwise offsets from the CG are opposite (mirror images).
                "planform_max_abs_right_minus_left": np.abs(right - left).max(),
                "planform_max_abs_right_minus_left_mirrored": np.abs(right - left[::-1]).max(),
            }
            ax = figs[quantity][1]
            colour = COLOURS[name]
            ax.plot(psi_deg, closed[quantity], color=colour, lw=2.2, label=f"BET-{name.upper()}")
            for i, (style, marker) in enumerate((("--", None), (":", "o"))):
                ax.plot(
                    psi_deg,
                    planform[quantity][i],
                    style,
                    color=colour,
                    lw=1.6,
                    marker=marker,
                    markevery=30,
                    markerfacecolor="none",
                    label=f"BET-{name.upper()} planform, {BLADE_NAMES[i].split(' (')[0]} blade",
                )
        results[name] = entry

    titles = {
        "lift": ("Fig. 24: cyclic lift per blade", "$C_l$ = L / (q $S_{blade}$)"),
        "rolling": (
            "Fig. 25: cyclic rolling moment per blade",
            "$C_m$ = M / (q $S_{blade}$ $R_{ref}$)",
        ),
    }
    files = {}
    for quantity, (fig, ax) in figs.items():
        title, ylabel = titles[quantity]
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_title(f"{title}, $\\chi$ = {CHI:g}, $\\alpha$ = 0 (V-boomerang)")
        ax.set_xlabel("blade azimuth $\\psi$ (deg), 0 = advancing, mid-chord line ⊥ freestream")
        ax.set_ylabel(ylabel)
        ax.set_xlim(0, 360)
        ax.set_xticks(np.arange(0, 361, 45))
        ax.grid(alpha=0.3)
        note = "\n(BET: left blade = right blade)" if quantity == "lift" else ""
        ax.legend(fontsize=8, title=f"solid: idealised closed form{note}", title_fontsize=8)
        files[quantity] = save_figure(fig, out / f"cyclic_{quantity}.png").name

    summary = {
        "reproduces": "Vassberg (2012) Figs 24-25, BET lines (Eqns 32, 46) and planform BET",
        "chi": CHI,
        "alpha_deg": 0.0,
        "n_per_blade": N_PER_BLADE,
        "n_azimuth": N_AZIMUTH,
        "phase_convention": (
            "ours: psi_blade = psi_t + shift, psi_t the body's turn from the library's zero "
            "azimuth (b1 along the flight direction d1, i.e. pointing upstream). The paper's "
            "zero has the body X axis streamwise (downstream, Sec. III), 180 deg from ours, "
            "and it writes psi_blade = psi - shift: paper shift = 180 deg - ours."
        ),
        "figures": files,
        "coefficient_sets": results,
    }
    write_json(summary, out / "cyclic_loads.json")

    print(f"Figs 24-25 (BET lines), V-boomerang, chi = {CHI:g}, alpha = 0, per blade")
    for name, entry in results.items():
        print(f"  coefficient set {name} (C_l0 = {entry['cl0']:g})")
        for blade, shifts in entry["phase_shift_deg"].items():
            p = shifts["paper_convention"]
            print(
                f"    phase shift, {blade}: {shifts['ours_from_library_azimuth_zero']:.1f} deg "
                f"from our zero = {p['ours']:.1f} deg in the paper's convention "
                f"(paper {p['paper']:g} deg)"
            )
        for quantity in ("lift", "rolling"):
            e = entry[quantity]
            peaks = ", ".join(
                f"{b.split(' (')[0]} {v['max']:.4f} at {v['psi_at_max_deg']:.0f} deg"
                for b, v in e["planform_per_blade"].items()
            )
            c = e["closed_form_per_blade"]
            print(
                f"    {quantity}: closed-form peak {c['max']:.4f} at {c['psi_at_max_deg']:.0f} "
                f"deg; planform peaks {peaks}"
            )
            means = ", ".join(f"{v:.4f}" for v in e["planform_mean_per_blade"].values())
            print(
                f"      means per blade: closed form {e['closed_form_mean_per_blade']:.4f} "
                f"(Eqn {33 if quantity == 'lift' else 47}: {e['closed_form_mean_eqn']:.4f}), "
                f"planform {means}; whole boomerang {e['planform_mean_whole']:.5f} vs "
                f"averaged_coefficients {e['averaged_coefficients_whole']:.5f}"
            )
    print(f"wrote {', '.join(files.values())} and cyclic_loads.json to {out}")


if __name__ == "__main__":
    main()
