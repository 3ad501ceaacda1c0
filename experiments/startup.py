"""Start-up time of the ``boomerang`` commands: cold, warm, and with the cache off.

Issue 16 (Fast starts). Each command runs as a fresh process against a fresh, empty
cache folder (``BOOMERANG_JAX_CACHE=<temporary folder>``): the first run compiles
(cold), the next ``--repeats`` read the cache (warm; the median is reported), and one
more runs with the cache off (``BOOMERANG_JAX_CACHE=off``). The commands:

A third kind of run, warm with the stored programs off
(``BOOMERANG_JAX_STORED_PROGRAMS=off``: every process traces and lowers, and only XLA's
compile comes from the cache, as before `boomerang_jax.stored_programs`), after one
such run to compile its programs, times what the stored programs save.

- ``boomerang theory --json``;
- ``boomerang simulate --json`` (the default throw and model, time-accurate);
- ``boomerang simulate --model averaged --json``;
- ``boomerang montecarlo --n 2000 --model averaged --quiet --json --out <temporary
  folder>`` (with its default 128 sensitivity samples: a gradient program as well), and
  the same with ``--sensitivity-samples 0`` (the flights alone).

A run is ``python -c`` of a few lines that import `boomerang_jax.cli`, listen to JAX's
``jax.monitoring`` duration events and call ``boomerang_jax.cli.main`` with the
command's arguments (what ``boomerang ...`` runs), so each run also says where its time
went: importing the package, tracing (Python building the programs), lowering to
StableHLO, XLA compiling (or, warm, reading the cache) and the rest (running the
programs and the command's own Python). Plain ``python -m boomerang_jax.cli`` warm runs
(as many as the instrumented ones) time the command as a user runs it: the
instrumented runs end through Python's shutdown, which the command itself skips
(`cli.entry`), so they are the slower by its cost. Reported per command: the wall
times, the cache entries the cold run wrote and the warm runs wrote (none, if every
program came from the cache), and whether the warm and the cache-off output equal the
cold output (the JSON without its timing fields, ``seconds`` and
``throws_per_second``). Writes ``startup.json`` and prints a Markdown table (docs/speed.md,
Fast starts).

Run from the repository root (about 7 minutes here)::

    python experiments/startup.py [--repeats 3] [--only theory,simulate] [--out DIR]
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

COMMANDS = {
    "theory": ["theory", "--json"],
    "simulate": ["simulate", "--json"],
    "simulate --model averaged": ["simulate", "--model", "averaged", "--json"],
    "montecarlo --n 2000 --model averaged": (
        "montecarlo --n 2000 --model averaged --quiet --json".split()
    ),
    "montecarlo --n 2000 --model averaged --sensitivity-samples 0": (
        "montecarlo --n 2000 --model averaged --sensitivity-samples 0 --quiet --json".split()
    ),
}
TIMING = ("seconds", "throws_per_second")  # output fields that are wall times

# The instrumented run: argv[1] is where its breakdown goes, the rest the command's.
CHILD = """
import time
start = time.perf_counter()
import collections, json, sys
import jax.monitoring
events = collections.defaultdict(float)
jax.monitoring.register_event_duration_secs_listener(
    lambda event, duration, **kwargs: events.__setitem__(event, events[event] + duration))
from boomerang_jax.cli import main
imported = time.perf_counter()
code = main(sys.argv[2:])
done = time.perf_counter()
with open(sys.argv[1], "w") as f:
    json.dump({"import_s": imported - start, "command_s": done - imported, "events": events}, f)
sys.exit(code)
"""

EVENTS = {  # jax.monitoring duration events, by what they time
    "trace_s": "/jax/core/compile/jaxpr_trace_duration",
    "lower_s": "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "compile_s": "/jax/core/compile/backend_compile_duration",  # or read from the cache
    "cache_read_s": "/jax/compilation_cache/cache_retrieval_time_sec",
}


def _entries(folder: Path) -> int:
    """Compiled programs in a JAX cache folder."""
    return sum(1 for p in folder.iterdir() if p.name.endswith("-cache")) if folder.is_dir() else 0


def _without_timing(value):
    if isinstance(value, dict):
        return {k: _without_timing(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [_without_timing(v) for v in value]
    return value


def _output(stdout: str):
    """The run's output as compared: its JSON without the timing fields."""
    try:
        return _without_timing(json.loads(stdout))
    except json.JSONDecodeError:
        return stdout


def _run(argv, cache: str, scratch: Path, plain: bool = False, traced: bool = False) -> dict:
    """One fresh process of ``boomerang <argv>`` with ``BOOMERANG_JAX_CACHE=cache``
    (``traced``: with the stored programs off, ``BOOMERANG_JAX_STORED_PROGRAMS=off``)."""
    env = {**os.environ, "BOOMERANG_JAX_CACHE": cache}
    if traced:
        env["BOOMERANG_JAX_STORED_PROGRAMS"] = "off"
    breakdown = scratch / "breakdown.json"
    if plain:
        command = [sys.executable, "-m", "boomerang_jax.cli", *argv]
    else:
        command = [sys.executable, "-c", CHILD, str(breakdown), *argv]
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: a flagged flight, still an answer
        raise RuntimeError(f"boomerang {' '.join(argv)} failed:\n{done.stderr[-3000:]}")
    run = {"wall_s": wall, "exit_code": done.returncode, "output": _output(done.stdout)}
    if not plain:
        parts = json.loads(breakdown.read_text())
        events = parts["events"]
        run.update(import_s=parts["import_s"], command_s=parts["command_s"])
        run.update({k: events.get(name, 0.0) for k, name in EVENTS.items()})
        accounted = sum(run[k] for k in ("trace_s", "lower_s", "compile_s"))
        run["rest_s"] = parts["command_s"] - accounted
    return run


