"""Gradient-based design optimisation with constraints.

A `Problem` is a `boomerang_jax.parameters.DesignSpace` plus an ``evaluate(design,
throw) -> (objective, constraints)`` function: a JAX scalar to minimise and a dict of
constraint values ``g`` that must be ``<= 0`` (already divided by a scale, so 1 means
"one unit of violation that matters"). Constraints enter through an augmented Lagrangian
(Powell-Hestenes-Rockafellar, for inequalities; `lagrangian`): each round minimises

    L(z) = f(z) + (mu / 2) sum_i max(0, g_i(z) + lambda_i / mu)^2 - lambda_i^2 / (2 mu)

and then updates ``lambda_i <- max(0, lambda_i + mu g_i)``; with one round and
``lambda = 0`` this is a plain quadratic penalty (`penalised_loss`). Two optimisers:

- `adam`: optax Adam with a warm-up + cosine learning-rate schedule;
- `bfgs`: optimistix BFGS (backtracking line search), stepped one iteration at a time.

Both run the same loop (`_minimise`: the rounds, the multiplier updates, the stopping
rule, the progress bar on stderr), which records an `Iterate` (objective, penalised
loss, constraint values and the free numbers) at every iteration and gathers them into
a `History`; only their step differs. Both are deterministic. Gradients are reverse
mode through the whole simulation (the model's default adjoint,
`SimulationOptions.adjoint_method`); optimistix asks for a linearisation, so `bfgs`
hands it the reverse-mode gradient through a custom JVP rule.
"""

import abc
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import optimistix as optx

from .design import Design
from .parameters import DesignSpace
from .throw import Throw

#: ``evaluate(design, throw) -> (objective, {name: g})`` of a `Problem`.
Evaluate = Callable[[Design, Throw], tuple[jax.Array, Mapping[str, jax.Array]]]


class Problem(eqx.Module):
    """What to optimise: ``space`` and ``evaluate(design, throw) -> (objective, {name:
    g})`` with every ``g <= 0`` at a feasible point."""

    space: DesignSpace
    evaluate: Evaluate = eqx.field(static=True)

    def objective_and_constraints(self, z):
        design, throw = self.space.build(z)
        objective, constraints = self.evaluate(design, throw)
        return objective, dict(constraints)


def constraint_names(problem: Problem) -> list[str]:
    """The names of ``problem``'s constraints, sorted: the order of the constraint
    values ``g`` (and of the multipliers) in `lagrangian` and `Iterate`. Traces
    ``evaluate`` once for shapes; runs nothing."""
    _, constraints = jax.eval_shape(problem.objective_and_constraints, problem.space.initial())
    return sorted(constraints)


def lagrangian(problem: Problem, z, multipliers, mu):
    """The augmented Lagrangian ``L(z)`` of the module docstring at ``z``, with one
    multiplier per constraint (in `constraint_names` order) and the penalty weight
    ``mu``. Returns ``(L, (objective, g))``, ``g`` the constraint values stacked in
    `constraint_names` order; differentiable in ``z``."""
    objective, constraints = problem.objective_and_constraints(z)
    names = sorted(constraints)
    g = jnp.stack([constraints[n] for n in names]) if names else jnp.zeros(0)
    shifted = jnp.maximum(0.0, g + multipliers / mu)
    loss = objective + 0.5 * mu * jnp.sum(shifted**2) - jnp.sum(multipliers**2) / (2.0 * mu)
    return loss, (objective, g)


def penalised_loss(problem: Problem, mu: float = 10.0) -> Callable[[jax.Array], jax.Array]:
    """``z -> L(z)``: `lagrangian` with every multiplier 0, the quadratic penalty
    ``f + (mu / 2) sum max(0, g)^2`` that the first round of `adam` and `bfgs` minimises.
    Not jitted; vmap or jit it (e.g. to score a batch of starts)."""
    multipliers = jnp.zeros(len(constraint_names(problem)))
    return lambda z: lagrangian(problem, z, multipliers, mu)[0]


class Iterate(NamedTuple):
    """What an optimiser recorded at one iteration (NumPy / Python numbers)."""

    iteration: int  # the optimiser iteration, from 0
    objective: float  # f(z)
    loss: float  # the augmented Lagrangian L(z) minimised in that round
    constraints: np.ndarray  # g(z), in `constraint_names` order
    z: np.ndarray  # the unconstrained free numbers, `DesignSpace.build`'s input

    @property
    def violation(self) -> float:
        """The largest ``max(0, g)`` (0 with no constraints)."""
        return float(np.max(np.maximum(self.constraints, 0.0), initial=0.0))


