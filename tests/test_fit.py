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
from boomerang_jax.fit import (
    ROBUST_SCALE,
    FitProblem,
    _residuals_and_jacobian,
    fit,
    robust_residuals,
    to_track_frame,
)
from boomerang_jax.track import load_track, track_from_arrays, write_track_csv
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


def _free():
    """Speed, inclination and C_l0 with their bounds: the free numbers of `space`, of the
    edge-of-the-box start and of ``boomerang fit``'s test. Fits that agree in these
    numbers, the track's frames, the flight options and the loss run one compiled
    program (JAX compiles a fit anew for each, and the compile is most of a fit's time),
    so those tests share `fitted`'s. The inclination's bounds are ``boomerang fit``'s
    default about a 70 deg start (`boomerang_jax.fit.default_variable`)."""
    return (
        bj.Variable("speed", 15.0, 35.0, "m/s"),
        bj.Variable("inclination", 50.0, 89.9, "deg"),
        bj.Variable("cl0", 0.3, 0.8),
    )


def _with_cl0(design, cl0):
    # dtype given: an unweakened float like a loaded design's, so that a design read by
    # ``boomerang fit`` has this one's array types (and shares its compiled fit).
    return eqx.tree_at(lambda d: d.airfoil.cl0, design, jnp.asarray(cl0, dtype=float))


@pytest.fixture(scope="module")
def space(sport):
    """Speed, inclination and C_l0 free, the fit started 2 m/s, 3 deg and 0.05 off."""
    return bj.DesignSpace(_free(), _with_cl0(sport, 0.496), _throw(23.0, 70.0))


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


@pytest.mark.slow
def test_a_ground_track_fits_with_the_horizontal_positions_alone(space, observed, fitted):
    """The same track without its heights: the fit still recovers the numbers within 3
    standard errors, each error at least the full track's, and the residual is the
    noise of two coordinates; the heights are no residuals (NaN)."""
    ground = track_from_arrays(observed.times, observed.positions[:, :2], 0.03, "ground")
    result = fit(space, ground, bj.SimulationOptions(model=MODEL))
    assert result.converged
    truth = np.array([TRUTH[n] for n in result.names])
    assert np.all(np.abs((result.values - truth) / result.std_errors) < 3.0)
    assert np.all(result.std_errors >= fitted.std_errors * (1 - 1e-6))
    assert abs(result.rms_residual_m / (np.sqrt(2) * 0.03) - 1) < 0.1
    assert np.all(np.isnan(result.residuals_m[:, 2]))


@pytest.mark.slow
def test_the_inflow_gain_is_recovered_beside_the_speed(sport, observed):
    """The track was flown with the inflow gain 1; started at 1.6 (and 1 m/s slow), the
    fit brings both back within 3 standard errors."""
    start = eqx.tree_at(lambda d: d.airfoil.inflow_gain, sport, jnp.asarray(1.6))
    variables = (bj.Variable("inflow_gain", 0.3, 3.0), bj.Variable("speed", 15.0, 35.0, "m/s"))
    space = bj.DesignSpace(variables, start, _throw(24.0, 73.0))
    result = fit(space, observed, bj.SimulationOptions(model=MODEL))
    assert result.converged
    z = (result.values - np.array([1.0, 25.0])) / result.std_errors
    assert np.all(np.abs(z) < 3.0), z


