"""Every paper reproduction run again into one folder, with an ``index.html`` that shows
each figure beside the paper's numbers and ours (``boomerang reproduce``).

The reproductions are the scripts in a source checkout's ``experiments/`` folder
(`REPRODUCTIONS`), each run as its own process (``python experiments/NAME.py --out
OUT/NAME``), as a user would run it. Each writes its figures and one JSON file; the
index collects, from every JSON file, the records that `plotting.paper_vs_ours` made
(the paper's value, ours, the tolerance, whether they agree, and the reason where they
do not), labelled by where they sit in the file. A script that fails is reported in the
index with the end of its error output; the others still run.
"""

import dataclasses
import datetime
import html
import json
import subprocess
import sys
import time
from pathlib import Path

from .validation import DesignError


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """One script of ``experiments/``: its name (the script ``NAME.py``, the folder
    ``OUT/NAME`` and the JSON file ``NAME.json``) and what it reproduces."""

    name: str
    title: str


#: The paper's reproductions, in the paper's order, and the lay-over ablation that
#: answers the paper's closing question (Sec. VI).
REPRODUCTIONS = (
    Reproduction("vn_contours", "Figs 8-10: the chordwise onset speed V_n over the disk"),
    Reproduction("cyclic_loads", "Figs 24-25: lift and rolling moment over a revolution"),
    Reproduction("trim_stability", "Figs 39-41: C_M/C_L, C_L and C_M against alpha (trim)"),
    Reproduction("theory_table", "Sec. VII-VIII numbers and the V's Table II mass properties"),
    Reproduction("fig42_flight", "Fig. 42: the Sec. XII throw of the V, flown with BET-6DOF"),
    Reproduction("layover", "Lay-over: the induced-inflow ablation (beyond the paper)"),
)
NAMES = tuple(r.name for r in REPRODUCTIONS)


def experiments_folder(given=None) -> Path:
    """The ``experiments/`` folder holding the scripts: ``given``, else ``./experiments``,
    else the one beside the package's source (a source checkout); a `DesignError` if none
    holds them (a package installed without its source tree)."""
    candidates = [Path(given)] if given is not None else [
        Path("experiments"), Path(__file__).resolve().parent.parent / "experiments"
    ]  # fmt: skip
    for folder in candidates:
        if all((folder / f"{name}.py").is_file() for name in NAMES):
            return folder
    where = ", ".join(str(c) for c in candidates)
    raise DesignError(
        f"no experiments folder with the reproduction scripts at {where}: run from a "
        "source checkout of boomerang-jax or give --experiments DIR"
    )


def selected(only: str | None = None, skip: str | None = None) -> tuple[Reproduction, ...]:
    """The reproductions named in ``only`` (comma-separated; default all) less those in
    ``skip``; an unknown name is a `DesignError` that lists the known ones."""

    def names(text, flag):
        chosen = [n.strip() for n in text.split(",") if n.strip()]
        unknown = [n for n in chosen if n not in NAMES]
        if unknown:
            raise DesignError(f"{flag} {', '.join(unknown)}: unknown; allowed: {', '.join(NAMES)}")
        return chosen

    keep = names(only, "--only") if only else list(NAMES)
    drop = names(skip, "--skip") if skip else []
    chosen = tuple(r for r in REPRODUCTIONS if r.name in keep and r.name not in drop)
    if not chosen:
        raise DesignError("--only/--skip leave no reproduction to run")
    return chosen


def paper_records(data, path=()) -> list[tuple[str, dict]]:
    """Every `paper_vs_ours` record in a JSON value, with its path (``a / b / c``)."""
    if isinstance(data, dict):
        if {"paper", "ours", "agrees"} <= data.keys():
            return [(" / ".join(path), data)]
        return [row for k, v in data.items() for row in paper_records(v, (*path, str(k)))]
    if isinstance(data, list):
        return [row for i, v in enumerate(data) for row in paper_records(v, (*path, str(i)))]
    return []


def agreement(result: dict) -> tuple[int, int]:
    """How many of a run's `paper_vs_ours` records agree, and how many there are."""
    return sum(bool(x["agrees"]) for x in result["records"]), len(result["records"])


def run_one(reproduction: Reproduction, experiments: Path, out: Path) -> dict:
    """Run one script into ``out / name``; its outcome (JSON-ready): exit status, seconds,
    the figures and JSON file it wrote, its records, and the end of its output."""
    folder = out / reproduction.name
    command = [sys.executable, str(experiments / f"{reproduction.name}.py"), "--out", str(folder)]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    data_path = folder / f"{reproduction.name}.json"
    ran = done.returncode == 0 and data_path.is_file()
    data = json.loads(data_path.read_text()) if ran else None
    returncode, output = done.returncode, _tail(done.stdout if ran else done.stderr)
    if returncode == 0 and not ran:  # a script that ends well must leave its numbers
        returncode, output = 1, f"exited 0 but wrote no {data_path}"
    return {
        "name": reproduction.name,
        "title": reproduction.title,
        "command": f"python experiments/{reproduction.name}.py --out {folder}",
        "returncode": returncode,
        "seconds": seconds,
        "figures": sorted(p.name for p in folder.glob("*.png")) if folder.is_dir() else [],
        "json": data_path.name if data is not None else None,
        "records": [{"quantity": q, **r} for q, r in paper_records(data)] if data else [],
        "output": output,
    }


