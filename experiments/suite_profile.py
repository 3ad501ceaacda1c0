"""Where the test suite's time goes: JAX tracing, lowering and XLA compiling, per test.

    PYTHONPATH=experiments python -m pytest -n 2 -p suite_profile   # record
    python experiments/suite_profile.py                            # the summary

As a pytest plugin (``-p suite_profile``, with ``experiments`` on ``PYTHONPATH``) it
records, for every test, its wall time (setup, call and teardown), the seconds JAX's
monitoring events report for tracing (``jaxpr_trace_duration``), lowering
(``jaxpr_to_mlir_module_duration``) and XLA's compile (``backend_compile_duration``),
and the number of XLA compiles, as JSON lines in ``out/suite_profile/<worker>.jsonl``
(emptied when the run starts, before its workers do). Run as a script, it sums them:
in all, per test module, and the slowest tests. Worker seconds: with two workers the
suite's wall time is about half their sum.
"""

import collections
import json
import os
import sys
import time
from pathlib import Path

FOLDER = Path("out") / "suite_profile"
EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "xla_s",
}

_seconds = collections.Counter()
_compiles = [0]


def _listener(event, duration, **_):
    key = EVENTS.get(event)
    if key:
        _seconds[key] += duration
        _compiles[0] += key == "xla_s"


def pytest_configure(config):
    import jax.monitoring

    if not hasattr(config, "workerinput"):  # the controller (or a run without workers)
        FOLDER.mkdir(parents=True, exist_ok=True)
        for old in FOLDER.glob("*.jsonl"):
            old.unlink()
    jax.monitoring.register_event_duration_secs_listener(_listener)


def _record(item, wall):
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    row = {"test": item.nodeid, "wall_s": wall, "compiles": _compiles[0], **_seconds}
    with open(FOLDER / f"{worker}.jsonl", "a") as out:
        out.write(json.dumps(row) + "\n")


try:
    import pytest

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _seconds.clear()
        _compiles[0] = 0
        start = time.perf_counter()
        yield
        _record(item, time.perf_counter() - start)

except ImportError:  # the summary needs no pytest
    pass


def summary(folder: Path = FOLDER, slowest: int = 15) -> str:
    """The recorded run's totals, per module and its slowest tests, as text."""
    rows = [json.loads(line) for f in sorted(folder.glob("*.jsonl")) for line in open(f)]
    if not rows:
        return f"nothing recorded in {folder}: run the suite with -p suite_profile first"
    keys = ("wall_s", "trace_s", "lower_s", "xla_s")
    total = {k: sum(r.get(k, 0.0) for r in rows) for k in keys}
    modules = collections.defaultdict(collections.Counter)
    for r in rows:
        for k in (*keys, "compiles"):
            modules[r["test"].split("::")[0]][k] += r.get(k, 0)
    lines = [
        f"{len(rows)} tests, worker seconds: wall {total['wall_s']:.0f}, tracing "
        f"{total['trace_s']:.0f}, lowering {total['lower_s']:.0f}, XLA {total['xla_s']:.0f}, "
        f"{sum(r['compiles'] for r in rows)} XLA compiles",
        "",
        f"{'module':<44} {'wall':>7} {'trace':>7} {'XLA':>7} {'compiles':>9}",
    ]
    for name, c in sorted(modules.items(), key=lambda kv: -kv[1]["wall_s"]):
        lines.append(f"{name:<44} {c['wall_s']:>6.0f}s {c['trace_s']:>6.0f}s "
                     f"{c['xla_s']:>6.0f}s {c['compiles']:>9}")  # fmt: skip
    lines += ["", f"slowest {slowest} tests (wall, XLA):"]
    for r in sorted(rows, key=lambda r: -r["wall_s"])[:slowest]:
        lines.append(f"{r['wall_s']:6.1f}s {r.get('xla_s', 0.0):6.1f}s  {r['test']}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary(Path(sys.argv[1]) if len(sys.argv) > 1 else FOLDER))
