"""What the spin-averaged flight costs, and how close it stays, at coarser settings.

The averaged model's default (12 blade elements, rtol 1e-6) is far more resolved than
its difference from the time-accurate model (metres on the paper's throw): this study
prices the two knobs that would make it cheaper, blade elements per blade and the
solver tolerance, against the time-accurate batch timed in the same run (the
time-accurate / averaged target is 20x: docs/speed.md). For each setting: steps, the
batched and single-flight cost, and the landing point's distance from the averaged
model's own converged flight (6 elements a blade, rtol 1e-11), beside the
time-accurate default's distance from its own converged flight.

Run from the repository root::

    python experiments/averaged_cost.py [--out DIR] [--batch 256]
"""

import argparse
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.options import SimulationOptions  # noqa: E402
from boomerang_jax.plotting import write_json  # noqa: E402
from boomerang_jax.throw import paper_throw  # noqa: E402
from boomerang_jax.trajectory import simulate  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import benchmark  # noqa: E402

SETTINGS = [(6, 1e-6), (4, 1e-6), (3, 1e-6), (6, 1e-5), (4, 1e-5), (3, 1e-5)]


def landing_error(design, throw, options, reference):
    """Distance (m) of the landing point from ``reference``'s."""
    flight = simulate(design, throw, options)
    return float(jnp.linalg.norm(flight.landing_point - reference.landing_point)), flight


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path("experiments/out/averaged_cost"), help="output folder"
    )
    parser.add_argument("--batch", type=int, default=256, help="throws per batch")
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (median)")
    args = parser.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    design = bj.load_design("vassberg_v")
    throw = paper_throw(design)
    throws = benchmark.scattered_throws(throw, args.batch)
    converged = {
        model: simulate(
            design,
            throw,
            SimulationOptions(model=model, rtol=1e-11, atol=1e-11, max_steps=200_000),
        )
        for model in ("time-accurate", "averaged")
    }
    time_accurate = SimulationOptions()
    ta_error, _ = landing_error(design, throw, time_accurate, converged["time-accurate"])

    calls, rows = {}, []
    run = benchmark.batched(time_accurate, throw)
    jax.block_until_ready(run(design, throws))
    calls["time-accurate batch"] = lambda: run(design, throws)
    for n_per_blade, rtol in SETTINGS:
        options = SimulationOptions(model="averaged", n_per_blade=n_per_blade, rtol=rtol, atol=rtol)
        error, flight = landing_error(design, throw, options, converged["averaged"])
        label = f"{n_per_blade} per blade, rtol {rtol:g}"
        batch = benchmark.batched(options, throw)
        jax.block_until_ready(batch(design, throws))
        single = eqx.filter_jit(lambda d, t, o=options: simulate(d, t, o))
        jax.block_until_ready(single(design, throw))
        calls[f"{label} batch"] = lambda b=batch: b(design, throws)
        calls[f"{label} single"] = lambda s=single: s(design, throw)
        rows.append(
            dict(
                n_per_blade=n_per_blade,
                rtol=rtol,
                steps=int(flight.steps),
                landing_error_m=error,
                label=label,
            )
        )
    times = benchmark.interleaved_medians(calls, args.rounds, block=1)
    ta_batched = times["time-accurate batch"] / args.batch
    for row in rows:
        label = row.pop("label")
        row["batched_s_per_flight"] = times[f"{label} batch"] / args.batch
        row["single_s_per_flight"] = times[f"{label} single"]
        row["time_accurate_over_averaged_batched"] = ta_batched / row["batched_s_per_flight"]

    print(f"time-accurate default: batched {ta_batched * 1e3:.2f} ms per flight, landing")
    print(f"  {ta_error * 1e3:.2f} mm from its rtol 1e-11 flight")
    print("averaged: elements/blade  rtol   steps  batched ms  single ms  TA/AV batched  landing")
    print("          (error from 6/blade at rtol 1e-11)")
    for r in rows:
        print(
            f"          {r['n_per_blade']:>14}  {r['rtol']:5.0e}  {r['steps']:5d}"
            f"  {r['batched_s_per_flight'] * 1e3:10.3f}  {r['single_s_per_flight'] * 1e3:9.3f}"
            f"  {r['time_accurate_over_averaged_batched']:12.1f}x"
            f"  {r['landing_error_m'] * 1e3:7.2f} mm"
        )
    summary = dict(
        time_accurate_batched_s_per_flight=ta_batched,
        time_accurate_landing_error_m=ta_error,
        averaged=rows,
        batch=args.batch,
    )
    write_json(summary, out / "averaged_cost.json")
    print(f"wrote {out / 'averaged_cost.json'}")


if __name__ == "__main__":
    main()
