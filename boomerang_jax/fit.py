"""Calibrating a flight model to an observed track: weighted least squares through the
simulator.

The free numbers are a `boomerang_jax.DesignSpace`'s variables (design numbers such as
``cl0`` or ``mass``, and release numbers such as ``speed`` or ``inclination``), each
inside its bounds. The residuals are the simulated CG position at the track's times
minus the observed one, per coordinate, over the point's ``sigma`` (unit weights where
the track gives none):

    r_3i+k = (p_k(t_i; theta) - x_ik) / sigma_i,        minimise  sum r^2 / 2.

The simulated position at ``t_i`` is the cubic Hermite interpolant
(`boomerang_jax.extrema.hermite_positions`) of a save grid four times the track's frame
rate (the solver's dense output there); after the simulated flight ends (on the ground)
it is the end point. The fit is optimistix's Levenberg-Marquardt on the unconstrained
vector ``z`` of the space (the sigmoid map keeps every value inside its bounds), its
Jacobian by forward mode through the solve (``SimulationOptions(adjoint="forward")``:
a few parameters against hundreds of residuals).

What comes out (`FitResult`), at the optimum ``theta*`` with ``J = dr/dtheta``:

- the Gauss-Newton covariance ``C = s^2 (J^T J)^-1``, scaled by the residual variance
  ``s^2 = |r|^2 / (m - p)`` (m residuals, p parameters), the standard errors
  ``sqrt(diag C)`` and the correlation matrix;
- identifiability: the singular values of ``J`` with its columns in units of each
  parameter's bound width; a right-singular direction whose 1-sigma uncertainty
  ``s / sigma_k`` exceeds `UNIDENTIFIED_WIDTH` of the box is a combination the track
  cannot determine, named by its largest components; a parameter is flagged where its
  own standard error exceeds that share of its width.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .extrema import hermite_positions
from .options import SimulationOptions
from .parameters import DesignSpace
from .track import Track
from .trajectory import simulate
from .validation import DesignError

UNIDENTIFIED_WIDTH = 0.25  # 1-sigma uncertainty over the bound width that flags a direction
GRID_PER_FRAME = 4  # save points per track frame interval
POLISH_STEPS = 5  # Gauss-Newton steps after Levenberg-Marquardt, at most
POLISH_TOLERANCE = 0.01  # ... until every step is under this share of its standard error
SINGULAR_FLOOR = 1e-12  # singular values below this share of the largest: a blind direction
TAIL_S = 0.5  # simulated past the track's last time (s)


def simulation_options(tracks, options: SimulationOptions) -> SimulationOptions:
    """``options`` for fitting ``tracks`` (a `Track` or several): forward mode,
    simulated to ``TAIL_S`` past the last track time, with a save grid `GRID_PER_FRAME`
    times the fastest track's median frame rate (at least every 10 ms)."""
    tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
    t_end = max(float(t.times[-1]) for t in tracks) + TAIL_S
    frame = min(float(np.median(np.diff(t.times))) for t in tracks)
    spacing = min(frame / GRID_PER_FRAME, 0.01)
    n_save = int(math.ceil(t_end / spacing)) + 1
    return dataclasses.replace(options, adjoint="forward", t_max=t_end, n_save=n_save)


