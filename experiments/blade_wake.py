"""Blade-wake interference: what the discrete wake changes against Pitt-Peters inflow.

The flight models take the induced flow from quasi-steady Pitt-Peters inflow
(`boomerang_jax.inflow`): linear over the disk, ``v(x, y) = v0 + vc x + vs y`` (m/s,
down), the mean wake and its gradients. The rear blade flies through the front blade's
wake: tip and root vortices, shed vorticity, blade-vortex passages, which no linear
inflow holds. This script measures what that discrete wake changes in the
revolution-mean loads, with an independent prescribed-wake vortex lattice.

Flight states, "frozen" as in ``returns.py``: the built-in ``sport_twoarm`` at 25 m/s,
10 Hz spin, disk incidence 0, 3 and 6 deg, and a slow state near the end of a flight,
12 m/s, 8 Hz, 10 deg (a hovering descent, the wake less swept away). Disk frame: x along
the in-plane part of the CG's velocity relative to the air ``V_d = U (cos a, 0,
-sin a)``, z the spin axis; body azimuth ``psi = omega t``, body-to-disk ``R_z(psi)``.

The vortex model is the library's prescribed-wake lattice, `boomerang_jax.vortex_wake`
(its docstring: Kutta-Joukowski circulation smoothed by `GAMMA_EPS`, a vortex ring shed
by every element every step, the wake convected with the air, Vatistas cores of
`CORE_CHORDS` mean chords, the direct solve of the circulation), run here at finer
settings than in flight (`N_AZIMUTH`, `WAKE_REVOLUTIONS`) and on frozen states without
precession. Here the wake drifts with the Pitt-Peters revolution-mean ``v0``; its
induced velocity is split four ways (`PARTS`): each blade's own trailed and shed wake,
the other blade's bound line and the other blade's wake (the rear blade in the front
blade's wake). As a check on the direct solve, the fixed-point iteration relaxed by
``1 / (1 + radius)`` (its map's spectral radius, by power iteration) and started from
the Pitt-Peters ``Gamma`` runs until the revolution-mean loads change by under
`TOLERANCE` per step; its iterations and its distance from the direct solve are
reported.

Reported per state: the disk-frame revolution-mean lift ``F_z`` (N), rolling moment
``M_x`` and lay-over moment ``M_y`` (N m) with (a) no inflow, (b) Pitt-Peters and (c)
the vortex wake, (c) - (b) absolute and relative, and against (b) - (a), the inflow's
own effect, and the four wake parts' shares of (c) - (a) (the loads are linear in
``w`` for the linear section, to its ``k V_z^2`` drag term); the least-squares
first-harmonic fit ``v0 + vc x + vs y`` of the vortex ``w`` over all element samples
against Pitt-Peters', and the RMS of what a linear inflow cannot hold. Validation: one
segment against the closed form; a straight wing's elliptic loading (uniform downwash,
lifting-line theory); Glauert's edgewise limit (the vortex wake's disk-mean ``w``,
area-weighted, against momentum theory ``T / (2 rho A V)``) at 25 m/s, and at 20 and 40
Hz spin, with a fixed-wing estimate ``(2 R / b)^2`` beside it (``b`` the lattice's mean
width across the flow: at these advance ratios the blades at any instant span less
than ``2 R`` across the flow). Convergence: time steps per revolution, wake
revolutions, core radius, elements per blade, ``eps``. Writes ``blade_wake.json`` and
``blade_wake.png`` (``w`` over the disk, both models, and ``w`` at two elements against
azimuth) and prints the tables as Markdown.

Run from the repository root (about 2.5 min on two cores)::

    python experiments/blade_wake.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.aero import assemble, onset  # noqa: E402
from boomerang_jax.plotting import (  # noqa: E402
    experiment_output_dir,
    save_figure,
    subplots,
    write_json,
)
from boomerang_jax.units import DEGREE  # noqa: E402
from boomerang_jax.vortex_wake import (  # noqa: E402
    PARTS,
    Lattice,
    lattice,
    ring_parts,
    rot_z,
    segment_velocity,
)

vw = bj.vortex_wake
influence_jit = jax.jit(vw.influence, static_argnums=(1, 2))

DESIGN = "sport_twoarm"
# (label, air speed m/s, spin rad/s, disk incidence deg): module docstring
STATES = (
    ("25 m/s, 10 Hz, 0 deg", 25.0, 2 * np.pi * 10.0, 0.0),
    ("25 m/s, 10 Hz, 3 deg", 25.0, 2 * np.pi * 10.0, 3.0),
    ("25 m/s, 10 Hz, 6 deg", 25.0, 2 * np.pi * 10.0, 6.0),
    ("12 m/s, 8 Hz, 10 deg", 12.0, 2 * np.pi * 8.0, 10.0),
)
CHECKED = (1, 3)  # the states whose convergence is checked (indices into STATES)
N_AZIMUTH = 96  # time steps per revolution (checked: 72, 144)
WAKE_REVOLUTIONS = 4  # revolutions of wake kept (checked: 2, 6)
CORE_CHORDS = 0.1  # vortex core radius over the mean chord (Leishman ch. 10; 0.05, 0.25)
N_PER_BLADE = 6  # the library's default (checked: 12)
GAMMA_EPS = 0.5  # m/s, smoothing of 1 / V_n in Kutta-Joukowski (module docstring, 1)
TOLERANCE = 1e-3  # relative change of the revolution-mean loads that ends the iteration
MAX_ITERATIONS = 2000  # of the relaxed fixed-point iteration (module docstring, 5)
GLAUERT_SPIN_FACTORS = (2.0, 4.0)  # the 3 deg state spun 2 and 4 times faster (Glauert check)
VERDICT_SHARE = 0.10  # "matters": (c) - (b) over 10% of (b) - (a) (the bar)
MODEL = bj.TimeAccurate(inflow="pitt-peters", pitching_moment=True)


def validate_biot_savart() -> dict:
    """`segment_velocity` against closed forms: the finite segment in Katz and Plotkin's
    angle form, ``Gamma / (4 pi h) (cos theta_1 - cos theta_2)`` (with and without the
    core factor), at scattered points; and a long segment against the
    infinite line ``Gamma / (2 pi d)`` (relative difference ``(d / L)^2 / 2``, ``L``
    the half length)."""
    rng = np.random.default_rng(0)
    start, end = np.array([-0.3, 0.1, 0.0]), np.array([0.4, -0.2, 0.05])
    points = rng.uniform(-0.5, 0.5, (200, 3))
    r0 = end - start
    errors = {}
    for core in (0.0, 0.01):
        u = np.asarray(segment_velocity(jnp.asarray(points), start, end, core))
        r1, r2 = points - start, points - end
        cross = np.cross(r0, r1)
        h = np.linalg.norm(cross, axis=-1) / np.linalg.norm(r0)
        cos1 = r1 @ r0 / (np.linalg.norm(r1, axis=-1) * np.linalg.norm(r0))
        cos2 = r2 @ r0 / (np.linalg.norm(r2, axis=-1) * np.linalg.norm(r0))
        factor = h**2 / np.sqrt(core**4 + h**4)
        speed = (cos1 - cos2) / (4 * np.pi * h) * factor
        exact = speed[:, None] * cross / np.linalg.norm(cross, axis=-1, keepdims=True)
        errors[f"core_{core:g}_m"] = float(
            np.max(np.abs(u - exact) / np.abs(exact).max(-1)[:, None])
        )
    d, half = 0.01, 100.0
    u = segment_velocity(jnp.array([0.0, d, 0.0]), jnp.array([-half, 0, 0.0]),
                         jnp.array([half, 0, 0.0]), 0.0)  # fmt: skip
    infinite = 1.0 / (2 * np.pi * d)
    return {
        "finite_segment_max_relative_error": errors,
        "long_segment_over_infinite_line": float(u[2]) / infinite,
        "long_segment_expected": 1.0 - 0.5 * (d / half) ** 2,
        "d_m": d,
        "half_length_m": half,
    }


# -- the library's loads -----------------------------------------------------------------------
def disk_velocity(speed, incidence):
    """``V_d = U (cos a, 0, -sin a)`` (m/s): the CG relative to the air, disk frame."""
    return speed * jnp.array([jnp.cos(incidence), 0.0, -jnp.sin(incidence)])


@eqx.filter_jit
def library_samples(params, speed, spin, incidence, psi):
    """At body azimuths ``psi`` (rad): every element's onset ``V_n`` and upflow ``V_z``
    (m/s), the Pitt-Peters induced velocity (m/s, down), and the library's own
    `TimeAccurate.body_loads` in the disk frame (N, N m)."""
    v_disk, omega = disk_velocity(speed, incidence), jnp.array([0.0, 0.0, spin])

    def at(p):
        rot = rot_z(p)
        vel_b = rot.T @ v_disk
        v_n, v_z = onset(params.loads.matrices, vel_b, omega)
        induced = MODEL.induced_velocity(params, vel_b, v_n, v_z)
        (force, moment), _ = MODEL.body_loads(params, vel_b, omega)
        return v_n, v_z, induced, rot @ force, rot @ moment

    return jax.vmap(at)(psi)


@eqx.filter_jit
def loads_with(params, psi, v_n, v_z, induced):
    """The library's section (`TimeAccurate.section`, linear + C_m) with an arbitrary
    induced velocity ``induced`` ``(N, n)`` (m/s, down along each normal): disk-frame
    force and moment about the CG ``(N, 3)`` (N, N m; `boomerang_jax.aero.assemble` plus
    the pitching moment as `TimeAccurate.body_loads` adds it) and the normal load over
    ``rho c / 2`` ``(N, n)`` (m^2/s^2)."""
    data, rho = params.loads, params.air_density

    def at(p, vn, vz, w):
        normal, inplane, pitching = MODEL.section(params, vn, vz - w)
        force, moment = assemble(data.matrices, normal, inplane, rho)
        moment = moment + (rho * data.pitch_scale * pitching) @ data.span_dir
        rot = rot_z(p)
        return rot @ force, rot @ moment, normal

    return jax.vmap(at)(psi, v_n, v_z, induced)


def circulation(chord, v_n, normal, eps=GAMMA_EPS):
    """`boomerang_jax.vortex_wake.circulation` with this script's ``eps``."""
    return vw.circulation(chord, v_n, normal, eps)


