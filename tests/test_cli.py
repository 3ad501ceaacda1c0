"""The `boomerang theory` command, as a user runs it."""

import json

import jax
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


SIMULATE_KEYS = [
    "flight_time_s", "landing_point_m", "max_distance_m", "max_height_m", "closest_approach_m",
    "closest_approach_time_s",
    "launch_curvature_radius_m", "steps", "outcome", "succeeded", "returned",
    "max_height_time_s", "within_model_validity", "warnings", "throw",
]  # fmt: skip


@pytest.mark.slow
def test_simulate_json_and_plot(tmp_path, capsys):
    plot, gif = tmp_path / "flight.png", tmp_path / "flight.gif"
    argv = ["simulate", "--model", "averaged", "--json", "--plot", str(plot), "--animate", str(gif)]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["animation"] == str(gif) and gif.stat().st_size > 10_000
    assert all(key in result for key in SIMULATE_KEYS)
    assert result["outcome"] == "landed" and result["succeeded"] and not result["warnings"]
    assert len(result["landing_point_m"]) == 3
    np.testing.assert_allclose(result["chi_0"], 1.0, rtol=1e-3)  # 88 rad/s at 60 mph, R = 12 in
    assert plot.stat().st_size > 10_000


# Bad input to every command: tests/test_bad_inputs.py.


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
    # With no angle of attack the disk banks at the inclination given.
    assert throw["release_disk_inclination_deg"] == pytest.approx(75.0, abs=1e-9)
    _, phased = run("--release-phase-deg", "45")
    assert phased["throw"]["release_phase_deg"] == pytest.approx(45.0)
    _, thin = run("--air-density", "1.0", "--gravity", "9.7")
    assert thin["landing_point_m"] != default["landing_point_m"]
    # Thinner air (18% less): Eqn 63's path radius goes as 1 / rho, the path opens.
    assert thin["circle_fit_radius_m"] > default["circle_fit_radius_m"]


@pytest.mark.slow
def test_a_left_handed_throw_is_the_mirror_image(capsys):
    """``--handedness left`` flies the design's mirror twin, mirrored: in still air, a
    throw along +Y (aim 90 deg) lands at the mirror image in the Y-Z plane."""

    def run(*extra):
        argv = ["simulate", "--model", "averaged", "--wind", "0", "--json", *extra]
        assert main(argv) == 0
        return json.loads(capsys.readouterr().out)

    right, left = run(), run("--handedness", "left")
    assert left["throw"]["handedness"] == "left" and left["design"].endswith("(left-handed)")
    x, y, z = right["landing_point_m"]
    np.testing.assert_allclose(left["landing_point_m"], [-x, y, z], rtol=1e-9, atol=1e-9)
    assert left["flight_time_s"] == pytest.approx(right["flight_time_s"], rel=1e-9)


def test_new_design_writes_a_template_that_loads_and_documents_every_key(tmp_path, capsys):
    from boomerang_jax.design_io import load_design
    from boomerang_jax.design_template import documented_keys

    path = tmp_path / "mine.toml"
    assert main(["new-design", "mine", "--out", str(path)]) == 0
    text = path.read_text()
    design, sport = load_design(path), load_design("sport_twoarm")
    assert design.name == "mine"
    for a, b in zip(jax.tree_util.tree_leaves(design), jax.tree_util.tree_leaves(sport),
                    strict=True):  # fmt: skip
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-15)
    # Every key of the format is on a line of its own (the optional ones commented out).
    table = ""
    seen = set()
    for line in text.splitlines():
        line = line.lstrip("# ").strip()
        if line.startswith("["):
            table = line.strip("[]")
        elif " = " in line:
            key = line.split(" = ")[0]
            seen.add(f"{table}.{key}" if table else key)
    assert documented_keys() <= seen, documented_keys() - seen
    # The optional tables, uncommented, load too (and the mass override is used).
    required, _, optional = text.partition("# -- optional tables")
    uncommented = "\n".join(
        line[2:] if line.startswith("# [") or line.startswith("# ") and " = " in line else line
        for line in optional.splitlines()[1:]
    )
    path.write_text(required + uncommented)
    full = load_design(path)
    assert full.mass_override is not None and float(full.mass_override.mass) == 0.130
    assert full.ballast.mass.shape == (1,) and full.reference is not None
    # Never replaces a file unasked; a bad name is one line.
    assert main(["new-design", "mine", "--out", str(path)]) == 2
    assert "exists; give another --out, or --force" in capsys.readouterr().err
    assert main(["new-design", "mine", "--out", str(path), "--force"]) == 0
    assert main(["new-design", "../up"]) == 2
    assert "a name is letters, digits" in capsys.readouterr().err


