"""Figure and output helpers: the experiment scripts' (``experiments/*.py``), the
flight figures (the paper's Fig. 42 four-view, time series, ``boomerang simulate
--plot``) and the figures that `boomerang_jax.montecarlo.write_outputs` and the design
studies write.

The only module that imports matplotlib (with the non-interactive "Agg" backend).
Importing `boomerang_jax` and simulating a flight never load it: the library modules
that draw (`boomerang_jax.montecarlo.write_outputs`, the CLI's ``simulate --plot``, the
design studies) import it inside the function that needs it. Each experiment script
writes its PNGs and one JSON file into ``experiments/out/<script name>/`` (relative to
the working directory) or the folder given by its ``--out`` option.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .jsonio import write_json  # noqa: E402, F401  (re-exported for the studies)
from .units import DEGREE, INCH, MPH, SEA_LEVEL_AIR_DENSITY  # noqa: E402


def experiment_output_dir(name: str, description: str | None = None) -> Path:
    """Parse the script's ``--out DIR`` option and return that folder, created.

    The default is ``experiments/out/<name>``; ``description`` is the ``--help`` text.
    """
    parser = argparse.ArgumentParser(description=description)
    default = Path("experiments") / "out" / name
    parser.add_argument(
        "--out", type=Path, default=default, help=f"output folder (default: {default})"
    )
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


#: The figure file types the commands write (``--plot``), by suffix.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots`` (Agg backend, constrained layout by default)."""
    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def save_figure(fig, path) -> Path:
    """Save ``fig`` as ``path`` (parent folders created; the file type from its suffix,
    PNG if it has none) at 150 dpi, through a temporary file renamed over ``path``, and
    close it."""
    from .outputs import atomic_path

    path = Path(path)
    try:
        with atomic_path(path) as partial:
            fig.savefig(partial, dpi=150, format=path.suffix[1:].lower() or "png")
    finally:
        plt.close(fig)
    return path


def paper_vs_ours(paper, ours, tolerance, unit: str = "", reason: str | None = None) -> dict:
    """A JSON record of a number printed in the paper beside ours.

    ``agrees`` is ``|ours - paper| <= tolerance`` (e.g. half a unit in the paper's last
    printed digit); ``reason`` (one line) explains a disagreement and is kept only then.
    """
    ours = float(ours)
    record = {"paper": paper, "ours": ours, "unit": unit, "tolerance": tolerance}
    record["agrees"] = bool(abs(ours - paper) <= tolerance)
    if not record["agrees"]:
        record["reason"] = reason or "UNEXPLAINED"
    return record


# --- flight figures: the paper's Fig. 42 four-view and time series ------------------------
FLIGHT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
_AXIS_NAMES = "XYZ"


def _flight_dict(trajectories) -> dict:
    """``{label: Trajectory}`` from a dict or a single unbatched `Trajectory`."""
    if not isinstance(trajectories, dict):
        trajectories = {trajectories.model.name: trajectories}
    for label, trajectory in trajectories.items():
        if np.ndim(trajectory.position) != 2:
            raise ValueError(
                f"trajectory {label!r} is batched (position shape "
                f"{np.shape(trajectory.position)}): plot one flight at a time"
            )
    return trajectories


def _revolution_mean(t, y, psi):
    """Running mean of ``y(t)`` over one spin revolution: the window at each sample spans
    ``psi -/+ pi`` (unwrapped Euler psi, rad), so it follows the spin as it slows; NaN
    where the window runs past the ends (or if psi does not increase monotonically)."""
    if len(t) < 3:
        return np.full_like(y, np.nan)
    direction = np.sign(psi[-1] - psi[0])
    psi = direction * psi
    if not np.all(np.diff(psi) > 0):
        return np.full_like(y, np.nan)
    lo = np.interp(psi - np.pi, psi, t, left=np.nan)
    hi = np.interp(psi + np.pi, psi, t, right=np.nan)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    ok = np.isfinite(lo) & np.isfinite(hi)
    mean = np.full_like(y, np.nan)
    mean[ok] = (np.interp(hi[ok], t, integral) - np.interp(lo[ok], t, integral)) / (hi[ok] - lo[ok])
    return mean


