"""Calibration: fitting design and release numbers to a track recovers them within their
standard errors, the Jacobian it uses is the finite difference's, and a number the track
cannot see is flagged."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax.cli import main
from boomerang_jax.fit import Layout, _residuals, fit, simulation_options
from boomerang_jax.track import track_from_arrays
from boomerang_jax.units import DEGREE

TRUTH = dict(speed=25.0, inclination=73.0, cl0=0.546)
MODEL = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)


def _throw(speed, inclination_deg):
    return bj.Throw(speed=speed, spin=2 * np.pi * 10.0, inclination=inclination_deg * DEGREE,
                    release_height=1.5)  # fmt: skip


@pytest.fixture(scope="module")
def sport():
    return bj.load_design("sport_twoarm")


@pytest.fixture(scope="module")
def observed(sport):
    """The first 4 s of the sport boomerang's 73 deg throw as a 60 Hz tracker with 3 cm
    noise sees it, with 0.3 s of lost frames."""
    flight = bj.simulate(sport, _throw(25.0, 73.0), bj.SimulationOptions(model=MODEL))
    track = bj.synthetic_track(flight, 60.0, 0.03, seed=7, gaps=[(2.0, 2.3)])
    keep = track.times < 4.0
    return track_from_arrays(track.times[keep], track.positions[keep], 0.03, "synthetic")


@pytest.fixture(scope="module")
def space(sport):
    """Speed, inclination and C_l0 free, the fit started 2 m/s, 3 deg and 0.05 off."""
    start = eqx.tree_at(lambda d: d.airfoil.cl0, sport, jnp.asarray(0.496))
    variables = (
        bj.Variable("speed", 15.0, 35.0, "m/s"),
        bj.Variable("inclination", 50.0, 89.0, "deg"),
        bj.Variable("cl0", 0.3, 0.8),
    )
    return bj.DesignSpace(variables, start, _throw(23.0, 70.0))


@pytest.fixture(scope="module")
def fitted(space, observed):
    return fit(space, observed, bj.SimulationOptions(model=MODEL))


def test_the_fit_recovers_the_throw_and_the_section_within_three_standard_errors(fitted):
    assert fitted.converged and fitted.names == ("speed", "inclination", "cl0")
    truth = np.array([TRUTH[n] for n in fitted.names])
    z = (fitted.values - truth) / fitted.std_errors
    assert np.all(np.abs(z) < 3.0), z
    assert np.all(fitted.identifiable) and not fitted.unidentified
    np.testing.assert_allclose(fitted.initial, [23.0, 70.0, 0.496], rtol=1e-9)
    # The residual is the noise: 3 cm per coordinate, sqrt(3) times that per point.
    assert abs(fitted.rms_residual_m / (np.sqrt(3) * 0.03) - 1) < 0.1
    np.testing.assert_allclose(np.diag(fitted.correlation), 1.0, rtol=1e-9)


def test_the_forward_mode_jacobian_is_the_finite_difference(space, observed, fitted):
    options = simulation_options(observed, bj.SimulationOptions(model=MODEL))
    data = ((jnp.asarray(observed.times), jnp.asarray(observed.positions),
             jnp.full((observed.n, 1), 1 / 0.03)),)  # fmt: skip
    layout = Layout.of(space, 1)
    z = space.unconstrained(jnp.asarray([TRUTH["speed"], TRUTH["inclination"] * DEGREE,
                                         TRUTH["cl0"]]))  # fmt: skip
    function = lambda x: _residuals(x, space, layout, data, options)  # noqa: E731
    residual = jax.jit(function)
    jacobian = np.asarray(jax.jit(jax.jacfwd(function))(z))
    h = 1e-4
    for k in range(3):
        e = jnp.zeros(3).at[k].set(h)
        fd = (np.asarray(residual(z + e)) - np.asarray(residual(z - e))) / (2 * h)
        scale = np.abs(fd).max()
        assert np.abs(jacobian[:, k] - fd).max() < 1e-4 * scale, k


@pytest.mark.slow
def test_two_throws_fitted_jointly_share_the_section_and_keep_their_speeds(sport):
    """One boomerang, two throws (24 and 26 m/s): C_l0 shared, a speed per throw, all
    recovered within three standard errors from 2 s tracks each."""
    tracks = []
    for seed, speed in enumerate((24.0, 26.0)):
        flight = bj.simulate(sport, _throw(speed, 73.0), bj.SimulationOptions(model=MODEL))
        track = bj.synthetic_track(flight, 60.0, 0.03, seed=seed)
        keep = track.times < 2.0
        tracks.append(track_from_arrays(track.times[keep], track.positions[keep], 0.03))
    start = eqx.tree_at(lambda d: d.airfoil.cl0, sport, jnp.asarray(0.5))
    space = bj.DesignSpace(
        (bj.Variable("cl0", 0.3, 0.8), bj.Variable("speed", 15.0, 35.0, "m/s")),
        start, _throw(25.0, 73.0),
    )  # fmt: skip
    result = fit(space, tracks, bj.SimulationOptions(model=MODEL))
    assert result.names == ("cl0", "speed@1", "speed@2") and result.converged
    z = (result.values - np.array([0.546, 24.0, 26.0])) / result.std_errors
    assert np.all(np.abs(z) < 3.0), z
    assert result.track_points == (tracks[0].n, tracks[1].n)
    np.testing.assert_allclose([float(t.speed) for t in result.throws], result.values[1:])


@pytest.mark.slow
def test_a_number_the_flight_does_not_depend_on_is_flagged():
    """The V's mass properties are Table II's override, so the material density does not
    enter its flight: free beside the speed, it is flagged, and the speed is not."""
    v = bj.load_design("vassberg_v")
    throw = bj.paper_throw(v)
    flight = bj.simulate(v, throw, bj.SimulationOptions(model="averaged"))
    track = bj.synthetic_track(flight, 30.0, 0.05, seed=0)
    keep = track.times < 1.5
    track = track_from_arrays(track.times[keep], track.positions[keep], 0.05)
    space = bj.DesignSpace(
        (bj.Variable("speed", 20.0, 35.0, "m/s"), bj.Variable("density", 500.0, 2000.0)),
        v, throw,
    )  # fmt: skip
    result = fit(space, track, bj.SimulationOptions(model="averaged"))
    assert bool(result.identifiable[0]) and not bool(result.identifiable[1])
    assert any("density" in c for c in result.unidentified)


@pytest.mark.slow
def test_boomerang_fit_writes_a_design_that_flies(tmp_path, capsys):
    track = tmp_path / "throw.csv"
    throw_args = ["--design", "sport_twoarm", "--spin-rad-s", "62.8319", "--elevation-deg", "0",
                  "--wind-mph", "0", "--release-height-m", "1.5", "--model", "averaged",
                  "--inflow", "pitt-peters", "--pitching-moment"]  # fmt: skip
    assert main(["simulate", *throw_args, "--speed-mph", "55.9234", "--inclination-deg", "73",
                 "--t-max", "3", "--track-csv", str(track), "--json"]) in (0, 1)  # fmt: skip
    capsys.readouterr()
    out = tmp_path / "fit"
    argv = ["fit", str(track), *throw_args, "--speed-mph", "52", "--inclination-deg", "71",
            "--free", "speed,inclination=60:85", "--out", str(out), "--json",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    record = json.loads(capsys.readouterr().out)
    for key in ("parameters", "std_errors", "correlation", "rms_residual_m", "iterations",
                "converged", "identifiable"):  # fmt: skip
        assert key in record
    speed = record["parameters"]["speed"]["value"]
    assert abs(speed - 25.0) < 3 * record["std_errors"]["speed"] + 1e-9
    # The fitted file reloads, keeping the numbers that were not free.
    fitted, original = bj.load_design(out / "fitted.toml"), bj.load_design("sport_twoarm")
    np.testing.assert_allclose(float(fitted.airfoil.cl0), float(original.airfoil.cl0))
    np.testing.assert_allclose(fitted.planform.span, original.planform.span)
    assert (out / "fit.png").stat().st_size > 10_000


def test_boomerang_fit_refuses_bad_requests_in_one_line(tmp_path, capsys):
    track = tmp_path / "t.csv"
    track.write_text("t,x,y,z\n" + "".join(f"{0.1 * k},{k},0,1\n" for k in range(8)))
    cases = {
        ("--free", "wingspan"): "wingspan",
        ("--free", "speed=30:20"): "speed",
        ("--free", "speed=a:b"): "bounds are LOW:HIGH",
    }
    for (flag, value), expected in cases.items():
        assert main(["fit", str(track), flag, value, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
    assert main(["fit", str(track), str(tmp_path / "none.csv"), "--free", "speed"]) == 2
    assert "none.csv" in capsys.readouterr().err
    early = tmp_path / "early.csv"
    early.write_text("t,x,y,z\n" + "".join(f"{0.1 * k - 0.2},{k},0,1\n" for k in range(8)))
    assert main(["fit", str(early), "--free", "speed", "--out", str(tmp_path / "o")]) == 2
    assert "times are from the release" in capsys.readouterr().err