def mean_loads(force, moment) -> np.ndarray:
    """Revolution means ``[F_z, M_x, M_y]`` (N, N m, N m) from disk-frame samples."""
    return np.array([np.mean(force[:, 2]), np.mean(moment[:, 0]), np.mean(moment[:, 1])])


def wake_coordinates(lat: Lattice, psi, radius):
    """Every element's wake coordinates ``(x, y)`` ``(N, n)`` at azimuths ``psi``
    (`boomerang_jax.inflow`: ``x = -X / R`` toward downstream, ``y = Y / R``), and its
    disk-frame position ``(X, Y)`` (m)."""
    pos = np.einsum("kab,eb->kea", np.asarray(rot_z(jnp.asarray(psi))), np.asarray(lat.nodes))
    return -pos[..., 0] / radius, pos[..., 1] / radius, pos[..., 0], pos[..., 1]


def first_harmonic(w, x, y):
    """Least-squares ``[v0, vc, vs]`` (m/s) of ``w = v0 + vc x + vs y`` over all samples,
    and the RMS of the remainder (m/s)."""
    basis = np.stack([np.ones(w.size), x.ravel(), y.ravel()], axis=1)
    coef, *_ = np.linalg.lstsq(basis, w.ravel(), rcond=None)
    return coef, float(np.sqrt(np.mean((w.ravel() - basis @ coef) ** 2)))


