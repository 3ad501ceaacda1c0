"""Reverse-mode gradients of an adaptive solve by replaying its accepted steps.

diffrax's `RecursiveCheckpointAdjoint` differentiates its whole integration loop: the
loop carry, the step-size bookkeeping, the save buffers and, for its Runge-Kutta
solvers, a nested stage loop, in every step. For a small vector field that costs far
more than the steps themselves (`experiments/benchmark.py`'s per-step rows, README
Speed). This adjoint records what the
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
vector field over the stage points of a chunk of steps (batched, a field costs a
fraction of a single call), and with a first-same-as-last tableau the last stage is
not differentiated twice: it is the next step's first.

`solve` is a `jax.custom_vjp` function; it works under ``jax.vmap`` (the backward loop
then runs to the longest flight in the batch). Forward mode (``jax.jvp``) is not
defined for it: use diffrax's `ForwardMode` for that.
"""

from collections.abc import Callable, Sequence

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jax.custom_derivatives import SymbolicZero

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
    result: object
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


def replay_solver(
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
    chunk: int = 32,
):
    """A function ``solve(args, y0, moving_ts) -> ReplayOutput`` integrating
    ``dy/dt = term.vf(t, y, args)`` (flat state ``y``) from 0 to ``t_max``, stopping at
    the first root of any of ``conditions`` (each ``c(t, y, args, **kwargs)``, as in
    `diffrax.Event`), with the replay adjoint of the module docstring.

    ``fixed_ts``: constant save times (NumPy arrays, increasing); ``moving_ts`` (a tuple
    of increasing arrays) may depend on what is differentiated; ``step_size``: how many
    leading state components are kept at the end of every accepted step. ``solver`` integrates;
    ``tableau`` is its Butcher tableau (the backward pass writes its stages out with
    `boomerang_jax.solvers.runge_kutta_stages`). Backward, each step's VJP is taken
    w.r.t. its start state and a perturbation of each stage's field value, which gives
    the stages' field cotangents; the parameter cotangent is then one vmapped VJP of the
    vector field over the stage points of ``chunk`` steps at a time (a batched field
    costs a fraction of ``chunk`` single ones).
    """
    event = dfx.Event(tuple(conditions), root_finder=root_finder)
    interpolation_cls = solver.interpolation_cls
    fixed_ts = tuple(np.asarray(ts, dtype=float) for ts in fixed_ts)

    def leading(t, y, args):
        return y[:step_size]

    def whole(t, y, args):
        return y

    def diffeqsolve(args, y0, moving_ts, record):
        subs = [dfx.SubSaveAt(ts=ts) for ts in fixed_ts + tuple(moving_ts)]
        # Recording keeps the whole state at each step (the backward pass starts each
        # step from it) and reads the leading components off it.
        subs += [dfx.SubSaveAt(steps=True, fn=whole if record else leading)]
        subs += [dfx.SubSaveAt(t1=True)]
        return dfx.diffeqsolve(
            term, _StepEndRecorder(solver) if record else solver, t0=0.0, t1=t_max,
            dt0=dt0, y0=y0, args=args, stepsize_controller=controller, event=event,
            saveat=dfx.SaveAt(subs=subs, solver_state=record), max_steps=max_steps,
            throw=False,
        )  # fmt: skip

    def output(sol, n_moving):
        n_fixed = len(fixed_ts)
        return ReplayOutput(
            fixed_ys=tuple(sol.ys[:n_fixed]),
            moving_ys=tuple(sol.ys[n_fixed : n_fixed + n_moving]),
            step_ts=sol.ts[-2],
            step_ys=sol.ys[-2][:, :step_size],
            end_time=sol.ts[-1][-1],
            end_state=sol.ys[-1][-1],
            event_mask=tuple(sol.event_mask),
            result=sol.result,
            steps=sol.stats["num_steps"],
        )

    def evaluate(info, t0, t1, t):
        return interpolation_cls(t0=t0, t1=t1, **info).evaluate(t)

    def step_dense(y, args, t0, t1, perturbation=None, last_field=True):
        """The step's dense output (and its stage points) from its start state."""

        def field(t, y, j):
            f = term.vf(t, y, args)
            return f if perturbation is None else f + perturbation[j]

        dt = t1 - t0
        y1, _, ks, _, points = solvers.runge_kutta_stages(
            tableau, field, lambda f: f * dt, t0, t1, y, last_field=last_field
        )
        return dict(y0=y, y1=y1, k=jnp.stack(ks)), points

    @jax.custom_vjp
    def solve(args, y0, moving_ts):
        return output(diffeqsolve(args, y0, moving_ts, record=False), len(moving_ts))

    def solve_forward(args, y0, moving_ts):
        args, y0, moving_ts = (jtu.tree_map(_value, x) for x in (args, y0, moving_ts))
        sol = diffeqsolve(args, y0, moving_ts, record=True)
        out = output(sol, len(moving_ts))
        n = sol.stats["num_accepted_steps"]
        # Step boundaries and start states of the accepted steps: the recorded steps end
        # in the event (or the end) point, so the last step's end comes from the solver.
        step_ys, step_ts = sol.ys[-2], sol.ts[-2]
        times = jnp.concatenate([jnp.zeros(1), step_ts]).at[n].set(sol.solver_state[1])
        times = jnp.where(jnp.arange(max_steps + 1) <= n, times, jnp.inf)
        starts = jnp.concatenate([y0[None], step_ys[:-1]])
        return out, (args, moving_ts, out, times, starts, n)

    def weights(t0, t1, t, template):
        """The interpolant at ``t`` as weights on the step's dense output (it is linear
        in it, and the same for every component of the flat state)."""
        zeros = jtu.tree_map(lambda x: jnp.zeros(x.shape[:-1]), template)
        return jax.grad(lambda info: evaluate(info, t0, t1, t))(zeros)

    def solve_backward(residuals, cotangent):
        args, moving_ts, out, times, starts, n = residuals
        last = jnp.maximum(n - 1, 0)
        y_end_bar = _instantiate(cotangent.end_state, out.end_state)
        # Step ends: the last one is the end point, the others their steps' end states.
        step_bar = None
        if not isinstance(cotangent.step_ys, SymbolicZero):
            y_end_bar = y_end_bar.at[:step_size].add(cotangent.step_ys[last])
            step_bar = jnp.zeros((max_steps,) + y_end_bar.shape)
            step_bar = step_bar.at[:, :step_size].set(cotangent.step_ys)
            step_bar = jnp.where((jnp.arange(max_steps) < last)[:, None], step_bar, 0.0)
        time_end_bar = _instantiate(cotangent.end_time, out.end_time)

        t0, t1 = times[last], times[last + 1]
        info_last, _ = step_dense(starts[last], args, t0, t1)

        def step_of(t):
            return jnp.clip(jnp.searchsorted(times, t, side="left") - 1, 0, last)

        # Save points: per step, the sum of their cotangents on its dense output, read
        # off cumulative sums (points are sorted in time, so a step's are contiguous).
        sums = []
        steps = jnp.arange(max_steps)
        all_ts = fixed_ts + tuple(moving_ts)
        all_bars = tuple(cotangent.fixed_ys) + tuple(cotangent.moving_ys)
        for ts, y_bar in zip(all_ts, all_bars, strict=True):
            if isinstance(y_bar, SymbolicZero):
                continue
            ts = jnp.asarray(ts)
            y_bar = jnp.where((ts <= out.end_time)[:, None], y_bar, 0.0)  # inf after the end
            index = step_of(ts)
            w = jax.vmap(weights, in_axes=(0, 0, 0, None))(
                times[index], times[index + 1], ts, info_last
            )
            cumulative = _cumulative_outer(w, y_bar)
            lo = jnp.searchsorted(index, steps, side="left")
            hi = jnp.searchsorted(index, steps, side="right")
            sums.append((cumulative, lo, hi))

        # Moving save times: the interpolant's slope there (its step recomputed).
        ts_bar = []
        for ts, y_bar in zip(moving_ts, cotangent.moving_ys, strict=True):
            if isinstance(y_bar, SymbolicZero):
                ts_bar.append(jnp.zeros_like(ts))
                continue

            def slope(t, i):
                info, _ = step_dense(starts[i], args, times[i], times[i + 1])
                return jax.jvp(lambda s: evaluate(info, times[i], times[i + 1], s), (t,), (1.0,))[1]

            rates = jax.vmap(slope)(ts, step_of(ts))
            ts_bar.append(jnp.where(ts <= out.end_time, jnp.sum(rates * y_bar, axis=-1), 0.0))

        # End point: on the last step's interpolant at the event time, or its end.
        fired = jnp.stack(out.event_mask)
        event_happened = jnp.any(fired)
        _, pullback = jax.vjp(lambda info, s: evaluate(info, t0, t1, s), info_last, out.end_time)
        info_end_bar, t_from_y = pullback(y_end_bar)
        time_bar = time_end_bar + t_from_y

        def condition(info, t, a):
            y = evaluate(info, t0, t1, t)
            values = jnp.stack([c(t, y, a) for c in conditions])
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

        # Backward through the steps, each step's map differentiated with its times fixed
        # (w.r.t. its start state and each stage's field value), ``chunk`` steps at a time;
        # then the parameter cotangent of the chunk's stage fields, batched.
        # First-same-as-last: a step's last stage is the next step's first (the field at
        # the same point), so each step is differentiated without it and its cotangent
        # joins the next step's first stage (the last step's, below the loop).
        reuse = tableau.fsal
        stages = len(tableau.c) + (0 if reuse else 1)
        perturbation = jnp.zeros((stages,) + y_end_bar.shape)

        def dense_bar_of(i):
            bar = jtu.tree_map(lambda x: jnp.where(i == last, x, 0.0), end_bar)
            if step_bar is not None:
                bar = dict(bar, y1=bar["y1"] + step_bar[i])
            for cumulative, lo, hi in sums:
                bar = _add(
                    bar, jtu.tree_map(lambda c, lo=lo, hi=hi: c[hi[i]] - c[lo[i]], cumulative)
                )
            return bar

        if reuse:
            # The last step's last stage: the field at its end point.
            dt = times[last + 1] - times[last]
            _, pullback = jax.vjp(
                lambda y, a: term.vf(times[last + 1], y, a), info_last["y1"], args
            )
            dy, da = pullback(dt * dense_bar_of(last)["k"][-1])
            end_bar = dict(end_bar, y1=end_bar["y1"] + dy)
            args_bar = _add(args_bar, da)

        def step_backward(j, carry):
            y_bar, points, field_bars = carry
            i = jnp.maximum(n - 1 - j, 0)
            valid = j < n
            bar = dense_bar_of(i)
            k_bar = bar["k"]
            if reuse:
                previous = jnp.maximum(i - 1, 0)
                ratio = (times[previous + 1] - times[previous]) / (times[i + 1] - times[i])
                carried = jnp.where(i > 0, ratio, 0.0) * dense_bar_of(previous)["k"][-1]
                k_bar = k_bar[:-1].at[0].add(carried)

            def dense(y, e):
                info, points = step_dense(y, args, times[i], times[i + 1], e, not reuse)
                return (info["y1"], info["k"]), points

            _, pullback, step_points = jax.vjp(dense, starts[i], perturbation, has_aux=True)
            dy, field_bar = pullback((y_bar + bar["y1"], k_bar))
            slot = j % chunk
            t_stage = jnp.stack([t for t, _ in step_points])
            y_stage = jnp.stack([y for _, y in step_points])
            points = (points[0].at[slot].set(t_stage), points[1].at[slot].set(y_stage))
            field_bars = field_bars.at[slot].set(jnp.where(valid, field_bar, 0.0))
            return jnp.where(valid, dy + bar["y0"], y_bar), points, field_bars

        def chunk_backward(c, carry):
            y_bar, a_bar = carry
            points = (jnp.zeros((chunk, stages)), jnp.zeros((chunk,) + perturbation.shape))
            y_bar, (t_stage, y_stage), field_bars = jax.lax.fori_loop(
                c * chunk, (c + 1) * chunk, step_backward,
                (y_bar, points, jnp.zeros_like(points[1])),
            )  # fmt: skip
            field = jax.vmap(jax.vmap(term.vf, in_axes=(0, 0, None)), in_axes=(0, 0, None))
            _, pullback = jax.vjp(lambda a: field(t_stage, y_stage, a), args)
            (da,) = pullback(field_bars)
            return y_bar, _add(a_bar, da)

        chunks = (n + chunk - 1) // chunk
        y0_bar, args_bar = jax.lax.fori_loop(
            0, chunks, chunk_backward, (jnp.zeros_like(y_end_bar), args_bar)
        )
        return args_bar, y0_bar, tuple(ts_bar)

    solve.defvjp(solve_forward, solve_backward, symbolic_zeros=True)
    return solve