@pytest.mark.slow
def test_compare_puts_designs_side_by_side(tmp_path, capsys):
    """The same design twice: identical columns, each the design's own theory numbers
    (`theory_summary` at the throw's inclination and chi) and flight."""
    from boomerang_jax.design_io import design_path, load_design
    from boomerang_jax.summary import theory_summary
    from boomerang_jax.units import DEGREE

    argv = ["compare", "sport_twoarm", str(design_path("sport_twoarm")), "--speed", "25",
            "--spin-rad-s", "62.83", "--inclination-deg", "73", "--elevation-deg", "0",
            "--wind", "0", "--release-height-m", "1.5", "--out", str(tmp_path),
            "--json"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert len(result["designs"]) == 2 and result["designs"][0] != result["designs"][1]
    a, b = result["flights"]
    assert a["landing_point_m"] == b["landing_point_m"] and a["throw"] == b["throw"]
    chi = 62.83 * float(load_design("sport_twoarm").reference_quantities().radius) / 25.0
    expected = theory_summary(load_design("sport_twoarm"), 73 * DEGREE, chi)
    for theory in result["theory"]:
        np.testing.assert_allclose(theory["flight_path_radius_m"],
                                   expected["flight_path_radius_m"], rtol=1e-12)  # fmt: skip
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "compare.json").read_text()) == result
    assert main(["compare", "sport_twoarm"]) == 2


def test_draw_writes_the_cutting_template(tmp_path, capsys):
    assert main(["draw", "sport_twoarm", "--out", f"{tmp_path}/", "--formats", "svg,dxf"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sport_twoarm.dxf", "sport_twoarm.svg"]
    assert "scale bar must measure 100 mm" in capsys.readouterr().out
    assert main(["draw", "sport_twoarm", "--formats", "pdf"]) == 2
    assert "unknown template format 'pdf'" in capsys.readouterr().err


def _boomerang(*argv, cwd):
    """The installed ``boomerang`` command (``python -m boomerang_jax.cli`` where the
    console script is not on the path) in a fresh process, its output through pipes."""
    import os
    import shutil
    import subprocess
    import sys

    script = shutil.which("boomerang", path=os.path.dirname(sys.executable))
    command = [script] if script else [sys.executable, "-m", "boomerang_jax.cli"]
    env = {**os.environ, "BOOMERANG_JAX_CACHE": "off"}
    return subprocess.run([*command, *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, check=False)  # fmt: skip


@pytest.mark.slow
def test_the_command_in_a_fresh_process_prints_everything_and_exits_with_its_status(tmp_path):
    """The process ends at once after its work (`cli.entry`): what it printed to the
    pipes is all there, its files are whole, and the exit status is the command's."""
    theory = _boomerang("theory", "--json", cwd=tmp_path)
    assert theory.returncode == 0, theory.stderr
    assert set(REQUIRED) <= set(json.loads(theory.stdout))
    bad = _boomerang("theory", "--chi", "0", cwd=tmp_path)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip() == "boomerang theory: error: chi = 0 is outside (0, 20)"
    made = _boomerang("new-design", "mine", cwd=tmp_path)
    assert made.returncode == 0 and "written: mine.toml" in made.stdout
    drawn = _boomerang("draw", str(tmp_path / "mine.toml"), "--formats", "svg", cwd=tmp_path)
    assert drawn.returncode == 0, drawn.stderr
    svg = (tmp_path / "out" / "draw" / "mine.svg").read_text()
    assert svg.rstrip().endswith("</svg>")
