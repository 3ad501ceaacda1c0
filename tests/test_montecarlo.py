"""Monte-Carlo over scattered throws (issue 5)."""

import dataclasses
import json
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax import cpu_devices, studies
from boomerang_jax import montecarlo as mc
from boomerang_jax.options import SimulationOptions
from boomerang_jax.throw import THROW_RANGES, Throw, throw_violations
from boomerang_jax.trajectory import simulate
from boomerang_jax.units import DEGREE
from boomerang_jax.validation import DesignError

OPTIONS = SimulationOptions(model="averaged")


@pytest.fixture(scope="module")
def setup():
    design = bj.load_design("vassberg_v")
    throw = studies.hand_throw(design)
    return design, throw, mc.realistic_scatter(throw, design)


@pytest.mark.slow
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


@pytest.mark.slow
def test_throws_at_the_first_pass_limit_are_flown_again(setup, monkeypatch):
    """A chunk is first flown with a small step limit (short node buffers); the throws
    that reach it are flown again at the full limit, and every outcome equals the run
    at the full limit alone."""
    design, throw, scatter = setup
    key = jax.random.key(5)
    monkeypatch.setattr(mc, "first_pass", lambda options: options)
    full = mc.run(design, throw, scatter, 4, key, OPTIONS, chunk=4)
    assert full.flown_again == 0
    monkeypatch.setattr(mc, "first_pass", lambda o: dataclasses.replace(o, max_steps=18))
    two = mc.run(design, throw, scatter, 4, key, OPTIONS, chunk=4)
    assert 0 < two.flown_again < 4
    assert mc.summarise(two)["flown_again_at_full_step_limit"] == two.flown_again
    for k in full.outcomes:
        np.testing.assert_allclose(two.outcomes[k], full.outcomes[k], rtol=1e-12, atol=1e-12)