class History(eqx.Module):
    """Per-iteration record of a run (NumPy arrays; row ``k`` is the ``k``-th recorded
    `Iterate`)."""

    objective: np.ndarray
    loss: np.ndarray
    violation: np.ndarray  # largest max(0, g)
    constraints: dict[str, np.ndarray]  # name -> (iterations,)
    values: np.ndarray  # (iterations, n) free numbers in their units
    names: tuple[str, ...] = eqx.field(static=True)
    seconds: float = eqx.field(static=True)

    @classmethod
    def from_iterates(
        cls, iterates: Sequence[Iterate], space: DesignSpace, names: Sequence[str], seconds: float
    ) -> "History":
        """The `History` of ``iterates`` (constraint ``names`` in `constraint_names`
        order), with the free numbers in ``space``'s units."""
        return cls(
            objective=np.array([r.objective for r in iterates]),
            loss=np.array([r.loss for r in iterates]),
            violation=np.array([r.violation for r in iterates]),
            constraints={
                n: np.array([r.constraints[i] for r in iterates]) for i, n in enumerate(names)
            },
            values=np.array([list(space.describe(r.z).values()) for r in iterates]),
            names=space.names,
            seconds=seconds,
        )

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
    design: Design
    throw: Throw
    objective: float = eqx.field(static=True)
    constraints: dict[str, float] = eqx.field(static=True)
    history: History
    method: str = eqx.field(static=True)

    @property
    def feasible(self) -> bool:
        return all(v <= 1e-3 for v in self.constraints.values())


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


def _check(value, what: str, k: int):
    if not np.isfinite(value):
        raise FloatingPointError(f"{what} is not finite at iteration {k}: the solve failed there")


# -- the loop both optimisers share -----------------------------------------------------------
class _Method(abc.ABC):
    """What differs between the optimisers, around `_minimise`'s loop: the state a
    round starts from, one step, the constraint values that update the multipliers
    at the end of a round, and which iterate is the answer."""

    name: str
    finite: str  # the field of each `Iterate` that must be finite: "objective" or "loss"

    @abc.abstractmethod
    def start(self, z, multipliers) -> Any:
        """The state the first round starts from."""

    @abc.abstractmethod
    def step(self, k: int, z, state, multipliers) -> tuple[jax.Array, Any, Iterate | None, bool]:
        """Iteration ``k`` from ``z``: the next ``z``, the state, the `Iterate` to
        record (``None``: nothing to record) and whether the method converged."""

    def round_constraints(self, z, iterate: Iterate | None, multipliers):
        """The constraint values the multipliers are updated with when a round ends."""
        return jnp.asarray(iterate.constraints)

    def new_round(self, z, state, multipliers) -> Any:
        """The state the next round starts from, after the multipliers changed."""
        return state

    def answer(self, z, iterates: list[Iterate]) -> jax.Array:
        """The result's ``z``: the last one."""
        return z


