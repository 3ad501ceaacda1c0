"""Observed flight tracks: the boomerang's position over time, as a camera tracker exports it.

Frame and units: the thrower at the origin, ``z`` up, ``x`` and ``y`` horizontal (the
simulator's earth frame, `boomerang_jax.throw`); ``t`` in seconds from the release,
positions in metres; an optional per-point ``sigma`` (m), the standard deviation of each
coordinate of that point.

Files:

A *ground track* has no ``z`` (a camera looking down, or a ground survey): its fit uses
the horizontal positions alone.

- **CSV**: a header row naming the columns ``t``, ``x``, ``y``, optionally ``z`` and
  ``sigma``, in any order, each optionally with its unit in brackets or parentheses
  (``t [s]``, ``x (m)``); any other unit, or any other column, is refused. A frame the
  tracker lost may be left out, or written with ``x``, ``y`` and ``z`` all empty; a
  partly empty row, a ``nan`` or a text that is not a number is an error.
- **JSON**: an object of equal-length lists ``{"t": [...], "x": [...], "y": [...],
  "z": [...]}`` (``"sigma"`` optional; ``null`` for a lost frame's ``x, y, z``), or a list
  of records ``[{"t": 0.0, "x": ..., "y": ..., "z": ...}, ...]``.

Every error is one line naming the file, the row or field, the value and what is
allowed (`TrackError`), raised before anything is traced. Times must increase strictly;
a track has at least `MIN_POINTS` points.

`synthetic_track` samples a simulated flight the same way a tracker would (a frame rate,
Gaussian noise, optional gaps), and `write_track_csv` writes either kind.
"""

import csv
import json
import math
import re
from pathlib import Path

import equinox as eqx
import numpy as np

from .validation import DesignError

MIN_POINTS = 5
COLUMNS = ("t", "x", "y", "z", "sigma")
UNITS = {"t": "s", "x": "m", "y": "m", "z": "m", "sigma": "m"}
_HEADER = re.compile(r"^\s*([A-Za-z_]+)\s*(?:[\[(]\s*([^\])]*?)\s*[\])])?\s*$")


class TrackError(DesignError):
    """A track file or array that cannot be a flight track (one line: where and why)."""


class Track(eqx.Module):
    """An observed (or synthetic) flight track: ``times`` (s, increasing), ``positions``
    (m, earth frame, ``(n, 3)``; a ground track's ``z`` is NaN), ``sigma`` (m, per point;
    NaN where the file gave none), the file or description it came from, how many lost
    frames it left out, and the coordinates it observes, ``axes``: ``"xyz"``, or
    ``"xy"`` for a ground track. The arrays are NumPy float64 (data, kept at full
    precision whatever JAX's default)."""

    times: np.ndarray
    positions: np.ndarray
    sigma: np.ndarray
    source: str = eqx.field(static=True, default="")
    missing: int = eqx.field(static=True, default=0)
    axes: str = eqx.field(static=True, default="xyz")

    @property
    def n(self) -> int:
        return int(self.times.shape[0])

    @property
    def ground(self) -> bool:
        """Whether it is a ground track (no heights)."""
        return self.axes == "xy"

    @property
    def has_sigma(self) -> bool:
        return bool(np.all(np.isfinite(np.asarray(self.sigma))))


def track_from_arrays(times, positions, sigma=None, source: str = "track", missing: int = 0):
    """A validated `Track` from arrays: ``times`` (n,) s, ``positions`` (n, 3) m, or
    (n, 2) for a ground track, ``sigma`` (n,) m or a scalar or None."""
    t = np.asarray(times, dtype=float)
    p = np.asarray(positions, dtype=float)
    if t.ndim != 1 or p.ndim != 2 or p.shape[0] != t.shape[0] or p.shape[1] not in (2, 3):
        raise TrackError(
            f"{source}: times must be (n,) and positions (n, 3), or (n, 2) for a ground "
            f"track; got {t.shape} and {p.shape}"
        )
    axes = "xyz"[: p.shape[1]]
    if t.shape[0] < MIN_POINTS:
        raise TrackError(f"{source}: {t.shape[0]} points; a track needs at least {MIN_POINTS}")
    for name, values in (("t", t), *((c, p[:, k]) for k, c in enumerate(axes))):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise TrackError(
                f"{source}: {name} = {values[bad[0]]:g} at point {bad[0] + 1}; "
                "every value must be a finite number"
            )
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise TrackError(
            f"{source}: t = {t[k + 1]:g} s at point {k + 2} follows t = {t[k]:g} s; times must "
            "increase strictly"
        )
    if sigma is None:
        s = np.full(t.shape, np.nan)
    else:
        s = np.broadcast_to(np.asarray(sigma, dtype=float), t.shape).copy()
        bad = np.flatnonzero(~(s > 0) | ~np.isfinite(s))
        if bad.size:
            raise TrackError(
                f"{source}: sigma = {s[bad[0]]:g} m at point {bad[0] + 1}; it must be a finite "
                "number > 0"
            )
    if axes == "xy":
        p = np.concatenate([p, np.full((p.shape[0], 1), np.nan)], axis=1)
    return Track(t, p, s, source, missing, axes)


