"""Reverse-mode gradients of an adaptive solve by replaying its accepted steps.

diffrax's `RecursiveCheckpointAdjoint` differentiates its whole integration loop: the
loop carry, the step-size bookkeeping, the save buffers and, for its Runge-Kutta
solvers, a nested stage loop, in every step. `ReplayAdjoint` instead records what the
forward solve did (the accepted steps' end states and times, `SaveAt(steps=True)`, and
the last step's end, which an event replaces by the event point) and, backward, runs
the VJP of each step map ``y_{i+1} = Phi(y_i, t_i, t_{i+1}, args)`` from the last step
to the first, with the step times held fixed, as diffrax holds them (its step-size
controller is under ``stop_gradient``). It is the same derivative of the same discrete
solve, so the gradients equal diffrax's to rounding (tests/test_simulate.py).

The outputs it differentiates are the ones the simulator needs:

- states at given save times: each is the interpolant of the step that holds it,
  linear in that step's dense output, so its cotangent enters that step's dense-output
  cotangent; a save time itself may depend on the parameters (the interpolant's slope
  gives its cotangent);
- the leading ``step_size`` components of the state at the end of every accepted step
  (the solution's own nodes, for outcomes that must not depend on a save grid): each
  is the end state of its step, so its cotangent joins that step's end-state cotangent
  (the last entry is the end point, below);
- the end time and state. With a terminating event located by a root finder the end
  time ``t*`` solves ``c(t*, y(t*), args) = 0`` on the last step's interpolant, and its
  cotangent is carried by the implicit function theorem:
  ``dt* = -(dc/dy dy + dc/dargs dargs) / (dc/dt + dc/dy y')``.

Outputs nobody differentiates cost nothing (``symbolic_zeros``: a landing-point
gradient skips the save grid). Per step, the VJP is taken w.r.t. the start state and
each stage's field value only; the parameter cotangent is then one vmapped VJP of the
vector field over the stage points of a chunk of steps, and with a first-same-as-last
tableau the last stage is not differentiated twice: it is the next step's first.

`ReplayAdjoint.solve` is a `jax.custom_vjp` function of ``(args, y0, moving_ts)``; it
works under ``jax.jit`` and ``jax.vmap`` (the backward loop then runs to the longest
flight in the batch). Forward mode (``jax.jvp``) is not defined for it: use diffrax's
`ForwardMode` for that.
"""

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import NamedTuple

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx
from jax.custom_derivatives import SymbolicZero
from jaxtyping import PyTree

from . import solvers


class ReplayOutput(eqx.Module):
    """What a replayed solve returns: the states at the fixed and at the moving save
    times (``inf`` after the end), the accepted steps' end times and the leading
    ``step_size`` components of their end states (``inf`` after the last step, whose end
    is the end point), the end time and state, which event ended the solve (one flag per
    condition), diffrax's result and the number of steps taken."""

    fixed_ys: tuple
    moving_ys: tuple
    step_ts: jax.Array
    step_ys: jax.Array
    end_time: jax.Array
    end_state: jax.Array
    event_mask: tuple
    result: dfx.RESULTS
    steps: jax.Array


class _StepEndRecorder(dfx.AbstractAdaptiveSolver, dfx.AbstractWrappedSolver):
    """``solver``, with the end time of its last accepted step kept in the solver state:
    with a terminating event diffrax reports the event time, and the replay needs the
    step the event's interpolant came from."""

    solver: dfx.AbstractAdaptiveSolver

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):
        return self.solver.interpolation_cls

    def order(self, terms):
        return self.solver.order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    def init(self, terms, t0, t1, y0, args):
        return self.solver.init(terms, t0, t1, y0, args), jnp.asarray(t0, dtype=float)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        y1, error, dense, state, result = self.solver.step(
            terms, t0, t1, y0, args, solver_state[0], made_jump
        )
        return y1, error, dense, (state, jnp.asarray(t1, dtype=float)), result

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)


def _zeros_like_tree(tree):
    return jtu.tree_map(jnp.zeros_like, tree)


