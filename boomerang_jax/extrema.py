"""Extrema of a flight from the solver's own nodes, independent of any save grid.

The solver's accepted steps are the solution's nodes: times ``t_i``, CG positions
``p_i`` and velocities ``v_i = dp/dt``. Between two nodes the position is the cubic
Hermite interpolant of ``(p_i, v_i)`` and ``(p_{i+1}, v_{i+1})``, in ``s = (t - t_i) / h``
with ``h = t_{i+1} - t_i``:

    p(s) = p_i + h v_i s + (3 (p_{i+1} - p_i) - h (2 v_i + v_{i+1})) s^2
               + (2 (p_i - p_{i+1}) + h (v_i + v_{i+1})) s^3,

third-order accurate in ``h`` and continuously differentiable across nodes. The
measured quantity is ``f = a . p + sum_k w_k (p_k - c_k)^2`` (a `Measure`): a
height-like linear function (``w = 0``) or a squared distance (``a = 0``: horizontal
distance from the thrower, distance from the catch point), with closed-form derivatives
in ``s``. An extremum is found at the best node and refined on the two intervals beside
it: a scan, then Newton on ``df/ds = 0``.

Gradients. The refined ``s*`` is found under ``stop_gradient``. At an interior
stationary point it carries the implicit-function derivative ``d s* = -d g / (dg/ds)``
with ``g = df/ds``, and the value ``f(p(s*))`` the exact derivative of the extremum
(``g = 0`` there, so the position's derivative drops out: the envelope theorem). At a
node (the release, or the end, whose time and state are the event's, differentiable),
the value and time are the node's.

Cost. The node buffers are as long as the solver's step limit (``max_steps``), far more
than a flight's accepted steps; the best node is searched block by block over the
flight's own nodes only (`fold_nodes`), so the work is that of the flight, not of the
buffer (a batch of flights under ``vmap`` runs as many blocks as its longest flight).
Compile: a flight's outcomes search four measures (`node_extrema`) as one batch, and
each search its two intervals as one batch, so the program holds one copy of the search;
written out once per measure and interval, the searches were a large share of a flight's
program (docs/speed.md, Cold compiles).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

SCAN_POINTS = 9  # per interval, before Newton
NEWTON_STEPS = 3
BLOCK = 64  # nodes per block of the best-node search (a cost setting; results do not depend on it)


class Measure(NamedTuple):
    """``f(p) = linear . p + quadratic . (p - centre)^2`` (``p`` and ``centre`` in m, earth
    frame; ``f`` in m or m^2): a height-like linear function, a (weighted) squared
    distance, or both. One form for every measure, so that several
    are searched as one batch (`node_extrema`)."""

    linear: jax.Array
    quadratic: jax.Array
    centre: jax.Array


def height() -> Measure:
    """The CG height, ``p_z``."""
    return Measure(jnp.array([0.0, 0.0, 1.0]), jnp.zeros(3), jnp.zeros(3))


def squared_distance(centre, horizontal: bool = False) -> Measure:
    """The squared distance from ``centre`` (in plan view if ``horizontal``)."""
    weights = jnp.array([1.0, 1.0, 0.0 if horizontal else 1.0])
    return Measure(jnp.zeros(3), weights, jnp.asarray(centre, dtype=float))


class Extremum(NamedTuple):
    """An extremum of a `Measure` along the flight: its value, its time, the position
    there and the index of the best node."""

    value: jax.Array
    time: jax.Array
    position: jax.Array
    index: jax.Array


def hermite_coefficients(t0, t1, p0, p1, v0, v1):
    """``(c0, c1, c2, c3)`` of ``p(s) = c0 + c1 s + c2 s^2 + c3 s^3`` on ``[t0, t1]``."""
    h = t1 - t0
    return p0, h * v0, 3.0 * (p1 - p0) - h * (2.0 * v0 + v1), 2.0 * (p0 - p1) + h * (v0 + v1)


def _derivatives(measure: Measure, c, s):
    """``f, df/ds, d2f/ds2`` of the measure along the cubic ``c`` at ``s``."""
    p = c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    dp = c[1] + s * (2.0 * c[2] + 3.0 * s * c[3])
    ddp = 2.0 * c[2] + 6.0 * s * c[3]
    a, q, r = measure.linear, measure.quadratic, p - measure.centre
    return (
        jnp.dot(a, p) + jnp.dot(q, r * r),
        jnp.dot(a, dp) + 2.0 * jnp.dot(q, r * dp),
        jnp.dot(a, ddp) + 2.0 * jnp.dot(q, dp * dp + r * ddp),
    )


def _refine(measure: Measure, c, sign):
    """The best ``s`` in [0, 1] for ``sign * f`` (constant coefficients ``c``)."""
    scan = jnp.linspace(0.0, 1.0, SCAN_POINTS)
    values = jax.vmap(lambda s: _derivatives(measure, c, s)[0])(scan)
    best = scan[jnp.argmax(sign * values)]

    def newton(_, s):
        _, g, dg = _derivatives(measure, c, s)
        ok = sign * dg < 0  # curving the right way: a step toward the extremum
        return jnp.clip(s - jnp.where(ok, g / jnp.where(ok, dg, 1.0), 0.0), 0.0, 1.0)

    s = jax.lax.fori_loop(0, NEWTON_STEPS, newton, best)
    better = sign * _derivatives(measure, c, s)[0] >= sign * _derivatives(measure, c, best)[0]
    return jnp.where(better, s, best)


def fold_nodes(partial, combine, init, arrays, start, stop, block: int = BLOCK, overlap=0):
    """``init`` combined with ``partial(index, mask, *pieces)`` of each block of the
    nodes ``start <= index < stop`` (``arrays``: node arrays, first axis the node),
    block by block in a ``while_loop``: the work is the range's, not the arrays'.

    ``pieces`` are the arrays' rows ``index`` (a block of ``block`` consecutive
    nodes; ``mask`` marks those in the range). Successive blocks share ``overlap``
    nodes (1: every pair of neighbours lies in some block), and the last block is
    shifted back to end inside the arrays, so a node may be seen twice: ``combine``
    must be idempotent (a minimum, a maximum, a best index). Not differentiable: give
    it values under ``stop_gradient``; an empty range gives ``init``."""
    n = arrays[0].shape[0]
    size = min(block, n)

    def body(carry):
        lo, acc = carry
        first = jnp.clip(lo, 0, n - size)
        index = first + jnp.arange(size)
        pieces = [jax.lax.dynamic_slice_in_dim(a, first, size) for a in arrays]
        mask = (index >= start) & (index < stop)
        return lo + size - overlap, combine(acc, partial(index, mask, *pieces))

    return jax.lax.while_loop(lambda carry: carry[0] < stop, body, (start, init))[1]


def best_node(measure: Measure, position, start, stop, maximise):
    """The index of the node in ``start <= index < stop`` with the largest
    (``maximise``, a bool, traced or not) or smallest ``measure`` (the first such;
    ``start`` clipped to 0 for an empty range)."""
    sign = jnp.where(maximise, 1.0, -1.0)

    def partial(index, mask, p):
        values = jax.vmap(lambda x: _derivatives(measure, (x, 0.0, 0.0, 0.0), 0.0)[0])(p)
        values = jnp.where(mask, sign * values, -jnp.inf)
        j = jnp.argmax(values)
        return values[j], index[j]

    def combine(a, b):
        take = (b[0] > a[0]) | ((b[0] == a[0]) & (b[1] < a[1]))
        return jnp.where(take, b[0], a[0]), jnp.where(take, b[1], a[1])

    # Reverse mode cannot enter a while_loop: nothing in it is differentiated.
    measure = jax.lax.stop_gradient(measure)
    start = jnp.maximum(jnp.asarray(start), 0)
    init = (jnp.asarray(-jnp.inf, dtype=position.dtype), start)
    return fold_nodes(partial, combine, init, (jax.lax.stop_gradient(position),), start, stop)[1]


def node_extremum(measure: Measure, times, position, velocity, start, stop, maximise) -> Extremum:
    """The largest (``maximise``) or smallest ``measure`` over the nodes
    ``start <= index < stop`` and the interpolant between neighbouring such nodes.

    ``times`` (n,) in s, ``position`` (n, 3) in m and ``velocity`` (n, 3) in m/s are the
    nodes, earth frame (entries outside the range, e.g. ``inf`` after the flight, are
    never read into the result). ``start`` and ``stop`` are integers and ``maximise`` a
    bool (each traced or not). The value is in the measure's units (m for `height`, m^2
    for `squared_distance`), the time in s. With an empty range the result is node
    ``max(start, 0)``'s (clipped into the arrays).
    """
    sign = jnp.where(maximise, 1.0, -1.0)
    n = times.shape[0]
    k = jnp.clip(best_node(measure, position, start, stop, maximise), 0, n - 1)
    # The intervals beside node k that lie inside the range; the others collapse onto k.
    inside = lambda i: (i >= start) & (i < stop)  # noqa: E731
    lo, hi = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
    idx = jnp.stack([jnp.where(inside(lo), lo, k), k, jnp.where(inside(hi), hi, k)])
    t, p, v = times[idx], position[idx], velocity[idx]

    def extremum_on(j):
        """The extremum on interval j (0: before k, 1: after): its score, value, time
        and position. A collapsed interval (no neighbour) is the constant node, given
        unit length so that everything stays finite."""
        t0, t1, p0, p1, v0, v1 = t[j], t[j + 1], p[j], p[j + 1], v[j], v[j + 1]
        collapsed = ~(t1 > t0)
        t1 = jnp.where(collapsed, t0 + 1.0, t1)
        p1 = jnp.where(collapsed, p0, p1)
        v0, v1 = jnp.where(collapsed, 0.0, v0), jnp.where(collapsed, 0.0, v1)
        c = hermite_coefficients(t0, t1, p0, p1, v0, v1)
        frozen = jax.lax.stop_gradient(c)
        s = _refine(measure, frozen, sign)
        score = sign * _derivatives(measure, frozen, s)[0]
        _, g, dg = _derivatives(measure, c, s)
        dg = jax.lax.stop_gradient(dg)
        interior = (s > 0.0) & (s < 1.0) & (sign * dg < 0)
        # A Newton step whose value is zero: s* itself, with the derivative -dg / g'.
        s = jnp.where(
            interior, s - (g - jax.lax.stop_gradient(g)) / jnp.where(interior, dg, 1.0), s
        )
        where = c[0] + s * (c[1] + s * (c[2] + s * c[3]))
        return score, _derivatives(measure, c, s)[0], t0 + s * (t1 - t0), where

    # Both intervals as one batch: one copy of the search in the program, not two.
    scores, values, at_times, positions = jax.vmap(extremum_on)(jnp.arange(2))
    j = jnp.argmax(scores)
    return Extremum(values[j], at_times[j], positions[j], k)


def node_extrema(measures: list[Measure], times, position, velocity, start, stop,
                 maximise) -> list[Extremum]:  # fmt: skip
    """`node_extremum` of each of ``measures`` over the same nodes, with its own
    ``start``, ``stop`` and ``maximise`` (sequences as long as ``measures``), searched
    as one batch: the program holds one copy of the search, not one per measure."""
    stacked = jax.tree.map(lambda *leaves: jnp.stack(leaves), *measures)
    indices = lambda xs: jnp.stack([jnp.asarray(x) for x in xs])  # noqa: E731
    batched = jax.vmap(node_extremum, in_axes=(0, None, None, None, 0, 0, 0))(
        stacked, times, position, velocity, indices(start), indices(stop),
        jnp.asarray(maximise),
    )  # fmt: skip
    return [jax.tree.map(lambda x, i=i: x[i], batched) for i in range(len(measures))]


def hermite_positions(times, position, velocity, at):
    """The nodes' interpolant (module docstring) at the times ``at`` (s): positions
    ``(len(at), 3)`` (m). ``times`` (n,), increasing and finite, ``position`` and
    ``velocity`` (n, 3); times outside ``[times[0], times[-1]]`` take the end
    interval's cubic (extrapolated). Differentiable in the node values."""
    times, at = jnp.asarray(times), jnp.asarray(at)
    i = jnp.clip(jnp.searchsorted(times, at, side="right") - 1, 0, times.shape[0] - 2)
    t0, t1 = times[i], times[i + 1]
    c = hermite_coefficients(
        t0[:, None], t1[:, None], position[i], position[i + 1], velocity[i], velocity[i + 1]
    )
    s = ((at - t0) / (t1 - t0))[:, None]
    return c[0] + s * (c[1] + s * (c[2] + s * c[3]))
