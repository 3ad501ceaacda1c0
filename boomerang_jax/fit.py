"""Calibrating a flight model to an observed track: weighted least squares through the
simulator.

The free numbers are a `boomerang_jax.DesignSpace`'s variables (design numbers such as
``cl0`` or ``mass``, and release numbers such as ``speed`` or ``inclination``), each
inside its bounds. The residuals are the simulated CG position at the track's times
minus the observed one, per coordinate, over the point's ``sigma`` (unit weights where
the track gives none; a ground track's heights weigh 0 and count as no residual):

    r_3i+k = (p_k(t_i; theta) - x_ik) / sigma_i,        minimise  sum r^2 / 2.

The simulated position at ``t_i`` is the cubic Hermite interpolant
(`boomerang_jax.extrema.hermite_positions`) of a save grid four times the track's frame
rate (the solver's dense output there); after the simulated flight ends (on the ground)
it is the end point. The fit is optimistix's Levenberg-Marquardt on the unconstrained
vector ``z`` of the space (the sigmoid map keeps every value inside its bounds), its
Jacobian by forward mode through the solve (``SimulationOptions(adjoint="forward")``:
a few parameters against hundreds of residuals).

Options (`fit`): the track's frame placed in the thrower's by fitted alignment numbers
(a heading about z and an offset: a camera's frame is never exactly the thrower's); a
robust loss (Huber or Cauchy) for tracking outliers; a multi-start from a seeded screen
(release-state fits have local minima); several tracks fitted jointly, with the design
numbers shared and the release numbers per track.

What comes out (`FitResult`), at the optimum ``theta*`` with ``J = dr/dtheta``:

- the Gauss-Newton covariance ``C = s^2 (J^T J)^-1``, scaled by the residual variance
  ``s^2 = |r|^2 / (m - p)`` (m observed coordinates, p parameters), the standard errors
  ``sqrt(diag C)`` and the correlation matrix;
- identifiability: the singular values of ``J`` with its columns in units of each
  parameter's bound width; a right-singular direction whose 1-sigma uncertainty
  ``s / sigma_k`` exceeds `UNIDENTIFIED_WIDTH` of the box is a combination the track
  cannot determine, named by its largest components; a parameter is flagged where its
  own standard error exceeds that share of its width.
"""

import dataclasses
import math
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .choices import LOSSES as LOSSES
from .choices import SCREEN_KEPT as SCREEN_KEPT
from .extrema import hermite_positions
from .options import SimulationOptions
from .parameters import ALIGNMENT_NUMBERS, THROW_NUMBERS, WIND_NUMBERS, DesignSpace, Variable
from .track import Track
from .trajectory import simulate
from .validation import DesignError

UNIDENTIFIED_WIDTH = 0.25  # 1-sigma uncertainty over the bound width that flags a direction
GRID_PER_FRAME = 4  # save points per track frame interval
MAX_SAVE_SPACING_S = 0.01  # ... and at most this far apart (s)
POLISH_STEPS = 5  # Gauss-Newton steps after Levenberg-Marquardt, at most
POLISH_TOLERANCE = 0.01  # ... until every step is under this share of its standard error
POLISH_HALVINGS = 4  # halvings of a Gauss-Newton step that raises the cost, then refused
SINGULAR_FLOOR = 1e-12  # singular values below this share of the largest: a blind direction
TAIL_S = 0.5  # simulated past the track's last time (s)
#: Robust losses' tuning constants (in sigmas), each 95% asymptotically efficient at the
#: normal distribution: P. W. Holland and R. E. Welsch, "Robust regression using
#: iteratively reweighted least-squares", Commun. Statist. A6 (1977) 813-827.
ROBUST_SCALE = {"huber": 1.345, "cauchy": 2.385}
Z_LIMIT = 30.0  # the unconstrained vector is kept inside +-Z_LIMIT (1e-13 from the bounds)
AT_BOUND = 1e-6  # a fitted number within this share of its width of a bound is at it


class FitError(DesignError):
    """A fit that cannot go on (one line: what, where, what to try)."""


