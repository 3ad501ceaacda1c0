"""Paper Figs 8-10: the chordwise onset speed over the rotation disk.

Vassberg (2012), Sec. VI, Eqns 27-28: a radial blade at angle psi (psi = 0 when the
advancing blade is perpendicular to the freestream) sees ``V_n / V = cos(psi) + chi eta``
at ``eta = r / R``. Plotted over the disk for chi = 0.7, 1.0, 1.5, freestream from left
to right, counter-clockwise rotation, ``V_n < 0`` (reversed flow) shaded blue. The drawn
``V_n = 0`` contour is checked numerically against the paper's "circle of diameter
1/chi" (a least-squares circle fitted to the contour's vertices).

Run from the repository root::

    python experiments/vn_contours.py [--out DIR]
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.patches import Circle, FancyArrowPatch  # noqa: E402

from boomerang_jax.objectives import circle_fit  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    paper_vs_ours,
    save_figure,
    subplots,
    write_json,
)

CHIS = (0.7, 1.0, 1.5)
FIGURES = (8, 9, 10)
N_GRID = 800  # even: the singular centre (V_n depends on direction there) is not a node


@jax.jit
def onset_speed(x, y, chi):
    """``V_n / V`` at disk point ``(x, y) / R``: the blade through it has ``psi`` with
    ``(x, y) = eta (-sin psi, cos psi)`` (freestream along +x, counter-clockwise spin),
    so ``cos(psi) = y / eta``. NaN outside the disk."""
    eta = jnp.hypot(x, y)
    return jnp.where(eta <= 1.0, y / eta + chi * eta, jnp.nan)


def fit_circle(points):
    """The least-squares (Kasa) circle through ``points`` ``(n, 2)``, equally weighted
    (`boomerang_jax.objectives.circle_fit`): centre, radius, and the largest distance of
    a point from it."""
    centre, radius = circle_fit(jnp.asarray(points), jnp.ones(len(points)))
    centre, radius = np.asarray(centre), float(radius)
    deviation = np.max(np.abs(np.linalg.norm(points - centre, axis=-1) - radius))
    return centre, radius, deviation


def zero_contour_record(zero, x, y, vn, chi, number):
    """The circle fitted to the drawn ``V_n = 0`` contour ``zero`` (its vertices away from
    the disk rim, where the grid clips it) against the paper's, and the reversed-flow
    region of ``vn`` on the grid ``(x, y)``. Returns the JSON record, centre and radius."""
    points = np.concatenate([p.vertices for p in zero.get_paths() if len(p.vertices)])
    points = points[np.hypot(points[:, 0], points[:, 1]) < 0.99]
    centre, radius, deviation = fit_circle(points)
    inside = np.isfinite(vn)
    reversed_flow = inside & (vn < 0)
    record = {
        "figure": number,
        "chi": chi,
        "zero_contour_fit": {
            "n_vertices": len(points),
            "centre_over_R": centre,
            "diameter_over_R": 2 * radius,
            "max_distance_from_circle_over_R": deviation,
        },
        "paper_diameter_over_R": 1.0 / chi,
        "paper_centre_over_R": [0.0, -0.5 / chi],
        # The paper's circle against the fitted one, to half the grid spacing.
        "diameter_vs_paper": paper_vs_ours(1.0 / chi, 2 * radius, 1.0 / N_GRID, "R"),
        "centre_y_vs_paper": paper_vs_ours(-0.5 / chi, centre[1], 1.0 / N_GRID, "R"),
        "diameter_relative_error": 2 * radius * chi - 1.0,
        "reversed_flow_area_fraction": reversed_flow.sum() / inside.sum(),
        "reversed_flow_area_fraction_circle": (
            1.0 / (4 * chi * chi) if chi >= 1.0 else None
        ),  # the whole circle lies in the disk only for chi >= 1
        "reversed_flow_max_y_over_R": float(y[reversed_flow].max()),
        "vn_over_v_range": [np.nanmin(vn), np.nanmax(vn)],
    }
    assert y[reversed_flow].max() <= 0.0  # only for 90 <= psi <= 270 deg (y <= 0)
    return record, centre, radius


def decorate_disk(ax, chi, number, centre, radius):
    """The fitted centre, title, azimuth labels, freestream and spin arrows, and the
    fitted diameter against ``1/chi``, on one disk panel."""
    ax.plot(*centre, "k+", ms=8)
    ax.set_title(f"Fig. {number}: $V_n/V$ over the disk, $\\chi$ = {chi:g}")
    ax.set_xlabel("x/R")
    ax.set_ylabel("y/R")
    ax.set_aspect("equal")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    for psi_deg, (px, py), ha, va in [
        (0, (0, 1.02), "center", "bottom"),
        (90, (-1.02, 0), "right", "center"),
        (180, (0, -1.02), "center", "top"),
        (270, (1.02, 0), "left", "center"),
    ]:
        ax.text(px, py, f"$\\psi$={psi_deg}°", ha=ha, va=va, fontsize=8)
    ax.add_patch(FancyArrowPatch((-1.25, 1.12), (-0.8, 1.12), arrowstyle="-|>", mutation_scale=14))
    ax.text(-1.02, 1.16, "$V$", ha="center", va="bottom")
    ax.add_patch(
        FancyArrowPatch(
            (1.15, 0.75),
            (0.75, 1.15),
            connectionstyle="arc3,rad=0.3",
            arrowstyle="-|>",
            mutation_scale=12,
        )
    )
    ax.text(1.12, 1.12, "$\\omega$", ha="center", va="center")
    ax.text(
        0.5,
        0.015,
        f"$V_n$ = 0: circle, diameter {2 * radius:.4f} R (1/$\\chi$ = {1 / chi:.4f} R)",
        transform=ax.transAxes,
        ha="center",
        fontsize=8,
    )


def print_results(results):
    """One line per chi: the fitted circle against ``1/chi`` and the reversed-flow area."""
    print("V_n/V = cos(psi) + chi eta (Figs 8-10): the V_n = 0 contour against 1/chi")
    for key, r in results.items():
        fit = r["zero_contour_fit"]
        print(
            f"  {key}: fitted diameter {fit['diameter_over_R']:.5f} R vs 1/chi "
            f"{r['paper_diameter_over_R']:.5f} R; centre ({fit['centre_over_R'][0]:+.5f}, "
            f"{fit['centre_over_R'][1]:+.5f}) R; max deviation "
            f"{fit['max_distance_from_circle_over_R']:.1e} R; reversed-flow area "
            f"{r['reversed_flow_area_fraction']:.4f} of the disk"
        )


def main():
    out = experiment_output_dir("vn_contours", __doc__.splitlines()[0])
    coords = np.linspace(-1.0, 1.0, N_GRID)
    x, y = np.meshgrid(coords, coords)
    norm = TwoSlopeNorm(vmin=-1.0, vcenter=0.0, vmax=1.0 + max(CHIS))
    levels = np.arange(-1.0, 1.0 + max(CHIS) + 1e-9, 0.125)

    fig, axes = subplots(1, 3, figsize=(13, 4.6), layout="compressed")
    results = {}
    for ax, chi, number in zip(axes, CHIS, FIGURES, strict=True):
        vn = np.asarray(onset_speed(x, y, chi))
        filled = ax.contourf(x, y, vn, levels=levels, cmap="RdBu_r", norm=norm)
        ax.contour(x, y, vn, levels=levels[::4], colors="0.3", linewidths=0.4)
        zero = ax.contour(x, y, vn, levels=[0.0], colors="k", linewidths=2.0)
        ax.add_patch(Circle((0, 0), 1.0, fill=False, color="k", lw=1.0))
        results[f"chi={chi:g}"], centre, radius = zero_contour_record(zero, x, y, vn, chi, number)
        decorate_disk(ax, chi, number, centre, radius)
    bar = fig.colorbar(
        filled, ax=axes, shrink=0.8, fraction=0.025, pad=0.02, ticks=np.arange(-1.0, 2.51, 0.5)
    )
    bar.set_label("$V_n / V$  (blue: $V_n$ < 0, reversed flow)")
    figure = save_figure(fig, out / "vn_contours.png")

    summary = {
        "reproduces": "Vassberg (2012) Figs 8-10, Eqns 27-28",
        "grid": f"{N_GRID} x {N_GRID} over [-1, 1]^2",
        "figure": figure.name,
        "cases": results,
    }
    write_json(summary, out / "vn_contours.json")
    print_results(results)
    print(f"wrote {figure} and {out / 'vn_contours.json'}")


if __name__ == "__main__":
    main()