def _unwrap_spin(psi):
    """Continuous Euler psi (rad). The spin-averaged model saves it unwrapped already; a
    wrapped one (time-accurate, in [-pi, pi]) is unwrapped assuming it turns one way,
    which holds for up to a full turn between samples (`numpy.unwrap` only to half)."""
    psi = np.asarray(psi, dtype=float)
    if len(psi) < 2 or np.any(np.abs(psi) > np.pi + 1e-9):
        return psi
    step = np.diff(psi)
    direction = np.sign(np.median(np.angle(np.exp(1j * step)))) or 1.0
    step = direction * np.mod(direction * step, 2.0 * np.pi)
    return psi[0] + np.concatenate([[0.0], np.cumsum(step)])


def flight_series(trajectory, length_unit: float = INCH) -> dict:
    """Numpy series of one flight for plotting, on its valid save-grid points.

    Lengths are divided by ``length_unit`` (default: inches); angles in degrees (``phi``
    unwrapped; ``psi`` unwrapped in rad, and its rate ``psi_rate`` in rad/s), rates in
    rad/s, speed in m/s. ``path`` is the CG path with the end point (ground contact)
    appended; ``end`` the height and distance there."""
    valid = np.asarray(trajectory.valid, dtype=bool)
    t = np.asarray(trajectory.times)[valid]
    position = np.asarray(trajectory.position)[valid]
    euler = np.asarray(trajectory.euler)[valid]
    end = np.asarray(trajectory.end_position)
    end_time = float(trajectory.flight_time)
    path = position
    if np.all(np.isfinite(end)) and (len(t) == 0 or end_time > t[-1] + 1e-12):
        path = np.vstack([position, end])
    psi = _unwrap_spin(euler[:, 2])
    psi_rate = np.gradient(psi, t) if len(t) > 2 else np.zeros_like(psi)
    deg = 1.0 / DEGREE
    return {
        "model": trajectory.model,
        "time": t,
        "path": path / length_unit,
        "end_time": end_time,
        "landing": np.asarray(trajectory.landing_point) / length_unit,
        "phi": np.unwrap(euler[:, 0]) * deg,
        "theta": euler[:, 1] * deg,
        "psi_rate": psi_rate,
        "chi": np.asarray(trajectory.chi)[valid],
        "alpha": np.asarray(trajectory.alpha)[valid] * deg,
        "precession_rate": np.asarray(trajectory.precession_rate)[valid],
        "speed": np.asarray(trajectory.speed)[valid],
        "height": np.asarray(trajectory.height)[valid] / length_unit,
        "distance": np.hypot(position[:, 0], position[:, 1]) / length_unit,
        "psi": psi,
        # Values at the end of the flight (ground contact), past the last grid point.
        "end": (
            {"height": end[2] / length_unit, "distance": np.hypot(end[0], end[1]) / length_unit}
            if path is not position
            else {}
        ),
    }


def flight_path_circle(design, throw, air_density: float = SEA_LEVEL_AIR_DENSITY):
    """Eqn 63's circle for ``throw``: ``(centre_xy, radius)``, metres.

    ``R_p = 3 m sin(theta_0) / (rho S C_l0)`` (`theory.flight_path_radius`, the design's
    mass, reference area and ``C_l0``, the throw's inclination), tangent to the
    horizontal launch direction at the release point, on the side the path curves to
    (left of the aim for a right-handed throw, right for a left-handed one)."""
    from . import theory

    props, ref = design.mass_properties(), design.reference_quantities()
    radius = float(
        theory.flight_path_radius(
            props.mass, throw.inclination, design.airfoil.cl0, ref.area, air_density
        )
    )
    aim = float(throw.aim)
    left = np.array([-np.sin(aim), np.cos(aim)])
    release = np.asarray(throw.release_state().position)[:2]
    return release + throw.handedness * radius * left, radius


def _box_edges(box):
    """The 12 edges of the box ``((x0, x1), (y0, y1), (z0, z1))`` as (2, 3) arrays."""
    corners = np.array([[x, y, z] for x in box[0] for y in box[1] for z in box[2]])
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(corners[i] != corners[j]) == 1:
                edges.append(corners[[i, j]])
    return edges