def test_the_forward_mode_jacobian_is_the_finite_difference(space, observed):
    """``jax.jacfwd`` of the fit's residuals is their central difference. Both come from
    `boomerang_jax.fit._residuals_and_jacobian` (the residuals and their ``jacfwd``, the
    function the Gauss-Newton polish evaluates): one compiled program, which the
    edge-of-the-box test's polish then reuses."""
    problem = FitProblem.of(space, observed, bj.SimulationOptions(model=MODEL))
    z = space.unconstrained(jnp.asarray([TRUTH["speed"], TRUTH["inclination"] * DEGREE,
                                         TRUTH["cl0"]]))  # fmt: skip

    def residual(x):
        return np.asarray(_residuals_and_jacobian(problem, x)[0])

    jacobian = np.asarray(_residuals_and_jacobian(problem, z)[1])
    assert jacobian.shape == (3 * observed.n, 3)
    h = 1e-4
    for k in range(3):
        e = jnp.zeros(3).at[k].set(h)
        fd = (residual(z + e) - residual(z - e)) / (2 * h)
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
    starts = [_throw(23.0, 73.0), _throw(27.0, 73.0)]
    result = fit(space, tracks, bj.SimulationOptions(model=MODEL), throws=starts)
    assert result.names == ("cl0", "speed@1", "speed@2") and result.converged
    np.testing.assert_allclose(result.initial, [0.5, 23.0, 27.0], rtol=1e-9)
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
    """``boomerang simulate`` writes the 73 deg throw's track; its first 4 s, less the
    frames of 2.0-2.3 s, are the `observed` fixture's frames (and the flight the
    `observed` one), and ``--free`` names `space`'s numbers and bounds (the inclination's
    by default), so ``boomerang simulate`` and ``boomerang fit`` run the programs that
    `observed` and `fitted` compiled. The fit writes its record, the fitted design (the
    fitted C_l0 in it, the numbers that were not free kept) and its figure."""
    track = tmp_path / "throw.csv"
    throw_args = ["--design", "sport_twoarm", "--spin-rad-s", "62.8319", "--elevation-deg", "0",
                  "--wind-mph", "0", "--release-height-m", "1.5", "--model", "averaged",
                  "--inflow", "pitt-peters", "--pitching-moment"]  # fmt: skip
    assert main(["simulate", *throw_args, "--speed-mph", "55.9234", "--inclination-deg", "73",
                 "--track-csv", str(track), "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    full = load_track(track)
    keep = (full.times < 4.0) & ~((full.times >= 2.0) & (full.times <= 2.3))
    write_track_csv(track_from_arrays(full.times[keep], full.positions[keep], full.sigma[keep]),
                    track)  # fmt: skip
    out = tmp_path / "fit"
    argv = ["fit", str(track), *throw_args, "--speed-mph", "52", "--inclination-deg", "70",
            "--free", "speed=15:35,inclination,cl0=0.3:0.8", "--out", str(out), "--json",
            "--quiet", "--track-start", "1:speed=23.5"]  # fmt: skip
    assert main(argv) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["initial"]["speed"] == pytest.approx(23.5)  # --track-start over --speed-mph
    assert record["initial"]["inclination"] == pytest.approx(70.0)
    for key in ("parameters", "std_errors", "correlation", "rms_residual_m", "iterations",
                "converged", "identifiable"):  # fmt: skip
        assert key in record
    assert record["converged"]
    for name in ("speed", "inclination", "cl0"):
        value = record["parameters"][name]["value"]
        assert abs(value - TRUTH[name]) < 3 * record["std_errors"][name] + 1e-9, name
    # The fitted file reloads, with the fitted C_l0 and the numbers that were not free.
    fitted, original = bj.load_design(out / "fitted.toml"), bj.load_design("sport_twoarm")
    np.testing.assert_allclose(float(fitted.airfoil.cl0), record["parameters"]["cl0"]["value"],
                               rtol=1e-12)  # fmt: skip
    assert float(fitted.airfoil.cl0) != float(original.airfoil.cl0)
    np.testing.assert_allclose(float(fitted.airfoil.cl_alpha), float(original.airfoil.cl_alpha))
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
    starts = {
        "3:speed=20": "a track number, 1 to 1",
        "speed=20": "a track number",
        "1:cl0=0.5": "'cl0' is not a release number",
        "1:speed=fast": "speed = 'fast' is not a number",
        "1:speed=-5": "speed",
    }
    for value, expected in starts.items():
        argv = ["fit", str(track), "--free", "speed", "--track-start", value]
        assert main(argv + ["--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
    assert main(["fit", str(track), str(tmp_path / "none.csv"), "--free", "speed"]) == 2
    assert "none.csv" in capsys.readouterr().err
    early = tmp_path / "early.csv"
    early.write_text("t,x,y,z\n" + "".join(f"{0.1 * k - 0.2},{k},0,1\n" for k in range(8)))
    assert main(["fit", str(early), "--free", "speed", "--out", str(tmp_path / "o")]) == 2
    assert "times are from the release" in capsys.readouterr().err


def test_the_robust_losses_rescale_residuals_to_their_rho():
    """Squares of the rescaled residuals are 2 rho(r) (Huber, Cauchy); the rescaling is
    the identity for small residuals, continuous at Huber's corner, and has a finite
    gradient everywhere, zero included."""
    r = jnp.linspace(-12.0, 12.0, 2401)
    # Jitted: run op by op, each of the rescaling's and its gradient's operations is
    # compiled on its own, which took seconds.
    rescaled = jax.jit(robust_residuals, static_argnums=1)
    for loss, k in ROBUST_SCALE.items():
        a = np.abs(np.asarray(r))
        rho = np.where(a <= k, a**2 / 2, k * a - k**2 / 2) if loss == "huber" else (
            k**2 / 2 * np.log1p((a / k) ** 2))  # fmt: skip
        np.testing.assert_allclose(np.asarray(rescaled(r, loss)) ** 2, 2 * rho,
                                   rtol=1e-12, atol=1e-14)  # fmt: skip
        slope = jax.jit(jax.vmap(jax.grad(lambda x, loss=loss: robust_residuals(x, loss))))(r)
        assert np.all(np.isfinite(np.asarray(slope)))
        assert abs(float(jax.grad(lambda x, loss=loss: robust_residuals(x, loss))(0.0)) - 1) < 1e-12
    np.testing.assert_array_equal(robust_residuals(r, "squared"), r)
    k = ROBUST_SCALE["huber"]
    below, above = rescaled(jnp.array([k - 1e-9, k + 1e-9]), "huber")
    assert abs(float(above - below)) < 1e-8


def test_the_track_frame_is_turned_then_shifted():
    p = jnp.array([[1.0, 0.0, 2.0], [0.0, 3.0, -1.0]])
    q = to_track_frame(p, ["track_heading", "track_x", "track_z"], [jnp.pi / 2, 0.5, 1.0])
    np.testing.assert_allclose(q, [[0.5, 1.0, 3.0], [-2.5, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(to_track_frame(p, [], []), p)


@pytest.fixture(scope="module")
def windy_camera(sport):
    """The 73 deg throw in a 2 m/s wind (x 1.5, y -1.3 m/s), its track seen by a camera
    turned 4 deg and 0.6 m off (x -0.4, y 0.5 m), 4 s at 60 Hz, 3 cm noise."""
    throw = eqx.tree_at(lambda t: t.wind, _throw(25.0, 73.0), bj.Wind([1.5, -1.3, 0.0]))
    flight = bj.simulate(sport, throw, bj.SimulationOptions(model=MODEL))
    track = bj.synthetic_track(flight, 60.0, 0.03, seed=3)
    keep = track.times < 4.0
    seen = to_track_frame(jnp.asarray(track.positions[keep]), ["track_heading", "track_x",
                          "track_y"], [4.0 * DEGREE, -0.4, 0.5])  # fmt: skip
    return track_from_arrays(track.times[keep], np.asarray(seen), 0.03, "camera")


@pytest.mark.slow
def test_the_wind_and_the_cameras_frame_are_fitted_beside_the_throw(sport, windy_camera):
    space = bj.DesignSpace(
        (bj.Variable("speed", 15.0, 35.0, "m/s"), bj.Variable("wind_x", -5.0, 5.0, "m/s"),
         bj.Variable("wind_y", -5.0, 5.0, "m/s")),
        sport, _throw(24.0, 73.0),
    )  # fmt: skip
    alignment = (bj.Variable("track_heading", -20.0, 20.0, "deg"),
                 bj.Variable("track_x", -2.0, 2.0), bj.Variable("track_y", -2.0, 2.0))  # fmt: skip
    result = fit(space, windy_camera, bj.SimulationOptions(model=MODEL), alignment=alignment)
    assert result.converged and result.names[3:] == ("track_heading", "track_x", "track_y")
    truth = np.array([25.0, 1.5, -1.3, 4.0, -0.4, 0.5])
    z = (result.values - truth) / result.std_errors
    assert np.all(np.abs(z) < 3.0), z
    assert np.all(result.identifiable)
    np.testing.assert_allclose(np.asarray(result.throw.wind.velocity)[:2], result.values[1:3])
    assert abs(result.rms_residual_m / (np.sqrt(3) * 0.03) - 1) < 0.1


@pytest.mark.slow
def test_a_robust_loss_ignores_tracking_outliers_that_bias_least_squares(space, observed, fitted):
    """Every 15th point of the track thrown 1.5 m off (a tracker's wrong blob): least
    squares lands many of the clean track's standard errors from the truth, the Huber
    fit within three of its own (and of the clean fit's)."""
    positions = observed.positions.copy()
    positions[::15] += np.array([1.5, -1.0, 0.5])
    spoiled = track_from_arrays(observed.times, positions, 0.03, "outliers")
    truth = np.array([TRUTH[n] for n in ("speed", "inclination", "cl0")])
    squared = fit(space, spoiled, bj.SimulationOptions(model=MODEL))
    assert np.max(np.abs(squared.values - truth) / fitted.std_errors) > 10.0
    robust = fit(space, spoiled, bj.SimulationOptions(model=MODEL), loss="huber")
    assert robust.converged and robust.loss == "huber"
    for scale in (robust.std_errors, fitted.std_errors):
        z = (robust.values - truth) / scale
        assert np.all(np.abs(z) < 3.0), z


def test_fit_refuses_bad_options_in_one_line(space, observed):
    unweighted = track_from_arrays(observed.times, observed.positions, None, "no sigma")
    cases = [
        (dict(loss="l1"), "loss = 'l1'"),
        (dict(starts=-1), "starts = -1"),
        (dict(alignment=(bj.Variable("speed", 1.0, 2.0),)), "alignment number 'speed'"),
        (dict(alignment=(bj.Variable("track_x", 0.5, 2.0),)), "must hold 0"),
        (dict(throws=[_throw(25.0, 73.0)] * 2), "2 starting throws for 1 tracks"),
    ]
    for kwargs, message in cases:
        with pytest.raises(bj.DesignError, match=message):
            fit(space, observed, **kwargs)
    with pytest.raises(bj.DesignError, match="no sigma column"):
        fit(space, unweighted, loss="huber")
    with pytest.raises(bj.DesignError, match="only a fit takes it"):
        bj.DesignSpace((bj.Variable("track_heading", -5.0, 5.0, "deg"),), space.design,
                       space.throw)  # fmt: skip


def test_the_wind_and_the_new_section_numbers_are_design_space_variables(sport):
    throw = eqx.tree_at(lambda t: t.wind, _throw(25.0, 73.0), bj.Wind([1.0, -2.0, 0.5]))
    design = eqx.tree_at(lambda d: (d.airfoil.cm0, d.airfoil.cl_max), sport,
                         (jnp.asarray(-0.02), jnp.asarray(1.1)))  # fmt: skip
    space = bj.DesignSpace(
        (bj.Variable("wind_y", -5.0, 5.0, "m/s"), bj.Variable("cm0", -0.1, 0.1),
         bj.Variable("cl_max", 0.8, 1.5)),
        design, throw,
    )  # fmt: skip
    np.testing.assert_allclose(space.base_values(), [-2.0, -0.02, 1.1])
    new_design, new_throw = space.build(space.unconstrained(jnp.array([3.0, 0.05, 1.2])))
    np.testing.assert_allclose(new_throw.wind.velocity, [1.0, 3.0, 0.5])
    np.testing.assert_allclose([new_design.airfoil.cm0, new_design.airfoil.cl_max], [0.05, 1.2])


@pytest.mark.slow
def test_a_start_at_the_edge_of_the_box_ends_on_a_bound_and_multi_start_recovers(
    sport, observed, fitted
):
    """Started at 33 m/s, 86 deg and C_l0 0.32, one fit runs into the bounds: it says so
    (not converged, the numbers named). A seeded screen of 16 starts finds the minimum
    the fit from the good start found."""
    space = bj.DesignSpace(_free(), _with_cl0(sport, 0.32), _throw(33.0, 86.0))
    single = fit(space, observed, bj.SimulationOptions(model=MODEL))
    assert not single.converged and single.at_bounds
    assert single.rms_residual_m > 10 * fitted.rms_residual_m
    multi = fit(space, observed, bj.SimulationOptions(model=MODEL), starts=16, seed=0)
    assert multi.converged and not multi.at_bounds
    assert np.all(np.abs(multi.values - fitted.values) < 0.01 * fitted.std_errors)


def test_gauss_newton_polish_halves_a_step_that_raises_the_cost():
    """``r = (atan z, 0.1)`` from z = 3: the full Gauss-Newton step lands at z = -9.5,
    where the cost is higher; halved twice it descends, and the polish converges to the
    minimum z = 0. Where no step gives finite numbers, the start is kept, unpolished."""
    from boomerang_jax.fit import gauss_newton_polish

    seen = []

    def evaluate(z):
        z = np.asarray(z, dtype=float)
        seen.append(float(z[0]))
        r = np.array([np.arctan(z[0]), 0.1])
        return z, r, np.array([[1.0 / (1.0 + z[0] ** 2)], [0.0]])

    (z, _, _), polished = gauss_newton_polish(evaluate, np.array([3.0]))
    assert seen[1] == pytest.approx(3.0 - 10.0 * np.arctan(3.0))  # the full step, refused
    assert np.arctan(abs(seen[1])) > np.arctan(3.0)
    assert polished and abs(z[0]) < 1e-8

    def failing(z):
        return evaluate(z) if float(np.asarray(z)[0]) == 3.0 else None

    (z, _, _), polished = gauss_newton_polish(failing, np.array([3.0]))
    assert z[0] == 3.0 and not polished
