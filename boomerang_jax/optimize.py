"""Gradient-based design optimisation with constraints.

A `Problem` is a `boomerang_jax.parameters.DesignSpace` plus an ``evaluate(design,
throw) -> (objective, constraints)`` function: a JAX scalar to minimise and a dict of
constraint values ``g`` that must be ``<= 0`` (already divided by a scale, so 1 means
"one unit of violation that matters"). Constraints enter through an augmented Lagrangian
(Powell-Hestenes-Rockafellar, for inequalities): each round minimises

    L(z) = f(z) + (mu / 2) sum_i max(0, g_i(z) + lambda_i / mu)^2 - lambda_i^2 / (2 mu)

and then updates ``lambda_i <- max(0, lambda_i + mu g_i)``; with one round and
``lambda = 0`` this is a plain quadratic penalty. Two optimisers:

- `adam`: optax Adam with a warm-up + cosine learning-rate schedule;
- `bfgs`: optimistix BFGS (backtracking line search), stepped one iteration at a time.

Both are deterministic, record a `History` (objective, penalised loss, largest
constraint violation and the free numbers at every iteration) and can show a progress
bar on stderr. Gradients are reverse mode through the whole simulation (the model's
default adjoint, `SimulationOptions.adjoint_method`); optimistix asks for a
linearisation, so `bfgs` hands it the reverse-mode gradient through a custom JVP rule.
"""

import sys
import time
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import optimistix as optx

from .parameters import DesignSpace


class Problem(eqx.Module):
    """What to optimise: ``space`` and ``evaluate(design, throw) -> (objective, {name:
    g})`` with every ``g <= 0`` at a feasible point."""

    space: DesignSpace
    evaluate: Callable = eqx.field(static=True)

    def objective_and_constraints(self, z):
        design, throw = self.space.build(z)
        objective, constraints = self.evaluate(design, throw)
        return objective, dict(constraints)


class History(eqx.Module):
    """Per-iteration record of a run (NumPy arrays; row ``k`` is iteration ``k``)."""

    objective: np.ndarray
    loss: np.ndarray
    violation: np.ndarray  # largest max(0, g)
    constraints: dict  # name -> (iterations,)
    values: np.ndarray  # (iterations, n) free numbers in their units
    names: tuple = eqx.field(static=True)
    seconds: float = eqx.field(static=True)

    def as_dict(self) -> dict:
        return {
            "objective": self.objective.tolist(),
            "loss": self.loss.tolist(),
            "max_violation": self.violation.tolist(),
            "constraints": {k: v.tolist() for k, v in self.constraints.items()},
            "values": {n: self.values[:, i].tolist() for i, n in enumerate(self.names)},
            "seconds": self.seconds,
        }


class Result(eqx.Module):
    """The optimised ``z``, design and throw, the objective and constraints there, and
    the `History`."""

    z: jax.Array
    design: object
    throw: object
    objective: float = eqx.field(static=True)
    constraints: dict = eqx.field(static=True)
    history: History
    method: str = eqx.field(static=True)

    @property
    def feasible(self) -> bool:
        return all(v <= 1e-3 for v in self.constraints.values())


def _lagrangian(problem: Problem, z, multipliers, mu):
    objective, constraints = problem.objective_and_constraints(z)
    names = sorted(constraints)
    g = jnp.stack([constraints[n] for n in names]) if names else jnp.zeros(0)
    shifted = jnp.maximum(0.0, g + multipliers / mu)
    loss = objective + 0.5 * mu * jnp.sum(shifted**2) - jnp.sum(multipliers**2) / (2.0 * mu)
    return loss, (objective, g)


class _Progress:
    """A one-line progress bar on stderr (only when ``enabled``)."""

    def __init__(self, total: int, label: str, enabled: bool):
        self.total, self.label, self.enabled = total, label, enabled
        self.start = self.shown = time.perf_counter()

    def update(self, k: int, objective: float, violation: float):
        now = time.perf_counter()
        if not self.enabled or (now - self.shown < 0.2 and k + 1 < self.total):
            return
        self.shown = now
        done = int(30 * (k + 1) / self.total)
        elapsed = now - self.start
        sys.stderr.write(
            f"\r{self.label} [{'#' * done}{'.' * (30 - done)}] {k + 1}/{self.total} "
            f"objective {objective:.4g} violation {violation:.2g} {elapsed:.0f} s"
        )
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _constraint_names(problem: Problem):
    _, constraints = jax.eval_shape(problem.objective_and_constraints, problem.space.initial())
    return sorted(constraints)


def _finish(problem, z, records, names, start, method) -> Result:
    objective, constraints = eqx.filter_jit(problem.objective_and_constraints)(z)
    space = problem.space
    design, throw = space.build(z)
    history = History(
        objective=np.array([r[0] for r in records]),
        loss=np.array([r[1] for r in records]),
        violation=np.array([np.max(np.maximum(r[2], 0.0), initial=0.0) for r in records]),
        constraints={n: np.array([r[2][i] for r in records]) for i, n in enumerate(names)},
        values=np.array([list(space.describe(r[3]).values()) for r in records]),
        names=space.names,
        seconds=time.perf_counter() - start,
    )
    return Result(
        z=z,
        design=design,
        throw=throw,
        objective=float(objective),
        constraints={k: float(v) for k, v in constraints.items()},
        history=history,
        method=method,
    )


def _check(value, what: str, k: int):
    if not np.isfinite(value):
        raise FloatingPointError(f"{what} is not finite at iteration {k}: the solve failed there")