def simulation_options(tracks, options: SimulationOptions) -> SimulationOptions:
    """``options`` for fitting ``tracks`` (a `Track` or several): forward mode,
    simulated to ``TAIL_S`` past the last track time, with a save grid `GRID_PER_FRAME`
    times the fastest track's median frame rate (no coarser than `MAX_SAVE_SPACING_S`)."""
    tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
    t_end = max(float(t.times[-1]) for t in tracks) + TAIL_S
    frame = min(float(np.median(np.diff(t.times))) for t in tracks)
    spacing = min(frame / GRID_PER_FRAME, MAX_SAVE_SPACING_S)
    n_save = int(math.ceil(t_end / spacing)) + 1
    return dataclasses.replace(options, adjoint="forward", t_max=t_end, n_save=n_save)


class Layout(eqx.Module):
    """How the fitted vector is laid out over several tracks: the design numbers (the
    space's variables at ``shared``) once, then each track's own copy of the release
    numbers (at ``own``), then each track's alignment numbers (``n_align`` of them);
    with one track, the space's variables in their own order, then the alignment."""

    shared: tuple[int, ...] = eqx.field(static=True)
    own: tuple[int, ...] = eqx.field(static=True)
    n_tracks: int = eqx.field(static=True)
    n_align: int = eqx.field(static=True, default=0)

    @classmethod
    def of(cls, space: DesignSpace, n_tracks: int, n_align: int = 0) -> "Layout":
        p = len(space.variables)
        if n_tracks == 1:
            return cls(tuple(range(p)), (), 1, n_align)
        release = set(THROW_NUMBERS) | set(WIND_NUMBERS) | {"chi"}
        own = tuple(i for i, v in enumerate(space.variables) if v.base_name in release)
        return cls(tuple(i for i in range(p) if i not in own), own, n_tracks, n_align)

    @property
    def size(self) -> int:
        return len(self.shared) + (len(self.own) + self.n_align) * self.n_tracks

    def per_track(self, z, i: int):
        """The space's vector for track ``i`` from the fitted vector ``z``."""
        n_shared, n_own = len(self.shared), len(self.own)
        full = jnp.zeros(n_shared + n_own, dtype=z.dtype)
        full = full.at[jnp.asarray(self.shared, dtype=int)].set(z[:n_shared])
        if n_own:
            mine = z[n_shared + i * n_own : n_shared + (i + 1) * n_own]
            full = full.at[jnp.asarray(self.own, dtype=int)].set(mine)
        return full

    def alignment(self, z, i: int):
        """Track ``i``'s alignment numbers from the fitted vector ``z``."""
        begin = len(self.shared) + len(self.own) * self.n_tracks + i * self.n_align
        return z[begin : begin + self.n_align]

    def joint(self, per_variable, per_alignment=()) -> np.ndarray:
        """Per-variable and per-alignment-number arrays laid out as the fitted vector."""
        a, b = np.asarray(per_variable), np.asarray(per_alignment)
        parts = [a[list(self.shared)], np.tile(a[list(self.own)], self.n_tracks)]
        return np.concatenate([*parts, np.tile(b, self.n_tracks)])

    def names(self, names, alignment_names=()) -> tuple[str, ...]:
        """The fitted vector's names: a per-track number of track ``k`` as ``name@k``
        (with several tracks)."""
        own = [f"{names[i]}@{k + 1}" for k in range(self.n_tracks) for i in self.own]
        if self.n_tracks == 1:
            return tuple([names[i] for i in self.shared] + list(alignment_names))
        align = [f"{n}@{k + 1}" for k in range(self.n_tracks) for n in alignment_names]
        return tuple([names[i] for i in self.shared] + own + align)


def robust_residuals(r, loss: str):
    """Residuals ``r`` (in units of their sigma) rescaled so that their squares sum to
    ``2 rho(r)`` (the square-root trick that lets a least-squares solver minimise a
    robust loss): Huber ``rho = r^2 / 2`` for ``|r| <= k``, ``k |r| - k^2 / 2`` beyond;
    Cauchy ``rho = (k^2 / 2) log(1 + (r / k)^2)``; ``k`` from `ROBUST_SCALE`."""
    if loss == "squared":
        return r
    k = ROBUST_SCALE[loss]
    size = jnp.abs(r)
    if loss == "huber":
        outside = size > k
        safe = jnp.where(outside, size, 2 * k)
        return r * jnp.where(outside, jnp.sqrt(2 * k * safe - k**2) / safe, 1.0)
    u2 = (r / k) ** 2
    small = u2 < 1e-8
    safe = jnp.where(small, 1.0, u2)
    return r * jnp.where(small, 1.0 - u2 / 4, jnp.sqrt(jnp.log1p(safe) / safe))