def _inside(points, limits):
    """``points`` (n, k) with rows outside ``limits`` (k pairs) set to NaN (breaks lines)."""
    points = np.array(points, dtype=float)
    keep = np.ones(len(points), dtype=bool)
    for k, (lo, hi) in enumerate(limits):
        keep &= (points[:, k] >= lo) & (points[:, k] <= hi)
    points[~keep] = np.nan
    return points


def _view_limits(series, box):
    """Axis limits ``[(lo, hi)] * 3`` in the plot's length unit: every path, the origin
    and ``box`` (if given), the ground (z = 0) included, with a 6% margin."""
    points = [s["path"] for s in series.values()] + [np.zeros((1, 3))]
    if box is not None:
        points.append(np.array([[b[0] for b in box], [b[1] for b in box]], dtype=float))
    points = np.vstack(points)
    points = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = points.min(axis=0), points.max(axis=0)
    lo[2] = min(lo[2], 0.0)
    margin = 0.06 * max(np.max(hi - lo), 1e-9)
    return [(lo[k] - margin, hi[k] + margin) for k in range(3)]


def _four_view_axes(fig, limits):
    """The plan, oblique (3D), side and front axes on a 2x2 grid in ``fig``.

    Row heights and column widths follow the data ranges, so the equal-aspect panels
    fill their cells: plan (Y by X) and front (X by Z) share X's extent."""
    extent = [hi_ - lo_ for lo_, hi_ in limits]
    grid = fig.add_gridspec(
        2,
        2,
        width_ratios=[extent[1], max(extent[0], 0.5 * extent[1])],
        height_ratios=[max(extent[0], 0.4 * extent[1]), max(extent[2], 0.4 * extent[1])],
    )
    ax_plan = fig.add_subplot(grid[0, 0])
    ax_3d = fig.add_subplot(grid[0, 1], projection="3d")
    ax_side = fig.add_subplot(grid[1, 0])
    ax_front = fig.add_subplot(grid[1, 1])
    return ax_plan, ax_3d, ax_side, ax_front


def _draw_projection(ax, view, series, colours, box, limits, unit, tick_every):
    """One equal-aspect 2D panel of `four_view`: ``view`` is ``(horizontal coordinate,
    vertical coordinate, reversed horizontal, reversed vertical)`` (0, 1, 2 for X, Y,
    Z); draws the box's outline and centre, each path with its landing point and time
    ticks, and the release point."""
    h, v, flip_h, flip_v = view
    if box is not None:
        (h0, h1), (v0, v1) = box[h], box[v]
        ax.plot([h0, h1, h1, h0, h0], [v0, v0, v1, v1, v0], color="0.45", lw=1.0)
        centre = [np.mean(b) for b in box]
        ax.plot(centre[h], centre[v], "*", color="0.45", ms=7)
    for label, s in series.items():
        p = s["path"]
        ax.plot(p[:, h], p[:, v], color=colours[label], lw=1.6)
        landing = s["landing"]
        if np.all(np.isfinite(landing)):
            ax.plot(landing[h], landing[v], "X", color=colours[label], ms=9, mec="k", mew=0.6)
        if tick_every:
            k = np.searchsorted(s["time"], np.arange(tick_every, s["end_time"], tick_every))
            k = k[k < len(s["time"])]
            ax.plot(p[k, h], p[k, v], ".", color=colours[label], ms=5)
    ax.plot(0.0, 0.0, "o", color="k", ms=6, zorder=5)
    ax.set_xlim(*(limits[h][::-1] if flip_h else limits[h]))
    ax.set_ylim(*(limits[v][::-1] if flip_v else limits[v]))
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"{_AXIS_NAMES[h]} ({unit})")
    ax.set_ylabel(f"{_AXIS_NAMES[v]} ({unit})")
    ax.grid(alpha=0.25)
    ax.tick_params(labelsize=8)
    ax.ticklabel_format(useOffset=False, style="plain")


