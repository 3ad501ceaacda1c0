"""Locating the event that ends a flight.

Every event (ground contact, the catch, a model's own) has a condition ``c(t, y, args)``
that is positive until the event happens, and fires when it crosses to zero or below
(`diffrax.Event` with ``direction=False``). In the step where one fires, diffrax's root
find sees the conditions as a tuple with the ones that did not fire set to zero, so
their sum is the firing condition: `SummedBisection` bisects on it, in the step.

Bisection, not Newton: the step is known to hold the root, where Newton from the step's
end can leave it, e.g. a slow descent that touches the ground and rises again within
the step (the slope at the step's end points away from the root; Newton, clipped to the
step, then never moves). The event time's gradient is the implicit-function one either
way (optimistix differentiates the root, not the iterations).
"""

import jax
import jax.numpy as jnp
import optimistix as optx


def _summed(fn):
    """``fn`` with its output's leaves summed into one scalar."""

    def summed(y, args):
        f, aux = fn(y, args)
        leaves = jax.tree_util.tree_leaves(f)
        return sum(leaves[1:], leaves[0]), aux

    return summed


class SummedBisection(optx.AbstractRootFinder):
    """`optimistix.Bisection` on the sum of a pytree-valued function's leaves (module
    docstring), over the interval of ``options["lower"]`` to ``options["upper"]`` where
    the sum goes from positive to zero or below; ``rtol``, ``atol`` as there (on the
    time and on the condition)."""

    rtol: float
    atol: float
    norm = staticmethod(optx.max_norm)

    @property
    def _bisection(self) -> optx.Bisection:
        return optx.Bisection(rtol=self.rtol, atol=self.atol, flip=True)

    def init(self, fn, y, args, options, f_struct, aux_struct, tags):
        scalar = jax.ShapeDtypeStruct((), jnp.result_type(y))
        return self._bisection.init(_summed(fn), y, args, options, scalar, aux_struct, tags)

    def step(self, fn, y, args, options, state, tags):
        return self._bisection.step(_summed(fn), y, args, options, state, tags)

    def terminate(self, fn, y, args, options, state, tags):
        return self._bisection.terminate(_summed(fn), y, args, options, state, tags)

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        return self._bisection.postprocess(_summed(fn), y, aux, args, options, state, tags, result)
