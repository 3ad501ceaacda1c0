"""The section beyond linear (stall, drag to 90 deg, reversed flow) and the pitching
moment: limits, agreement with the linear BET where it holds, exact averages against
azimuth quadrature, three implementations of the same moment, and gradients."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import time_accurate_and_element_loads

import boomerang_jax as bj
from boomerang_jax import aero
from boomerang_jax import averaging as av
from boomerang_jax.units import DEGREE


@pytest.fixture(scope="module")
def sport():
    return bj.load_design("sport_twoarm")


def test_stall_law_is_the_flat_plate_far_past_stall_and_in_reversed_flow(sport):
    foil = sport.airfoil
    for deg in (35.0, 60.0, 90.0, 120.0, 180.0, -45.0, -150.0):
        a = deg * DEGREE
        cl, cd, cm = aero.stall_coefficients(foil, a)
        np.testing.assert_allclose(cl, float(foil.cd90) * math.sin(a) * math.cos(a), atol=1e-6)
        expected_cd = float(foil.cd0) + (float(foil.cd90) - float(foil.cd0)) * math.sin(a) ** 2
        np.testing.assert_allclose(cd, expected_cd, atol=1e-6)
        np.testing.assert_allclose(cm, 0.0, atol=1e-6)
    cl, cd, _ = aero.stall_coefficients(foil, 90 * DEGREE)
    np.testing.assert_allclose(cd, foil.cd90, rtol=1e-12)


@pytest.mark.slow
def test_stall_law_saturates_below_cl_max_and_falls_past_it(sport):
    foil = sport.airfoil
    alphas = jnp.linspace(-30, 30, 601) * DEGREE
    cl = jax.vmap(lambda a: aero.stall_coefficients(foil, a)[0])(alphas)
    assert float(jnp.max(cl)) < float(foil.cl_max)
    peak = int(jnp.argmax(cl))
    assert float(cl[peak + 60]) < 0.6 * float(cl[peak])  # 6 deg past the peak: stalled
    assert np.all(
        np.isfinite(jax.vmap(jax.grad(lambda a: aero.stall_coefficients(foil, a)[0]))(alphas))
    )


def test_below_stall_the_loads_are_the_linear_bet_to_first_order(sport):
    """For small upflow over onset the two laws agree to O((V_z / V_n)^2) of the loads,
    the saturation's (C_l / C_l,max)^4 and the blend's tail."""
    foil = sport.airfoil
    v_n = jnp.array([15.0, 25.0, 40.0])
    for ratio in (0.005, 0.01, 0.02):
        v_z = ratio * v_n
        lin_n, lin_i = aero.sectional_loads(foil, v_n, v_z, 0.0)
        st_n, st_i, _ = aero.stall_sectional_loads(foil, v_n, v_z, 0.0)
        np.testing.assert_allclose(st_n, lin_n, rtol=2e-2)
        np.testing.assert_allclose(st_i, lin_i, rtol=5e-2, atol=5e-3 * float(jnp.max(lin_n)))


def test_the_stall_model_needs_cl_max(sport):
    none = eqx.tree_at(lambda d: d.airfoil.cl_max, sport, jnp.asarray(0.0))
    with pytest.raises(bj.DesignError, match="airfoil.cl_max = 0"):
        bj.TimeAccurate(stall=True).load_data(none, 2)
    with pytest.raises(bj.DesignError, match="stall needs the time-accurate model"):
        bj.SpinAveraged(stall=True)


def test_averaged_pitching_moment_equals_azimuth_quadrature(sport):
    elements = sport.elements(4)
    for upflow, rate, inflow in [(0.8, (0.0, 0.0), None), (-1.0, (2.0, -3.0), (1.0, 0.5, -0.3))]:
        flat = eqx.tree_at(lambda e: e.position, elements, elements.position.at[..., 2].set(0.0))
        args = (flat, sport.airfoil, 20.0, upflow, 70.0, 1.225, jnp.array(rate))
        kw = dict(pitching=True, disk_radius=0.3)
        if inflow is not None:
            kw["inflow"] = jnp.array(inflow)
        exact = av.averaged_loads(*args, **kw)
        brute = av.revolution_average_by_quadrature(*args, n_azimuth=4000, **kw)
        without = av.averaged_loads(*args, **{**kw, "pitching": False})
        np.testing.assert_allclose(
            exact.moment, brute.moment, atol=2e-5 * float(jnp.max(jnp.abs(exact.moment)))
        )
        assert float(jnp.max(jnp.abs(exact.moment - without.moment))) > 1e-3  # it is there


def test_time_accurate_pitching_moment_is_the_element_sum(sport):
    model = bj.TimeAccurate(pitching_moment=True)
    (force, moment), direct = time_accurate_and_element_loads(sport, model, 62.8)
    np.testing.assert_allclose(force, direct[0], rtol=1e-12)
    np.testing.assert_allclose(moment, direct[1], rtol=1e-12)


def test_the_pitching_moment_lays_the_disk_over(sport):
    """The lift acts at the quarter chord, ahead of the elements' mid-chord: on the
    advancing side it is larger, a nose-up moment about the span there; its revolution
    mean is a positive C_Y, and the spin axis turns toward the vertical."""
    throw = bj.Throw(speed=25.0, spin=62.8, inclination=73 * DEGREE, release_height=1.5)
    rates = {}
    for pitching in (False, True):
        model = bj.SpinAveraged(pitching_moment=pitching)
        params = bj.integrate.flight_parameters(sport, throw, bj.SimulationOptions(model=model))
        rates[pitching] = float(model.vector_field(0.0, model.initial_state(throw), params).axis[2])
    assert rates[True] > rates[False]


def _end_point(design, throw, model, t_max=0.4):
    """Tight tolerances: at rtol 1e-8 the step-size choices alone move a finite
    difference of this flight by percents (the adjoints agree with each other, and with
    the finite difference at 1e-10)."""
    options = bj.SimulationOptions(model=model, t_max=t_max, rtol=1e-10, atol=1e-10, n_per_blade=3)
    return bj.simulate(design, throw, options).end_position


@pytest.mark.slow
def test_gradients_with_inflow_stall_and_moment_match_finite_differences(sport):
    throw = bj.Throw(speed=25.0, spin=62.8, inclination=73 * DEGREE, release_height=1.5)
    for model in (
        bj.TimeAccurate(inflow="pitt-peters", stall=True, pitching_moment=True),
        bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True),
    ):

        def f(x, model=model):
            d = eqx.tree_at(lambda d: (d.airfoil.cl0, d.airfoil.cm0), sport, (x[0], x[1]))
            return _end_point(d, throw, model) @ jnp.array([1.0, 0.5, 2.0])

        x0 = jnp.array([float(sport.airfoil.cl0), float(sport.airfoil.cm0)])
        grad = jax.grad(f)(x0)
        direction, h = jnp.array([0.6, 0.8]), 1e-4  # one directional difference
        fd = (f(x0 + h * direction) - f(x0 - h * direction)) / (2 * h)
        assert np.all(np.isfinite(grad)) and np.all(grad != 0.0)
        np.testing.assert_allclose(grad @ direction, fd, rtol=1e-3)
