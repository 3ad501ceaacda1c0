"""Strict JSON out: every number finite, NaN and infinities written as ``null``.

Python's `json` writes ``NaN`` and ``Infinity`` by default, which are not JSON
(RFC 8259) and which most readers reject. Everything the toolkit prints or writes as
JSON goes through `dumps`, which converts NumPy and JAX values, turns non-finite numbers
into ``null`` and then refuses (``allow_nan=False``) anything it missed.
"""

import json
from pathlib import Path

import numpy as np


def _plain(value):
    """A NumPy or JAX scalar or array as a Python number or (nested) list."""
    array = np.asarray(value)
    return array.item() if array.ndim == 0 else array.tolist()


def strict(data):
    """``data`` (dicts, lists, tuples, numbers, strings; NumPy/JAX values allowed) with
    every value a JSON value and every non-finite float ``None``."""
    if isinstance(data, dict):
        return {str(k): strict(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [strict(v) for v in data]
    if isinstance(data, str | bool | int) or data is None:
        return data
    value = _plain(data)
    if isinstance(value, list):
        return strict(value)
    if isinstance(value, bool | int | str):
        return value
    return value if np.isfinite(value) else None


def dumps(data, indent: int | None = 2) -> str:
    """``data`` as strict JSON text (see `strict`)."""
    return json.dumps(strict(data), indent=indent, allow_nan=False)


def write_json(data, path) -> Path:
    """Write ``data`` as indented strict JSON to ``path`` (folders made as needed)."""
    from .outputs import atomic_write_text

    return atomic_write_text(path, dumps(data) + "\n")
