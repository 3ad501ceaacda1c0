"""Design variables, objectives and optimisers (issue 4)."""

import dataclasses
import json
import shlex

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax import cli, studies
from boomerang_jax import objectives as obj
from boomerang_jax import optimize as opt
from boomerang_jax.design_io import load_design, save_design
from boomerang_jax.parameters import DesignSpace, Variable, validated
from boomerang_jax.section import SectionModel, form_factor
from boomerang_jax.throw import paper_throw
from boomerang_jax.trajectory import simulate
from boomerang_jax.validation import DesignError

ACCURATE = bj.SimulationOptions(model="averaged", solver="tsit5", rtol=1e-10, atol=1e-10)
# A returning flight of the redesign study's space (SI: thickness ratio, camber, root chord,
# inclination, elevation, chi, angle of attack, aim), found by its random screen.
RETURNING = jnp.array([0.0971, 0.0755, 0.0604, 0.8387, 0.5388, 1.45, -0.1455, 0.9148])


@pytest.fixture(scope="module")
def redesign_space():
    return studies.redesign_space(bj.load_design("vassberg_v"))


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


# -- design variables --------------------------------------------------------------------------
def test_bounds_hold_for_any_z(redesign_space):
    """The sigmoid bijection: whatever an optimiser does to z, every free number stays in
    its bounds and the built design and throw pass validation."""
    space = redesign_space
    rng = np.random.default_rng(0)
    for z in [
        jnp.full(8, -40.0),
        jnp.full(8, 40.0),
        jnp.zeros(8),
        jnp.asarray(rng.normal(0, 5, 8)),
    ]:
        values = np.asarray(space.values(z))
        assert np.all(values >= np.asarray(space.lower)) and np.all(
            values <= np.asarray(space.upper)
        )
        design, throw = space.build(z)
        validated(design), validated(throw)  # raises DesignError if anything is out of range
    np.testing.assert_allclose(space.values(space.initial()), space.base_values(), rtol=1e-12)


def test_fixed_numbers_pass_through(redesign_space):
    """Building at the base z returns the base design (the section model calibrated on it
    reproduces its airfoil); at any z the numbers that are not free are untouched."""
    space = redesign_space
    design, throw = space.build(space.initial())
    for a, b in zip(_leaves((design, throw)), _leaves((space.design, space.throw)), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    moved, moved_throw = space.build(space.initial() + 0.7)
    for name in ("span", "taper", "sweep", "arm_angle", "offset", "twist"):
        np.testing.assert_array_equal(
            getattr(moved.planform, name), getattr(space.design.planform, name)
        )
    np.testing.assert_array_equal(moved.density, space.design.density)
    np.testing.assert_array_equal(moved_throw.speed, space.throw.speed)
    np.testing.assert_array_equal(moved_throw.wind.velocity, space.throw.wind.velocity)
    # Per-blade numbers keep each blade's sign: the V's sweeps are +-40 deg.
    swept = DesignSpace((Variable("sweep", 10, 60, "deg"),), space.design, space.throw)
    d, _ = swept.build(swept.unconstrained(jnp.array([np.radians(30.0)])))
    np.testing.assert_allclose(np.degrees(d.planform.sweep), [30.0, -30.0])


def test_mass_variables_keep_inertia_consistent():
    """With a mass override, ``mass`` scales mass and inertia together (the triangle
    inequality holds for any value) and ``inertia_scale`` scales the inertia alone."""
    design = bj.load_design("vassberg_v")
    space = DesignSpace(
        (Variable("mass", 100, 500, "g"), Variable("inertia_scale", 0.5, 2.0)),
        design,
        paper_throw(design),
    )
    d, _ = space.build(space.unconstrained(jnp.array([0.15, 1.5])))
    base = design.mass_override
    np.testing.assert_allclose(d.mass_override.mass, 0.15)
    np.testing.assert_allclose(d.mass_override.inertia, base.inertia * 0.15 / base.mass * 1.5)
    validated(d)


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda d, t: DesignSpace((Variable("chord", 1, 2),), d, t), "unknown design variable"),
        (lambda d, t: DesignSpace((Variable("span", 1, 2, "furlong"),), d, t), "unknown unit"),
        (lambda d, t: DesignSpace((Variable("taper", 0.9, 0.1),), d, t), "lower < upper"),
        (lambda d, t: DesignSpace((Variable("taper", 0.8, 0.9),), d, t), "outside its bounds"),
        (lambda d, t: DesignSpace((Variable("camber", 0.0, 0.1),), d, t), "section model"),
        (
            lambda d, t: DesignSpace((Variable("mass", 0.1, 1.0),), studies.derived_mass(d), t),
            "needs a mass_override",
        ),
        (lambda d, t: DesignSpace((Variable("cl0[1]", 0.1, 1.0),), d, t), "take an index"),
    ],
)
def test_bad_variables_are_rejected(build, message):
    design = bj.load_design("vassberg_v")
    with pytest.raises(DesignError, match=message):
        build(design, paper_throw(design))