def _add(a, b):
    return jtu.tree_map(jnp.add, a, b)


def _cumulative_outer(weights, y_bar):
    """``C[m] = sum_{k < m} weights[k] (x) y_bar[k]`` for each leaf of ``weights`` (points
    along the first axis), with a leading zero row: the sum over points ``lo..hi-1`` is
    ``C[hi] - C[lo]``."""

    def leaf(w):
        shape = y_bar.shape[:1] + (1,) * (w.ndim - 1) + y_bar.shape[1:]
        terms = w[..., None] * y_bar.reshape(shape)
        return jnp.concatenate([jnp.zeros_like(terms[:1]), jnp.cumsum(terms, axis=0)])

    return jtu.tree_map(leaf, weights)


def _instantiate(cotangent, like):
    """A `SymbolicZero` cotangent as zeros shaped like the primal ``like``."""
    return jnp.zeros_like(like) if isinstance(cotangent, SymbolicZero) else cotangent


def _value(x):
    """The primal of a `jax.custom_vjp` ``symbolic_zeros`` argument."""
    return x.value if isinstance(x, jax.custom_derivatives.CustomVJPPrimal) else x


@dataclasses.dataclass(frozen=True, eq=False)
class _Problem:
    """The static problem of a replayed solve (`ReplayAdjoint.solve`'s arguments other
    than ``args, y0, moving_ts``, and the chunk size): the `jax.custom_vjp` function
    takes it as a non-differentiated argument. Not a pytree, so what its functions close
    over stays out of sight of JAX's checks, as in a closure."""

    term: dfx.ODETerm
    solver: dfx.AbstractAdaptiveSolver
    tableau: dfx.ButcherTableau
    t_max: float
    dt0: float
    controller: dfx.AbstractStepSizeController
    conditions: tuple
    root_finder: optx.AbstractRootFinder
    max_steps: int
    fixed_ts: tuple
    step_size: int
    chunk: int

    @property
    def stages(self) -> int:
        """How many stage fields each step's VJP perturbs (first-same-as-last: not the
        last, which is the next step's first)."""
        return len(self.tableau.c) + (0 if self.tableau.fsal else 1)


class _Tape(NamedTuple):
    """What the backward step loop reads: the parameters, the accepted steps' boundary
    times and start states, their number ``n`` and the last one's index, and the output
    cotangents on the steps' dense outputs (the end point's on the last step, the step
    ends', the save points' cumulative sums)."""

    args: PyTree
    times: jax.Array
    starts: jax.Array
    n: jax.Array
    last: jax.Array
    end_bar: dict
    step_bar: jax.Array | None
    sums: tuple


def _leading(size, t, y, args):
    """The leading ``size`` components of the state."""
    return y[:size]


def _whole(t, y, args):
    """The whole state."""
    return y


def _diffeqsolve(problem, args, y0, moving_ts, record):
    """The forward solve, saving at the fixed and moving times, every accepted step and
    the end; ``record`` keeps the whole state at each step and the last step's end."""
    subs = [dfx.SubSaveAt(ts=ts) for ts in problem.fixed_ts + tuple(moving_ts)]
    # Recording keeps the whole state at each step (the backward pass starts each
    # step from it) and reads the leading components off it.
    fn = _whole if record else functools.partial(_leading, problem.step_size)
    subs += [dfx.SubSaveAt(steps=True, fn=fn)]
    subs += [dfx.SubSaveAt(t1=True)]
    solver = _StepEndRecorder(problem.solver) if record else problem.solver
    # Each condition fires when it crosses from positive to zero (`boomerang_jax.events`).
    event = dfx.Event(problem.conditions, root_finder=problem.root_finder, direction=False)
    return dfx.diffeqsolve(
        problem.term, solver, t0=0.0, t1=problem.t_max, dt0=problem.dt0, y0=y0, args=args,
        stepsize_controller=problem.controller, event=event,
        saveat=dfx.SaveAt(subs=subs, solver_state=record), max_steps=problem.max_steps,
        throw=False,
    )  # fmt: skip