def _draw_circle(ax_plan, ax_3d, circle, limits, length_unit):
    """``circle`` ``(centre_xy, radius)`` (m) on the ground, dashed, in the plan and
    oblique views, where it falls inside the horizontal ``limits``."""
    centre, radius = circle
    angle = np.linspace(0.0, 2.0 * np.pi, 721)
    ring = np.stack(
        [
            (centre[0] + radius * np.cos(angle)) / length_unit,
            (centre[1] + radius * np.sin(angle)) / length_unit,
            np.zeros_like(angle),
        ],
        axis=1,
    )
    ring = _inside(ring, limits[:2])
    ax_plan.plot(ring[:, 1], ring[:, 0], color="k", ls="--", lw=1.0)
    ax_3d.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="k", ls="--", lw=1.0)


def _draw_wind(ax_plan, ax_front, ax_3d, wind, limits, si: bool = False):
    """The horizontal ``wind`` ``(vx, vy)`` (m/s) as an arrow labelled with its speed
    (mph, or m/s with ``si``) in the plan and front views (skipped where it points along
    the line of sight), and as an arrow near a corner of the oblique view."""
    speed = float(np.hypot(*wind))
    direction = np.asarray(wind, dtype=float) / speed
    text = f"wind {speed:.3g} m/s" if si else f"wind {speed / MPH:.3g} mph"
    # Screen directions: plan (right = +Y, up = -X), front (right = -X).
    for ax, screen, anchor in (
        (ax_plan, (direction[1], -direction[0]), (0.13, 0.82)),
        (ax_front, (-direction[0], 0.0), (0.82, 0.8)),
    ):
        if np.hypot(*screen) < 1e-6:
            continue
        screen = np.asarray(screen) / np.hypot(*screen)
        tail = np.asarray(anchor) - 0.06 * screen
        head = np.asarray(anchor) + 0.06 * screen
        ax.annotate(
            "",
            xy=head,
            xytext=tail,
            xycoords="axes fraction",
            arrowprops=dict(arrowstyle="-|>", color="tab:cyan", lw=2.0),
        )
        ax.text(
            anchor[0],
            anchor[1] + 0.09,
            text,
            transform=ax.transAxes,
            fontsize=8,
            color="tab:cyan",
            ha="center",
            va="center",
        )
    span = 0.15 * max(limits[0][1] - limits[0][0], limits[1][1] - limits[1][0])
    start = np.array([limits[0][0] + 0.5 * span, limits[1][1] - 0.5 * span, 0.0])
    ax_3d.quiver(
        *start, *(span * np.array([direction[0], direction[1], 0.0])), color="tab:cyan", lw=2
    )
    ax_3d.text(
        *(start + 1.3 * span * np.array([direction[0], direction[1], 0.0])),
        "wind",
        color="tab:cyan",
        fontsize=8,
    )


