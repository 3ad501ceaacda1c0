"""Calibration studies with `boomerang fit` (issue 15).

**A. Model form.** The time-accurate model (Pitt-Peters inflow and the section pitching
moment) flies the built-in ``sport_twoarm`` at 25 m/s, 10 Hz spin and 73 deg from 1.5 m;
its first ``TRACK_S`` seconds, seen as a 60 Hz tracker with 3 cm noise sees them, are
the "observed" track. The averaged model with the same physics and the same design and
throw misses it; fitting the averaged model's release numbers and section numbers
(``MODEL_FORM_FREE``) to the track shows how much of the two models' difference the
averaged model can absorb into effective numbers, and what it cannot. Reported: the RMS
position residual before and after (m), the share of the mean-square difference above
the noise that the fit absorbs, ``1 - (rms_after^2 - n^2) / (rms_before^2 - n^2)`` with
``n^2 = 3 (0.03 m)^2``, the fitted numbers against the true ones, and the residual that
is left.

**B. A wrong C_l0.** The design starts with C_l0 30% low (0.382 for 0.546). Three
synthetic flights of the true design (averaged model, Pitt-Peters + C_m; 24 m/s at 72
deg, 25 at 75, 26 at 73; 60 Hz, 3 cm noise, 4 s) are fitted jointly: C_l0 shared, the
speed and inclination per flight, all flights started at 25 m/s and 73 deg. Reported:
the recovered C_l0 with its standard error, and the catch error (m, distance from the
catch point at the closest approach of the return leg) and the closest approach (m) of
the nominal throw (25 m/s, 73 deg) with the true, the wrong and the fitted design.

Writes ``calibration.json`` and ``calibration.png`` (A: track and the averaged flight
before and after the fit, plan and side views, and the residual after the fit) and
prints the numbers (docs/calibration.md).

Run from the repository root (several minutes here)::

    python experiments/calibration.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.fit import FitProblem, fit  # noqa: E402
from boomerang_jax.plotting import experiment_output_dir, plot_fit, write_json  # noqa: E402
from boomerang_jax.track import track_from_arrays  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402

NOISE_M = 0.03
RATE_HZ = 60.0
TRACK_S = 4.0
TRUE_CL0 = 0.546  # sport_twoarm's airfoil.cl0
AVERAGED = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
TIME_ACCURATE = bj.TimeAccurate(inflow="pitt-peters", pitching_moment=True)
MODEL_FORM_FREE = (
    bj.Variable("speed", 18.0, 32.0, "m/s"),
    bj.Variable("spin", 40.0, 90.0),
    bj.Variable("inclination", 60.0, 86.0, "deg"),
    bj.Variable("elevation", -10.0, 10.0, "deg"),
    bj.Variable("angle_of_attack", -10.0, 10.0, "deg"),
    bj.Variable("cl0", 0.25, 0.9),
    bj.Variable("cd0", 0.002, 0.05),
)
THROWS_B = ((24.0, 72.0), (25.0, 75.0), (26.0, 73.0))  # speed m/s, inclination deg


def throw(speed, inclination_deg):
    return bj.Throw(speed=speed, spin=2 * np.pi * 10.0, inclination=inclination_deg * DEGREE,
                    release_height=1.5)  # fmt: skip


def observed_track(design, model, speed, inclination_deg, seed):
    flight = bj.simulate(design, throw(speed, inclination_deg), bj.SimulationOptions(model=model))
    track = bj.synthetic_track(flight, RATE_HZ, NOISE_M, seed=seed)
    keep = track.times < TRACK_S
    return track_from_arrays(track.times[keep], track.positions[keep], NOISE_M,
                             f"{model.name} {speed:g} m/s {inclination_deg:g} deg")  # fmt: skip


def rms(residuals):
    return float(np.sqrt(np.mean(np.sum(np.asarray(residuals) ** 2, axis=1))))


def model_form(sport):
    track = observed_track(sport, TIME_ACCURATE, 25.0, 73.0, seed=0)
    space = bj.DesignSpace(MODEL_FORM_FREE, sport, throw(25.0, 73.0))
    options = bj.SimulationOptions(model=AVERAGED)
    problem = FitProblem.of(space, track, options)
    before = np.asarray(problem.residuals(space.initial())).reshape(-1, 3) * NOISE_M
    begin = time.perf_counter()
    result = fit(space, track, options, progress=True)
    fit_s = time.perf_counter() - begin
    noise2 = 3 * NOISE_M**2
    rms_before, rms_after = rms(before), result.rms_residual_m
    absorbed = 1 - (rms_after**2 - noise2) / (rms_before**2 - noise2)
    truth = space.describe()
    left = result.residuals_m
    # What is left, split: the part that varies within a revolution (10 Hz: the
    # residual minus its 0.1 s running mean) and the slow part.
    window = int(round(RATE_HZ / 10.0))
    slow = np.stack([np.convolve(left[:, k], np.ones(window) / window, mode="same")
                     for k in range(3)], axis=1)  # fmt: skip
    record = {
        "track_points": track.n,
        "rms_before_m": rms_before,
        "rms_after_m": rms_after,
        "noise_rms_m": float(np.sqrt(noise2)),
        "absorbed_share": absorbed,
        "max_residual_before_m": float(np.max(np.linalg.norm(before, axis=1))),
        "max_residual_after_m": float(np.max(np.linalg.norm(left, axis=1))),
        "residual_after_slow_rms_m": rms(slow[window:-window]),
        "residual_after_fast_rms_m": rms((left - slow)[window:-window]),
        "true": truth,
        "fitted": dict(zip(result.names, result.values.tolist(), strict=True)),
        "std_errors": dict(zip(result.names, result.std_errors.tolist(), strict=True)),
        "converged": result.converged,
        "at_bounds": list(result.at_bounds),
        "fit_s": fit_s,
    }
    return record, track, before, result


def wrong_cl0(sport):
    tracks = [observed_track(sport, AVERAGED, s, i, seed=k) for k, (s, i) in enumerate(THROWS_B)]
    wrong = eqx.tree_at(lambda d: d.airfoil.cl0, sport, jnp.asarray(0.7 * TRUE_CL0))
    variables = (
        bj.Variable("cl0", 0.2, 0.9),
        bj.Variable("speed", 18.0, 32.0, "m/s"),
        bj.Variable("inclination", 60.0, 86.0, "deg"),
    )
    space = bj.DesignSpace(variables, wrong, throw(25.0, 73.0))
    begin = time.perf_counter()
    result = fit(space, tracks, bj.SimulationOptions(model=AVERAGED), progress=True)
    fit_s = time.perf_counter() - begin
    nominal = throw(25.0, 73.0)
    outcomes = {}
    for name, design in (("true", sport), ("wrong", wrong), ("fitted", result.design)):
        flight = bj.simulate(design, nominal, bj.SimulationOptions(model=AVERAGED))
        outcomes[name] = {
            "cl0": float(design.airfoil.cl0),
            "catch_error_m": float(bj.objectives.catch_error(flight)),
            "closest_approach_m": float(flight.closest_approach),
            "flight_time_s": float(flight.flight_time),
        }
    k = result.names.index("cl0")
    truth = [TRUE_CL0] + [x for s, i in THROWS_B for x in (s, i)]
    record = {
        "cl0_start": 0.7 * TRUE_CL0,
        "cl0_fitted": float(result.values[k]),
        "cl0_std_error": float(result.std_errors[k]),
        "errors_over_se": dict(
            zip(result.names, ((result.values - truth) / result.std_errors).tolist(), strict=True)
        ),  # fmt: skip
        "rms_residual_m": result.rms_residual_m,
        "converged": result.converged,
        "iterations": result.iterations,
        "nominal_throw": outcomes,
        "fit_s": fit_s,
    }
    return record


def plot(track, before, result, path):
    return plot_fit(
        track, result.residuals_m, path,
        title="sport_twoarm, 25 m/s, 10 Hz, 73 deg: the averaged model fitted to the "
        "time-accurate model's flight (experiments/calibration.py)",
        others={"averaged, same numbers": track.positions + before},
        labels=("time-accurate track (3 cm noise)", "averaged, fitted"),
    )  # fmt: skip


def main():
    out = experiment_output_dir("calibration", __doc__.splitlines()[0])
    start = time.perf_counter()
    sport = bj.load_design("sport_twoarm")
    a, track, before, result = model_form(sport)
    plot(track, before, result, out / "calibration.png")
    b = wrong_cl0(sport)
    summary = {"model_form": a, "wrong_cl0": b, "run_s": time.perf_counter() - start}
    write_json(summary, out / "calibration.json")
    print("A. averaged model fitted to the time-accurate flight:")
    print(f"  rms residual {a['rms_before_m']:.3f} m before, {a['rms_after_m']:.3f} m after "
          f"(noise {a['noise_rms_m']:.3f} m); absorbed {a['absorbed_share']:.1%} of the "
          f"mean-square difference; left: {a['residual_after_slow_rms_m']:.3f} m slow, "
          f"{a['residual_after_fast_rms_m']:.3f} m within a revolution")  # fmt: skip
    for name, value in a["fitted"].items():
        bound = " (at its bound)" if name in a["at_bounds"] else ""
        print(f"  {name}: {a['true'][name]:.5g} -> {value:.5g} +- {a['std_errors'][name]:.2g}"
              f"{bound}")  # fmt: skip
    print(f"  converged: {a['converged']}")
    print("B. C_l0 30% low, three flights fitted jointly:")
    print(f"  C_l0 {b['cl0_start']:.4f} -> {b['cl0_fitted']:.5f} +- {b['cl0_std_error']:.2g} "
          f"(true {TRUE_CL0}); errors / SE {b['errors_over_se']}")  # fmt: skip
    for name, o in b["nominal_throw"].items():
        print(f"  {name} design (C_l0 {o['cl0']:.4f}): catch error {o['catch_error_m']:.3f} m, "
              f"closest approach {o['closest_approach_m']:.3f} m, "
              f"flight {o['flight_time_s']:.2f} s")  # fmt: skip
    print(f"{summary['run_s']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
