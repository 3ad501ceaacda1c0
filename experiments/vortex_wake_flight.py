"""The blades' own wake in flight: convergence and cost of ``inflow="vortex-wake"``.

The spin-averaged model with the prescribed vortex wake (`boomerang_jax.vortex_wake`,
`boomerang_jax.models.spin_averaged.vortex_wake_loads`) takes its settings from
`boomerang_jax.vortex_wake.VortexWake`: time steps (azimuth samples) per revolution,
revolutions of wake, the core and ``1 / V_n``'s smoothing. This script measures what
the first two cost and change, on the built-in ``sport_twoarm`` with the section
pitching moment:

1. Frozen states (25 m/s, 10 Hz, disk incidence 0, 3 and 6 deg; no precession): the
   revolution-mean lift ``F_z`` (N) and lay-over moment ``M_y`` (N m, disk frame) for
   48-128 samples per revolution and 1-4 revolutions of wake, and the time per call.
   At 96 samples and 4 revolutions these are `experiments/blade_wake.py`'s settings
   (that script's wake drifts with the Pitt-Peters ``v0``, this one's with momentum
   theory's).
2. The sport boomerang's 73 deg throw (25 m/s, 10 Hz, from 1.5 m) flown at the default
   settings, at 128 samples, with 2 revolutions of wake, and with 8 elements per blade:
   out distance, apex, flight time, landing distance, final inclination, steps and
   the wall time (with the compile); and the same throw with Pitt-Peters inflow (its
   cost beside).

Writes ``vortex_wake_flight.json`` and prints the tables as Markdown (docs/induced-flow.md,
The blades' own wake in flight).

Run from the repository root (about 9 minutes here)::

    python experiments/vortex_wake_flight.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.models.spin_averaged import vortex_wake_loads  # noqa: E402
from boomerang_jax.plotting import experiment_output_dir, write_json  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402
from boomerang_jax.vortex_wake import VortexWake  # noqa: E402

SPEED, SPIN = 25.0, 2 * np.pi * 10.0
INCIDENCE_DEG = (0.0, 3.0, 6.0)
FROZEN = ((48, 1), (64, 1), (72, 1), (96, 1), (96, 4), (128, 1))  # (samples, revolutions)
FLIGHTS = {  # label -> (settings, elements per blade)
    "default (96 samples, 1 revolution, 6 elements)": (VortexWake(), 6),
    "128 samples": (VortexWake(n_azimuth=128), 6),
    "2 revolutions": (VortexWake(revolutions=2), 6),
    "8 elements per blade": (VortexWake(), 8),
}
THROW = dict(speed=SPEED, spin=SPIN, inclination=73 * DEGREE, release_height=1.5)


def frozen_loads(design, settings) -> dict:
    model = bj.SpinAveraged(inflow="vortex-wake", pitching_moment=True, vortex_wake=settings)
    params = bj.integrate.flight_parameters(design, bj.Throw(**THROW),
                                            bj.SimulationOptions(model=model))  # fmt: skip
    loads = jax.jit(
        lambda speed, upflow: vortex_wake_loads(
            params.loads,
            settings,
            speed,
            upflow,
            SPIN,
            1e12,
            params.air_density,
            params.abs_eps,
            True,
        )  # fmt: skip
    )  # spin momentum 1e12: no precession
    out, times = {}, []
    for deg in INCIDENCE_DEG:
        a = deg * DEGREE
        args = (SPEED * np.cos(a), SPEED * np.sin(a))
        jax.block_until_ready(loads(*args))
        start = time.perf_counter()
        result = jax.block_until_ready(loads(*args))
        times.append(time.perf_counter() - start)
        out[f"{deg:g}"] = {"F_z_N": float(result.force[2]), "M_y_N_m": float(result.moment[1])}
    return {"loads": out, "s_per_call": float(np.median(times))}


def fly(design, model, n_per_blade) -> dict:
    options = bj.SimulationOptions(model=model, n_per_blade=n_per_blade)
    start = time.perf_counter()
    flight = bj.simulate(design, bj.Throw(**THROW), options)
    jax.block_until_ready(flight.position)
    valid = np.asarray(flight.valid)
    return {
        "out_m": float(flight.max_distance),
        "apex_m": float(flight.max_height),
        "flight_time_s": float(flight.flight_time),
        "landing_distance_m": float(np.linalg.norm(np.asarray(flight.landing_point)[:2])),
        "final_inclination_deg": float(np.asarray(flight.euler)[valid, 1][-1] / DEGREE),
        "steps": int(flight.steps),
        "status": flight.status_name(),
        "wall_s_with_compile": time.perf_counter() - start,
    }


def main():
    out = experiment_output_dir("vortex_wake_flight", __doc__.splitlines()[0])
    design = bj.load_design("sport_twoarm")
    frozen = {}
    for n_azimuth, revolutions in FROZEN:
        key = f"{n_azimuth} samples, {revolutions} revolution{'s' * (revolutions > 1)}"
        frozen[key] = frozen_loads(design, VortexWake(n_azimuth, revolutions))
        print(key, frozen[key], flush=True)
    flights = {}
    for label, (settings, n) in FLIGHTS.items():
        model = bj.SpinAveraged(inflow="vortex-wake", pitching_moment=True, vortex_wake=settings)
        flights[label] = fly(design, model, n)
        print(label, flights[label], flush=True)
    pitt_peters = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
    flights["Pitt-Peters (for the cost)"] = fly(design, pitt_peters, 6)
    write_json({"frozen_states": frozen, "flights": flights}, out / "vortex_wake_flight.json")
    cells = " | ".join(f"{d:g} deg F_z / M_y" for d in INCIDENCE_DEG)
    print(f"| settings | {cells} | s per call |")
    print("|---|" + "---|" * len(INCIDENCE_DEG) + "---|")
    for key, r in frozen.items():
        values = " | ".join(f"{v['F_z_N']:.4f} / {v['M_y_N_m']:.4f}" for v in r["loads"].values())
        print(f"| {key} | {values} | {r['s_per_call']:.3f} |")
    print("\n| flight | out (m) | apex (m) | time (s) | lands from thrower (m) | final "
          "inclination (deg) | steps | wall with compile (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for label, r in flights.items():
        print(f"| {label} | {r['out_m']:.1f} | {r['apex_m']:.1f} | {r['flight_time_s']:.2f} | "
              f"{r['landing_distance_m']:.1f} | {r['final_inclination_deg']:.1f} | "
              f"{r['steps']} | {r['wall_s_with_compile']:.1f} |")  # fmt: skip
    print(f"written: {out / 'vortex_wake_flight.json'}")


if __name__ == "__main__":
    main()