def validate_elliptic_wing(n_per_wing: int = 6) -> dict:
    """`ring_parts` on a straight wing of span ``b`` = 1 m in steady translation at 10 m/s
    (no rotation), elliptic circulation ``Gamma0 sqrt(1 - (2 y / b)^2)`` on
    ``n_per_wing`` Gauss-Legendre elements laid out as the blades are (`lattice`), no
    core: lifting-line theory's downwash is uniform, ``Gamma0 / (2 b)`` (m/s), along
    ``+n`` for lift along ``+n`` (this checks the signs). Returns the element ratios to
    it (the discrete lattice is short of it at the tip elements)."""
    span, speed, steps, dt = 1.0, 10.0, 400, 0.002
    nodes, weights = np.polynomial.legendre.leggauss(n_per_wing)
    # moving along +x (t = x), n = z: span_dir t x n = -y, so root at +b/2, tip at -b/2
    cuts = 0.5 * span - 0.5 * span * np.concatenate([[0.0], np.cumsum(weights)])
    y = -0.5 * span * nodes
    ages = np.arange(steps + 1) * dt
    wake = np.zeros((steps + 1, 1, n_per_wing + 1, 3))
    wake[..., 0] = -speed * ages[:, None, None]
    wake[..., 1] = cuts
    target = np.stack([0 * y, y, 0 * y], axis=-1)
    normal = np.broadcast_to([0.0, 0.0, 1.0], target.shape)
    parts = ring_parts(jnp.asarray(target), jnp.asarray(normal), jnp.asarray(wake),
                       jnp.ones((n_per_wing, n_per_wing)), 0.0)  # fmt: skip
    gamma = np.sqrt(1.0 - (2.0 * y / span) ** 2)
    w = np.einsum("pejf,f->e", np.asarray(parts), gamma)  # steady: every ring its Gamma
    return {"n_elements": n_per_wing, "y_m": y.tolist(),
            "w_over_gamma0_over_2b": (w / (1.0 / (2.0 * span))).tolist()}  # fmt: skip


