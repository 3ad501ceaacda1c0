"""The `boomerang theory` command, as a user runs it."""

import json

import numpy as np
import pytest

from boomerang_jax.cli import main
from boomerang_jax.units import INCH, SLUG

REQUIRED = [
    "mass_kg", "cg_m", "inertia_kg_m2", "flight_path_radius_m", "flight_path_radius_chi_m",
    "equilibrium_inclination_deg", "chi_min", "cl_bar", "cm_bar", "trim_ratio",
    "trim_alpha_deg", "stable",
]  # fmt: skip


@pytest.fixture(scope="module")
def theory_json():
    def run(*args):
        import contextlib
        import io

        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main(["theory", "--json", *args]) == 0
        return json.loads(out.getvalue())

    return run


@pytest.mark.slow
def test_theory_json_for_the_built_in_v(theory_json):
    result = theory_json()
    assert all(key in result for key in REQUIRED)
    np.testing.assert_allclose(result["mass_kg"], 0.0207 * SLUG)
    assert np.shape(result["cg_m"]) == (3,) and np.shape(result["inertia_kg_m2"]) == (3, 3)
    np.testing.assert_allclose(result["flight_path_radius_m"] / INCH, 2783, atol=2)  # Sec. XII
    # Eqn 64 at chi = 1: sin^2 = 1/(3/4 + 1/2); Eqn 44/57 at alpha = 0.
    np.testing.assert_allclose(
        result["equilibrium_inclination_deg"], np.degrees(np.arcsin(np.sqrt(0.8)))
    )
    np.testing.assert_allclose([result["cl_bar"], result["cm_bar"]], [0.262 * 5 / 6, 0.262 / 3])
    np.testing.assert_allclose(
        result["trim_ratio"], 0.534 / (0.0207 * 144) * np.sin(np.radians(75)) ** 2
    )
    assert result["trim_exists"] is False and result["trim_alpha_deg"] is None


@pytest.mark.slow
def test_theory_trims_a_design_that_can(theory_json):
    result = theory_json("--design", "tri_blade", "--chi", "1.2", "--theta-deg", "60")
    assert result["trim_exists"] and result["stable"]
    assert -20 < result["trim_alpha_deg"] < 20


@pytest.mark.parametrize(
    "args,message",
    [
        (["--chi", "-1"], "chi = -1 is outside (0, 20)"),
        (["--theta-deg", "120"], "theta = 120 deg is outside (0, 90] deg"),
        (["--design", "no_such_design"], "no built-in design 'no_such_design'"),
        (["--design", "missing.toml"], "design file 'missing.toml' does not exist"),
    ],
)
def test_theory_bad_input_is_one_line(capsys, args, message):
    assert main(["theory", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


SIMULATE_KEYS = [
    "flight_time_s", "landing_point_m", "max_distance_m", "max_height_m", "closest_approach_m",
    "closest_approach_time_s",
    "launch_curvature_radius_m", "steps", "outcome", "succeeded", "returned",
    "max_height_time_s", "within_model_validity", "warnings", "throw",
]  # fmt: skip


@pytest.mark.slow
def test_simulate_json_and_plot(tmp_path, capsys):
    plot = tmp_path / "flight.png"
    assert main(["simulate", "--model", "averaged", "--json", "--plot", str(plot)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert all(key in result for key in SIMULATE_KEYS)
    assert result["outcome"] == "landed" and result["succeeded"] and not result["warnings"]
    assert len(result["landing_point_m"]) == 3
    np.testing.assert_allclose(result["chi_0"], 1.0, rtol=1e-3)  # 88 rad/s at 60 mph, R = 12 in
    assert plot.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args,message",
    [
        (["--speed-mph", "0"], "--speed-mph = 0; the release speed must be > 0"),
        (["--speed", "-3"], "--speed = -3; the release speed must be > 0"),
        (["--wind-mph", "-1"], "--wind-mph = -1; the wind speed must be >= 0"),
        (["--air-density", "-1"], "air_density = -1 kg/m^3 is outside"),
        (["--gravity", "nan"], "gravity = nan is not a finite number"),
        (["--elevation-deg", "-5"], "a throw into the ground"),
        (["--model", "averaged", "--inclination-deg", "95"], "throw.inclination = 95 deg"),
    ],
)
def test_simulate_bad_input_is_one_line(capsys, args, message):
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


@pytest.mark.slow
def test_simulate_takes_si_options_and_says_what_it_flew(capsys):
    """``--speed`` and ``--wind`` in m/s fly the same throw as the mph defaults (60 and 5
    mph), the JSON's ``throw`` is that throw, and ``--release-phase-deg``, the air
    density and gravity reach the flight."""

    def run(*extra):
        code = main(["simulate", "--model", "averaged", "--json", *extra])
        return code, json.loads(capsys.readouterr().out)

    code, default = run()
    code_si, si = run("--speed", "26.8224", "--wind", "2.2352")
    assert code == code_si == 0
    assert si["throw"] == default["throw"]
    np.testing.assert_allclose(si["landing_point_m"], default["landing_point_m"], rtol=1e-12)
    throw = default["throw"]
    np.testing.assert_allclose([throw["speed_m_s"], throw["spin_rad_s"], throw["inclination_deg"],
                                throw["elevation_deg"], throw["aim_deg"]],
                               [26.8224, 88.0, 75.0, 30.0, 90.0], rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.linalg.norm(throw["wind_m_s"]), 2.2352, rtol=1e-12)
    assert throw["handedness"] == "right"
    _, phased = run("--release-phase-deg", "45")
    assert phased["throw"]["release_phase_deg"] == pytest.approx(45.0)
    _, thin = run("--air-density", "1.0", "--gravity", "9.7")
    assert thin["landing_point_m"] != default["landing_point_m"]
    # Thinner air (18% less): Eqn 63's path radius goes as 1 / rho, the path opens.
    assert thin["circle_fit_radius_m"] > default["circle_fit_radius_m"]