def test_section_model():
    """Calibration reproduces the airfoil; the model is thin-airfoil theory (C_l0 = 4 pi f
    and C_la = 2 pi at unit efficiency) with Hoerner's drag factor."""
    airfoil = bj.load_design("vassberg_v").airfoil
    model = SectionModel.calibrated(airfoil, 0.075)
    same = model.airfoil(airfoil)
    for name in ("cl0", "cl_alpha", "cd0", "thickness_ratio"):
        np.testing.assert_allclose(getattr(same, name), getattr(airfoil, name), rtol=1e-14)
    ideal = SectionModel(camber=0.05, lift_efficiency=1.0, slope_efficiency=1.0, skin_friction=0.01)
    a = ideal.airfoil(airfoil, thickness_ratio=0.12)
    np.testing.assert_allclose(a.cl0, 4 * np.pi * 0.05)
    np.testing.assert_allclose(a.cl_alpha, 2 * np.pi)
    np.testing.assert_allclose(a.cd0, 0.02 * (1 + 0.24 + 60 * 0.12**4))
    assert float(form_factor(0.06)) < float(form_factor(0.15))  # thinner drags less


# -- objectives ----------------------------------------------------------------------------------
def test_circle_fit_recovers_a_circle():
    theta = jnp.linspace(0.3, 2.5, 40)  # an arc, not the whole circle
    points = jnp.stack([3.0 + 7.0 * jnp.cos(theta), -2.0 + 7.0 * jnp.sin(theta)], -1)
    centre, radius = obj.circle_fit(points, jnp.ones(40))
    np.testing.assert_allclose(centre, [3.0, -2.0], atol=1e-10)
    np.testing.assert_allclose(radius, 7.0, rtol=1e-12)


def _all_objectives(space, options):
    def outcomes(z):
        design, throw = space.build(z)
        flight = simulate(design, throw, options)
        return jnp.stack(
            [
                obj.catch_error(flight),
                obj.landing_distance(flight),
                obj.time_aloft(flight),
                obj.max_distance(flight),
                obj.max_height(flight),
                obj.lateral_drift(flight, throw),
                obj.track_radius(flight),
                obj.theory_radius(design, throw),
                obj.theory_radius_chi(design, throw),
                obj.tip_span(design),
                obj.stability_slope(design, throw),
                obj.trim_deficit(design, throw),
                obj.ground_clearance_deficit(flight),
                design.mass_properties().mass,
            ]
        )

    return outcomes


@pytest.mark.slow
def test_objective_gradients_match_finite_differences(redesign_space):
    """Every objective and constraint, differentiated w.r.t. design numbers (thickness,
    camber, chord) and throw numbers (angles, spin ratio, aim) through the simulated
    flight, agrees with central differences: each outcome's gradient vector to 1e-3 of
    its largest entry (max norm), rtol 1e-10 solves.

    The flight is the first 4 s (``t_max``) of a returning flight: out, the farthest
    point and part of the way back. Over its whole 8 s the outcome is so sensitive that
    the adaptive solver's step sequence makes the differences themselves noisy (1% at
    this step, 50% at a 1e-5 step), though the gradients are the same."""
    space = redesign_space
    outcomes = _all_objectives(space, dataclasses.replace(ACCURATE, t_max=4.0))
    z0 = space.unconstrained(RETURNING)
    forward = eqx.filter_jit(outcomes)
    jacobian = np.asarray(eqx.filter_jit(jax.jacrev(outcomes))(z0))
    assert np.all(np.isfinite(jacobian))
    h = 1e-3  # in z: about 2.5e-4 of each variable's range
    differences = np.stack(
        [
            (np.asarray(forward(z0 + h * e)) - np.asarray(forward(z0 - h * e))) / (2 * h)
            for e in jnp.eye(z0.shape[0])
        ],
        axis=1,
    )
    moving = np.max(np.abs(differences), axis=1) > 0
    # Every flight outcome responds (the time aloft is t_max here, so its gradient is 0).
    assert moving[[0, 1, 3, 4, 5, 6, 12]].all() and not moving[2]
    error = np.max(np.abs(jacobian - differences), axis=1)
    scale = np.max(np.abs(differences), axis=1) + 1e-12
    assert np.all(error <= 1e-3 * scale), (error / scale, jacobian, differences)


