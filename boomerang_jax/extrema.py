"""Extrema of a flight from the solver's own nodes, independent of any save grid.

The solver's accepted steps are the solution's nodes: times ``t_i``, CG positions
``p_i`` and velocities ``v_i = dp/dt``. Between two nodes the position is the cubic
Hermite interpolant of ``(p_i, v_i)`` and ``(p_{i+1}, v_{i+1})``:

    p(t) = h00(s) p_i + h10(s) h v_i + h01(s) p_{i+1} + h11(s) h v_{i+1},
    s = (t - t_i) / h,  h = t_{i+1} - t_i,

with ``h00 = 2s^3 - 3s^2 + 1``, ``h10 = s^3 - 2s^2 + s``, ``h01 = -2s^3 + 3s^2`` and
``h11 = s^3 - s^2``: third-order accurate in ``h`` and continuously differentiable
across nodes. An extremum of a smooth function ``f(p(t))`` is found at the best node
and refined on the two intervals beside it (a scan, then Newton on ``d f / dt = 0``).

Gradients. The refined time ``t*`` is found under ``stop_gradient``. At an interior
stationary point it carries the implicit-function derivative ``d t* = -d g / (dg/dt)``
with ``g = d f / dt``, and the value ``f(p(t*))`` the exact derivative of the extremum
(``g = 0`` there, so the time's derivative drops out: the envelope theorem). At a node
(the release, or the end, whose time is the event's, differentiable), ``t*`` is that
node's time.
"""

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

SCAN_POINTS = 9  # per interval, before Newton
NEWTON_STEPS = 3


def hermite(t, t0, t1, p0, p1, v0, v1):
    """Cubic Hermite interpolant at ``t`` of positions ``p0, p1`` and velocities
    ``v0, v1`` at times ``t0 < t1`` (the module docstring's equation)."""
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    return (
        (2.0 * s3 - 3.0 * s2 + 1.0) * p0
        + (s3 - 2.0 * s2 + s) * h * v0
        + (-2.0 * s3 + 3.0 * s2) * p1
        + (s3 - s2) * h * v1
    )


class Extremum(NamedTuple):
    """An extremum of ``objective(p(t))``: its value, its time, the position there and
    the index of the best node."""

    value: jax.Array
    time: jax.Array
    position: jax.Array
    index: jax.Array


def node_extremum(objective: Callable, times, position, velocity, mask, maximise: bool) -> Extremum:
    """The largest (``maximise``) or smallest ``objective(p(t))`` over the nodes where
    ``mask`` holds and the interpolant between neighbouring such nodes.

    ``times`` (n,), ``position`` and ``velocity`` (n, 3) are the nodes (entries after
    the flight may be ``inf``: they must be masked out). ``objective`` maps one position
    to a number and must be smooth. With no node in ``mask`` the result is node 0's.
    """
    sign = 1.0 if maximise else -1.0
    n = times.shape[0]
    node_values = jax.vmap(objective)(jnp.where(mask[:, None], position, position[:1]))
    k = jnp.argmax(jnp.where(mask, sign * node_values, -jnp.inf))
    # The intervals beside node k that lie inside the mask; the others collapse onto k.
    lo, hi = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
    lo = jnp.where(mask[lo], lo, k)
    hi = jnp.where(mask[hi], hi, k)
    idx = jnp.stack([lo, k, hi])
    t, p, v = times[idx], position[idx], velocity[idx]

    def interval(j):
        """Nodes of interval j (0: lo..k, 1: k..hi); a collapsed interval is given a
        unit length so that its interpolant is finite (and constant)."""
        t0, t1 = t[j], t[j + 1]
        collapsed = ~(t1 > t0)
        t1 = jnp.where(collapsed, t0 + 1.0, t1)
        p1 = jnp.where(collapsed, p[j], p[j + 1])
        v0 = jnp.where(collapsed, 0.0, v[j])
        v1 = jnp.where(collapsed, 0.0, v[j + 1])
        return t0, t1, p[j], p1, v0, v1

    def along(j, nodes, s):
        t0, t1, p0, p1, v0, v1 = nodes
        return objective(hermite(s, t0, t1, p0, p1, v0, v1))

    def refine(j):
        nodes = jax.lax.stop_gradient(interval(j))
        t0, t1 = nodes[0], nodes[1]
        scan = t0 + (t1 - t0) * jnp.linspace(0.0, 1.0, SCAN_POINTS)
        values = jax.vmap(lambda s: along(j, nodes, s))(scan)
        best = scan[jnp.argmax(sign * values)]

        def newton(_, s):
            slope = lambda u: jax.jvp(lambda w: along(j, nodes, w), (u,), (1.0,))[1]  # noqa: E731
            g, dg = jax.jvp(slope, (s,), (1.0,))
            ok = sign * dg < 0  # curving the right way: a step toward the extremum
            step = jnp.where(ok, -g / jnp.where(ok, dg, 1.0), 0.0)
            return jnp.clip(s + step, t0, t1)

        s = jax.lax.fori_loop(0, NEWTON_STEPS, newton, best)
        better = sign * along(j, nodes, s) >= sign * along(j, nodes, best)
        return jnp.where(better, s, best)

    candidates = jnp.stack([refine(0), refine(1)])
    frozen = [jax.lax.stop_gradient(interval(j)) for j in (0, 1)]
    scores = jnp.stack([sign * along(j, frozen[j], candidates[j]) for j in (0, 1)])
    j_best = jnp.argmax(scores)
    t_star = candidates[j_best]

    # t* by the implicit function theorem where it is an interior stationary point of
    # the interpolant, or the node it sits on (the end node's time is differentiable:
    # an event time); the value there, whose derivative at an interior t* is the
    # envelope theorem's.
    def time_on(j):
        nodes = interval(j)
        slope = lambda u: jax.jvp(lambda w: along(j, nodes, w), (u,), (1.0,))[1]  # noqa: E731
        g, dg = jax.jvp(slope, (t_star,), (1.0,))
        dg = jax.lax.stop_gradient(dg)
        t0, t1 = jax.lax.stop_gradient(nodes[0]), jax.lax.stop_gradient(nodes[1])
        interior = (t_star > t0) & (t_star < t1) & (sign * dg < 0)
        # A Newton step whose value is zero: t* itself, with the derivative -dg / g'.
        shift = (g - jax.lax.stop_gradient(g)) / jnp.where(interior, dg, 1.0)
        on_node = jnp.where(t_star >= t1, nodes[1], jnp.where(t_star <= t0, nodes[0], t_star))
        return jnp.where(interior, t_star - shift, on_node)

    time = jnp.where(j_best == 0, time_on(0), time_on(1))
    value = jnp.where(j_best == 0, along(0, interval(0), time), along(1, interval(1), time))
    where = [hermite(time, *interval(j)[:2], *interval(j)[2:]) for j in (0, 1)]
    return Extremum(value, time, jnp.where(j_best == 0, where[0], where[1]), k)
