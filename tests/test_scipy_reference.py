"""Cross-check of the time-accurate model against an independent NumPy + SciPy version.

`experiments/scipy_reference.py` writes the same BET-6DOF vector field from its
definition in NumPy and integrates it with `scipy.integrate.solve_ivp`; the library only
builds its inputs (elements, mass properties, release state).
"""

import sys
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from boomerang_jax import integrate
from boomerang_jax.models import RigidBodyState, TimeAccurate
from boomerang_jax.options import SimulationOptions
from boomerang_jax.throw import Throw, paper_throw
from boomerang_jax.units import DEGREE

sys.path.insert(0, str(Path(__file__).parent.parent / "experiments"))

import scipy_reference as ref  # noqa: E402

T_MAX = 0.5  # s: 7 (V) to 10 (tri-blade) revolutions, no ground contact
TOL = 1e-9  # rtol = atol on both sides


def _throw(name, design):
    if name == "vassberg_v":
        return paper_throw(design)  # from the ground, 30 deg up: 4.6 m high at 0.4 s
    return Throw.from_chi(
        design, 20.0, 0.85, inclination=70 * DEGREE, elevation=10 * DEGREE, release_height=1.5
    )


@pytest.fixture(scope="module")
def cases(vassberg, tri_blade):
    return {"vassberg_v": vassberg, "tri_blade": tri_blade, "vassberg_v_left": vassberg.mirrored()}


def _flat(state):
    return np.concatenate(
        [np.asarray(x) for x in (state.position, state.velocity, state.quaternion, state.omega)]
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", ["vassberg_v", "tri_blade", "vassberg_v_left"])
def test_vector_field_matches(cases, name):
    """The NumPy field equals `TimeAccurate.vector_field` at arbitrary states.

    With the library's basis expansion (``library_basis``) to round-off; with the
    smoothed formula as written (the default) to the O(abs_eps^2) gap of the in-plane
    induced drag of twisted sections (zero for the untwisted V, see the module docstring
    of scipy_reference).
    """
    design = cases[name]
    throw = _throw(name.removesuffix("_left"), design)
    options = SimulationOptions(t_max=T_MAX)
    inputs = ref.reference_inputs(design, throw, options)
    params = integrate.flight_parameters(design, throw, options)
    field = eqx.filter_jit(TimeAccurate().vector_field)
    rng = np.random.default_rng(0)
    states = [inputs.y0]
    for _ in range(8):
        q = rng.normal(size=4)
        q *= (1.0 + 1e-3 * rng.normal()) / np.linalg.norm(q)  # slightly off the unit sphere
        omega = np.array([*rng.normal(scale=5.0, size=2), rng.choice([-1, 1]) * 100.0])
        velocity = rng.normal(scale=15.0, size=3)
        states.append(np.concatenate([rng.normal(size=3), velocity, q, omega]))
    twisted = np.any(inputs.twist != 0.0) and inputs.cd_alpha2 > 0
    for y in states:
        state = RigidBodyState(*(jnp.asarray(part) for part in np.split(y, [3, 6, 10])))
        expected = _flat(field(0.0, state, params))
        scale = np.abs(expected) + 1.0
        inputs.library_basis = True
        assert np.max(np.abs(ref.rhs(0.0, y, inputs) - expected) / scale) < 1e-12
        inputs.library_basis = False
        gap = np.max(np.abs(ref.rhs(0.0, y, inputs) - expected) / scale)
        assert gap < (1e-4 if twisted else 1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["vassberg_v", "tri_blade"])
def test_short_flight_matches(cases, name):
    """The library (Dopri5) and SciPy RK45 (Dormand-Prince), both at rtol = atol = 1e-9, agree
    on the state after 0.5 s.

    Tolerances: each solver keeps its local error near 1e-9 (relative to the state,
    |v| ~ 20-27 m/s, |omega| ~ 80-130 rad/s) over 2000-3300 steps; the observed gaps are
    <= 4e-7 m, 2e-6 m/s, 6e-7 (quaternion) and 1e-5 rad/s (the last for the tri-blade,
    mostly the O(abs_eps^2) smoothing gap). The bounds below leave a margin of ~10x and
    are well below the effect of a real model change: a 1e-4 relative change of gravity
    moves the position by 1e-4 m, a 0.1 % change of C_l0 by 1.4-2.5 mm.
    """
    design = cases[name]
    throw = _throw(name, design)
    options = SimulationOptions(t_max=T_MAX, rtol=TOL, atol=TOL)
    sol = integrate.solve(design, throw, options)
    assert not any(bool(m) for m in sol.event_mask), "the short flight must not reach the ground"
    lib = _flat(sol.end_state)
    inputs = ref.reference_inputs(design, throw, options)
    flight = ref.simulate_scipy(inputs, rtol=TOL, atol=TOL, method="RK45")
    assert not flight.landed
    assert float(sol.end_time) == pytest.approx(T_MAX, abs=1e-12)
    assert flight.flight_time == pytest.approx(T_MAX, abs=1e-12)
    y = flight.final_state
    np.testing.assert_allclose(y[0:3], lib[0:3], rtol=0, atol=1e-5)  # m
    np.testing.assert_allclose(y[3:6], lib[3:6], rtol=0, atol=2e-5)  # m/s
    q_gap = min(np.max(np.abs(y[6:10] - lib[6:10])), np.max(np.abs(y[6:10] + lib[6:10])))
    assert q_gap < 1e-5
    np.testing.assert_allclose(y[10:13], lib[10:13], rtol=0, atol=1e-4)  # rad/s
