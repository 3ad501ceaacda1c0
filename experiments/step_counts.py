"""How many solver steps Monte-Carlo flights take: the evidence for each model's
first-pass step limit (`boomerang_jax.models.SolverDefaults.first_pass_steps`).

    python experiments/step_counts.py                       # both models, 5000 / 400 throws
    python experiments/step_counts.py --model averaged --n 2000

For each built-in design thrown by hand from chest height (`studies.hand_throw`), and
the sport boomerang's 73 deg throw, under the realistic scatter (`realistic_scatter`,
key 3): the largest, 99th-percentile and median step count of `montecarlo.run`'s
flights and their statuses, with the model's defaults (no inflow) and with Pitt-Peters
inflow and the section pitching moment, at the given fidelity presets. A throw that
reaches the first pass's limit is flown again at the full one, so the counts are the
full limit's. ``--one-pass`` flies each case again in one pass at the full limit and
counts the throws whose status or catch error (by more than 1 mm) differs: the two-pass
run's outcomes should be the full limit's.
"""

import argparse
import gc
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax import montecarlo as mc  # noqa: E402
from boomerang_jax import studies  # noqa: E402
from boomerang_jax.cpu_devices import use_cores  # noqa: E402
from boomerang_jax.options import SimulationOptions  # noqa: E402
from boomerang_jax.status import Status  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import benchmark  # noqa: E402


def cases():
    """(label, design, throw): each built-in design's hand throw, the sport 73 deg throw."""
    out = []
    for name in ("vassberg_v", "sport_twoarm", "tri_blade", "idealised_pair"):
        design = bj.load_design(name)
        out.append((f"{name}, hand throw", design, studies.hand_throw(design)))
    design, throw, _ = benchmark.sport_throw()
    out.append(("sport_twoarm, 73 deg throw", design, throw))
    return out


def differ_from_one_pass(result, design, throw, scatter, n, options) -> int:
    """Throws whose status or catch error (by more than 1 mm) differs in a one-pass run."""
    first_pass = mc.first_pass
    mc.first_pass = lambda options: options
    try:
        one = mc.run(design, throw, scatter, n, jax.random.key(3), options)
    finally:
        mc.first_pass = first_pass
    valid = result.valid
    status = result.outcomes["status"][valid] != one.outcomes["status"][valid]
    a, b = result.outcomes["catch_error"][valid], one.outcomes["catch_error"][valid]
    error = ~(np.abs(a - b) <= 1e-3) & ~(np.isnan(a) & np.isnan(b))
    return int(np.sum(status | error))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", choices=("averaged", "time-accurate"), nargs="*",
                        default=["averaged", "time-accurate"])  # fmt: skip
    parser.add_argument("--n", type=int, nargs=2, default=[5000, 400],
                        metavar=("AVERAGED", "TIME_ACCURATE"), help="throws per case")  # fmt: skip
    parser.add_argument("--fidelity", nargs="*", default=None,
                        help="presets (default: exact and fast for the averaged model, "
                             "exact for the time-accurate one)")  # fmt: skip
    parser.add_argument("--one-pass", action="store_true",
                        help="compare each case with a one-pass run at the full limit")  # fmt: skip
    args = parser.parse_args()
    use_cores()
    mc.OUTCOMES = mc.OUTCOMES + ("steps",)
    extra = " differ from one pass |" if args.one_pass else ""
    print("| model | physics | preset | throw | steps: max / p99 / median | statuses |" + extra)
    print("| --- | --- | --- | --- | --- | --- |" + (" --- |" if args.one_pass else ""))
    for name in args.model:
        kind = bj.SpinAveraged if name == "averaged" else bj.TimeAccurate
        n = args.n[0] if name == "averaged" else args.n[1]
        presets = args.fidelity or (["exact", "fast"] if name == "averaged" else ["exact"])
        for physics, model in (("none", kind()),
                               ("Pitt-Peters + C_m", kind(inflow="pitt-peters",
                                                          pitching_moment=True))):  # fmt: skip
            for preset in presets:
                options = mc.options_for(preset, SimulationOptions(model=model))
                for label, design, throw in cases():
                    scatter = mc.realistic_scatter(throw, design)
                    result = mc.run(design, throw, scatter, n, jax.random.key(3), options)
                    steps = result.outcomes["steps"][result.valid]
                    codes, counts = np.unique(result.outcomes["status"][result.valid],
                                              return_counts=True)  # fmt: skip
                    statuses = ", ".join(f"{Status(int(c)).label} {k}"
                                         for c, k in zip(codes, counts, strict=True))  # fmt: skip
                    row = (f"| {name} | {physics} | {preset} | {label} | {steps.max():.0f} / "
                           f"{np.percentile(steps, 99):.0f} / {np.median(steps):.0f} | "
                           f"{statuses} |")  # fmt: skip
                    if args.one_pass:
                        row += (
                            f" {differ_from_one_pass(result, design, throw, scatter, n, options)} |"
                        )
                    print(row, flush=True)
                    # Each compiled program holds memory mappings; a process that keeps
                    # them all passes Linux's default limit (tests/conftest.py).
                    jax.clear_caches()
                    gc.collect()


if __name__ == "__main__":
    main()