def adam(
    problem: Problem,
    iterations: int = 200,
    learning_rate: float = 0.05,
    rounds: int = 4,
    mu: float = 10.0,
    z0=None,
    progress: bool = False,
    b2: float = 0.9,
) -> Result:
    """Minimise with optax Adam (warm-up then cosine decay of the learning rate, in the
    unconstrained ``z``), ``rounds`` augmented-Lagrangian rounds of equal length; the
    result is the best iterate (least violation, then least objective).
    ``b2`` 0.9 rather than optax's 0.999: the gradient shrinks by orders of magnitude as
    a run converges, and a long memory of the early large gradients stalls the steps (on
    Eqn 63's radius problem, 300 steps end 2.7% short of the optimum with 0.999, 1.4% with
    0.99 and 6e-5 with 0.9: tests/test_optimize.py)."""
    z = problem.space.initial() if z0 is None else jnp.asarray(z0)
    names = _constraint_names(problem)
    multipliers = jnp.zeros(len(names))
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, learning_rate, max(1, iterations // 20), iterations, learning_rate / 20
    )
    optimiser = optax.adam(schedule, b2=b2)
    state = optimiser.init(z)

    @eqx.filter_jit
    def step(z, state, multipliers):
        (loss, (objective, g)), grad = jax.value_and_grad(
            lambda z: _lagrangian(problem, z, multipliers, mu), has_aux=True
        )(z)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, state = optimiser.update(grad, state, z)
        return optax.apply_updates(z, updates), state, loss, objective, g

    records, bar, start = [], _Progress(iterations, "adam", progress), time.perf_counter()
    per_round = max(1, iterations // rounds)
    for k in range(iterations):
        z_new, state, loss, objective, g = step(z, state, multipliers)
        objective, loss, g = float(objective), float(loss), np.asarray(g)
        _check(objective, "the objective", k)
        records.append((objective, loss, g, np.asarray(z)))
        bar.update(k, objective, float(np.max(np.maximum(g, 0.0), initial=0.0)))
        if (k + 1) % per_round == 0 and k + 1 < iterations:
            multipliers = jnp.maximum(0.0, multipliers + mu * jnp.asarray(g))
        z = z_new
    bar.close()
    # Adam's iterates are not monotone: return the best one seen (least constraint
    # violation beyond 1e-3, then the smallest objective).
    best = min(records, key=lambda r: (max(float(np.max(r[2], initial=0.0)) - 1e-3, 0.0), r[0]))
    return _finish(problem, jnp.asarray(best[3]), records, names, start, "adam")


def _reverse_gradient_as_jvp(fn):
    """``fn(z) -> (value, aux)`` with a JVP rule built on its reverse-mode gradient, so
    optimistix (which linearises) can differentiate a diffrax solve whose adjoint is
    reverse mode only."""

    @jax.custom_jvp
    def wrapped(z):
        return fn(z)

    @wrapped.defjvp
    def _jvp(primals, tangents):
        (z,), (t,) = primals, tangents
        (value, aux), grad = jax.value_and_grad(fn, has_aux=True)(z)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        zeros = jax.tree_util.tree_map(jnp.zeros_like, aux)
        return (value, aux), (jnp.dot(grad, t), zeros)

    return wrapped


def bfgs(
    problem: Problem,
    iterations: int = 100,
    rounds: int = 4,
    mu: float = 10.0,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    z0=None,
    progress: bool = False,
) -> Result:
    """Minimise with optimistix BFGS, ``rounds`` augmented-Lagrangian rounds sharing the
    ``iterations`` (one iteration = one objective and gradient evaluation; a round ends
    early when BFGS converges)."""
    z = problem.space.initial() if z0 is None else jnp.asarray(z0)
    names = _constraint_names(problem)
    multipliers = jnp.zeros(len(names))
    solver = optx.BFGS(rtol=rtol, atol=atol)
    tags = frozenset()

    def fn(z, multipliers):
        return _reverse_gradient_as_jvp(lambda z: _lagrangian(problem, z, multipliers, mu))(z)

    @eqx.filter_jit
    def init(z, multipliers):
        f_struct, aux_struct = jax.eval_shape(lambda: fn(z, multipliers))
        return solver.init(fn, z, multipliers, {}, f_struct, aux_struct, tags)

    @eqx.filter_jit
    def step(z, state, multipliers):
        z, state, aux = solver.step(fn, z, multipliers, {}, state, tags)
        done, result = solver.terminate(fn, z, multipliers, {}, state, tags)
        return z, state, aux, state.f_info.f, done

    constraints_at = eqx.filter_jit(lambda z, m: _lagrangian(problem, z, m, mu)[1][1])
    records, bar, start = [], _Progress(iterations, "bfgs", progress), time.perf_counter()
    per_round = max(1, iterations // rounds)
    state = init(z, multipliers)
    in_round = 0
    for k in range(iterations):
        z, state, aux, loss, done = step(z, state, multipliers)
        objective, g = float(aux[0]), np.asarray(aux[1])
        if k > 0:  # the first step only evaluates the start point
            _check(float(loss), "the loss", k)
            records.append((objective, float(loss), g, np.asarray(z)))
            bar.update(k, objective, float(np.max(np.maximum(g, 0.0), initial=0.0)))
        in_round += 1
        if (bool(done) or in_round >= per_round) and k + 1 < iterations:
            g_now = constraints_at(z, multipliers)
            if bool(done) and not np.any(np.asarray(g_now) > 1e-6):
                break
            multipliers = jnp.maximum(0.0, multipliers + mu * g_now)
            state, in_round = init(z, multipliers), 0
    bar.close()
    return _finish(problem, z, records, names, start, "bfgs")