def measure(name: str, argv: list, repeats: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="boomerang-startup-") as tmp:
        tmp = Path(tmp)
        folder = tmp / "cache"
        if argv[0] == "montecarlo":
            argv = [*argv, "--out", str(tmp / "montecarlo")]
        cold = _run(argv, str(folder), tmp)
        written = _entries(folder)
        warm = [_run(argv, str(folder), tmp) for _ in range(repeats)]
        plain = [_run(argv, str(folder), tmp, plain=True) for _ in range(repeats)]
        new = _entries(folder) - written
        _run(argv, str(folder), tmp, traced=True)  # compiles the plain programs once
        traced = [_run(argv, str(folder), tmp, traced=True) for _ in range(repeats)]
        off = _run(argv, "off", tmp)
    same = all(w["output"] == cold["output"] for w in warm + plain)
    same_traced = all(t["output"] == cold["output"] for t in traced)
    summary = {
        "argv": argv,
        "cold_s": cold["wall_s"],
        "warm_s": statistics.median(w["wall_s"] for w in warm),
        "warm_runs_s": [w["wall_s"] for w in warm],
        "plain_warm_s": statistics.median(p["wall_s"] for p in plain),
        "warm_traced_s": statistics.median(t["wall_s"] for t in traced),
        "off_s": off["wall_s"],
        "entries_written_cold": written,
        "entries_written_warm": new,
        "warm_output_equals_cold": same,
        "off_output_equals_cold": off["output"] == cold["output"],
        "warm_traced_output_equals_cold": same_traced,
    }
    for label, runs in (("cold", [cold]), ("warm", warm), ("warm_traced", traced), ("off", [off])):
        keys = ("import_s", "trace_s", "lower_s", "compile_s", "cache_read_s", "rest_s")
        summary[f"{label}_breakdown"] = {k: statistics.median(r[k] for r in runs) for k in keys}
    return summary


PARTS = ("import_s", "trace_s", "lower_s", "compile_s", "rest_s")


def table(results: dict) -> str:
    head = (
        "| command | cold (s) | warm (s) | warm, as run (s) | warm, traced (s) | cache off (s) "
        "| entries written cold / warm | warm output = cold "
        "| warm: import / trace / lower / compile or read / rest (s) |"
    )
    rows = [head, "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in results.items():
        parts = " / ".join(f"{r['warm_breakdown'][k]:.2f}" for k in PARTS)
        rows.append(
            f"| `boomerang {name}` | {r['cold_s']:.1f} | {r['warm_s']:.1f} "
            f"| {r['plain_warm_s']:.1f} "
            f"| {r['warm_traced_s']:.1f} | {r['off_s']:.1f} "
            f"| {r['entries_written_cold']} / {r['entries_written_warm']} "
            f"| {'yes' if r['warm_output_equals_cold'] else 'NO'}"
            f"{'' if r['warm_traced_output_equals_cold'] else ' (traced: NO)'} | {parts} |"
        )
    rows += ["", "| command, cold | import | trace | lower | compile | rest |"]
    rows += ["| --- | --- | --- | --- | --- | --- |"]
    for name, r in results.items():
        parts = " | ".join(f"{r['cold_breakdown'][k]:.2f}" for k in PARTS)
        rows.append(f"| `boomerang {name}` | {parts} |")
    return "\n".join(rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path("experiments") / "out" / "startup"
    parser.add_argument("--out", type=Path, default=default, help=f"default: {default}")
    parser.add_argument("--repeats", type=int, default=3, help="warm runs per command")
    parser.add_argument("--only", default=None, help="comma-separated: theory, simulate, ...")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    chosen = COMMANDS
    if args.only:
        wanted = [w.strip() for w in args.only.split(",")]
        chosen = {k: v for k, v in COMMANDS.items() if any(k.startswith(w) for w in wanted)}
    load = os.getloadavg()
    results = {}
    for name, argv in chosen.items():
        print(f"boomerang {name} ...", file=sys.stderr, flush=True)
        results[name] = measure(name, argv, args.repeats)
    record = {
        "python": sys.version.split()[0],
        "cpus": os.cpu_count(),
        "load_average_before_after": [load, os.getloadavg()],
        "repeats": args.repeats,
        "commands": results,
    }
    (args.out / "startup.json").write_text(json.dumps(record, indent=2) + "\n")
    print(table(results))
    print(f"written: {args.out / 'startup.json'}")


if __name__ == "__main__":
    main()
