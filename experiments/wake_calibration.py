"""The actuator disk calibrated to the blades' own wake: which inflow gain makes the
cheap Pitt-Peters model fly the vortex-wake flight?

The prescribed vortex wake (`boomerang_jax.vortex_wake`, ``inflow="vortex-wake"``)
costs about a minute a flight here; the quasi-steady Pitt-Peters inflow costs
milliseconds. `experiments/blade_wake.py` measured the wake's mean induced velocity at
2.2-2.7 times momentum theory's at frozen states. This script asks the same of whole
flights, with `boomerang fit`'s machinery: the built-in ``sport_twoarm`` thrown at
25 m/s, 10 Hz, inclination 73 deg, from 1.5 m, is flown in the spin-averaged model with
the vortex wake and the section pitching moment; its first `TRACK_S` seconds, sampled
as a 60 Hz tracker with 3 cm noise would (seed 0), are the track. The spin-averaged
model with Pitt-Peters inflow and the pitching moment is fitted to it:

- A. the inflow gain ``kappa`` (`boomerang_jax.Airfoil.inflow_gain`) alone;
- B. ``kappa`` and the section's ``C_m0`` (the other number the lay-over rests on).

Reported: the fitted numbers with their standard errors, the RMS miss before (kappa =
1) and after, and the share of the mean-square miss the fit absorbs; and the RMS miss
along ``kappa`` over `PROFILE` (C_m0 the design's), to show whether the fit's minimum
is the only one. Writes
``wake_calibration.json`` and ``wake_calibration.png`` (the track and both fits) and
prints the table as Markdown (docs/induced-flow.md).

Run from the repository root (about 3 minutes here)::

    python experiments/wake_calibration.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.fit import fit, model_positions  # noqa: E402
from boomerang_jax.plotting import experiment_output_dir, plot_fit, write_json  # noqa: E402
from boomerang_jax.track import track_from_arrays  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402

TRACK_S = 4.0  # s of track (the vortex-wake flight lands after about 3.3 s)
NOISE_M = 0.03
THROW = dict(speed=25.0, spin=2 * np.pi * 10.0, inclination=73 * DEGREE, release_height=1.5)
WAKE = bj.SpinAveraged(inflow="vortex-wake", pitching_moment=True)
DISK = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
PROFILE = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0)  # kappa values
CASES = {
    "A: kappa": (bj.Variable("inflow_gain", 0.2, 5.0),),
    "B: kappa, C_m0": (bj.Variable("inflow_gain", 0.2, 5.0), bj.Variable("cm0", -0.3, 0.2)),
}


def miss(design, throw, track) -> float:
    """RMS distance (m) of the Pitt-Peters flight from the track's points."""
    options = bj.SimulationOptions(model=DISK)
    p, _ = model_positions(design, throw, options, np.asarray(track.times))
    return float(np.sqrt(np.mean(np.sum((np.asarray(p) - track.positions) ** 2, axis=1))))


def main():
    out = experiment_output_dir("wake_calibration", __doc__.splitlines()[0])
    design = bj.load_design("sport_twoarm")
    throw = bj.Throw(**THROW)
    start = time.perf_counter()
    flight = bj.simulate(design, throw, bj.SimulationOptions(model=WAKE))
    wall_wake = time.perf_counter() - start
    track = bj.synthetic_track(flight, 60.0, NOISE_M, seed=0)
    keep = track.times < TRACK_S
    track = track_from_arrays(track.times[keep], track.positions[keep], NOISE_M,
                              "vortex-wake flight (synthetic)")  # fmt: skip
    before = miss(design, throw, track)
    print(f"vortex-wake flight: {float(flight.flight_time):.2f} s, lands "
          f"{np.linalg.norm(np.asarray(flight.landing_point)[:2]):.1f} m from the thrower "
          f"({wall_wake:.0f} s); Pitt-Peters at kappa = 1 misses it by {before:.3f} m RMS",
          flush=True)  # fmt: skip
    profile = {}
    for kappa in PROFILE:
        gained = eqx.tree_at(lambda d: d.airfoil.inflow_gain, design, jnp.asarray(kappa))
        profile[f"{kappa:g}"] = miss(gained, throw, track)
    print("RMS miss along kappa:", {k: round(v, 3) for k, v in profile.items()}, flush=True)
    results, others = {}, {}
    for label, variables in CASES.items():
        space = bj.DesignSpace(variables, design, throw)
        start = time.perf_counter()
        result = fit(space, track, bj.SimulationOptions(model=DISK))
        after = result.rms_residual_m
        results[label] = {
            "parameters": dict(zip(result.names, map(float, result.values), strict=True)),
            "std_errors": dict(zip(result.names, map(float, result.std_errors), strict=True)),
            "correlation": np.asarray(result.correlation).tolist(),
            "converged": bool(result.converged),
            "at_bounds": list(result.at_bounds),
            "rms_before_m": before,
            "rms_after_m": after,
            "absorbed_share": 1.0 - (after**2) / (before**2),
            "wall_s": time.perf_counter() - start,
        }
        others[f"Pitt-Peters fit {label}"] = track.positions + result.track_residuals(0)
        print(f"{label}: {results[label]}", flush=True)
    lines = [
        "| fit | numbers (+- 1 SE) | RMS miss before / after (m) | absorbed | converged |",
        "|---|---|---|---|---|",
    ]
    for label, r in results.items():
        numbers = ", ".join(
            f"{k} {v:.4g} +- {r['std_errors'][k]:.2g}" for k, v in r["parameters"].items()
        )
        lines.append(
            f"| {label} | {numbers} | {r['rms_before_m']:.3f} / {r['rms_after_m']:.3f} | "
            f"{100 * r['absorbed_share']:.1f}% | {'yes' if r['converged'] else 'no'} |"
        )
    fitted_b = others.pop(f"Pitt-Peters fit {list(CASES)[-1]}")
    plot_fit(track, fitted_b - track.positions, out / "wake_calibration.png",
             title="sport_twoarm, 73 deg: Pitt-Peters + C_m fitted to the vortex-wake flight "
             f"(kappa and C_m0, and kappa alone; kappa = 1 misses by {before:.2f} m RMS)",
             others=others, labels=("vortex-wake flight (track)", "Pitt-Peters fit B"))  # fmt: skip
    write_json({"track_points": track.n, "noise_m": NOISE_M, "wake_flight_wall_s": wall_wake,
                "fits": results, "rms_miss_along_kappa_m": profile},
               out / "wake_calibration.json")  # fmt: skip
    print("\n".join(lines))
    print("\n| kappa | " + " | ".join(profile) + " |")
    print("|---|" + "---|" * len(profile))
    print("| RMS miss (m) | " + " | ".join(f"{v:.2f}" for v in profile.values()) + " |")
    print(f"written: {out / 'wake_calibration.png'}, {out / 'wake_calibration.json'}")


if __name__ == "__main__":
    main()