class Layout(eqx.Module):
    """How the fitted vector is laid out over several tracks: the design numbers (the
    variables at ``shared``) once, then each track's own copy of the release numbers (at
    ``own``); with one track, the variables in their own order."""

    shared: tuple[int, ...] = eqx.field(static=True)
    own: tuple[int, ...] = eqx.field(static=True)
    n_tracks: int = eqx.field(static=True)

    @classmethod
    def of(cls, space: DesignSpace, n_tracks: int) -> "Layout":
        from .parameters import THROW_NUMBERS

        p = len(space.variables)
        if n_tracks == 1:
            return cls(tuple(range(p)), (), 1)
        release = set(THROW_NUMBERS) | {"chi"}
        own = tuple(i for i, v in enumerate(space.variables) if v.base_name in release)
        return cls(tuple(i for i in range(p) if i not in own), own, n_tracks)

    def per_track(self, z, i: int):
        """The space's vector for track ``i`` from the fitted vector ``z``."""
        n_shared, n_own = len(self.shared), len(self.own)
        full = jnp.zeros(n_shared + n_own, dtype=z.dtype)
        full = full.at[jnp.asarray(self.shared, dtype=int)].set(z[:n_shared])
        if n_own:
            mine = z[n_shared + i * n_own : n_shared + (i + 1) * n_own]
            full = full.at[jnp.asarray(self.own, dtype=int)].set(mine)
        return full

    def joint(self, per_variable) -> np.ndarray:
        """A per-variable array laid out as the fitted vector."""
        a = np.asarray(per_variable)
        return np.concatenate([a[list(self.shared)], np.tile(a[list(self.own)], self.n_tracks)])

    def names(self, names) -> tuple[str, ...]:
        """The fitted vector's names: a release number of track ``k`` as ``name@k``."""
        own = [f"{names[i]}@{k + 1}" for k in range(self.n_tracks) for i in self.own]
        return tuple([names[i] for i in self.shared] + own)


def model_positions(design, throw, options: SimulationOptions, times):
    """The simulated CG positions (m) at ``times`` (s): the Hermite interpolant of the
    save grid, the end point after the flight's end (module docstring)."""
    flight = simulate(design, throw, options)
    valid = flight.valid
    # After the end: at rest at the end point (the grid times there stay increasing).
    n = valid.shape[0]
    grid_times = jnp.where(valid, flight.times, flight.flight_time + 1e-6 * (1 + jnp.arange(n)))
    position = jnp.where(valid[:, None], flight.position, flight.end_position)
    velocity = jnp.where(valid[:, None], flight.velocity, 0.0)
    inside = jnp.asarray(times) <= flight.flight_time
    at = hermite_positions(grid_times, position, velocity, times)
    return jnp.where(inside[:, None], at, flight.end_position), flight


class FitResult(eqx.Module):
    """A fit's outcome (module docstring): values and standard errors in each variable's
    unit, keyed by name; the correlation matrix (in `names` order); the weighted
    Jacobian's singular values (columns in bound widths) and the directions the track
    cannot determine; RMS position residual (m); iterations and whether the solver
    converged; the fitted design and the first track's throw (``throws``: every track's);
    the residuals per point (m, ``(n, 3)``, the tracks one after the other, their sizes
    in ``track_points``)."""

    names: tuple[str, ...] = eqx.field(static=True)
    units: tuple[str, ...] = eqx.field(static=True)
    values: np.ndarray
    std_errors: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    unidentified: tuple[str, ...] = eqx.field(static=True)
    identifiable: np.ndarray
    rms_residual_m: float
    iterations: int
    converged: bool
    design: object
    throw: object
    throws: tuple
    residuals_m: np.ndarray
    track_points: tuple[int, ...] = eqx.field(static=True)
    initial: np.ndarray = None

    def track_residuals(self, k: int) -> np.ndarray:
        """The residuals (m, ``(n, 3)``) of track ``k`` (0-based)."""
        start = sum(self.track_points[:k])
        return self.residuals_m[start : start + self.track_points[k]]

    def as_dict(self) -> dict:
        """The ``fit.json`` record."""
        pairs = zip(self.names, self.units, strict=True)
        return {
            "parameters": {
                n: {"value": float(v), "unit": u}
                for (n, u), v in zip(pairs, self.values, strict=True)
            },
            "initial": dict(zip(self.names, map(float, self.initial), strict=True)),
            "std_errors": dict(zip(self.names, map(float, self.std_errors), strict=True)),
            "correlation": np.asarray(self.correlation).tolist(),
            "singular_values": np.asarray(self.singular_values).tolist(),
            "rms_residual_m": float(self.rms_residual_m),
            "iterations": int(self.iterations),
            "converged": bool(self.converged),
            "identifiable": dict(zip(self.names, map(bool, self.identifiable), strict=True)),
            "unidentified_combinations": list(self.unidentified),
        }