# -- optimisers ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def radius_problem():
    """Minimise (R_p / 20 m - 1)^2 over C_l0 with Eqn 63: the optimum is known exactly."""
    design = bj.load_design("vassberg_v")
    throw = paper_throw(design)
    space = DesignSpace((Variable("cl0", 0.05, 1.5),), design, throw)
    m = float(design.mass_properties().mass)
    area = float(design.reference_quantities().area)
    exact = 3 * m * np.sin(float(throw.inclination)) / (1.225 * area * 20.0)
    return space, exact


@pytest.mark.slow
def test_optimisers_find_the_known_optimum(radius_problem):
    space, exact = radius_problem
    problem = opt.Problem(space, lambda d, t: ((obj.theory_radius(d, t) / 20.0 - 1.0) ** 2, {}))
    found = opt.bfgs(problem, iterations=60)
    np.testing.assert_allclose(found.history.values[-1, 0], exact, rtol=1e-6)
    found = opt.adam(problem, iterations=300, learning_rate=0.1)
    np.testing.assert_allclose(space.values(found.z)[0], exact, rtol=1e-3)


@pytest.mark.slow
def test_constrained_optimum_and_determinism(radius_problem):
    """Smallest radius with C_l0 <= 0.5 as a constraint (not a bound): the augmented
    Lagrangian lands on the constraint. The same inputs give the same history."""
    space, _ = radius_problem
    problem = opt.Problem(
        space, lambda d, t: (obj.theory_radius(d, t) / 10.0, {"cl0": (d.airfoil.cl0 - 0.5) / 0.1})
    )
    for method, tolerance in [(opt.bfgs, 1e-5), (opt.adam, 2e-3)]:
        first = method(problem, iterations=200)
        np.testing.assert_allclose(space.values(first.z)[0], 0.5, rtol=tolerance)
        assert first.history.objective.shape[0] > 10
        again = method(problem, iterations=200)
        np.testing.assert_array_equal(first.history.objective, again.history.objective)


@pytest.mark.slow
def test_optimised_flight_is_reproduced_by_boomerang_simulate(redesign_space, tmp_path, capsys):
    """A short throw optimisation; the saved design is valid, reloads to the same
    numbers, and `boomerang simulate` of it reproduces the optimised catch error."""
    design, throw = redesign_space.build(redesign_space.unconstrained(RETURNING))
    space = DesignSpace(
        (Variable("elevation", 20, 45, "deg"), Variable("chi", 1.0, 1.8)), design, throw
    )
    options = bj.SimulationOptions(model="averaged")
    problem = opt.Problem(space, lambda d, t: (simulate(d, t, options).catch_error, {}))
    result = opt.bfgs(problem, iterations=8)
    assert result.objective < result.history.objective[0]
    saved = save_design(validated(result.design), tmp_path / "optimum.toml")
    for a, b in zip(_leaves(load_design(saved)), _leaves(result.design), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-15)
    command = shlex.split(studies.simulate_command(saved, result.throw, "averaged"))
    assert command[:2] == ["boomerang", "simulate"]
    capsys.readouterr()
    cli.main(command[1:])
    printed = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(printed["catch_error_m"], result.objective, rtol=1e-6, atol=1e-6)


def test_optimize_cli_rejects_an_unknown_study(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["optimize", "--study", "nonsense"])
    assert exit_.value.code == 2
    assert "choose from 'redesign', 'joint', 'sweep', 'robust'" in capsys.readouterr().err


# -- iteration counts of the studies' stages (issue 12) ------------------------------------------
def test_iterations_resolve_for_every_stage():
    assert set(studies.STAGES) == set(studies.STUDIES)
    # No flags: each stage's default, as before.
    assert studies.resolve_iterations("redesign") == {"averaged": 100, "refine": 40}
    assert studies.resolve_iterations("joint") == {"throw_only": 100, "design_and_throw": 100}
    assert studies.resolve_iterations("robust") == {"nominal": 40, "robust": 40}
    assert studies.resolve_iterations("sweep") == {}
    # --iterations reaches every stage; --stage-iterations names stages over it.
    for study, stages in studies.STAGES.items():
        if stages:
            counts = studies.resolve_iterations(study, studies.MIN_ITERATIONS)
            assert counts == {s.name: studies.MIN_ITERATIONS for s in stages}
    named = studies.parse_stage_iterations("refine=0, averaged=7")
    assert studies.resolve_iterations("redesign", None, named) == {"averaged": 7, "refine": 0}
    assert studies.resolve_iterations("redesign", 5, {"refine": 3}) == {"averaged": 5, "refine": 3}
    assert studies.parse_stage_iterations(None) == {}