def _output(problem, sol, n_moving):
    """The `ReplayOutput` of a forward solve with ``n_moving`` moving save-time arrays."""
    n_fixed = len(problem.fixed_ts)
    return ReplayOutput(
        fixed_ys=tuple(sol.ys[:n_fixed]),
        moving_ys=tuple(sol.ys[n_fixed : n_fixed + n_moving]),
        step_ts=sol.ts[-2],
        step_ys=sol.ys[-2][:, : problem.step_size],
        end_time=sol.ts[-1][-1],
        end_state=sol.ys[-1][-1],
        event_mask=tuple(sol.event_mask),
        result=sol.result,
        steps=sol.stats["num_steps"],
    )


def _evaluate(problem, info, t0, t1, t):
    """The step ``[t0, t1]``'s interpolant, from its dense output ``info``, at ``t``."""
    return problem.solver.interpolation_cls(t0=t0, t1=t1, **info).evaluate(t)


def _step_dense(problem, y, args, t0, t1, perturbation=None, last_field=True):
    """The step's dense output (and its stage points) from its start state, each stage's
    field value plus ``perturbation[j]`` where given."""

    def field(t, y, j):
        f = problem.term.vf(t, y, args)
        return f if perturbation is None else f + perturbation[j]

    dt = t1 - t0
    y1, _, ks, _, points = solvers.runge_kutta_stages(
        problem.tableau, field, lambda f: f * dt, t0, t1, y, last_field=last_field
    )
    return dict(y0=y, y1=y1, k=jnp.stack(ks)), points


def _weights(problem, t0, t1, t, template):
    """The interpolant at ``t`` as weights on the step's dense output (it is linear
    in it, and the same for every component of the flat state)."""
    zeros = jtu.tree_map(lambda x: jnp.zeros(x.shape[:-1]), template)
    return jax.grad(lambda info: _evaluate(problem, info, t0, t1, t))(zeros)


def _step_of(times, last, t):
    """The index of the accepted step holding time ``t`` (clipped to ``0..last``)."""
    return jnp.clip(jnp.searchsorted(times, t, side="left") - 1, 0, last)


@functools.partial(jax.custom_vjp, nondiff_argnums=(0,))
def _replay(problem, args, y0, moving_ts):
    """The solve of ``problem`` as a `ReplayOutput`, with the replay adjoint."""
    return _output(problem, _diffeqsolve(problem, args, y0, moving_ts, False), len(moving_ts))


def _replay_forward(problem, args, y0, moving_ts):
    """The recording solve: its output, and the residuals the backward pass replays (the
    accepted steps' boundary times, ``inf`` after the last, and start states)."""
    args, y0, moving_ts = (jtu.tree_map(_value, x) for x in (args, y0, moving_ts))
    sol = _diffeqsolve(problem, args, y0, moving_ts, True)
    out = _output(problem, sol, len(moving_ts))
    n = sol.stats["num_accepted_steps"]
    # Step boundaries and start states of the accepted steps: the recorded steps end
    # in the event (or the end) point, so the last step's end comes from the solver.
    step_ys, step_ts = sol.ys[-2], sol.ts[-2]
    times = jnp.concatenate([jnp.zeros(1), step_ts]).at[n].set(sol.solver_state[1])
    times = jnp.where(jnp.arange(problem.max_steps + 1) <= n, times, jnp.inf)
    starts = jnp.concatenate([y0[None], step_ys[:-1]])
    return out, (args, moving_ts, out, times, starts, n)


def _step_end_cotangents(problem, cotangent, out, last):
    """The end state's cotangent, with the last step end's, and the other step ends'
    cotangents on their steps' end states (``None`` if not differentiated)."""
    step_size, max_steps = problem.step_size, problem.max_steps
    y_end_bar = _instantiate(cotangent.end_state, out.end_state)
    step_bar = None
    if not isinstance(cotangent.step_ys, SymbolicZero):
        y_end_bar = y_end_bar.at[:step_size].add(cotangent.step_ys[last])
        step_bar = jnp.zeros((max_steps,) + y_end_bar.shape)
        step_bar = step_bar.at[:, :step_size].set(cotangent.step_ys)
        step_bar = jnp.where((jnp.arange(max_steps) < last)[:, None], step_bar, 0.0)
    return y_end_bar, step_bar