def _weights(track: Track) -> np.ndarray:
    return 1.0 / track.sigma if track.has_sigma else np.ones(track.n)


def _residuals(z, space, layout, data, options):
    """The weighted residuals (module docstring) of every track at the fitted vector
    ``z``; ``data`` per track its times, positions and weights."""
    out = []
    for i, (times, observed, weights) in enumerate(data):
        design, throw = space.build(layout.per_track(z, i))
        p, _ = model_positions(design, throw, options, times)
        out.append(((p - observed) * weights).reshape(-1))
    return jnp.concatenate(out)


@eqx.filter_jit
def _least_squares(space, layout, z0, data, options, max_steps, rtol, atol):
    """Levenberg-Marquardt from ``z0`` (compiled once per space, track shapes and
    options)."""
    solution = optx.least_squares(
        lambda z, _: _residuals(z, space, layout, data, options),
        optx.LevenbergMarquardt(rtol=rtol, atol=atol),
        z0,
        max_steps=max_steps,
        throw=False,
        options={"jac": "fwd"},
    )
    return solution.value, solution.stats["num_steps"], solution.result


@eqx.filter_jit
def _residuals_and_jacobian(space, layout, data, options, z):
    residual = lambda x: _residuals(x, space, layout, data, options)  # noqa: E731
    return residual(z), jax.jacfwd(residual)(z)