def _minimise(
    problem: Problem, method: _Method, iterations: int, rounds: int, mu: float, z0, progress: bool
) -> Result:
    """``iterations`` steps of ``method`` in ``rounds`` augmented-Lagrangian rounds of
    equal length; a round ends early when the method converges, and the run stops when
    it converges at a feasible point (every ``g <= 1e-6``)."""
    z = problem.space.initial() if z0 is None else jnp.asarray(z0)
    names = constraint_names(problem)
    multipliers = jnp.zeros(len(names))
    state = method.start(z, multipliers)
    iterates, bar, start = [], _Progress(iterations, method.name, progress), time.perf_counter()
    per_round, in_round = max(1, iterations // rounds), 0
    for k in range(iterations):
        z, state, iterate, converged = method.step(k, z, state, multipliers)
        if iterate is not None:
            _check(getattr(iterate, method.finite), f"the {method.finite}", k)
            iterates.append(iterate)
            bar.update(k, iterate.objective, iterate.violation)
        in_round += 1
        if (converged or in_round >= per_round) and k + 1 < iterations:
            g = method.round_constraints(z, iterate, multipliers)
            if converged and not np.any(np.asarray(g) > 1e-6):
                break
            multipliers = jnp.maximum(0.0, multipliers + mu * g)
            state, in_round = method.new_round(z, state, multipliers), 0
    bar.close()
    return _finish(problem, method.answer(z, iterates), iterates, names, start, method.name)


def _finish(problem, z, iterates, names, start, method) -> Result:
    objective, constraints = eqx.filter_jit(problem.objective_and_constraints)(z)
    space = problem.space
    design, throw = space.build(z)
    history = History.from_iterates(iterates, space, names, time.perf_counter() - start)
    return Result(
        z=z,
        design=design,
        throw=throw,
        objective=float(objective),
        constraints={k: float(v) for k, v in constraints.items()},
        history=history,
        method=method,
    )


# -- adam ----------------------------------------------------------------------------------------
class _Adam(_Method):
    """One optax step per iteration, recorded at the point it starts from; the answer is
    the best iterate, since Adam's iterates are not monotone."""

    name, finite = "adam", "objective"

    def __init__(self, problem: Problem, mu: float, optimiser: optax.GradientTransformation):
        self.optimiser = optimiser

        @eqx.filter_jit
        def step(z, state, multipliers):
            (loss, (objective, g)), grad = jax.value_and_grad(
                lambda z: lagrangian(problem, z, multipliers, mu), has_aux=True
            )(z)
            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
            updates, state = optimiser.update(grad, state, z)
            return optax.apply_updates(z, updates), state, loss, objective, g

        self._step = step

    def start(self, z, multipliers):
        return self.optimiser.init(z)

    def step(self, k, z, state, multipliers):
        z_new, state, loss, objective, g = self._step(z, state, multipliers)
        iterate = Iterate(k, float(objective), float(loss), np.asarray(g), np.asarray(z))
        return z_new, state, iterate, False

    def answer(self, z, iterates):
        # The least constraint violation beyond 1e-3, then the smallest objective.
        best = min(iterates, key=lambda r: (max(r.violation - 1e-3, 0.0), r.objective))
        return jnp.asarray(best.z)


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
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, learning_rate, max(1, iterations // 20), iterations, learning_rate / 20
    )
    method = _Adam(problem, mu, optax.adam(schedule, b2=b2))
    return _minimise(problem, method, iterations, rounds, mu, z0, progress)


# -- bfgs ----------------------------------------------------------------------------------------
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


class _Bfgs(_Method):
    """One optimistix BFGS step per iteration, recorded at the point it accepted (the
    first step only evaluates the start, so records nothing); a new round restarts BFGS
    from where it is."""

    name, finite = "bfgs", "loss"

    def __init__(self, problem: Problem, mu: float, solver: optx.BFGS):
        tags = frozenset()

        def fn(z, multipliers):
            return _reverse_gradient_as_jvp(lambda z: lagrangian(problem, z, multipliers, mu))(z)

        @eqx.filter_jit
        def init(z, multipliers):
            f_struct, aux_struct = jax.eval_shape(lambda: fn(z, multipliers))
            return solver.init(fn, z, multipliers, {}, f_struct, aux_struct, tags)

        @eqx.filter_jit
        def step(z, state, multipliers):
            z, state, aux = solver.step(fn, z, multipliers, {}, state, tags)
            done, result = solver.terminate(fn, z, multipliers, {}, state, tags)
            return z, state, aux, state.f_info.f, done

        self._init, self._step = init, step
        self._constraints_at = eqx.filter_jit(lambda z, m: lagrangian(problem, z, m, mu)[1][1])

    def start(self, z, multipliers):
        return self._init(z, multipliers)

    def step(self, k, z, state, multipliers):
        z, state, aux, loss, done = self._step(z, state, multipliers)
        iterate = None
        if k > 0:  # the first step only evaluates the start point
            iterate = Iterate(k, float(aux[0]), float(loss), np.asarray(aux[1]), np.asarray(z))
        return z, state, iterate, bool(done)

    def round_constraints(self, z, iterate, multipliers):
        return self._constraints_at(z, multipliers)

    def new_round(self, z, state, multipliers):
        return self._init(z, multipliers)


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
    method = _Bfgs(problem, mu, optx.BFGS(rtol=rtol, atol=atol))
    return _minimise(problem, method, iterations, rounds, mu, z0, progress)
