"""Explicit Runge-Kutta pairs for diffrax with their stages written out.

diffrax evaluates the stages of a Runge-Kutta step in a (checkpointed) while loop, which
works for every kind of tableau. For a small explicit one that loop costs more than
the vector field: per stage it slices the tableau, contracts it with the stored stages
(one small matrix product per state leaf) and, under reverse mode, runs a nested
checkpointed loop inside every step of the outer one.
`unrolled` takes the same Butcher tableau and dense-output interpolation from a diffrax
solver and writes the stages out in Python, so a step is straight-line code that XLA
fuses, and its reverse pass is a plain VJP of that code. The arithmetic is the same
(tests/test_simulate.py checks it against diffrax's own Dopri5 and Tsit5: equal to
rounding with fixed steps). It pays for a small vector field taken through thousands
of steps (the time-accurate model: see `SimulationOptions.unrolled`); a large field
written out once per stage compiles slowly.
"""

from typing import ClassVar

import diffrax as dfx
import jax.numpy as jnp
import jax.tree_util as jtu


def _linear_combination(coefficients, ks, y0=None):
    """``y0 + sum_j c_j k_j`` (pytrees; ``y0`` optional), skipping zero coefficients."""
    pairs = [(float(c), k) for c, k in zip(coefficients, ks, strict=True) if c != 0.0]
    weights = [c for c, _ in pairs]

    def leaf(*leaves):
        start, stages = (leaves[0], leaves[1:]) if y0 is not None else (0.0, leaves)
        return start + sum(c * k for c, k in zip(weights, stages, strict=True))

    trees = ([y0] if y0 is not None else []) + [k for _, k in pairs]
    return jtu.tree_map(leaf, *trees)


class _UnrolledERK(dfx.AbstractAdaptiveSolver):
    """An explicit Runge-Kutta pair with the stages unrolled (see the module docstring).
    Subclasses set ``base`` (a diffrax explicit Runge-Kutta solver class)."""

    term_structure: ClassVar = dfx.AbstractTerm
    base: ClassVar[type]

    def order(self, terms):
        return self.base().order(terms)

    def init(self, terms, t0, t1, y0, args):
        # First-same-as-last: the state is the vector field at the step's start.
        return terms.vf(t0, y0, args) if self.base.tableau.fsal else None

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        tableau = self.base.tableau
        control = terms.contr(t0, t1)
        dt = t1 - t0
        if tableau.fsal:
            f0 = solver_state
            if _may_jump(made_jump):  # a jump in the vector field makes it stale
                fresh = terms.vf(t0, y0, args)
                f0 = jtu.tree_map(lambda old, new: jnp.where(made_jump, new, old), f0, fresh)
        else:
            f0 = terms.vf(t0, y0, args)
        ks = [terms.prod(f0, control)]
        for a_row, c in zip(tableau.a_lower, tableau.c, strict=True):
            y_stage = _linear_combination(a_row, ks, y0)
            f_last = terms.vf(t0 + c * dt, y_stage, args)
            ks.append(terms.prod(f_last, control))
        y1 = y_stage if tableau.ssal else _linear_combination(tableau.b_sol, ks, y0)
        y_error = _linear_combination(tableau.b_error, ks)
        dense_info = dict(y0=y0, y1=y1, k=jtu.tree_map(lambda *k: jnp.stack(k), *ks))
        new_state = f_last if tableau.fsal else None
        return y1, y_error, dense_info, new_state, dfx.RESULTS.successful


def _may_jump(made_jump) -> bool:
    """False when ``made_jump`` is the constant False (no jump times: the usual case)."""
    return not (isinstance(made_jump, bool) and not made_jump)


def unrolled(base) -> type:
    """The unrolled version of diffrax explicit Runge-Kutta solver class ``base``."""
    return type(
        f"Unrolled{base.__name__}",
        (_UnrolledERK,),
        {"base": base, "interpolation_cls": base.interpolation_cls, "__module__": __name__},
    )


Dopri5 = unrolled(dfx.Dopri5)
Tsit5 = unrolled(dfx.Tsit5)
Dopri8 = unrolled(dfx.Dopri8)
