"""Figure and output helpers for the experiment scripts (``experiments/*.py``).

The only module that imports matplotlib (with the non-interactive "Agg" backend); the
core library never imports it. Each script writes its PNGs and one JSON file into
``experiments/out/<script name>/`` (relative to the working directory) or the folder
given by its ``--out`` option.
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def experiment_output_dir(name: str, description: str | None = None) -> Path:
    """Parse the script's ``--out DIR`` option and return that folder, created.

    The default is ``experiments/out/<name>``; ``description`` is the ``--help`` text.
    """
    parser = argparse.ArgumentParser(description=description)
    default = Path("experiments") / "out" / name
    parser.add_argument(
        "--out", type=Path, default=default, help=f"output folder (default: {default})"
    )
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots`` (Agg backend, constrained layout by default)."""
    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def save_figure(fig, path) -> Path:
    """Save ``fig`` as ``path`` (parent folders created) at 150 dpi and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def _plain(value):
    """JSON fallback for numpy and JAX scalars and arrays."""
    array = np.asarray(value)
    return array.item() if array.ndim == 0 else array.tolist()


def write_json(data, path) -> Path:
    """Write ``data`` (dicts, lists, numbers; numpy/JAX values allowed) as indented JSON.
    NaN and infinities become ``null``."""

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, str | bool | int) or x is None:
            return x
        x = _plain(x)
        if isinstance(x, list):
            return clean(x)
        return x if not isinstance(x, float) or np.isfinite(x) else None

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean(data), indent=2) + "\n")
    return path


def paper_vs_ours(paper, ours, tolerance, unit: str = "", reason: str | None = None) -> dict:
    """A JSON record of a number printed in the paper beside ours.

    ``agrees`` is ``|ours - paper| <= tolerance`` (e.g. half a unit in the paper's last
    printed digit); ``reason`` (one line) explains a disagreement and is kept only then.
    """
    ours = float(ours)
    record = {"paper": paper, "ours": ours, "unit": unit, "tolerance": tolerance}
    record["agrees"] = bool(abs(ours - paper) <= tolerance)
    if not record["agrees"]:
        record["reason"] = reason or "UNEXPLAINED"
    return record
