"""Monte-Carlo throughput against the number of JAX CPU devices, and what 10^7 throws
would cost on the sharded path.

For each device count (``BOOMERANG_JAX_CPU_DEVICES``, `boomerang_jax.cpu_devices`) this
runs ``boomerang montecarlo`` as a user would, each run a fresh process with the cache
on in a folder of its own: one run to fill the cache, then ``--repeats`` timed runs, of
which the median throws per second (flown throws over the run's flight time, the
summary's ``throws_per_second``) and wall time are kept. The extrapolation to 10^7
throws is ``1e7 / throughput``: the chunks are independent and the same size, so the
flight time grows linearly with the throws (memory stays that of one chunk).

Run from the repository root::

    python experiments/scale_out.py [--devices 1 2 4] [--n 10000] [--out DIR]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from boomerang_jax.jsonio import write_json


def run(devices: int, n: int, fidelity: str, model: str, cache: Path) -> dict:
    """One ``boomerang montecarlo`` process: its summary's throughput and the wall time."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    env.update(BOOMERANG_JAX_CPU_DEVICES=str(devices), BOOMERANG_JAX_CACHE=str(cache))
    with tempfile.TemporaryDirectory() as out:
        command = [
            sys.executable, "-m", "boomerang_jax.cli", "montecarlo", "--n", str(n),
            "--model", model, "--fidelity", fidelity, "--sensitivity-samples", "0",
            "--quiet", "--json", "--out", out,
        ]  # fmt: skip
        start = time.perf_counter()
        done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - start
    summary = json.loads(done.stdout)
    assert summary["devices"] == devices, summary["devices"]
    return {"throws_per_second": summary["throws_per_second"], "wall_s": wall,
            "catch_probability": summary["catch_probability"]}  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--n", type=int, default=10_000, help="throws per run")
    parser.add_argument("--fidelity", default="fast", help="the Monte-Carlo preset")
    parser.add_argument("--model", default="averaged")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per count")
    default = Path("experiments") / "out" / "scale_out"
    parser.add_argument("--out", type=Path, default=default, help=f"default: {default}")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rows = {}
    with tempfile.TemporaryDirectory() as caches:
        for devices in args.devices:
            cache = Path(caches) / f"devices-{devices}"
            run(devices, args.n, args.fidelity, args.model, cache)  # fills the cache
            runs = [run(devices, args.n, args.fidelity, args.model, cache)
                    for _ in range(args.repeats)]  # fmt: skip
            rate = statistics.median(r["throws_per_second"] for r in runs)
            rows[devices] = {
                "throws_per_second": rate,
                "wall_s": statistics.median(r["wall_s"] for r in runs),
                "catch_probability": runs[0]["catch_probability"],
                "hours_for_1e7_throws": 1e7 / rate / 3600,
            }
            print(f"{devices} device(s): {rate:.0f} throws/s", file=sys.stderr)
    one = rows[args.devices[0]]["throws_per_second"]
    summary = {
        "command": f"boomerang montecarlo --n {args.n} --model {args.model} "
        f"--fidelity {args.fidelity} --sensitivity-samples 0",
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "repeats": args.repeats,
        "rows": {str(d): {**r, "speedup": r["throws_per_second"] / one} for d, r in rows.items()},
    }
    write_json(summary, args.out / "scale_out.json")
    print(f"| CPU devices | throws/s | speed-up | wall (s), {args.n} throws | 10^7 throws (h) |")
    print("| --- | --- | --- | --- | --- |")
    for d, r in summary["rows"].items():
        print(f"| {d} | {r['throws_per_second']:.0f} | {r['speedup']:.2f}x | {r['wall_s']:.1f} | "
              f"{r['hours_for_1e7_throws']:.2f} |")  # fmt: skip
    print(f"written: {args.out / 'scale_out.json'}")


if __name__ == "__main__":
    main()