def _tail(text: str, lines: int = 40) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


def run(out, reproductions=REPRODUCTIONS, experiments=None, progress=True) -> dict:
    """Run ``reproductions`` into ``out`` (one folder each) and write ``index.html`` and
    ``reproduce.json`` there; returns the JSON summary."""
    from . import __version__
    from .outputs import atomic_write_text

    experiments = experiments_folder(experiments)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for i, reproduction in enumerate(reproductions, 1):
        if progress:
            print(f"[{i}/{len(reproductions)}] {reproduction.name} ...", file=sys.stderr)
        result = run_one(reproduction, experiments, out)
        if progress:
            state = "done" if result["returncode"] == 0 else f"FAILED ({result['returncode']})"
            print(f"    {state} in {result['seconds']:.1f} s", file=sys.stderr)
        results.append(result)
    summary = {
        "version": __version__,
        "written": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "reproductions": results,
    }
    atomic_write_text(out / "reproduce.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "index.html", index_html(summary))
    return summary


def _number(x) -> str:
    if isinstance(x, bool) or x is None:
        return html.escape(str(x))
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, int):
        return str(x)
    return html.escape(json.dumps(x) if not isinstance(x, str) else x)


STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 90em; color: #222; }
section { border-top: 1px solid #ccc; padding-top: 1em; margin-top: 1.5em; }
.pair { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: flex-start; }
.figures img { max-width: 46em; width: 100%; border: 1px solid #ddd; margin-bottom: 0.5em; }
.figures { flex: 1 1 36em; } .numbers { flex: 1 1 30em; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.agree { color: #176d17; } .differ { color: #b00020; font-weight: bold; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
"""


def index_html(summary: dict) -> str:
    """The index page: a contents table (status, time, records that agree), then one
    section per reproduction, its figures beside the paper's numbers and ours."""
    rows, sections = [], []
    for r in summary["reproductions"]:
        agree, total = agreement(r)
        status = "ran" if r["returncode"] == 0 else f"failed (exit {r['returncode']})"
        counts = f"{agree} of {total}" if total else "no paper numbers"
        rows.append(
            f'<tr><td><a href="#{r["name"]}">{html.escape(r["title"])}</a></td>'
            f"<td>{status}</td><td class=num>{r['seconds']:.1f}</td><td>{counts}</td></tr>"
        )
        sections.append(_section(r))
    head = (
        "<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8>"
        "<title>boomerang-jax: the paper's reproductions</title>"
        f"<style>{STYLE}</style></head><body>\n"
        "<h1>boomerang-jax: the paper's reproductions</h1>\n"
        "<p>J. C. Vassberg, <i>Boomerang Flight Dynamics</i> (AIAA 2012), reproduced by "
        f"boomerang-jax {html.escape(summary['version'])}, written "
        f"{html.escape(summary['written'])} by <code>boomerang reproduce</code>. Each "
        "section shows a script's figures beside the paper's numbers and ours; a row in "
        "red is a disagreement, with its reason.</p>\n"
        "<table><tr><th>reproduction</th><th>status</th><th>seconds</th>"
        "<th>paper numbers that agree</th></tr>\n" + "\n".join(rows) + "\n</table>\n"
    )
    return head + "\n".join(sections) + "\n</body></html>\n"


def _section(r: dict) -> str:
    name = html.escape(r["name"])
    images = "".join(
        f'<img src="{name}/{html.escape(f)}" alt="{html.escape(f)}">' for f in r["figures"]
    )
    if r["records"]:
        lines = [
            "<table><tr><th>quantity</th><th>paper</th><th>ours</th><th>unit</th>"
            "<th>tolerance</th><th>agrees</th></tr>"
        ]
        for x in r["records"]:
            mark = "agree" if x["agrees"] else "differ"
            reason = f"<br>{html.escape(x['reason'])}" if x.get("reason") else ""
            lines.append(
                f"<tr class={mark}><td>{html.escape(x['quantity'])}{reason}</td>"
                f"<td class=num>{_number(x['paper'])}</td><td class=num>{_number(x['ours'])}</td>"
                f"<td>{html.escape(str(x.get('unit', '')))}</td>"
                f"<td class=num>{_number(x.get('tolerance'))}</td>"
                f"<td>{'yes' if x['agrees'] else 'no'}</td></tr>"
            )
        numbers = "\n".join(lines) + "</table>"
    else:
        numbers = "<p>No paper numbers in this script's JSON file.</p>"
    data = "none"
    if r["json"]:
        data = f'<a href="{name}/{html.escape(r["json"])}">{html.escape(r["json"])}</a>'
    status = "" if r["returncode"] == 0 else f"<p class=differ>Failed: exit {r['returncode']}.</p>"
    return (
        f'<section id="{name}"><h2>{html.escape(r["title"])}</h2>{status}'
        f"<p><code>{html.escape(r['command'])}</code> ({r['seconds']:.1f} s); data: {data}</p>"
        f"<div class=pair><div class=figures>{images}</div><div class=numbers>{numbers}</div></div>"
        f"<details><summary>output</summary><pre>{html.escape(r['output'])}</pre></details>"
        "</section>"
    )