def _number(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TrackError(f"{where}: {column} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise TrackError(f"{where}: {column} = {text!r}; every value must be a finite number")
    return value


def _columns(header: list[str], source: str) -> dict[str, int]:
    """Column name -> index from the CSV header, units checked."""
    index = {}
    for i, cell in enumerate(header):
        match = _HEADER.match(cell)
        name = match.group(1).lower() if match else cell.strip()
        if name not in COLUMNS:
            raise TrackError(
                f"{source}: column {cell.strip()!r} is not a track column; allowed: "
                f"{', '.join(COLUMNS)} (t in s, the others in m)"
            )
        unit = match.group(2)
        if unit is not None and unit.lower() not in (UNITS[name], ""):
            raise TrackError(
                f"{source}: column {cell.strip()!r} is in {unit!r}; {name} must be in "
                f"{UNITS[name]} (convert it first)"
            )
        if name in index:
            raise TrackError(f"{source}: column {name!r} appears twice")
        index[name] = i
    absent = [c for c in COLUMNS[:3] if c not in index]
    if absent:
        raise TrackError(
            f"{source}: no column {', '.join(absent)}; a track has t, x, y, and z unless it "
            "is a ground track (optional sigma)"
        )
    return index


def _read_csv(path: Path) -> Track:
    source = path.name
    with path.open(newline="", encoding="utf-8") as handle:
        rows = [r for r in csv.reader(handle) if any(cell.strip() for cell in r)]
    if not rows:
        raise TrackError(f"{source}: the file is empty; a track has a header t, x, y, z")
    index = _columns(rows[0], source)
    axes = "xyz" if "z" in index else "xy"
    times, positions, sigmas, missing = [], [], [], 0
    for line, row in enumerate(rows[1:], start=2):
        where = f"{source}, row {line}"
        if len(row) != len(rows[0]):
            raise TrackError(f"{where}: {len(row)} fields; the header has {len(rows[0])}")
        cells = {name: row[i].strip() for name, i in index.items()}
        xyz = [cells[c] for c in axes]
        if not cells["t"]:
            raise TrackError(f"{where}: t is empty; every row needs its time")
        if all(not c for c in xyz):
            missing += 1  # a frame the tracker lost
            continue
        if any(not c for c in xyz):
            raise TrackError(f"{where}: some of {', '.join(axes)} are empty; give all or none")
        times.append(_number(cells["t"], where, "t"))
        positions.append([_number(c, where, name) for c, name in zip(xyz, axes, strict=True)])
        if "sigma" in cells:
            sigmas.append(_number(cells["sigma"], where, "sigma") if cells["sigma"] else np.nan)
    sigma = np.asarray(sigmas) if "sigma" in index else None
    if sigma is not None and np.any(np.isnan(sigma)) and not np.all(np.isnan(sigma)):
        raise TrackError(f"{source}: sigma is given for some points only; give it for all")
    if sigma is not None and np.all(np.isnan(sigma)):
        sigma = None
    positions = np.asarray(positions, dtype=float).reshape(-1, len(axes))
    return track_from_arrays(times, positions, sigma, source, missing)


def _read_json(path: Path) -> Track:
    source = path.name
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise TrackError(f"{source}: not valid JSON ({error.msg}, line {error.lineno})") from None
    if isinstance(data, list):
        if not all(isinstance(r, dict) for r in data):
            raise TrackError(f"{source}: a list of records, each an object with t, x, y, z")
        keys = {k for r in data for k in r}
        data = {k: [r.get(k) for r in data] for k in keys}
    if not isinstance(data, dict):
        raise TrackError(f"{source}: an object of lists t, x, y, z (optional sigma)")
    unknown = sorted(set(data) - set(COLUMNS))
    if unknown:
        raise TrackError(
            f"{source}: unknown field {unknown[0]!r}; allowed: {', '.join(COLUMNS)} "
            "(t in s, the others in m)"
        )
    absent = [c for c in COLUMNS[:3] if c not in data]
    if absent:
        raise TrackError(
            f"{source}: no field {', '.join(absent)}; a track has t, x, y, and z unless it "
            "is a ground track"
        )
    axes = "xyz" if "z" in data else "xy"
    lengths = {k: len(v) if isinstance(v, list) else -1 for k, v in data.items()}
    if -1 in lengths.values() or len(set(lengths.values())) != 1:
        raise TrackError(f"{source}: t, x, y, z (and sigma) must be lists of one length")

    def value(k, i):
        v = data[k][i]
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise TrackError(f"{source}: {k} = {v!r} at point {i + 1} is not a number")
        return float(v)

    times, positions, sigmas, missing = [], [], [], 0
    for i in range(lengths["t"]):
        t, xyz = value("t", i), [value(c, i) for c in axes]
        if t is None:
            raise TrackError(f"{source}: t is null at point {i + 1}; every point needs its time")
        if all(c is None for c in xyz):
            missing += 1
            continue
        if any(c is None for c in xyz):
            raise TrackError(f"{source}: some of {', '.join(axes)} are null at point {i + 1}")
        times.append(t)
        positions.append(xyz)
        if "sigma" in data:
            sigmas.append(value("sigma", i))
    sigma = None
    if "sigma" in data:
        if any(s is None for s in sigmas):
            raise TrackError(f"{source}: sigma is null for some points; give it for all")
        sigma = np.asarray(sigmas)
    positions = np.asarray(positions, dtype=float).reshape(-1, len(axes))
    return track_from_arrays(times, positions, sigma, source, missing)


def load_track(path) -> Track:
    """Read a track from a CSV or JSON file (module docstring)."""
    path = Path(path)
    if not path.is_file():
        what = "a directory" if path.is_dir() else "not found"
        raise TrackError(f"track {str(path)!r}: {what}; give a .csv or .json file")
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise TrackError(f"track {path.name!r}: the file must end in .csv or .json")
    try:
        return _read_csv(path) if suffix == ".csv" else _read_json(path)
    except UnicodeDecodeError:
        raise TrackError(f"{path.name}: not a UTF-8 text file") from None


def write_track_csv(track: Track, path) -> Path:
    """Write ``track`` as a CSV track file (header ``t [s], x [m], y [m], z [m]`` and
    ``sigma [m]`` where the track has it); written to a temporary file, then renamed."""
    path = Path(path)
    header = ["t [s]"] + [f"{c} [m]" for c in track.axes]
    header += ["sigma [m]"] if track.has_sigma else []
    columns = [np.asarray(track.times), *np.asarray(track.positions)[:, : len(track.axes)].T]
    if track.has_sigma:
        columns.append(np.asarray(track.sigma))
    temporary = path.with_name(path.name + ".partial")
    with temporary.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in zip(*columns, strict=True):
            writer.writerow([repr(float(v)) for v in row])
    temporary.replace(path)
    return path


def synthetic_track(flight, rate_hz: float = 60.0, noise_m: float = 0.03, seed: int = 0,
                    gaps=()) -> Track:  # fmt: skip
    """A tracker's view of a simulated `boomerang_jax.Trajectory`: its CG position at
    ``t = k / rate_hz`` from the release to its last saved point (cubic Hermite
    interpolation of the saved positions and velocities), plus independent Gaussian
    noise of ``noise_m`` (m) on each coordinate (seeded, NumPy), with the frames inside
    each ``(start, end)`` of ``gaps`` (s) lost. ``sigma`` is ``noise_m`` (absent if 0)."""
    from .extrema import hermite_positions

    if not rate_hz > 0 or not noise_m >= 0:
        raise TrackError(
            f"rate_hz = {rate_hz:g} and noise_m = {noise_m:g}; the rate must be > 0 and the "
            "noise >= 0"
        )
    valid = np.asarray(flight.valid)
    times = np.asarray(flight.times)[valid]
    t = np.arange(0.0, times[-1] + 1e-12, 1.0 / rate_hz)
    keep = np.ones(t.shape, bool)
    for start, end in gaps:
        keep &= ~((t >= start) & (t <= end))
    t = t[keep]
    position = np.asarray(flight.position)[valid]
    velocity = np.asarray(flight.velocity)[valid]
    exact = np.asarray(hermite_positions(times, position, velocity, t))
    noise = np.random.default_rng(seed).normal(0.0, noise_m, exact.shape)
    sigma = noise_m if noise_m > 0 else None
    source = f"synthetic ({rate_hz:g} Hz, noise {noise_m:g} m, seed {seed})"
    return track_from_arrays(t, exact + noise, sigma, source, int(np.sum(~keep)))