def _save_point_sums(problem, cotangent, moving_ts, out, times, last, info_last):
    """Per save-time array, the cumulative sums of its points' cotangents on their steps'
    dense outputs and each step's ``lo, hi`` range in them (points are sorted in time, so
    a step's are contiguous)."""
    sums = []
    steps = jnp.arange(problem.max_steps)
    all_ts = problem.fixed_ts + tuple(moving_ts)
    all_bars = tuple(cotangent.fixed_ys) + tuple(cotangent.moving_ys)
    for ts, y_bar in zip(all_ts, all_bars, strict=True):
        if isinstance(y_bar, SymbolicZero):
            continue
        ts = jnp.asarray(ts)
        y_bar = jnp.where((ts <= out.end_time)[:, None], y_bar, 0.0)  # inf after the end
        index = _step_of(times, last, ts)
        w = jax.vmap(functools.partial(_weights, problem), in_axes=(0, 0, 0, None))(
            times[index], times[index + 1], ts, info_last
        )
        cumulative = _cumulative_outer(w, y_bar)
        lo = jnp.searchsorted(index, steps, side="left")
        hi = jnp.searchsorted(index, steps, side="right")
        sums.append((cumulative, lo, hi))
    return tuple(sums)


def _interpolant_slope(problem, args, times, starts, t, i):
    """The time derivative of step ``i``'s interpolant at ``t`` (the step recomputed)."""
    info, _ = _step_dense(problem, starts[i], args, times[i], times[i + 1])
    return jax.jvp(lambda s: _evaluate(problem, info, times[i], times[i + 1], s), (t,), (1.0,))[1]


def _moving_time_cotangents(problem, cotangent, moving_ts, out, args, times, starts, last):
    """The moving save times' cotangents: the interpolant's slope at each, dotted with
    its state's cotangent (zero after the end)."""
    ts_bar = []
    slope = functools.partial(_interpolant_slope, problem, args, times, starts)
    for ts, y_bar in zip(moving_ts, cotangent.moving_ys, strict=True):
        if isinstance(y_bar, SymbolicZero):
            ts_bar.append(jnp.zeros_like(ts))
            continue
        rates = jax.vmap(slope)(ts, _step_of(times, last, ts))
        ts_bar.append(jnp.where(ts <= out.end_time, jnp.sum(rates * y_bar, axis=-1), 0.0))
    return tuple(ts_bar)


def _end_point_cotangent(problem, out, args, t0, t1, info_last, y_end_bar, time_end_bar):
    """The end point's cotangent on the last step's dense output, and on ``args``: at an
    event, its time ``t*`` (``c(t*, y(t*), args) = 0``) by the implicit function theorem;
    else the end state is the step's end."""
    fired = jnp.stack(out.event_mask)
    event_happened = jnp.any(fired)
    _, pullback = jax.vjp(
        lambda info, s: _evaluate(problem, info, t0, t1, s), info_last, out.end_time
    )
    info_end_bar, t_from_y = pullback(y_end_bar)
    time_bar = time_end_bar + t_from_y

    def condition(info, t, a):
        y = _evaluate(problem, info, t0, t1, t)
        values = jnp.stack([c(t, y, a) for c in problem.conditions])
        return jnp.sum(jnp.where(fired, values, 0.0))

    _, slope = jax.jvp(lambda s: condition(info_last, s, args), (out.end_time,), (1.0,))
    multiplier = -time_bar / jnp.where(event_happened, slope, 1.0)
    _, pullback = jax.vjp(lambda info, a: condition(info, out.end_time, a), info_last, args)
    info_event_bar, args_bar = pullback(jnp.where(event_happened, multiplier, 0.0))
    no_event_bar = dict(_zeros_like_tree(info_last), y1=y_end_bar)
    end_bar = jtu.tree_map(
        lambda a, b, c: jnp.where(event_happened, a + b, c),
        info_end_bar, info_event_bar, no_event_bar,
    )  # fmt: skip
    return end_bar, args_bar


