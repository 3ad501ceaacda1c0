"""The node searches behind the flight outcomes (`boomerang_jax.extrema`): on a path
with closed-form extrema, the batched search equals each measure searched alone, finds
the closed-form extremum to the interpolant's accuracy, and has the envelope theorem's
gradient."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from boomerang_jax import extrema

RADIUS, RATE, CLIMB = 10.0, 1.3, 4.0  # a helix that climbs and comes down: m, rad/s, m
CENTRE = jnp.array([RADIUS, 0.5, 1.0])  # a catch point beside the path's start (m)


def _path(t):
    """Position and velocity (m, m/s): a circle of ``RADIUS`` from the origin's side,
    height ``CLIMB sin(t)``."""
    p = jnp.stack([RADIUS * (1 - jnp.cos(RATE * t)), RADIUS * jnp.sin(RATE * t),
                   CLIMB * jnp.sin(t)], axis=-1)  # fmt: skip
    v = jnp.stack([RADIUS * RATE * jnp.sin(RATE * t), RADIUS * RATE * jnp.cos(RATE * t),
                   CLIMB * jnp.cos(t)], axis=-1)  # fmt: skip
    return p, v


@pytest.fixture(scope="module")
def nodes():
    """Uneven nodes over 4 s, and padding past the end (as the solver's buffers have)."""
    t = np.sort(np.random.default_rng(3).uniform(0.0, 4.0, 61))
    t = np.concatenate([[0.0], t, [4.0]])
    p, v = _path(jnp.asarray(t))
    pad = 16
    times = jnp.concatenate([jnp.asarray(t), jnp.full(pad, jnp.inf)])
    position = jnp.concatenate([p, jnp.full((pad, 3), jnp.inf)])
    velocity = jnp.concatenate([v, jnp.full((pad, 3), jnp.inf)])
    return times, position, velocity, t.size


# Compiled once each (eager, the searches are hundreds of separately compiled operations).
node_extrema = jax.jit(extrema.node_extrema)
node_extremum = jax.jit(extrema.node_extremum)

MEASURES = [
    (extrema.squared_distance(jnp.zeros(3), horizontal=True), True),  # farthest
    (extrema.height(), True),  # highest
    (extrema.squared_distance(CENTRE), False),  # nearest the catch point
]


def test_the_batched_search_equals_each_search_alone(nodes):
    times, position, velocity, count = nodes
    starts, stops = (0, 0, 10), (count, count, count)
    batched = node_extrema(
        [m for m, _ in MEASURES], times, position, velocity, starts, stops,
        [x for _, x in MEASURES],
    )  # fmt: skip
    for (measure, maximise), start, stop, together in zip(
        MEASURES, starts, stops, batched, strict=True
    ):
        alone = node_extremum(measure, times, position, velocity, start, stop, maximise)
        for a, b in zip(alone, together, strict=True):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-14, atol=1e-14)


def test_the_extrema_are_the_paths_own(nodes):
    """Farthest (the circle's far side, 2 R at t = pi / RATE), highest (CLIMB at pi / 2)
    and nearest the catch point (found by a dense scan of the exact path), to the cubic
    interpolant's accuracy on nodes about 0.065 s apart."""
    times, position, velocity, count = nodes
    far, top, near = node_extrema(
        [m for m, _ in MEASURES], times, position, velocity, (0,) * 3, (count,) * 3,
        [x for _, x in MEASURES],
    )  # fmt: skip
    np.testing.assert_allclose(float(far.value), (2 * RADIUS) ** 2, rtol=1e-6)
    np.testing.assert_allclose(float(far.time), np.pi / RATE, atol=1e-3)
    np.testing.assert_allclose(float(top.value), CLIMB, rtol=1e-6)
    np.testing.assert_allclose(float(top.time), np.pi / 2, atol=1e-3)
    dense = np.linspace(0.0, 4.0, 400_001)
    d2 = np.sum((np.asarray(_path(jnp.asarray(dense))[0]) - np.asarray(CENTRE)) ** 2, axis=1)
    np.testing.assert_allclose(float(near.value), d2.min(), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(float(near.time), dense[np.argmin(d2)], atol=1e-3)
    np.testing.assert_allclose(np.asarray(near.position), _path(near.time)[0], atol=1e-4)


def test_the_gradient_is_the_envelope_theorems(nodes):
    """d(min |p - c|^2)/dc = 2 (c - p*): the extremum's position does not move the value
    to first order."""
    times, position, velocity, count = nodes

    def nearest(centre):
        measure = extrema.squared_distance(centre)
        return extrema.node_extrema([measure], times, position, velocity, (0,), (count,), (False,))[
            0
        ].value

    value, gradient = jax.jit(jax.value_and_grad(nearest))(CENTRE)
    at = node_extremum(
        extrema.squared_distance(CENTRE), times, position, velocity, 0, count, False
    ).position
    np.testing.assert_allclose(np.asarray(gradient), 2 * np.asarray(CENTRE - at), rtol=1e-9)
    assert np.isfinite(float(value))