def test_first_pass_limit():
    """The first pass shortens the step limit only where the model's is larger."""
    averaged = mc.first_pass(OPTIONS)
    limit = OPTIONS.model.defaults.first_pass_steps
    assert averaged.steps_limit == limit < OPTIONS.steps_limit
    assert dataclasses.replace(averaged, max_steps=None) == OPTIONS
    small = dataclasses.replace(OPTIONS, max_steps=limit // 2)
    assert mc.first_pass(small) is small


@pytest.mark.slow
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
    # No cancellation error where a bound is 0 or 1 (a textbook c -+ h leaves ~1e-17),
    # and the textbook form elsewhere.
    for n in (7, 50, 2000, 100_000):
        assert mc.wilson_interval(0, n)[0] == 0.0 and mc.wilson_interval(n, n)[1] == 1.0
        for k in (1, n // 3, n - 1):
            p, d = k / n, 1 + z2 / n
            c = (p + z2 / (2 * n)) / d
            h = np.sqrt(z2) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / d
            np.testing.assert_allclose(mc.wilson_interval(k, n), [c - h, c + h], rtol=1e-9)
    assert mc.probability_text(0.0) == "0" and mc.probability_text(3.8e-5) == "3.8e-05"
    assert mc.probability_text(0.07134) == "0.0713"


def test_robust_objectives():
    errors = jnp.array([0.2, 0.5, 0.9, 1.5, 3.0, 8.0])
    np.testing.assert_allclose(mc.smooth_catch_probability(errors, 1.0, 1e-4), 0.5)
    g = jax.grad(lambda e: mc.smooth_catch_probability(e, 1.0, 0.25))(errors)
    assert np.all(np.asarray(g) < 0)  # a larger error lowers the probability
    np.testing.assert_allclose(mc.cvar(errors, level=2 / 3), (3.0 + 8.0) / 2)


@pytest.mark.slow
def test_bad_scatter_is_rejected(setup):
    design, throw, _ = setup
    # Speeds <= 0 are invalid throws (rule throw.speed); a scatter of nothing else is an error.
    wild = mc.ThrowScatter(speed=mc.Normal(-50.0, 1.0))
    with pytest.raises(DesignError, match=r"no valid throw in 100: throw.speed \(100\)"):
        mc.run(design, throw, wild, 100, jax.random.key(0), OPTIONS)
    with pytest.raises(DesignError, match="scatters nothing"):
        mc.run(design, throw, mc.ThrowScatter(), 10, jax.random.key(0), OPTIONS)
    with pytest.raises(DesignError, match="chi or spin"):
        mc.ThrowScatter(chi=mc.Fixed(1.0), spin=mc.Fixed(80.0))


def _montecarlo_cli(out, devices: int) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    env[cpu_devices.ENVIRONMENT] = str(devices)  # the CPU devices the command asks for
    command = [
        sys.executable, "-m", "boomerang_jax.cli", "montecarlo", "--n", "10", "--chunk", "4",
        "--seed", "7", "--out", str(out), "--json", "--quiet", "--sensitivity-samples", "0",
    ]  # fmt: skip
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_sharded_over_two_devices_equals_one(tmp_path):
    """The batch sharded over 2 CPU devices gives the single-device numbers (the two
    commands run side by side)."""
    runs = [_montecarlo_cli(tmp_path / name, d) for name, d in (("one", 1), ("two", 2))]
    one, two = (json.loads(run.communicate()[0]) for run in runs)
    assert [run.returncode for run in runs] == [0, 0]
    assert one["devices"] == 1 and two["devices"] == 2
    for key in ("n", "seed", "model", "catch_radius_m", "catch_probability", "failed_solves"):
        assert one[key] == two[key]
    np.testing.assert_allclose(one["catch_probability_ci"], two["catch_probability_ci"])
    np.testing.assert_allclose(one["mean_catch_error_m"], two["mean_catch_error_m"], rtol=1e-9)
    np.testing.assert_allclose(
        one["landing_point_mean_m"], two["landing_point_mean_m"], rtol=1e-9, atol=1e-9
    )
    rows = (tmp_path / "two" / "throws.csv").read_text().splitlines()
    assert len(rows) == 11 and rows[0].startswith("speed [m/s],chi [1],inclination [deg],")
    for name in ("summary.json", "landing_points.png", "catch_error.png"):
        assert (tmp_path / "two" / name).is_file()


def test_throw_violations_are_the_rules_a_throw_raises():
    """One rule list: on concrete values, `throw_violations` flags exactly what
    ``Throw(...)`` rejects (at, inside and outside each range's ends), and its first
    broken rule is the field that the error names."""
    base = dict(speed=20.0, spin=80.0, inclination=1.2, elevation=0.3)
    cases = [dict(inclination=0.3, elevation=0.31), dict(inclination=0.3, elevation=-0.31),
             dict(elevation=0.0), dict(elevation=-0.1, release_height=0.0),
             dict(elevation=0.0, release_height=0.5), dict(speed=float("nan"))]  # fmt: skip
    for name, limits in THROW_RANGES:
        for end in (limits.get("low"), limits.get("high")):
            if end is not None:
                cases += [{name: v} for v in (end, end + 1e-9, end - 1e-9)]
    valid = Throw(**base)
    for case in cases:
        try:
            Throw(**(base | case))
            raised = None
        except DesignError as error:
            raised = str(error)
        # The same numbers without the constructor's check.
        unchecked = eqx.tree_at(
            lambda t, keys=tuple(case): tuple(getattr(t, k) for k in keys),
            valid,
            tuple(jnp.asarray(v, dtype=float) for v in case.values()),
        )
        broken = [rule for rule, v in throw_violations(unchecked).items() if bool(v)]
        assert (raised is None) == (not broken), (case, raised, broken)
        if broken:
            field = broken[0].split(" ")[0]  # "throw.inclination < |elevation|" -> field
            assert raised.startswith(field), (case, raised, broken)


@pytest.mark.slow
def test_invalid_throws_are_counted_not_flown(setup, tmp_path, monkeypatch):
    """A scatter straddling inclination = |elevation| (31 deg vs 30 deg, 3 deg each):
    the invalid throws are exactly those NumPy finds in the samples, none is flown, each
    is marked in throws.csv, and the catch probability's denominator is every throw."""
    design, hand, _ = setup
    throw = dataclasses.replace(hand, inclination=31 * DEGREE, elevation=30 * DEGREE)
    scatter = mc.realistic_scatter(throw, design)
    n, key = 64, jax.random.key(5)
    flown = []
    fly = mc._fly

    def recording(design, base, numbers, options):
        flown.append({k: np.asarray(v) for k, v in numbers.items()})
        return fly(design, base, numbers, options)

    monkeypatch.setattr(mc, "_fly", recording)
    result = mc.run(design, throw, scatter, n, key, OPTIONS, chunk=3)

    s = {k: np.asarray(v) for k, v in scatter.sample(key, n).items()}
    expected = s["inclination"] < np.abs(s["elevation"])  # NumPy, from the same samples
    assert 0 < expected.sum() < n
    rule = "throw.inclination < |elevation|"
    np.testing.assert_array_equal(result.violation, np.where(expected, rule, ""))
    # Nothing invalid reached the solver, and every valid throw did.
    inclination = np.concatenate([c["inclination"] for c in flown])
    elevation = np.concatenate([c["elevation"] for c in flown])
    assert np.all(inclination >= np.abs(elevation))
    assert set(inclination) == set(s["inclination"][~expected])
    o = result.outcomes
    for name in ("catch_error", "flight_time", "max_distance", "max_height"):
        assert np.all(np.isnan(o[name][expected])) and np.all(np.isfinite(o[name][~expected]))
    assert np.all(np.isnan(o["end_position"][expected]))
    assert np.all(o["status"][expected] == bj.Status.INVALID_THROW)

    summary = mc.summarise(result, catch_radius=3.0)
    invalid = int(expected.sum())
    assert summary["n"] == n and summary["invalid_throws"] == invalid
    assert summary["invalid_by_rule"] == {rule: invalid}
    assert summary["valid_throws"] == n - invalid
    ok = ~expected & (o["status"] <= 2)
    caught = int((ok & (o["catch_error"] <= 3.0)).sum())
    assert summary["failed_solves"] == int((~expected & ~ok).sum())
    assert summary["catch_probability"] == caught / n
    np.testing.assert_allclose(summary["catch_probability_ci"], mc.wilson_interval(caught, n))
    assert summary["catch_probability_valid"] == caught / (n - invalid)
    np.testing.assert_allclose(summary["mean_catch_error_m"], o["catch_error"][ok].mean())

    mc.write_outputs(result, summary, tmp_path)
    header, *rows = (tmp_path / "throws.csv").read_text().splitlines()
    names = header.split(",")
    rows = [dict(zip(names, r.split(","), strict=True)) for r in rows]
    assert len(rows) == n
    for row, bad, incl in zip(rows, expected, s["inclination"], strict=True):
        assert (row["status"] == f"invalid throw: {rule}") == bad
        assert (row["catch_error [m]"] == "nan") == bad
        # Angles in degrees, as the header says (SI inside).
        np.testing.assert_allclose(float(row["inclination [deg]"]), incl / DEGREE, rtol=1e-12)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["invalid_throws"] == invalid

    # The robust objectives' traceable mask: the same throws.
    mask = jax.jit(lambda t: mc.valid_throws(design, t, result.samples))(throw)
    np.testing.assert_array_equal(np.asarray(mask), ~expected)
    errors = jnp.where(mask, jnp.nan_to_num(o["catch_error"]), 1e6)
    p = mc.smooth_catch_probability(errors, 3.0, 1e-4, valid=mask)
    np.testing.assert_allclose(p, caught / n, atol=1e-3)


def test_fidelity_presets_options():
    """``exact`` is the options as given (the same object: nothing changes); ``fast``
    changes only the element count and tolerances, for either model."""
    for model in ("averaged", "time-accurate"):
        options = SimulationOptions(model=model)
        assert mc.options_for("exact", options) is options
        fast = mc.options_for("fast", options)
        assert (fast.n_per_blade, fast.rtol, fast.atol) == (3, 1e-5, 1e-5)
        assert dataclasses.replace(fast, n_per_blade=6, rtol=1e-6, atol=1e-6) == options
    with pytest.raises(DesignError, match="fidelity"):
        mc.options_for("quick", OPTIONS)


@pytest.mark.slow
def test_fast_fidelity_agrees_with_exact(setup):
    """The fast preset on 200 throws of the V's hand throw (averaged model): every catch
    error within 5 cm + 1% of the exact preset's (docs/montecarlo.md: the preset's
    measured differences), and the exact preset bitwise the options' own run."""
    design, throw, scatter = setup
    key, n = jax.random.key(11), 200
    plain = mc.run(design, throw, scatter, n, key, OPTIONS, chunk=100)
    exact = mc.run(design, throw, scatter, n, key, mc.options_for("exact", OPTIONS), chunk=100)
    fast = mc.run(design, throw, scatter, n, key, mc.options_for("fast", OPTIONS), chunk=100)
    for k in plain.outcomes:
        np.testing.assert_array_equal(plain.outcomes[k], exact.outcomes[k])
    ok = bj.Status.LANDED == exact.outcomes["status"]
    assert ok.mean() > 0.9
    np.testing.assert_array_equal(fast.outcomes["status"][ok], exact.outcomes["status"][ok])
    e, f = exact.outcomes["catch_error"][ok], fast.outcomes["catch_error"][ok]
    np.testing.assert_allclose(f, e, rtol=0.01, atol=0.05)