def _dense_bar(tape, i):
    """The outputs' cotangent on step ``i``'s dense output."""
    bar = jtu.tree_map(lambda x: jnp.where(i == tape.last, x, 0.0), tape.end_bar)
    if tape.step_bar is not None:
        bar = dict(bar, y1=bar["y1"] + tape.step_bar[i])
    for cumulative, lo, hi in tape.sums:
        bar = _add(bar, jtu.tree_map(lambda c, lo=lo, hi=hi: c[hi[i]] - c[lo[i]], cumulative))
    return bar


def _fsal_end(problem, tape, info_last, args_bar):
    """First-same-as-last: the last step's last stage is the field at its end point, not
    the next step's first; its cotangent joins the end state's and the parameters'."""
    times, last = tape.times, tape.last
    dt = times[last + 1] - times[last]
    _, pullback = jax.vjp(
        lambda y, a: problem.term.vf(times[last + 1], y, a), info_last["y1"], tape.args
    )
    dy, da = pullback(dt * _dense_bar(tape, last)["k"][-1])
    end_bar = dict(tape.end_bar, y1=tape.end_bar["y1"] + dy)
    return tape._replace(end_bar=end_bar), _add(args_bar, da)


def _fsal_carried(tape, i, k_bar):
    """First-same-as-last: step ``i``'s stage cotangents without its last stage, the
    previous step's last stage (this step's first, rescaled to this step) added."""
    times = tape.times
    previous = jnp.maximum(i - 1, 0)
    ratio = (times[previous + 1] - times[previous]) / (times[i + 1] - times[i])
    carried = jnp.where(i > 0, ratio, 0.0) * _dense_bar(tape, previous)["k"][-1]
    return k_bar[:-1].at[0].add(carried)


def _step_backward(problem, tape, j, carry):
    """The ``j``-th step from the end: the VJP of its map (times fixed) w.r.t. its start
    state and its stage fields, the stage points and field cotangents kept in the chunk."""
    y_bar, points, field_bars = carry
    times = tape.times
    i = jnp.maximum(tape.n - 1 - j, 0)
    valid = j < tape.n
    bar = _dense_bar(tape, i)
    reuse = problem.tableau.fsal
    k_bar = _fsal_carried(tape, i, bar["k"]) if reuse else bar["k"]
    perturbation = jnp.zeros((problem.stages,) + tape.starts.shape[1:])

    def dense(y, e):
        info, points = _step_dense(problem, y, tape.args, times[i], times[i + 1], e, not reuse)
        return (info["y1"], info["k"]), points

    _, pullback, step_points = jax.vjp(dense, tape.starts[i], perturbation, has_aux=True)
    dy, field_bar = pullback((y_bar + bar["y1"], k_bar))
    slot = j % problem.chunk
    t_stage = jnp.stack([t for t, _ in step_points])
    y_stage = jnp.stack([y for _, y in step_points])
    points = (points[0].at[slot].set(t_stage), points[1].at[slot].set(y_stage))
    field_bars = field_bars.at[slot].set(jnp.where(valid, field_bar, 0.0))
    return jnp.where(valid, dy + bar["y0"], y_bar), points, field_bars


def _chunk_backward(problem, tape, c, carry):
    """Chunk ``c`` of ``chunk`` steps backward, then the parameter cotangent of its stage
    fields by one VJP of the vector field vmapped over their points."""
    y_bar, a_bar = carry
    chunk, stages = problem.chunk, problem.stages
    points = (jnp.zeros((chunk, stages)), jnp.zeros((chunk, stages) + tape.starts.shape[1:]))
    y_bar, (t_stage, y_stage), field_bars = jax.lax.fori_loop(
        c * chunk, (c + 1) * chunk, functools.partial(_step_backward, problem, tape),
        (y_bar, points, jnp.zeros_like(points[1])),
    )  # fmt: skip
    field = jax.vmap(jax.vmap(problem.term.vf, in_axes=(0, 0, None)), in_axes=(0, 0, None))
    _, pullback = jax.vjp(lambda a: field(t_stage, y_stage, a), tape.args)
    (da,) = pullback(field_bars)
    return y_bar, _add(a_bar, da)