def to_track_frame(positions, names, values):
    """Positions (m, thrower's frame) in a track's frame: turned by ``track_heading``
    (rad) about z, then shifted by ``(track_x, track_y, track_z)`` (m); ``names`` and
    ``values`` the alignment numbers given (the others zero)."""
    by_name = dict(zip(names, values, strict=True))
    heading = by_name.get("track_heading", 0.0)
    c, s = jnp.cos(heading), jnp.sin(heading)
    x, y, z = positions[:, 0], positions[:, 1], positions[:, 2]
    offset = [by_name.get(f"track_{axis}", 0.0) for axis in "xyz"]
    return jnp.stack([c * x - s * y + offset[0], s * x + c * y + offset[1], z + offset[2]], 1)


class FitProblem(eqx.Module):
    """A fit's residual function (module docstring): the space and the alignment
    numbers' variables, the `Layout`, per track its times, positions and weights, the
    fitting options (`simulation_options`) and the loss."""

    space: DesignSpace
    alignment: tuple[Variable, ...] = eqx.field(static=True)
    layout: Layout
    data: tuple
    options: SimulationOptions
    loss: str = eqx.field(static=True)

    @classmethod
    def of(cls, space: DesignSpace, tracks, options: SimulationOptions,
           alignment=(), loss: str = "squared") -> "FitProblem":  # fmt: skip
        tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
        data = tuple(
            (jnp.asarray(t.times), jnp.asarray(np.nan_to_num(t.positions)),
             jnp.asarray(_weights(t)))
            for t in tracks
        )  # fmt: skip
        layout = Layout.of(space, len(tracks), len(alignment))
        return cls(space, tuple(alignment), layout, data, simulation_options(tracks, options),
                   loss)  # fmt: skip

    @property
    def lower(self) -> np.ndarray:
        return self.layout.joint(self.space.lower, [v.lower for v in self.alignment])

    @property
    def upper(self) -> np.ndarray:
        return self.layout.joint(self.space.upper, [v.upper for v in self.alignment])

    def residuals(self, z):
        """The weighted (and, for a robust loss, rescaled) residuals at ``z``."""
        names = [v.base_name for v in self.alignment]
        low = jnp.asarray([v.lower for v in self.alignment])
        high = jnp.asarray([v.upper for v in self.alignment])
        out = []
        for i, (times, observed, weights) in enumerate(self.data):
            design, throw = self.space.build(self.layout.per_track(z, i))
            p, _ = model_positions(design, throw, self.options, times)
            if self.alignment:
                values = low + (high - low) * jax.nn.sigmoid(self.layout.alignment(z, i))
                p = to_track_frame(p, names, values)
            out.append(((p - observed) * weights).reshape(-1))
        return robust_residuals(jnp.concatenate(out), self.loss)

    def flights(self, z) -> list:
        """Each track's ``(design, throw)`` at ``z``."""
        z = jnp.asarray(z)
        return [self.space.build(self.layout.per_track(z, i)) for i in range(len(self.data))]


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
    converged (false also where a number ends at a bound: ``at_bounds`` names them);
    the fitted design and the first track's throw (``throws``: every track's); the
    residuals per point (m, ``(n, 3)``, NaN for a ground track's heights; the tracks one
    after the other, their sizes in ``track_points``); the start's values
    (``initial``) and the ``loss``."""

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
    loss: str = eqx.field(static=True, default="squared")
    at_bounds: tuple[str, ...] = eqx.field(static=True, default=())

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
            "loss": self.loss,
            "at_bounds": list(self.at_bounds),
        }


def _weights(track: Track) -> np.ndarray:
    """Each coordinate's weight ``(n, 3)``: 1 / sigma (or 1), and 0 for the heights a
    ground track does not have."""
    per_point = 1.0 / track.sigma if track.has_sigma else np.ones(track.n)
    observed = np.array([c in track.axes for c in "xyz"], dtype=float)
    return per_point[:, None] * observed


@eqx.filter_jit
@eqx.filter_jit
def _least_squares(problem: FitProblem, z0, max_steps, rtol, atol):
    """Levenberg-Marquardt from ``z0`` (compiled once per problem's structure): the
    solution, its steps and result, and the residuals and Jacobian (materialised from
    the solver's own linearisation) where it stopped, so that the polish and the
    multi-start's comparison need no second compile of the simulator."""
    solution = optx.least_squares(
        lambda z, _: problem.residuals(z),
        optx.LevenbergMarquardt(rtol=rtol, atol=atol),
        z0,
        max_steps=max_steps,
        throw=False,
        options={"jac": "fwd"},
    )
    info = solution.state.f_info
    return (solution.value, solution.stats["num_steps"], solution.result, info.residual,
            info.jac.as_matrix())  # fmt: skip


@eqx.filter_jit
def _cost(problem: FitProblem, z):
    r = problem.residuals(z)
    return 0.5 * jnp.sum(r**2)


def _finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


@eqx.filter_jit
def _residuals_and_jacobian(problem: FitProblem, z):
    return problem.residuals(z), jax.jacfwd(problem.residuals)(z)


def _logit(fraction):
    return np.log(fraction) - np.log1p(-fraction)


def _check_alignment(alignment) -> tuple[Variable, ...]:
    alignment = tuple(alignment)
    names = [v.name for v in alignment]
    for v in alignment:
        if v.name not in ALIGNMENT_NUMBERS:
            raise DesignError(
                f"alignment number {v.name!r}; allowed: {', '.join(ALIGNMENT_NUMBERS)}"
            )
        if not v.lower < 0.0 < v.upper:
            s = v.scale
            raise DesignError(
                f"alignment number {v.name} in ({v.lower / s:g}, {v.upper / s:g}) {v.unit}: "
                "the bounds must hold 0, the start (the track in the thrower's frame)"
            )
    if len(set(names)) != len(names):
        raise DesignError(f"alignment numbers repeat: {names}")
    return alignment


def _start(problem: FitProblem, throws) -> np.ndarray:
    """The fitted vector at the space's base design, each track's starting throw (the
    space's throw where ``throws`` is None) and the track in the thrower's frame."""
    space, layout = problem.space, problem.layout
    per_track = [space.initial()] * layout.n_tracks
    if throws is not None:
        per_track = [
            DesignSpace(space.variables, space.design, t, space.section).initial() for t in throws
        ]
    align = [_logit(-v.lower / (v.upper - v.lower)) for v in problem.alignment]
    shared = np.asarray(per_track[0])[list(layout.shared)]
    own = [np.asarray(z)[list(layout.own)] for z in per_track]
    return np.concatenate([shared, *own, np.tile(np.asarray(align), layout.n_tracks)])


def gauss_newton_polish(evaluate, z):
    """Gauss-Newton steps from ``z``, until each step is under `POLISH_TOLERANCE` of its
    standard error (at most `POLISH_STEPS`). Levenberg-Marquardt stops when the loss
    stops changing, which along a long, flat valley (correlated parameters) can be
    short of the minimum. A step that raises the cost, or reaches a point where
    ``evaluate`` fails, is halved, and refused after `POLISH_HALVINGS` halvings.

    ``evaluate(z)`` gives ``(z, r, J)`` (residuals and their Jacobian) or None where
    they are not finite. Returns the last point evaluated with finite numbers (None if
    there is none) and whether the polish converged there.
    """
    last = evaluate(z)
    for i in range(POLISH_STEPS + 1):
        if last is None:
            return None, False
        z, r, jac_z = last
        step, *_ = np.linalg.lstsq(jac_z, -r, rcond=None)
        variance = float(r @ r) / max(r.size - z.size, 1)
        spread = np.sqrt(variance * np.diag(np.linalg.pinv(jac_z.T @ jac_z)))
        if np.all(np.abs(step) <= POLISH_TOLERANCE * spread + 1e-10):
            return last, True
        if i == POLISH_STEPS:
            break
        for _ in range(POLISH_HALVINGS + 1):
            trial = evaluate(np.clip(z + step, -Z_LIMIT, Z_LIMIT))
            if trial is not None and float(trial[1] @ trial[1]) <= float(r @ r):
                break
            step = 0.5 * step
        else:
            break
        last = trial
    return last, False


def fit(space: DesignSpace, tracks, options: SimulationOptions | None = None, *,
        alignment=(), loss: str = "squared", throws=None, starts: int = 0, seed: int = 0,
        max_steps: int = 60, rtol: float = 1e-8, atol: float = 1e-8,
        progress: bool = False) -> FitResult:  # fmt: skip
    """Fit ``space``'s free numbers to ``tracks`` (a `Track` or several; module
    docstring), starting from the space's base design and throw; ``options`` the flight
    model and solver settings (default: the averaged model).

    - Several tracks (one boomerang, several throws): the design numbers are shared and
      each track has its own copy of the release numbers (`Layout`), started from
      ``throws`` (one `boomerang_jax.Throw` per track) or the space's base throw.
    - ``alignment``: `boomerang_jax.Variable` objects named in
      `boomerang_jax.parameters.ALIGNMENT_NUMBERS`, fitted per track: the track's frame
      is the thrower's turned by ``track_heading`` about z and shifted by ``track_x``,
      ``track_y``, ``track_z`` (`to_track_frame`); their bounds must hold 0, the start.
    - ``loss``: ``"squared"`` (least squares), or ``"huber"`` or ``"cauchy"`` for
      tracks with outliers (`robust_residuals`; the tracks must give ``sigma``, the
      losses' scale). The standard errors then come from the rescaled residuals'
      Gauss-Newton covariance, an approximation.
    - ``starts``: multi-start. The cost is evaluated at ``starts`` points drawn
      uniformly over the bounds (NumPy, ``seed``) and at the start above, and the
      `SCREEN_KEPT` lowest are each fitted; the lowest fit is kept.
    - ``progress``: one line per stage on stderr."""
    options = SimulationOptions(model="averaged") if options is None else options
    tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
    if not tracks:
        raise DesignError("no track to fit")
    if loss not in LOSSES:
        raise DesignError(f"loss = {loss!r}; allowed: {', '.join(LOSSES)}")
    if not (isinstance(starts, int) and starts >= 0):
        raise DesignError(f"starts = {starts!r}; allowed: an integer >= 0")
    alignment = _check_alignment(alignment)
    for track in tracks:
        if track.times[0] < 0:
            raise DesignError(
                f"{track.source}: t = {track.times[0]:g} s; a track's times are from the "
                "release (t >= 0)"
            )
        if loss != "squared" and not track.has_sigma:
            raise DesignError(
                f"{track.source}: no sigma column; the {loss} loss measures residuals in "
                "sigmas: give the track's sigma (m) or use the squared loss"
            )
    if throws is not None and len(throws) != len(tracks):
        raise DesignError(f"{len(throws)} starting throws for {len(tracks)} tracks")
    problem = FitProblem.of(space, tracks, options, alignment, loss)
    n_free, n_points = problem.layout.size, sum(t.n for t in tracks)
    if 3 * n_points <= n_free:
        raise DesignError(
            f"{', '.join(t.source for t in tracks)}: {n_points} points give {3 * n_points} "
            f"residuals for {n_free} free numbers; the fit needs more"
        )

    def say(message):
        if progress:
            print(f"boomerang fit: {message}", file=sys.stderr, flush=True)

    z_start = _start(problem, throws)
    candidates = [z_start]
    if starts:
        draws = np.random.default_rng(seed).uniform(size=(starts, n_free))
        candidates += list(_logit(np.clip(draws, 1e-3, 1 - 1e-3)))
        costs = np.array([float(_cost(problem, jnp.asarray(z))) for z in candidates])
        costs = np.where(np.isfinite(costs), costs, np.inf)
        order = np.argsort(costs)[:SCREEN_KEPT]
        say(f"screened {len(candidates)} starts (seed {seed}); fitting the best "
            f"{len(order)}, costs {', '.join(f'{costs[k]:.4g}' for k in order)}")  # fmt: skip
        candidates = [candidates[k] for k in order]
    fits = []
    for k, z0 in enumerate(candidates):
        z, steps, result, r, jac_z = _least_squares(problem, jnp.asarray(z0), max_steps, rtol, atol)
        z, r, jac_z = np.asarray(z), np.asarray(r), np.asarray(jac_z)
        clipped = np.clip(z, -Z_LIMIT, Z_LIMIT)
        # the solver's residuals and Jacobian where it stopped, unless z was clipped
        known = (clipped, r, jac_z) if np.array_equal(clipped, z) and _finite(r, jac_z) else None
        cost = 0.5 * float(r @ r) if known is not None else math.inf  # as `_cost`
        say(f"fit {k + 1}/{len(candidates)}: cost {cost:.6g} after {int(steps)} steps"
            if len(candidates) > 1 else f"fit: {int(steps)} steps")  # fmt: skip
        fits.append((cost, k, clipped, int(steps), result, known))
    _, _, z, steps, result, known = min(fits, key=lambda f: (f[0], f[1]))

    def evaluate(z):
        if known is not None and np.array_equal(z, known[0]):
            return known
        r, jac_z = (np.asarray(a) for a in _residuals_and_jacobian(problem, jnp.asarray(z)))
        return (z, r, jac_z) if _finite(r, jac_z) else None

    last, polished = gauss_newton_polish(evaluate, z)
    if last is None:
        raise FitError(
            f"{', '.join(t.source for t in tracks)}: the simulated positions or their "
            "Jacobian are not finite where the fit stopped; try other starting numbers, "
            "narrower bounds or --starts"
        )
    z, r, jac_z = last
    return _result(problem, tracks, z, r, jac_z, steps, result, polished, z_start)


def _result(problem, tracks, z, r, jac_z, steps, result, polished, z_start) -> FitResult:
    """The `FitResult` at the fitted vector ``z`` (module docstring)."""
    lower, upper = problem.lower, problem.upper
    width = upper - lower
    sigmoid = 1.0 / (1.0 + np.exp(-z))
    values = lower + width * sigmoid
    at_bounds = np.minimum(sigmoid, 1.0 - sigmoid) < AT_BOUND
    jac = jac_z / (width * sigmoid * (1.0 - sigmoid))  # dr/dtheta
    weights = np.concatenate([np.asarray(w) for _, _, w in problem.data])
    m, p = int(np.count_nonzero(weights)), jac.shape[1]  # a ground track has no heights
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
    space, layout, alignment = problem.space, problem.layout, problem.alignment
    names = layout.names([v.name for v in space.variables], [v.name for v in alignment])
    unidentified = []
    for s_k, v_k in zip(singular, directions, strict=True):
        if not math.isfinite(s_k) or s_k <= 0 or math.sqrt(variance) / s_k > UNIDENTIFIED_WIDTH:
            order = np.argsort(-np.abs(v_k))
            parts = [f"{v_k[i]:+.2f} {names[i]}" for i in order if abs(v_k[i]) > 0.3]
            unidentified.append(" ".join(parts))
    identifiable = std < UNIDENTIFIED_WIDTH * width
    scales = layout.joint([v.scale for v in space.variables], [v.scale for v in alignment])
    units = np.array([v.unit for v in space.variables], dtype=object)
    flights = problem.flights(z)
    seen = weights > 0
    point_residual = np.where(seen, r.reshape(-1, 3) / np.where(seen, weights, 1.0), np.nan)
    return FitResult(
        names=names,
        units=tuple(layout.joint(units, np.array([v.unit for v in alignment], dtype=object))),
        values=values / scales,
        std_errors=std / scales,
        correlation=correlation,
        singular_values=singular,
        unidentified=tuple(unidentified),
        identifiable=identifiable,
        rms_residual_m=float(np.sqrt(np.mean(np.nansum(point_residual**2, axis=1)))),
        iterations=int(steps),
        converged=bool(result == optx.RESULTS.successful) and polished and not at_bounds.any(),
        design=flights[0][0],
        throw=flights[0][1],
        throws=tuple(t for _, t in flights),
        residuals_m=point_residual,
        track_points=tuple(t.n for t in tracks),
        initial=(lower + width / (1.0 + np.exp(-z_start))) / scales,
        loss=problem.loss,
        at_bounds=tuple(n for n, b in zip(names, at_bounds, strict=True) if b),
    )


def default_variable(name: str, base: float):
    """A `boomerang_jax.Variable` for ``name`` with bounds about its ``base`` value (SI):
    angles +-20 deg (the inclination kept inside (0.5, 89.9) deg), ``cl0`` +-0.5,
    the release height +-1 m (above 5 cm), the wind's components +-5 m/s, a track's
    offset +-2 m, other numbers from half to twice the base."""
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
    if base_name in WIND_NUMBERS:
        return Variable(name, base - 5.0, base + 5.0, "m/s")
    if base_name in ("track_x", "track_y", "track_z"):
        return Variable(name, base - 2.0, base + 2.0, "m")
    if not base > 0:
        raise DesignError(
            f"--free {name!r}: its base value is {base:g}; give bounds as {name}=LOW:HIGH"
        )
    return Variable(name, 0.5 * base, 2.0 * base)