# -- one state -------------------------------------------------------------------------------
def relative_change(new, old) -> float:
    """``max(|dF_z| / |F_z|, |d(M_x, M_y)| / |(M_x, M_y)|)`` of two `mean_loads`."""
    return float(max(abs(new[0] - old[0]) / abs(new[0]),
                     np.linalg.norm(new[1:] - old[1:]) / np.linalg.norm(new[1:])))  # fmt: skip


def spectral_radius(matrix, steps: int = 100) -> float:
    """The largest ``|lambda|`` of ``matrix`` by power iteration (a random start)."""
    v = np.random.default_rng(1).standard_normal(matrix.shape[0])
    radius = 0.0
    for _ in range(steps):
        u = matrix @ v
        radius = float(np.linalg.norm(u) / np.linalg.norm(v))
        v = u / np.linalg.norm(u)
    return radius


def solve_state(design, state, n_azimuth=N_AZIMUTH, revolutions=WAKE_REVOLUTIONS,
                core_chords=CORE_CHORDS, n_per_blade=N_PER_BLADE,
                gamma_eps=GAMMA_EPS) -> dict:  # fmt: skip
    """The loads of one state, (a) no inflow, (b) Pitt-Peters, (c) the vortex wake, the
    wake's induced velocity and the checks (module docstring). ``state`` one of
    `STATES`; the rest the lattice's settings."""
    start = time.perf_counter()
    label, speed, spin, incidence_deg = state
    incidence = incidence_deg * DEGREE
    options = bj.SimulationOptions(model=MODEL, n_per_blade=n_per_blade)
    throw = bj.Throw(speed=speed, spin=spin, release_height=1.5)
    params = bj.integrate.flight_parameters(design, throw, options)
    lat = lattice(design, n_per_blade)
    psi = jnp.arange(n_azimuth) * 2 * jnp.pi / n_azimuth
    v_n, v_z, w_pp, force_lib, moment_lib = library_samples(params, speed, spin, incidence, psi)
    zero = jnp.zeros_like(w_pp)
    force_pp, moment_pp, normal_pp = loads_with(params, psi, v_n, v_z, w_pp)
    check = float(jnp.max(jnp.abs(jnp.concatenate([force_pp - force_lib,
                                                   moment_pp - moment_lib]))))  # fmt: skip
    force_0, moment_0, normal_0 = loads_with(params, psi, v_n, v_z, zero)
    radius = float(params.loads.disk.radius)
    x, y, big_x, big_y = wake_coordinates(lat, np.asarray(psi), radius)
    # Pitt-Peters' own [v0, vc, vs] at each azimuth (exact: three modes on n elements)
    w_pp = np.asarray(w_pp)
    per_sample = np.array([np.linalg.lstsq(np.stack([np.ones_like(x[k]), x[k], y[k]], 1),
                                           w_pp[k], rcond=None)[0]
                           for k in range(n_azimuth)])  # fmt: skip
    v0_pp = float(np.mean(per_sample[:, 0]))
    recession = -(disk_velocity(speed, incidence) + jnp.array([0.0, 0.0, v0_pp]))
    core = core_chords * float(lat.mean_chord)
    parts = np.asarray(influence_jit(lat, n_azimuth, revolutions, spin, recession, core))
    n_el = w_pp.shape[1]
    size = n_azimuth * n_el
    parts = parts.reshape(len(PARTS), size, size)
    kernel = parts.sum(axis=0)
    # Gamma(w) = g0 + slope w exactly (the linear section), w = K Gamma: solved directly
    chord = np.asarray(lat.chord)[None]
    _, _, normal_1 = loads_with(params, psi, v_n, v_z, jnp.ones_like(zero))
    g0 = np.asarray(circulation(chord, v_n, normal_0, gamma_eps)).ravel()
    slope = np.asarray(circulation(chord, v_n, normal_1 - normal_0, gamma_eps)).ravel()
    fixed_point = slope[:, None] * kernel  # the map Gamma -> g0 + slope K Gamma, linear part
    gamma = np.linalg.solve(np.eye(size) - fixed_point, g0)
    w = (kernel @ gamma).reshape(n_azimuth, n_el)
    force, moment, _ = loads_with(params, psi, v_n, v_z, jnp.asarray(w))
    loads = {
        "none": mean_loads(np.asarray(force_0), np.asarray(moment_0)),
        "pitt-peters": mean_loads(np.asarray(force_pp), np.asarray(moment_pp)),
        "vortex": mean_loads(np.asarray(force), np.asarray(moment)),
    }
    # each part's share of (c) - (a) at the converged Gamma (loads linear in w, to the
    # section's k V_z^2 term)
    w_parts = (parts @ gamma).reshape(len(PARTS), n_azimuth, n_el)
    shares = {}
    for name, wp in zip(PARTS, w_parts, strict=True):
        f, m, _ = loads_with(params, psi, v_n, v_z, jnp.asarray(wp))
        shares[name] = (mean_loads(np.asarray(f), np.asarray(m)) - loads["none"]).tolist()
    # the fixed-point iteration from the Pitt-Peters Gamma, relaxed (module docstring, 5)
    radius_map = spectral_radius(fixed_point)
    relax = 1.0 / (1.0 + radius_map)
    iterate = np.asarray(circulation(chord, v_n, normal_pp, gamma_eps)).ravel()
    previous, history = loads["pitt-peters"], []
    for _ in range(MAX_ITERATIONS):
        w_it = (kernel @ iterate).reshape(n_azimuth, n_el)
        f, m, normal = loads_with(params, psi, v_n, v_z, jnp.asarray(w_it))
        current = mean_loads(np.asarray(f), np.asarray(m))
        history.append(relative_change(current, previous))
        previous = current
        if history[-1] < TOLERANCE:
            break
        update = np.asarray(circulation(chord, v_n, normal, gamma_eps)).ravel()
        iterate = iterate + relax * (update - iterate)
    fit_vortex, rms_vortex = first_harmonic(w, x, y)
    fit_pp, rms_pp = first_harmonic(w_pp, x, y)
    weight = np.broadcast_to(np.asarray(lat.area_weight), w.shape)
    v_par, v_up = speed * np.cos(incidence), speed * np.sin(incidence)
    v_total = np.sqrt(v_par**2 + (v0_pp - v_up) ** 2)
    rho_a = float(params.air_density) * float(params.loads.disk.area)
    across = np.einsum("kab,lib->klia", np.asarray(rot_z(psi)), np.asarray(lat.bounds))[..., 1]
    width = across.reshape(n_azimuth, -1).max(axis=1) - across.reshape(n_azimuth, -1).min(axis=1)
    return {
        "label": label,
        "speed_m_s": speed,
        "spin_rad_s": spin,
        "advance_ratio": speed / (spin * radius),
        "disk_radius_m": radius,
        "incidence_deg": incidence_deg,
        "n_azimuth": n_azimuth,
        "wake_revolutions": revolutions,
        "core_chords": core_chords,
        "core_m": core,
        "n_per_blade": n_per_blade,
        "gamma_eps_m_s": gamma_eps,
        "loads": {k: v.tolist() for k, v in loads.items()},
        "shares_of_vortex_minus_none": shares,
        "assembly_vs_body_loads_max_abs": check,
        "fixed_point_spectral_radius": radius_map,
        "relaxation": relax,
        "iterations": len(history),
        "iteration_change": history,
        "iterated_vs_direct": relative_change(previous, loads["vortex"]),
        "pitt_peters_v0_vc_vs_revolution_mean": per_sample.mean(axis=0).tolist(),
        "pitt_peters_fit_v0_vc_vs": fit_pp.tolist(),
        "pitt_peters_fit_remainder_rms_m_s": rms_pp,
        "vortex_fit_v0_vc_vs": fit_vortex.tolist(),
        "vortex_fit_remainder_rms_m_s": rms_vortex,
        "vortex_parts_fit_v0_vc_vs": {
            name: first_harmonic(wp, x, y)[0].tolist()
            for name, wp in zip(PARTS, w_parts, strict=True)
        },
        "vortex_w_rms_m_s": float(np.sqrt(np.mean(w**2))),
        "vortex_disk_mean_w_m_s": float(np.sum(weight * w) / np.sum(weight)),
        "momentum_v0_m_s": float(loads["pitt-peters"][0] / (2 * rho_a * v_total)),
        "width_across_flow_mean_m": float(np.mean(width)),
        "fixed_wing_estimate": float((2 * radius / np.mean(width)) ** 2),
        "wall_s": time.perf_counter() - start,
        "_samples": {
            "psi": np.asarray(psi),
            "X": big_x,
            "Y": big_y,
            "w_pp": w_pp,
            "w_vortex": w,
        },  # fmt: skip
    }