@pytest.mark.parametrize(
    "args,message",
    [
        (["--iterations", "0"], "--iterations = 0; must be >= 2"),
        (["--iterations", "-5"], "--iterations = -5; must be >= 2"),
        (["--iterations", "1"], "--iterations = 1; must be >= 2"),
        (["--study", "sweep", "--iterations", "5"],
         "--iterations does not apply to --study sweep: it runs no optimiser"),
        (["--study", "sweep", "--stage-iterations", "refine=5"],
         "--stage-iterations does not apply to --study sweep"),
        (["--stage-iterations", "polish=5"],
         "--study redesign has no stage 'polish'; its stages: averaged, refine"),
        (["--study", "joint", "--stage-iterations", "refine=0"], "--study joint has no stage"),
        (["--stage-iterations", "averaged=0"], "--stage-iterations averaged = 0; must be >= 2"),
        (["--stage-iterations", "refine=1"], "must be >= 2 (or 0 to skip the stage)"),
        (["--stage-iterations", "refine"], "expected STAGE=N[,STAGE=N...]"),
        (["--stage-iterations", "refine=2,refine=3"], "names the stage 'refine' twice"),
    ],
)  # fmt: skip
def test_optimize_rejects_iterations_a_study_cannot_run(capsys, monkeypatch, args, message):
    def never(**kwargs):
        raise AssertionError("the study ran")

    monkeypatch.setitem(studies.STUDIES, "redesign", never)
    monkeypatch.setitem(studies.STUDIES, "sweep", never)
    monkeypatch.setitem(studies.STUDIES, "joint", never)
    assert cli.main(["optimize", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize(
    "args,counts",
    [
        ([], {"averaged": 100, "refine": 40}),
        (["--iterations", "2"], {"averaged": 2, "refine": 2}),
        (["--iterations", "3", "--stage-iterations", "refine=0"], {"averaged": 3, "refine": 0}),
        (["--study", "robust", "--iterations", "4"], {"nominal": 4, "robust": 4}),
        (["--study", "sweep"], {}),
    ],
)
def test_optimize_passes_every_stage_its_count(tmp_path, capsys, monkeypatch, args, counts):
    received = {}

    def study(design, out, progress, stage_iterations, units):
        received.update(stage_iterations)
        # The study's design is written in the source file's units.
        assert units == {"length": "in", "mass": "slug", "angle": "deg"}
        return {"study": "stub", "json": str(tmp_path / "stub.json"),
                "stage_iterations": stage_iterations}  # fmt: skip

    for name in studies.STUDIES:
        monkeypatch.setitem(studies.STUDIES, name, study)
    assert cli.main(["optimize", "--quiet", "--out", str(tmp_path), *args]) == 0
    assert received == counts
    if counts:
        line = ", ".join(f"{k} {v}" for k, v in counts.items())
        assert f"iterations: {line}" in capsys.readouterr().out


def test_optimize_help_lists_every_stage_default(capsys):
    with pytest.raises(SystemExit):
        cli.main(["optimize", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for stages in studies.STAGES.values():
        for stage in stages:
            assert f"{stage.name}={stage.default}" in text


class _Stop(Exception):
    pass


@pytest.mark.parametrize(
    "study,expected",
    [
        ("redesign", [("bfgs", 2), ("adam", 2)]),
        ("joint", [("bfgs", 2), ("bfgs", 2)]),
        ("robust", [("bfgs", 2), ("bfgs", 2)]),
    ],
)
@pytest.mark.slow
def test_every_stage_of_a_study_runs_iterations(monkeypatch, study, expected):
    """The real study functions hand ``iterations`` to every optimiser they run (the
    optimisers and the screen stubbed: the studies themselves take minutes)."""
    calls = []

    def optimiser(method):
        def run(problem, iterations, z0=None, progress=False, **_):
            calls.append((method, iterations))
            if len(calls) == len(expected):
                raise _Stop
            space = problem.space
            return dataclasses.make_dataclass("R", ["z", "design", "throw"])(
                space.initial(), space.design, space.throw
            )

        return run

    fake = dataclasses.make_dataclass("Opt", ["Problem", "bfgs", "adam", "penalised_loss"])
    fake_opt = fake(
        opt.Problem, optimiser("bfgs"), optimiser("adam"),
        lambda problem, mu=10.0: lambda z: jnp.sum(z**2),
    )  # fmt: skip
    for module in (studies.redesign, studies.joint, studies.robust):
        monkeypatch.setattr(module, "opt", fake_opt)
        monkeypatch.setattr(module, "screen", lambda p, samples, seed=0: (p.space.initial(), [0]))
    with pytest.raises(_Stop):
        studies.STUDIES[study](progress=False, iterations=2)
    assert calls == expected
