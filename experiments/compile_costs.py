"""Cold compile of each entry point, split into tracing, lowering and XLA's compile.

    python experiments/compile_costs.py            # table, every entry point
    python experiments/compile_costs.py --json     # one JSON object
    python experiments/compile_costs.py --one averaged simulate \
        --xla-option xla_backend_optimization_level=0   # one entry, an XLA option

Each entry point is compiled in a fresh Python process (a cold start, as a user's first
command sees it; no compilation cache, no stored programs), on the paper's Fig. 42 throw
of the built-in V with the default options, for both models:

- ``simulate``: one flight (`boomerang_jax.trajectory.simulate`'s jitted program);
- ``gradient``: the gradient of the landing distance from the thrower w.r.t. every
  number of the design (reverse mode, the model's default adjoint);
- ``montecarlo_chunk``: one Monte-Carlo chunk of ``--chunk`` throws of the realistic
  scatter (`boomerang_jax.montecarlo`'s vmapped program, first-pass step limit);
- ``outcome_gradient`` (with ``--one`` only; not in the table): the gradient of the sum
  of four outcomes measured on the solver's nodes (max distance, max height, closest
  approach, catch error), the kind of program the optimiser and the gradient tests
  compile.

Per entry point: ``trace_s`` (Python tracing to a jaxpr), ``lower_s`` (to StableHLO),
``xla_s`` (XLA's compile) and their sum ``total_s``, then the compiled program's run
time; ``compile_s_max`` is the largest total. One CPU device (the chunk unsharded).
"""

import argparse
import json
import subprocess
import sys
import time

ENTRIES = ("simulate", "gradient", "montecarlo_chunk")
MODELS = ("time-accurate", "averaged")


def measure(model: str, entry: str, chunk: int, xla_options: dict | None = None) -> dict:
    """Trace, lower and compile one entry point in this process (cold if nothing was
    compiled before), with XLA ``compiler_options`` if given; then the compiled
    program's run time (``run_ms``, median of 10 calls) and, for ``simulate``, the
    landing point (m)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np

    import boomerang_jax as bj
    from boomerang_jax import montecarlo as mc
    from boomerang_jax import studies, trajectory
    from boomerang_jax.options import SimulationOptions
    from boomerang_jax.throw import paper_throw

    design = bj.load_design("vassberg_v")
    options = SimulationOptions(model=model)
    throw = paper_throw(design)
    if entry == "simulate":
        function, args = trajectory._simulate.__wrapped__, (design, throw, options)
    elif entry == "gradient":

        def distance(design, throw, options):
            return jnp.linalg.norm(trajectory._simulate.__wrapped__(design, throw, options)
                                   ["landing_point"][:2])  # fmt: skip

        function, args = eqx.filter_grad(distance), (design, throw, options)
    elif entry == "outcome_gradient":

        def outcomes(design, throw, options):
            flight = trajectory._simulate.__wrapped__(design, throw, options)
            names = ("max_distance", "max_height", "closest_approach", "catch_error")
            return sum(flight[name] for name in names)

        function, args = eqx.filter_grad(outcomes), (design, throw, options)
    else:
        base = studies.hand_throw(design)
        scatter = mc.realistic_scatter(base, design)
        numbers = {k: np.asarray(v) for k, v in scatter.sample(jax.random.key(0), chunk).items()}
        function, args = mc._fly.__wrapped__, (design, base, numbers, mc.first_pass(options))
    dynamic, static = eqx.partition(args, eqx.is_array)

    @jax.jit
    def program(dynamic):
        return function(*eqx.combine(dynamic, static))

    out = {}
    start = time.perf_counter()
    traced = program.trace(dynamic)
    out["trace_s"] = time.perf_counter() - start
    start = time.perf_counter()
    lowered = traced.lower()
    out["lower_s"] = time.perf_counter() - start
    start = time.perf_counter()
    compiled = lowered.compile(compiler_options=xla_options) if xla_options else lowered.compile()
    out["xla_s"] = time.perf_counter() - start
    out["total_s"] = out["trace_s"] + out["lower_s"] + out["xla_s"]
    out["jaxpr_equations"] = _equations(traced.jaxpr.jaxpr)
    out["hlo_kb"] = len(lowered.as_text()) / 1024
    result = jax.block_until_ready(compiled(dynamic))
    times = []
    for _ in range(10):
        start = time.perf_counter()
        jax.block_until_ready(compiled(dynamic))
        times.append(time.perf_counter() - start)
    out["run_ms"] = float(np.median(times)) * 1e3
    if entry == "simulate":
        out["landing_point_m"] = np.asarray(result["landing_point"]).tolist()
    return out


def _option(text: str):
    """``KEY=VALUE`` as a compiler option: an integer, true/false, or a string."""
    key, _, value = text.partition("=")
    if value.lower() in ("true", "false"):
        return key, value.lower() == "true"
    try:
        return key, int(value)
    except ValueError:
        return key, value


def _equations(jaxpr) -> int:
    """Equations in a jaxpr, counting those of its sub-jaxprs (loop bodies, branches)."""
    import jax

    count = 0
    for eqn in jaxpr.eqns:
        count += 1
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else [value]:
                if isinstance(sub, jax.extend.core.ClosedJaxpr):
                    count += _equations(sub.jaxpr)
                elif isinstance(sub, jax.extend.core.Jaxpr):
                    count += _equations(sub)
    return count


def all_costs(chunk: int) -> dict:
    """Every entry point of both models, each in a fresh process; keys
    ``compile_{model}_{entry}`` (model with an underscore) and ``compile_s_max``."""
    out = {}
    for model in MODELS:
        for entry in ENTRIES:
            command = [sys.executable, __file__, "--one", model, entry, "--chunk", str(chunk)]
            result = subprocess.run(command, capture_output=True, text=True, check=True)
            out[f"compile_{model.replace('-', '_')}_{entry}"] = json.loads(
                result.stdout.strip().splitlines()[-1]
            )
    out["compile_s_max"] = max(v["total_s"] for v in out.values())
    out["compile_chunk"] = chunk
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--chunk", type=int, default=1000, help="Monte-Carlo chunk size")
    parser.add_argument("--one", nargs=2, metavar=("MODEL", "ENTRY"),
                        help="measure one entry point here, print its JSON")  # fmt: skip
    parser.add_argument("--xla-option", action="append", default=[], metavar="KEY=VALUE",
                        help="an XLA compiler option for --one (e.g. "
                             "xla_backend_optimization_level=0)")  # fmt: skip
    args = parser.parse_args()
    if args.one:
        options = dict(_option(o) for o in args.xla_option)
        print(json.dumps(measure(*args.one, args.chunk, options)))
        return
    out = all_costs(args.chunk)
    if args.json:
        print(json.dumps(out))
        return
    print(f"{'entry point':<36} {'trace':>7} {'lower':>7} {'XLA':>7} {'total':>7} "
          f"{'eqns':>7} {'HLO kB':>7}")  # fmt: skip
    for model in MODELS:
        for entry in ENTRIES:
            r = out[f"compile_{model.replace('-', '_')}_{entry}"]
            print(f"{model + ' ' + entry:<36} {r['trace_s']:>6.2f}s {r['lower_s']:>6.2f}s "
                  f"{r['xla_s']:>6.2f}s {r['total_s']:>6.2f}s {r['jaxpr_equations']:>7} "
                  f"{r['hlo_kb']:>7.0f}")  # fmt: skip
    print(f"slowest entry point: {out['compile_s_max']:.1f} s")


if __name__ == "__main__":
    main()