def differences(res) -> dict:
    """(c) - (b) absolute, over |(b)|, and over (b) - (a), for F_z, M_x, M_y."""
    a, b, c = (np.array(res["loads"][k]) for k in ("none", "pitt-peters", "vortex"))
    return {
        "vortex_minus_pp": (c - b).tolist(),
        "over_pp": ((c - b) / np.abs(b)).tolist(),
        "over_inflow_effect": ((c - b) / (b - a)).tolist(),
        "inflow_effect": (b - a).tolist(),
    }


def trimmed(res) -> dict:
    """``res`` without its samples (for the JSON)."""
    return {k: v for k, v in res.items() if not k.startswith("_")}


# -- report ----------------------------------------------------------------------------------
LOADS = ("F_z (N)", "M_x (N m)", "M_y (N m)")


def load_table(results) -> list[str]:
    lines = [
        "| state | load | (a) none | (b) Pitt-Peters | (c) vortex | (c)-(b) | (c)-(b) / |(b)| "
        "| (c)-(b) / ((b)-(a)) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        d = differences(res)
        for i, name in enumerate(LOADS):
            a, b, c = (res["loads"][k][i] for k in ("none", "pitt-peters", "vortex"))
            lines.append(
                f"| {res['label']} | {name} | {a:.4f} | {b:.4f} | {c:.4f} | "
                f"{d['vortex_minus_pp'][i]:+.4f} | {100 * d['over_pp'][i]:+.1f}% | "
                f"{100 * d['over_inflow_effect'][i]:+.1f}% |"
            )
    return lines


def share_table(results) -> list[str]:
    lines = [
        "| state | load | (b)-(a) Pitt-Peters | (c)-(a) vortex | "
        + " | ".join(PARTS) + " |",
        "|---|---|---|---|" + "---|" * len(PARTS),
    ]  # fmt: skip
    for res in results:
        for i, name in enumerate(LOADS):
            a, b, c = (res["loads"][k][i] for k in ("none", "pitt-peters", "vortex"))
            cells = " | ".join(f"{res['shares_of_vortex_minus_none'][p][i]:+.4f}" for p in PARTS)
            lines.append(f"| {res['label']} | {name} | {b - a:+.4f} | {c - a:+.4f} | {cells} |")
    return lines


def inflow_table(results) -> list[str]:
    lines = [
        "| state | mu | PP v0, vc, vs (m/s) | vortex fit v0, vc, vs (m/s) | vortex remainder "
        "RMS (m/s) | vortex w RMS (m/s) | fixed-point radius | iterations (relaxed) "
        "| iterated vs direct |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        pp, vx = r["pitt_peters_v0_vc_vs_revolution_mean"], r["vortex_fit_v0_vc_vs"]
        lines.append(
            f"| {r['label']} | {r['advance_ratio']:.2f} | {pp[0]:.3f}, {pp[1]:.3f}, "
            f"{pp[2]:.3f} | {vx[0]:.3f}, {vx[1]:.3f}, {vx[2]:.3f} | "
            f"{r['vortex_fit_remainder_rms_m_s']:.3f} | {r['vortex_w_rms_m_s']:.3f} | "
            f"{r['fixed_point_spectral_radius']:.2f} | {r['iterations']} | "
            f"{r['iterated_vs_direct']:.1e} |"
        )
    return lines


def convergence_table(rows) -> list[str]:
    lines = [
        "| state | variant | vortex F_z (N) | vortex M_x (N m) | vortex M_y (N m) "
        "| (c)-(b) F_z / ((b)-(a)) | (c)-(b) M_y / ((b)-(a)) | s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c, d = r["loads"]["vortex"], differences(r)["over_inflow_effect"]
        lines.append(
            f"| {r['label']} | {r['variant']} | {c[0]:.4f} | {c[1]:.4f} | {c[2]:.4f} | "
            f"{100 * d[0]:+.1f}% | {100 * d[2]:+.1f}% | {r['wall_s']:.1f} |"
        )
    return lines


def figure(results, path):
    """``w`` over the disk (Pitt-Peters, vortex, one colour scale) and at two elements of
    blade 1 against azimuth, for the `CHECKED` states."""
    shown = [results[i] for i in CHECKED]
    fig, axes = subplots(len(shown), 3, figsize=(16, 4.8 * len(shown)))
    for row, res in zip(axes, shown, strict=True):
        s = res["_samples"]
        limit = float(np.percentile(np.abs(s["w_vortex"]), 98))
        for ax, key, name in zip(row[:2], ("w_pp", "w_vortex"), ("Pitt-Peters", "vortex wake"),
                                 strict=False):  # fmt: skip
            sc = ax.scatter(s["X"].ravel(), s["Y"].ravel(), c=s[key].ravel(), s=10,
                            cmap="RdBu_r", vmin=-limit, vmax=limit)  # fmt: skip
            ax.set_aspect("equal")
            ax.set(xlabel="x, disk frame, along the flight (m)", ylabel="y, disk frame (m)",
                   title=f"{res['label']}: w, {name}")  # fmt: skip
            fig.colorbar(sc, ax=ax, label="w at the element (m/s, down)")
        ax = row[2]
        deg = np.degrees(s["psi"])
        n = s["w_pp"].shape[1] // 2
        for e, colour, where in ((n - 1, "C0", "tip"), (n // 2, "C3", "mid-span")):
            name = f"element {e + 1} ({where})"
            ax.plot(deg, s["w_pp"][:, e], color=colour, linestyle="--",
                    label=f"Pitt-Peters, {name}")  # fmt: skip
            ax.plot(deg, s["w_vortex"][:, e], color=colour, label=f"vortex, {name}")
        ax.set(xlabel="body azimuth psi (deg)", ylabel="w at the element (m/s, down)",
               title=f"{res['label']}: blade 1 against azimuth", xlim=(0, 360))  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{DESIGN}: induced velocity at the elements over a revolution, Pitt-Peters vs "
                 f"prescribed-wake vortex lattice (core {CORE_CHORDS:g} c, {N_AZIMUTH} "
                 "steps/rev; colour clipped at the vortex w's 98th percentile)")  # fmt: skip
    save_figure(fig, path)


def verdict(results, sensitivity) -> str:
    """The answer to the issue from the numbers (module docstring): ranges over the states
    of (c) - (b) over (b) - (a), and of the wake parts' shares of (c) - (a) over it."""

    def span(values):
        return f"{100 * min(values):+.0f}% to {100 * max(values):+.0f}%"

    change = {i: [differences(r)["over_inflow_effect"][i] for r in results] for i in (0, 2)}
    share = {}
    for group, names in (("other", PARTS[2:]), ("own", PARTS[:2])):
        for i in (0, 2):
            share[group, i] = [
                sum(r["shares_of_vortex_minus_none"][p][i] for p in names)
                / differences(r)["inflow_effect"][i]
                for r in results
            ]
    smallest = min(max(abs(a), abs(b)) for a, b in zip(change[0], change[2], strict=True))
    matters = smallest > VERDICT_SHARE
    cores = "; ".join(
        f"{r['label']}, core {r['core_chords']:g} c: F_z "
        f"{100 * differences(r)['over_inflow_effect'][0]:+.0f}%, M_y "
        f"{100 * differences(r)['over_inflow_effect'][2]:+.0f}%"
        for r in sensitivity
    )
    ratio = [r["vortex_disk_mean_w_m_s"] / r["momentum_v0_m_s"] for r in results]
    return (
        f"Against the inflow's own effect (b) - (a), the discrete wake changes the "
        f"revolution-mean lift F_z by {span(change[0])} and the lay-over moment M_y by "
        f"{span(change[2])} ((c) - (b), core {CORE_CHORDS:g} c, the {len(results)} states; "
        f"(c) - (a) is {1 + min(change[0]):.2f} to {1 + max(change[0]):.2f} times (b) - (a) "
        f"on F_z and {1 + min(change[2]):+.2f} to {1 + max(change[2]):+.2f} times on M_y): "
        f"{'over' if matters else 'not over'} the {100 * VERDICT_SHARE:.0f}% bar in every "
        f"state, so the discrete wake {'DOES' if matters else 'does NOT'} matter for the "
        f"loads that fly the boomerang, in this model. Split at the converged circulation "
        f"(shares of (c) - (a), over (b) - (a)): the other blade's bound line and wake, the "
        f"rear blade in the front blade's wake, give {span(share['other', 0])} on F_z and "
        f"{span(share['other', 2])} on M_y (Pitt-Peters' whole effect is +100%); each "
        f"blade's own trailed and shed wake gives {span(share['own', 0])} on F_z and "
        f"{span(share['own', 2])} on M_y, which an actuator disk has no counterpart for "
        f"(the vortex wake's disk-mean w is {min(ratio):.1f} to {max(ratio):.1f} times "
        f"momentum theory's). Core radius: {cores}."
    )


def main():
    out = experiment_output_dir("blade_wake", __doc__.splitlines()[0])
    wall = time.perf_counter()
    design = bj.load_design(DESIGN)
    checks = {"biot_savart": validate_biot_savart(), "elliptic_wing": validate_elliptic_wing()}
    print(f"validation: {checks}", flush=True)
    results = []
    for state in STATES:
        res = solve_state(design, state)
        results.append(res)
        print(f"{res['label']}: loads {res['loads']}, fixed-point radius "
              f"{res['fixed_point_spectral_radius']:.2f}, relaxed iterations "
              f"{res['iterations']} (iterated vs direct {res['iterated_vs_direct']:.1e}), "
              f"assembly vs body_loads {res['assembly_vs_body_loads_max_abs']:.1e}, "
              f"{res['wall_s']:.1f} s", flush=True)  # fmt: skip
    variants = (
        ("N = 72", dict(n_azimuth=72)),
        ("N = 144", dict(n_azimuth=144)),
        ("wake 2 rev", dict(revolutions=2)),
        ("wake 6 rev", dict(revolutions=6)),
        ("core 0.05 c", dict(core_chords=0.05)),
        ("core 0.25 c", dict(core_chords=0.25)),
        ("12 elements/blade", dict(n_per_blade=12)),
        ("eps 0.25 m/s", dict(gamma_eps=0.25)),
        ("eps 1 m/s", dict(gamma_eps=1.0)),
    )
    baseline = (f"baseline: N = {N_AZIMUTH}, {WAKE_REVOLUTIONS} rev, core {CORE_CHORDS:g} c, "
                f"{N_PER_BLADE}/blade, eps {GAMMA_EPS:g} m/s")  # fmt: skip
    convergence = []
    for i in CHECKED:
        convergence.append(dict(trimmed(results[i]), variant=baseline))
        for name, kwargs in variants:
            res = dict(trimmed(solve_state(design, STATES[i], **kwargs)), variant=name)
            convergence.append(res)
            print(f"  {res['label']}, {name}: vortex {res['loads']['vortex']} "
                  f"({res['wall_s']:.1f} s)", flush=True)  # fmt: skip
    # Glauert's limit against the advance ratio: the 3 deg state spun faster
    label, speed, spin, incidence = STATES[1]
    sweep = [results[1]] + [
        solve_state(
            design, (f"25 m/s, {f * spin / (2 * np.pi):.0f} Hz, 3 deg", speed, f * spin, incidence)
        )  # fmt: skip
        for f in GLAUERT_SPIN_FACTORS
    ]
    glauert = [
        {
            "label": r["label"],
            "advance_ratio": r["advance_ratio"],
            "vortex_disk_mean_w_m_s": r["vortex_disk_mean_w_m_s"],
            "vortex_fit_v0_m_s": r["vortex_fit_v0_vc_vs"][0],
            "pitt_peters_v0_m_s": r["pitt_peters_v0_vc_vs_revolution_mean"][0],
            "momentum_v0_m_s": r["momentum_v0_m_s"],
            "disk_mean_over_momentum": r["vortex_disk_mean_w_m_s"] / r["momentum_v0_m_s"],
            "fit_v0_over_pitt_peters_v0": r["vortex_fit_v0_vc_vs"][0]
            / r["pitt_peters_v0_vc_vs_revolution_mean"][0],
            "width_across_flow_mean_m": r["width_across_flow_mean_m"],
            "fixed_wing_estimate": r["fixed_wing_estimate"],
        }
        for r in [results[0], results[2]] + sweep
    ]
    figure(results, out / "blade_wake.png")
    sensitivity = [r for r in convergence if r["variant"].startswith("core")]
    text = verdict(results, sensitivity)
    run_s = time.perf_counter() - wall
    write_json({
        "design": DESIGN,
        "settings": {"n_azimuth": N_AZIMUTH, "wake_revolutions": WAKE_REVOLUTIONS,
                     "core_chords": CORE_CHORDS, "n_per_blade": N_PER_BLADE,
                     "gamma_eps_m_s": GAMMA_EPS, "tolerance": TOLERANCE},
        "validation": dict(checks, glauert_edgewise=glauert),
        "states": [dict(trimmed(r), differences=differences(r)) for r in results],
        "convergence": convergence,
        "verdict": text,
        "run_s": run_s,
    }, out / "blade_wake.json")  # fmt: skip
    for table in (load_table(results), share_table(results), inflow_table(results),
                  convergence_table(convergence)):  # fmt: skip
        print("\n" + "\n".join(table))
    print()
    for g in glauert:
        print(f"Glauert, {g['label']} (mu {g['advance_ratio']:.2f}): vortex disk-mean w "
              f"{g['vortex_disk_mean_w_m_s']:.3f} m/s, momentum T / (2 rho A V) "
              f"{g['momentum_v0_m_s']:.3f} m/s: ratio {g['disk_mean_over_momentum']:.2f}; "
              f"fit v0 / Pitt-Peters v0 {g['fit_v0_over_pitt_peters_v0']:.2f}; fixed-wing "
              f"estimate (2 R / b)^2 {g['fixed_wing_estimate']:.2f}, b = "
              f"{g['width_across_flow_mean_m']:.3f} m the lattice's mean width across the "
              "flow")  # fmt: skip
    print("\n" + text)
    print(f"run time {run_s:.0f} s; written: {out / 'blade_wake.png'}, {out / 'blade_wake.json'}")


if __name__ == "__main__":
    main()