def _replay_backward(problem, residuals, cotangent):
    """The cotangents of ``args, y0, moving_ts`` from the outputs': the end point's and
    the save points' on the steps' dense outputs, then the steps backward, last first."""
    args, moving_ts, out, times, starts, n = residuals
    last = jnp.maximum(n - 1, 0)
    y_end_bar, step_bar = _step_end_cotangents(problem, cotangent, out, last)
    time_end_bar = _instantiate(cotangent.end_time, out.end_time)
    t0, t1 = times[last], times[last + 1]
    info_last, _ = _step_dense(problem, starts[last], args, t0, t1)
    sums = _save_point_sums(problem, cotangent, moving_ts, out, times, last, info_last)
    ts_bar = _moving_time_cotangents(problem, cotangent, moving_ts, out, args, times, starts, last)
    end_bar, args_bar = _end_point_cotangent(
        problem, out, args, t0, t1, info_last, y_end_bar, time_end_bar
    )
    tape = _Tape(args, times, starts, n, last, end_bar, step_bar, sums)
    if problem.tableau.fsal:
        tape, args_bar = _fsal_end(problem, tape, info_last, args_bar)
    chunks = (n + problem.chunk - 1) // problem.chunk
    y0_bar, args_bar = jax.lax.fori_loop(
        0, chunks, functools.partial(_chunk_backward, problem, tape),
        (jnp.zeros_like(y_end_bar), args_bar),
    )  # fmt: skip
    return args_bar, y0_bar, ts_bar


_replay.defvjp(_replay_forward, _replay_backward, symbolic_zeros=True)


class ReplayAdjoint(eqx.Module):
    """Reverse-mode gradients of an adaptive solve by replaying its accepted steps (the
    module docstring). ``chunk``: how many steps' stage points share one batched VJP of
    the vector field for the parameter cotangent."""

    chunk: int = eqx.field(static=True, default=32)

    def solve(
        self,
        term: dfx.ODETerm,
        solver,
        tableau,
        *,
        t_max: float,
        dt0: float,
        controller,
        conditions: Sequence[Callable],
        root_finder,
        max_steps: int,
        fixed_ts: Sequence[np.ndarray] = (),
        step_size: int = 0,
        args,
        y0,
        moving_ts,
    ) -> ReplayOutput:
        """Integrate ``dy/dt = term.vf(t, y, args)`` (flat state ``y``) from ``y0`` at 0
        to ``t_max``, stopping at the first root of any of ``conditions`` (each
        ``c(t, y, args, **kwargs)``, as in `diffrax.Event`), differentiable w.r.t.
        ``args``, ``y0`` and ``moving_ts``.

        ``fixed_ts``: constant save times (NumPy arrays, increasing); ``moving_ts`` (a
        tuple of increasing arrays) may depend on what is differentiated; ``step_size``:
        how many leading state components are kept at the end of every accepted step.
        ``solver`` integrates; ``tableau`` is its Butcher tableau (the backward pass writes
        its stages out with `boomerang_jax.solvers.runge_kutta_stages`).
        """
        problem = _Problem(
            term=term, solver=solver, tableau=tableau, t_max=t_max, dt0=dt0,
            controller=controller, conditions=tuple(conditions), root_finder=root_finder,
            max_steps=max_steps, fixed_ts=tuple(np.asarray(ts, dtype=float) for ts in fixed_ts),
            step_size=step_size, chunk=self.chunk,
        )  # fmt: skip
        return _replay(problem, args, y0, tuple(moving_ts))