def _draw_oblique(ax_3d, series, colours, box, limits, unit):
    """The oblique 3D panel of `four_view`: the box's edges, each path with its shadow
    on the ground and its landing point, the release point; equal aspect."""
    from matplotlib.ticker import MaxNLocator

    if box is not None:
        for edge in _box_edges(box):
            ax_3d.plot(edge[:, 0], edge[:, 1], edge[:, 2], color="0.6", lw=0.8)
    for label, s in series.items():
        p = s["path"]
        ax_3d.plot(p[:, 0], p[:, 1], p[:, 2], color=colours[label], lw=1.6)
        ax_3d.plot(p[:, 0], p[:, 1], 0.0 * p[:, 2], color=colours[label], lw=0.7, alpha=0.35)
        landing = s["landing"]
        if np.all(np.isfinite(landing)):
            ax_3d.plot(*landing, "X", color=colours[label], ms=8, mec="k", mew=0.6)
    ax_3d.plot(0.0, 0.0, 0.0, "o", color="k", ms=5)
    for k, axis in enumerate("xyz"):
        getattr(ax_3d, f"set_{axis}lim")(*limits[k])
        getattr(ax_3d, f"set_{axis}label")(f"{_AXIS_NAMES[k]} ({unit})", fontsize=8, labelpad=2)
    ax_3d.zaxis.set_rotate_label(False)
    ax_3d.zaxis.label.set_rotation(90)
    ax_3d.set_box_aspect([limits[k][1] - limits[k][0] for k in range(3)])
    ax_3d.view_init(elev=20, azim=-125)
    ax_3d.tick_params(labelsize=7, pad=0)
    for axis in (ax_3d.xaxis, ax_3d.yaxis, ax_3d.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax_3d.set_title("oblique view (shadow on the ground)", fontsize=10)


def _four_view_legend(fig, series, colours, tick_every, circle, box, length_unit, unit):
    """`four_view`'s legend below ``fig``: one line per flight, then the markers and,
    when drawn, the time ticks, the Eqn 63 circle (its radius in ``unit``) and the box."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colours[label], lw=1.6, label=label) for label in series]
    handles += [
        Line2D([], [], ls="", marker="o", color="k", label="release (origin)"),
        Line2D([], [], ls="", marker="X", color="0.5", mec="k", label="ground contact"),
    ]
    if tick_every:
        handles.append(
            Line2D([], [], ls="", marker=".", color="0.3", label=f"every {tick_every:g} s")
        )
    if circle is not None:
        handles.append(
            Line2D(
                [],
                [],
                color="k",
                ls="--",
                label=f"Eqn 63 circle, $R_p$ = {circle[1] / length_unit:.0f} {unit}",
            )
        )
    if box is not None:
        side = max(b[1] - b[0] for b in box)
        handles.append(
            Line2D([], [], color="0.45", marker="*", label=f"{side:g}-{unit} box and centre")
        )
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)


def four_view(
    fig,
    trajectories,
    box=None,
    circle=None,
    wind=None,
    length_unit: float = INCH,
    unit: str = "in",
    tick_every: float | None = 0.5,
    legend: bool = True,
):
    """Draw the paper's Fig. 42 four-view of one or more flights into ``fig``.

    ``fig`` is a matplotlib Figure or SubFigure; ``trajectories`` ``{label: Trajectory}``.
    Panels: plan view from above (Y to the right, -X up, as the paper: a wind along +X
    comes from the top), side view from +X (Y-Z), front view from +Y looking back at
    the thrower (-X to the right, Z), and an oblique 3D view; all equal-aspect, lengths
    in ``unit`` (``length_unit`` metres each). ``box``: ``((x0, x1), (y0, y1), (z0,
    z1))`` in ``unit``, drawn, and the axes hold at least it (the paths are never
    clipped); ``circle``: ``(centre_xy, radius)`` in metres (e.g. `flight_path_circle`),
    drawn on the ground where it falls inside the axes; ``wind``: the horizontal wind
    ``(vx, vy)`` in m/s, drawn as an arrow. Release (black circle), landing points
    (crosses) and dots every ``tick_every`` seconds of flight are marked. Returns the
    axes ``{"plan", "side", "front", "oblique"}``.
    """
    trajectories = _flight_dict(trajectories)
    series = {label: flight_series(tr, length_unit) for label, tr in trajectories.items()}
    colours = dict(zip(series, FLIGHT_COLOURS * 4, strict=False))
    limits = _view_limits(series, box)
    ax_plan, ax_3d, ax_side, ax_front = _four_view_axes(fig, limits)
    # (axes, (horizontal coordinate, vertical coordinate, reversed horizontal, reversed
    # vertical), title)
    for ax, view, title in (
        (ax_plan, (1, 0, False, True), "plan view, from above"),
        (ax_side, (1, 2, False, False), "side view, from +X"),
        (ax_front, (0, 2, True, False), "front view, from +Y (looking back at the thrower)"),
    ):
        _draw_projection(ax, view, series, colours, box, limits, unit, tick_every)
        ax.set_title(title, fontsize=10)
    if circle is not None:
        _draw_circle(ax_plan, ax_3d, circle, limits, length_unit)
    if wind is not None and np.hypot(*wind) > 0:
        _draw_wind(ax_plan, ax_front, ax_3d, wind, limits, si=unit == "m")
    _draw_oblique(ax_3d, series, colours, box, limits, unit)
    if legend:
        _four_view_legend(fig, series, colours, tick_every, circle, box, length_unit, unit)
    return {"plan": ax_plan, "side": ax_side, "front": ax_front, "oblique": ax_3d}


# Series that carry the twice-per-revolution wobble of a model that resolves the spin.
_WOBBLING = ("phi", "theta", "psi_rate", "alpha", "precession_rate")

#: Time-series panels: key of `flight_series` -> (y label, title).
TIME_SERIES_PANELS = {
    "phi": ("φ (deg, unwrapped)", "Euler φ: heading of the node"),
    "theta": ("θ (deg)", "Euler θ: inclination of the spin axis"),
    "psi_rate": ("dψ/dt (rad/s)", "Euler ψ rate (spin)"),
    "chi": ("χ = ωR/V", "tip-speed ratio χ"),
    "alpha": ("α (deg)", "angle of attack α (> 0: air on the lower side)"),
    "precession_rate": ("dφ/dt (rad/s)", "precession rate"),
    "speed": ("|v| (m/s)", "speed of the CG (ground frame)"),
    "height": ("height ({unit})", "height of the CG"),
    "distance": ("distance ({unit})", "horizontal distance from the thrower"),
}


def time_series(
    fig,
    trajectories,
    panels=tuple(TIME_SERIES_PANELS),
    ncols: int = 3,
    length_unit: float = INCH,
    unit: str = "in",
    smooth: bool = True,
):
    """Time series of one or more flights into ``fig`` (Figure or SubFigure).

    ``panels``: keys of `TIME_SERIES_PANELS`. For a time-accurate flight the attitude
    series (which carry the twice-per-revolution wobble) are drawn as their raw saved
    samples, thin, and, with ``smooth``, their one-revolution running mean, thick (the
    y range follows the mean where the samples swing far wider). Returns the axes."""
    trajectories = _flight_dict(trajectories)
    series = {label: flight_series(tr, length_unit) for label, tr in trajectories.items()}
    colours = dict(zip(series, FLIGHT_COLOURS * 4, strict=False))
    nrows = -(-len(panels) // ncols)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    any_smoothed = False
    for ax, key in zip(axes, panels, strict=False):
        ylabel, title = TIME_SERIES_PANELS[key]
        raw, thick = [], []
        for label, s in series.items():
            y = s[key]
            if smooth and key in _WOBBLING and s["model"].resolves_spin and len(y) > 2:
                any_smoothed = True
                mean = _revolution_mean(s["time"], y, s["psi"])
                ax.plot(s["time"], y, color=colours[label], lw=0.6, alpha=0.35)
                ax.plot(s["time"], mean, color=colours[label], lw=1.6, label=label)
                raw.append(y)
                thick.append(mean)
            else:
                t = s["time"]
                if key in s["end"]:
                    t, y = np.append(t, s["end_time"]), np.append(y, s["end"][key])
                ax.plot(t, y, color=colours[label], lw=1.6, label=label)
                thick.append(y)
        # Keep the thick lines readable when the raw samples swing far wider.
        if raw and np.any(np.isfinite(np.concatenate(thick))):
            t_lo, t_hi = np.nanmin(np.concatenate(thick)), np.nanmax(np.concatenate(thick))
            r_lo, r_hi = np.nanmin(np.concatenate(raw)), np.nanmax(np.concatenate(raw))
            span = max(t_hi - t_lo, 1e-9)
            if r_hi - r_lo > 3.0 * span:
                ax.set_ylim(t_lo - 0.6 * span, t_hi + 0.6 * span)
                ax.text(
                    0.99,
                    0.02,
                    f"samples span [{r_lo:.3g}, {r_hi:.3g}], clipped",
                    transform=ax.transAxes,
                    ha="right",
                    va="bottom",
                    fontsize=7,
                    color="0.4",
                )
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel.format(unit=unit), fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    for ax in axes[max(0, len(panels) - ncols) : len(panels)]:
        ax.set_xlabel("time (s)", fontsize=9)
        ax.tick_params(labelbottom=True)
    note = (
        " (time-accurate: thin = saved samples, thick = 1-revolution mean)" if any_smoothed else ""
    )
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=len(labels),
        fontsize=8,
        title=note.strip(" ()") or None,
        title_fontsize=8,
    )
    return list(axes[: len(panels)])


def plot_flight(trajectories, path, design=None, throw=None, box=None, title=None,
                si: bool = False) -> Path:  # fmt: skip
    """One figure of one or more flights: the four-view beside eight key time series.

    ``trajectories``: ``{label: Trajectory}`` (or one `Trajectory`, labelled by its
    model). With ``design`` and ``throw`` the Eqn 63 circle (`flight_path_circle`) is
    drawn; with ``throw`` its wind. Lengths in inches and the wind in mph, as the
    paper, or with ``si`` in metres and m/s (speeds are m/s either way). ``box`` as in
    `four_view`, in the same length unit. Returns the path written."""
    trajectories = _flight_dict(trajectories)
    circle = flight_path_circle(design, throw) if design is not None and throw is not None else None
    wind = None
    if throw is not None:
        release_height = float(throw.release_state().position[2])
        wind = np.asarray(throw.wind.at(release_height))[:2]
    fig = plt.figure(figsize=(19, 9.5), layout="constrained")
    left, right = fig.subfigures(1, 2, width_ratios=[1.15, 1.0])
    lengths = dict(length_unit=1.0, unit="m") if si else dict(length_unit=INCH, unit="in")
    four_view(left, trajectories, box=box, circle=circle, wind=wind, **lengths)
    time_series(
        right,
        trajectories,
        panels=("height", "distance", "speed", "theta", "alpha", "chi", "phi", "precession_rate"),
        ncols=2,
        **lengths,
    )
    if title is not None:
        fig.suptitle(title)
    return save_figure(fig, path)


def figure(*args, **kwargs):
    """``matplotlib.pyplot.figure`` (Agg backend, constrained layout by default), for
    figures filled by `four_view`, `time_series` or subfigures."""
    kwargs.setdefault("layout", "constrained")
    return plt.figure(*args, **kwargs)


def plot_fit(track, residuals_m, path, title: str = "", others=None,
             labels=("track", "fit")) -> Path:  # fmt: skip
    """The fit of a track: plan view (x, y) and side view (distance from the thrower,
    height) of the observed points and the fitted flight at their times, and the
    residuals (fitted minus observed, m) per coordinate against time. ``others``:
    more flights at the track's times to draw beside them (``{label: (n, 3) positions,
    m}``); ``labels``: the track's and the fit's."""
    observed = np.asarray(track.positions)
    fitted = observed + np.asarray(residuals_m)
    t = np.asarray(track.times)
    fig, axes = subplots(1, 3, figsize=(15, 4.6))
    plan, side, resid = axes
    plan.plot(observed[:, 0], observed[:, 1], ".", ms=3, color="0.5", label=labels[0])
    side.plot(np.hypot(observed[:, 0], observed[:, 1]), observed[:, 2], ".", ms=3, color="0.5")
    curves = {**(others or {}), labels[1]: fitted}
    for k, (label, p) in enumerate(curves.items()):
        color = "C3" if label == labels[1] else f"C{k}"
        p = np.asarray(p)
        plan.plot(p[:, 0], p[:, 1], "-", color=color, label=label)
        side.plot(np.hypot(p[:, 0], p[:, 1]), p[:, 2], "-", color=color)
    plan.plot([0.0], [0.0], "k^", label="thrower")
    plan.set_aspect("equal", adjustable="datalim")
    plan.legend(loc="best", fontsize=8)
    plan.set(xlabel="x (m)", ylabel="y (m)", title="plan view")
    ground = getattr(track, "ground", False)
    side.set(xlabel="horizontal distance from the thrower (m)", ylabel="height z (m)",
             title="side view" + (" (a ground track: no heights)" if ground else ""))  # fmt: skip
    for k, name in enumerate(getattr(track, "axes", "xyz")):
        resid.plot(t, residuals_m[:, k], ".", ms=2.5, label=f"{name}")
    resid.set(xlabel="time since release (s)", ylabel="fit minus track (m)", title="residuals")
    resid.legend(loc="best", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