def fit(space: DesignSpace, tracks, options: SimulationOptions | None = None,
        max_steps: int = 60, rtol: float = 1e-8, atol: float = 1e-8) -> FitResult:  # fmt: skip
    """Fit ``space``'s free numbers to ``tracks`` (a `Track` or several; module
    docstring), starting from the space's base design and throw; ``options`` the flight
    model and solver settings (default: the averaged model).

    With several tracks (one boomerang, several throws) the design numbers are shared
    and each track has its own copy of the release numbers (`Layout`), all started from
    the space's base throw."""
    options = SimulationOptions(model="averaged") if options is None else options
    tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
    if not tracks:
        raise DesignError("no track to fit")
    layout = Layout.of(space, len(tracks))
    n_free = len(layout.shared) + len(layout.own) * len(tracks)
    for track in tracks:
        if track.times[0] < 0:
            raise DesignError(
                f"{track.source}: t = {track.times[0]:g} s; a track's times are from the "
                "release (t >= 0)"
            )
    n_points = sum(t.n for t in tracks)
    if 3 * n_points <= n_free:
        raise DesignError(
            f"{', '.join(t.source for t in tracks)}: {n_points} points give {3 * n_points} "
            f"residuals for {n_free} free numbers; the fit needs more"
        )
    fit_options = simulation_options(tracks, options)
    data = tuple(
        (jnp.asarray(t.times), jnp.asarray(t.positions), jnp.asarray(_weights(t))[:, None])
        for t in tracks
    )
    lower, upper = layout.joint(space.lower), layout.joint(space.upper)
    z = jnp.asarray(layout.joint(space.initial()))
    z, steps, result = _least_squares(space, layout, z, data, fit_options, max_steps, rtol, atol)
    # Levenberg-Marquardt stops when the loss stops changing, which along a long, flat
    # valley (correlated parameters) can be short of the minimum: Gauss-Newton steps
    # from there, until the step is a small fraction of the standard errors.
    for _ in range(POLISH_STEPS + 1):
        r, jac_z = _residuals_and_jacobian(space, layout, data, fit_options, z)
        r, jac_z = np.asarray(r), np.asarray(jac_z)
        step, *_ = np.linalg.lstsq(jac_z, -r, rcond=None)
        variance = float(r @ r) / max(r.size - z.size, 1)
        spread = np.sqrt(variance * np.diag(np.linalg.pinv(jac_z.T @ jac_z)))
        polished = bool(np.all(np.abs(step) <= POLISH_TOLERANCE * spread + 1e-10))
        if polished:
            break
        z = z + step
    z = np.asarray(z)
    width = upper - lower
    sigmoid = 1.0 / (1.0 + np.exp(-z))
    values = lower + width * sigmoid
    jac = jac_z / (width * sigmoid * (1.0 - sigmoid))  # dr/dtheta
    m, p = jac.shape
    variance = float(r @ r) / max(m - p, 1)
    scaled = jac * width  # columns per bound width
    _, singular, directions = np.linalg.svd(scaled, full_matrices=False)
    # A direction the residuals do not see at all (a zero singular value) has no finite
    # variance: the numbers in it get an infinite standard error, the others none of it.
    blind = singular <= SINGULAR_FLOOR * singular.max()
    inverse_square = np.where(blind, 0.0, 1.0 / np.where(blind, 1.0, singular) ** 2)
    covariance = variance * (directions.T * inverse_square) @ directions * np.outer(width, width)
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    std[np.any(np.abs(directions[blind]) > 1e-9, axis=0)] = np.inf
    finite = np.isfinite(std) & (std > 0)
    correlation = np.full(covariance.shape, np.nan)
    correlation[np.ix_(finite, finite)] = covariance[np.ix_(finite, finite)] / np.outer(
        std[finite], std[finite]
    )
    names = layout.names([v.name for v in space.variables])
    unidentified = []
    for s_k, v_k in zip(singular, directions, strict=True):
        if not math.isfinite(s_k) or s_k <= 0 or math.sqrt(variance) / s_k > UNIDENTIFIED_WIDTH:
            order = np.argsort(-np.abs(v_k))
            parts = [f"{v_k[i]:+.2f} {names[i]}" for i in order if abs(v_k[i]) > 0.3]
            unidentified.append(" ".join(parts))
    identifiable = std < UNIDENTIFIED_WIDTH * width
    scales = layout.joint([v.scale for v in space.variables])
    z_joint = jnp.asarray(z)
    flights = [space.build(layout.per_track(z_joint, i)) for i in range(len(tracks))]
    weights = np.concatenate([np.asarray(w) for _, _, w in data])
    point_residual = r.reshape(-1, 3) / weights
    return FitResult(
        names=names,
        units=tuple(layout.joint(np.array([v.unit for v in space.variables], dtype=object))),
        values=values / scales,
        std_errors=std / scales,
        correlation=correlation,
        singular_values=singular,
        unidentified=tuple(unidentified),
        identifiable=identifiable,
        rms_residual_m=float(np.sqrt(np.mean(np.sum(point_residual**2, axis=1)))),
        iterations=int(steps),
        converged=bool(result == optx.RESULTS.successful) and polished,
        design=flights[0][0],
        throw=flights[0][1],
        throws=tuple(t for _, t in flights),
        residuals_m=point_residual,
        track_points=tuple(t.n for t in tracks),
        initial=layout.joint(space.base_values()) / scales,
    )


def default_variable(name: str, base: float):
    """A `boomerang_jax.Variable` for ``name`` with bounds about its ``base`` value (SI):
    angles +-20 deg (the inclination kept inside (0.5, 89.9) deg), ``cl0`` +-0.5,
    the release height +-1 m (above 5 cm), other numbers from half to twice the base."""
    from .parameters import VARIABLES, Variable
    from .units import DEGREE

    base_name = name.split("[")[0]
    if base_name not in VARIABLES:
        raise DesignError(
            f"--free {name!r}: not a free number; allowed: {', '.join(sorted(VARIABLES))}"
        )
    if VARIABLES[base_name] == "angle":
        low, high = base / DEGREE - 20.0, base / DEGREE + 20.0
        if base_name == "inclination":
            low, high = max(low, 0.5), min(high, 89.9)
        return Variable(name, low, high, "deg")
    if base_name == "cl0":
        return Variable(name, base - 0.5, base + 0.5)
    if base_name == "release_height":
        return Variable(name, max(base - 1.0, 0.05), base + 1.0, "m")
    if not base > 0:
        raise DesignError(
            f"--free {name!r}: its base value is {base:g}; give bounds as {name}=LOW:HIGH"
        )
    return Variable(name, 0.5 * base, 2.0 * base)
