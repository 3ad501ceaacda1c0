"""Monte-Carlo over scattered throws (issue 5)."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax import montecarlo as mc
from boomerang_jax.designs import studies
from boomerang_jax.simulate import SimulationOptions
from boomerang_jax.trajectory import simulate
from boomerang_jax.validation import DesignError

OPTIONS = SimulationOptions(model="averaged")


@pytest.fixture(scope="module")
def setup():
    design = bj.load_design("vassberg_v")
    throw = studies.hand_throw(design)
    return design, throw, mc.realistic_scatter(throw, design)


def test_same_key_same_results_any_chunking(setup):
    """Bit-identical samples and outcomes for one key; chunking and ordering by expected
    flight time change nothing but the cost; each result equals its own single flight."""
    design, throw, scatter = setup
    first = mc.run(design, throw, scatter, 6, jax.random.key(3), OPTIONS, chunk=3)
    again = mc.run(design, throw, scatter, 6, jax.random.key(3), OPTIONS, chunk=3)
    for k in first.outcomes:
        np.testing.assert_array_equal(first.outcomes[k], again.outcomes[k])
    # Unordered, and in chunks of 3 that hold different throws: the same outcomes.
    other = mc.run(design, throw, scatter, 6, jax.random.key(3), OPTIONS, chunk=3, order=False)
    for k in first.outcomes:
        np.testing.assert_allclose(first.outcomes[k], other.outcomes[k], rtol=1e-9, atol=1e-9)
    numbers = {k: v[4] for k, v in first.samples.items()}
    single = simulate(design, mc.throw_at(throw, design, numbers), OPTIONS)
    np.testing.assert_allclose(first.outcomes["catch_error"][4], single.catch_error, rtol=1e-9)
    different = mc.run(design, throw, scatter, 6, jax.random.key(4), OPTIONS, chunk=3)
    assert not np.array_equal(first.samples["speed"], different.samples["speed"])


def test_distributions_sample_what_they_say():
    n = 40000
    scatter = mc.ThrowScatter(
        speed=mc.Normal(25.0, 2.0),
        chi=mc.Uniform(0.8, 1.0),
        inclination=mc.TruncatedNormal(1.3, 0.1, 1.2, 1.5),
        aim=mc.Fixed(0.5),
    )
    s = scatter.sample(jax.random.key(0), n)
    assert set(s) == {"speed", "chi", "inclination", "aim"}
    np.testing.assert_allclose([s["speed"].mean(), s["speed"].std()], [25.0, 2.0], rtol=0.02)
    np.testing.assert_allclose([s["chi"].mean(), s["chi"].std()], [0.9, 0.2 / 12**0.5], rtol=0.02)
    assert s["inclination"].min() >= 1.2 and s["inclination"].max() <= 1.5
    # The truncated normal's mean (a = -1, b = 2 standard deviations about 1.3).
    phi = lambda x: np.exp(-0.5 * x * x) / np.sqrt(2 * np.pi)  # noqa: E731
    from math import erf

    cdf = lambda x: 0.5 * (1 + erf(x / np.sqrt(2)))  # noqa: E731
    mean = 1.3 + 0.1 * (phi(-1.0) - phi(2.0)) / (cdf(2.0) - cdf(-1.0))
    np.testing.assert_allclose(s["inclination"].mean(), mean, rtol=2e-3)
    np.testing.assert_array_equal(s["aim"], 0.5)


def test_wilson_interval():
    lo, hi = mc.wilson_interval(0, 10)
    z2 = 1.959963984540054**2
    np.testing.assert_allclose([lo, hi], [0.0, z2 / (10 + z2)], rtol=1e-12)
    np.testing.assert_allclose(mc.wilson_interval(50, 100), [0.40383, 0.59617], atol=1e-5)


def test_robust_objectives():
    errors = jnp.array([0.2, 0.5, 0.9, 1.5, 3.0, 8.0])
    np.testing.assert_allclose(mc.smooth_catch_probability(errors, 1.0, 1e-4), 0.5)
    g = jax.grad(lambda e: mc.smooth_catch_probability(e, 1.0, 0.25))(errors)
    assert np.all(np.asarray(g) < 0)  # a larger error lowers the probability
    np.testing.assert_allclose(mc.cvar(errors, level=2 / 3), (3.0 + 8.0) / 2)


def test_bad_scatter_is_rejected(setup):
    design, throw, _ = setup
    wild = mc.ThrowScatter(speed=mc.Normal(5.0, 20.0))
    with pytest.raises(DesignError, match="speed <= 0"):
        mc.run(design, throw, wild, 100, jax.random.key(0), OPTIONS)
    with pytest.raises(DesignError, match="scatters nothing"):
        mc.run(design, throw, mc.ThrowScatter(), 10, jax.random.key(0), OPTIONS)
    with pytest.raises(DesignError, match="chi or spin"):
        mc.ThrowScatter(chi=mc.Fixed(1.0), spin=mc.Fixed(80.0))


def _montecarlo_cli(out, devices: int) -> dict:
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    command = [
        sys.executable, "-m", "boomerang_jax.cli", "montecarlo", "--n", "10", "--chunk", "4",
        "--seed", "7", "--out", str(out), "--json", "--quiet", "--sensitivity-samples", "0",
    ]  # fmt: skip
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def test_sharded_over_two_devices_equals_one(tmp_path):
    """The batch sharded over 2 (forced host) devices gives the single-device numbers."""
    one = _montecarlo_cli(tmp_path / "one", 1)
    two = _montecarlo_cli(tmp_path / "two", 2)
    assert one["devices"] == 1 and two["devices"] == 2
    for key in ("n", "seed", "model", "catch_radius_m", "catch_probability", "failed_solves"):
        assert one[key] == two[key]
    np.testing.assert_allclose(one["catch_probability_ci"], two["catch_probability_ci"])
    np.testing.assert_allclose(one["mean_catch_error_m"], two["mean_catch_error_m"], rtol=1e-9)
    np.testing.assert_allclose(
        one["landing_point_mean_m"], two["landing_point_mean_m"], rtol=1e-9, atol=1e-9
    )
    rows = (tmp_path / "two" / "throws.csv").read_text().splitlines()
    assert len(rows) == 11 and rows[0].startswith("speed,chi,inclination,")
    for name in ("summary.json", "landing_points.png", "catch_error.png"):
        assert (tmp_path / "two" / name).is_file()
