"""Design studies: the paper's redesign as an optimisation, a joint throw + design
search, and a vmapped sweep of two design numbers. Each is a ``boomerang optimize
--study NAME`` verb and writes PNGs, a JSON of numbers and (for the optimisations) the
optimised design as a design file, with the ``boomerang simulate`` command that
reproduces its flight.

Every optimisation here runs on the spin-averaged model (tens of steps per flight, so
hundreds of gradient iterations take seconds) from the best of a seeded random screen
of the box (a vmapped batch: the catch-error landscape has many basins, most of them
flights that crash near the thrower), and then checks the result with the
time-accurate model.
"""

import operator
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from boomerang_jax import objectives as obj
from boomerang_jax import optimize as opt
from boomerang_jax.design_io import load_design, save_design
from boomerang_jax.parameters import DesignSpace, Variable, validated
from boomerang_jax.section import SectionModel
from boomerang_jax.simulate import SimulationOptions
from boomerang_jax.throw import paper_throw
from boomerang_jax.trajectory import simulate
from boomerang_jax.units import DEGREE, INCH, MPH
from boomerang_jax.validation import DesignError

CATCH_HEIGHT = 1.3  # m, chest height: the default catch point and the release height
MODELS = ("averaged", "time-accurate")


# -- the optimiser stages of each study and their iteration counts ---------------------------
@dataclass(frozen=True)
class Stage:
    """One optimiser stage of a study: its name (the key of ``--stage-iterations`` and of
    the summary's ``stage_iterations``), its default iteration count, what it runs, and
    whether 0 iterations skips it."""

    name: str
    default: int
    what: str
    optional: bool = False


#: Each study's optimiser stages in the order they run, with their default iteration
#: counts. `sweep` runs no optimiser, so it has none. (The screens are not iterative:
#: one vmapped batch.)
STAGES = {
    "redesign": (
        Stage("averaged", 100, "BFGS on the spin-averaged model"),
        Stage("refine", 40, "Adam on the time-accurate model", optional=True),
    ),
    "joint": (
        Stage("throw_only", 100, "BFGS: (a) the throw alone"),
        Stage("design_and_throw", 100, "BFGS: (b) design and throw over the stencil"),
    ),
    "sweep": (),
    "robust": (
        Stage("nominal", 40, "BFGS: the returning design and throw"),
        Stage("robust", 40, "BFGS: the mean catch error over the scatter"),
    ),
}
#: The fewest iterations a stage runs: BFGS's first iteration only evaluates its start
#: (one iteration records no history), Adam's schedule needs a warm-up and a decay step.
MIN_ITERATIONS = 2


def parse_stage_iterations(text: str | None) -> dict[str, int]:
    """``"averaged=60,refine=10"`` (``--stage-iterations``) as ``{"averaged": 60,
    "refine": 10}``; ``None`` or ``""`` as ``{}``."""
    counts = {}
    for item in (text or "").split(","):
        name, sep, value = (part.strip() for part in item.partition("="))
        if not item.strip():
            continue
        try:
            n = int(value)
        except ValueError:
            n = None
        if not sep or not name or n is None:
            raise DesignError(f"--stage-iterations {text!r}; expected STAGE=N[,STAGE=N...]")
        if name in counts:
            raise DesignError(f"--stage-iterations {text!r} names the stage {name!r} twice")
        counts[name] = n
    return counts


def resolve_iterations(
    study: str, iterations: int | None = None, stage_iterations: Mapping[str, int] | None = None
) -> dict[str, int]:
    """The iteration count of every optimiser stage of ``study`` (`STAGES`, in order),
    as ``boomerang optimize`` runs it: each stage's default; with ``iterations``
    (``--iterations``) every stage runs that many; the stages named in
    ``stage_iterations`` (``--stage-iterations``) run theirs, over ``iterations``.
    Raises `DesignError`, one line naming the option, for a count below
    `MIN_ITERATIONS` (0 is allowed for an optional stage: it skips it), a stage the
    study does not have, or any count for a study without optimiser stages."""
    if study not in STAGES:
        raise DesignError(f"--study {study!r}; allowed: {', '.join(STAGES)}")
    stages = {stage.name: stage for stage in STAGES[study]}
    given = dict(stage_iterations or {})
    if not stages and (iterations is not None or given):
        option = "--iterations" if iterations is not None else "--stage-iterations"
        raise DesignError(f"{option} does not apply to --study {study}: it runs no optimiser")

    def count(value, option: str, optional: bool) -> int:
        try:
            n = operator.index(value)
        except TypeError:
            raise DesignError(f"{option} = {value!r}; must be a whole number") from None
        if n < MIN_ITERATIONS and not (optional and n == 0):
            skip = " (or 0 to skip the stage)" if optional else ""
            raise DesignError(f"{option} = {n}; must be >= {MIN_ITERATIONS}{skip}")
        return n

    if iterations is not None:
        iterations = count(iterations, "--iterations", optional=False)
    for name, value in given.items():
        if name not in stages:
            raise DesignError(
                f"--stage-iterations: --study {study} has no stage {name!r}; "
                f"its stages: {', '.join(stages)}"
            )
        given[name] = count(value, f"--stage-iterations {name}", stages[name].optional)
    default = {name: stage.default if iterations is None else iterations
               for name, stage in stages.items()}  # fmt: skip
    return default | given


# -- shared pieces --------------------------------------------------------------------------
def derived_mass(design):
    """``design`` with mass properties and reference quantities that follow its
    geometry (Table II's override and Table I's reference removed), so thickness and
    chord change the mass, the inertia and the area."""
    return eqx.tree_at(
        lambda d: (d.mass_override, d.reference),
        design,
        (None, None),
        is_leaf=lambda x: x is None,
    )


def hand_throw(design, speed=60 * MPH):
    """The paper's throw (60 mph, 5 mph wind along +X, right- or left-handed with the
    design) released from chest height, where it should come back to."""
    throw = paper_throw(design)
    return eqx.tree_at(
        lambda t: (t.speed, t.release_height),
        throw,
        (jnp.asarray(speed), jnp.asarray(CATCH_HEIGHT)),
    )


def flight_numbers(design, throw, model: str) -> dict:
    """The outcome numbers of one flight, SI, for the JSON."""
    flight = simulate(design, throw, SimulationOptions(model=model))
    props = design.mass_properties()
    return {
        "model": model,
        "status": flight.status_name(),
        "catch_error_m": float(flight.catch_error),
        "catch_height_m": float(flight.catch_height),
        "track_radius_m": float(obj.track_radius(flight)),
        "flight_time_s": float(flight.flight_time),
        "max_distance_m": float(flight.max_distance),
        "max_height_m": float(flight.max_height),
        "end_point_m": np.asarray(flight.end_position).tolist(),
        "mass_kg": float(props.mass),
        "eqn63_radius_m": float(obj.theory_radius(design, throw)),
        "chi_0": float(obj.spin_ratio(design, throw)),
    }


def simulate_command(design_file, throw, model: str) -> str:
    """The ``boomerang simulate`` command line that flies ``throw`` with the saved design."""
    wind = np.asarray(throw.wind.velocity)
    return (
        f"boomerang simulate --design {design_file} --model {model} "
        f"--speed-mph {float(throw.speed) / MPH:.12g} --spin-rad-s {float(throw.spin):.12g} "
        f"--inclination-deg {float(throw.inclination) / DEGREE:.12g} "
        f"--elevation-deg {float(throw.elevation) / DEGREE:.12g} "
        f"--aim-deg {float(throw.aim) / DEGREE:.12g} "
        f"--angle-of-attack-deg {float(throw.angle_of_attack) / DEGREE:.12g} "
        f"--release-height-m {float(throw.release_height):.12g} "
        f"--wind-mph {float(np.hypot(wind[0], wind[1])) / MPH:.12g} "
        f"--wind-toward-deg {float(np.degrees(np.arctan2(wind[1], wind[0]))):.12g} --json"
    )


def screen(problem: opt.Problem, samples: int, seed: int = 0, mu: float = 10.0):
    """The best start of ``samples`` uniform random points of the box (seeded): the
    smallest penalised loss, vmapped. Returns ``(z, losses)``."""
    space = problem.space
    names = opt._constraint_names(problem)
    rng = np.random.default_rng(seed)
    fractions = rng.uniform(0.02, 0.98, size=(samples, len(space.variables)))
    values = (
        np.asarray(space.lower) + (np.asarray(space.upper) - np.asarray(space.lower)) * fractions
    )
    z = space.unconstrained(jnp.asarray(values))
    multipliers = jnp.zeros(len(names))
    loss = eqx.filter_jit(jax.vmap(lambda z: opt._lagrangian(problem, z, multipliers, mu)[0]))
    losses = np.asarray(loss(z))
    losses = np.where(np.isfinite(losses), losses, np.inf)
    return z[int(np.argmin(losses))], losses


def _plot_flights(flights: dict, path, title: str):
    """Plan and side views of labelled flights (``{label: Trajectory}``)."""
    from boomerang_jax.plotting import save_figure, subplots

    fig, (plan, side) = subplots(1, 2, figsize=(11, 4.8))
    for label, flight in flights.items():
        valid = np.asarray(flight.valid)
        p = np.asarray(flight.position)[valid]
        plan.plot(p[:, 0], p[:, 1], label=label)
        side.plot(np.hypot(p[:, 0], p[:, 1]), p[:, 2], label=label)
    plan.plot([0], [0], "k*", markersize=10, label="thrower")
    plan.set(xlabel="x (m, downwind)", ylabel="y (m)", title="ground track", aspect="equal")
    side.set(xlabel="horizontal distance from the thrower (m)", ylabel="height (m)",
             title="height")  # fmt: skip
    plan.legend(fontsize=8)
    side.axhline(CATCH_HEIGHT, color="grey", lw=0.6, ls="--")
    fig.suptitle(title)
    save_figure(fig, path)


def _plot_history(history: opt.History, path, title: str):
    from boomerang_jax.plotting import save_figure, subplots

    fig, (a, b) = subplots(1, 2, figsize=(10, 3.8))
    a.semilogy(np.maximum(history.objective, 1e-6))
    a.set(xlabel="iteration", ylabel="objective", title="objective")
    b.semilogy(np.maximum(history.violation, 1e-8))
    b.set(xlabel="iteration", ylabel="largest constraint violation (scaled)",
          title="constraint violation")  # fmt: skip
    fig.suptitle(title)
    save_figure(fig, path)


def _finish_optimisation(name, result, space, before, out: Path, extra: dict, models) -> dict:
    """Save the design, plots and JSON of an optimisation study."""
    from boomerang_jax.plotting import write_json

    out.mkdir(parents=True, exist_ok=True)
    design = validated(result.design)  # raises if anything left the allowed ranges
    validated(result.throw)
    design_file = save_design(
        design, out / f"{name}.toml", description=f"boomerang optimize --study {name}"
    )
    after = {m: flight_numbers(design, result.throw, m) for m in models}
    flights = {
        "before": simulate(before[0], before[1], SimulationOptions(model=models[0])),
        f"after ({models[0]})": simulate(design, result.throw, SimulationOptions(model=models[0])),
    }
    for m in models[1:]:
        flights[f"after ({m})"] = simulate(design, result.throw, SimulationOptions(model=m))
    _plot_flights(flights, out / f"{name}_flights.png", f"{name}: before and after")
    _plot_history(result.history, out / f"{name}_history.png", f"{name}: {result.method}")
    summary = {
        "study": name,
        "method": result.method,
        "iterations": int(result.history.objective.shape[0]),
        "seconds": result.history.seconds,
        "variables": {
            v.name: [v.lower / v.scale, v.upper / v.scale, v.unit] for v in space.variables
        },
        "before": {m: flight_numbers(before[0], before[1], m) for m in models},
        "after": after,
        "optimum": space.describe(result.z),
        "objective": result.objective,
        "constraints": result.constraints,
        "feasible": result.feasible,
        "design_file": str(design_file),
        "reproduce": {m: simulate_command(design_file, result.throw, m) for m in models},
        "history": result.history.as_dict(),
        **extra,
    }
    write_json(summary, out / f"{name}.json")
    return summary


# -- study 1: the paper's redesign ------------------------------------------------------------
def redesign_space(design):
    """Study 1's free numbers: the section (thickness, camber through the calibrated
    thin-airfoil model) and chord, as the paper suggests, and the release angles and spin
    a thrower adapts; speed fixed at 60 mph."""
    design = derived_mass(design)
    # The paper's section is flat-bottomed: its mean line's camber is about half the
    # thickness, 0.075 of chord at 15%.
    section = SectionModel.calibrated(design.airfoil, 0.5 * design.airfoil.thickness_ratio)
    variables = (
        Variable("thickness_ratio", 0.04, 0.16),
        Variable("camber", 0.01, 0.12),
        Variable("root_chord", 1.5, 4.5, "in"),
        Variable("inclination", 40.0, 89.9, "deg"),
        Variable("elevation", -10.0, 45.0, "deg"),
        Variable("chi", 0.6, 1.6),
        Variable("angle_of_attack", -10.0, 10.0, "deg"),
        Variable("aim", 0.0, 180.0, "deg"),
    )
    return DesignSpace(variables, design, hand_throw(design), section)


def returning_flight(options: SimulationOptions, radius=(10.0, 15.0), mass=(0.04, 0.3)):
    """``evaluate`` of study 1: minimise the catch error (m); constraints: the fitted
    ground-track radius inside ``radius`` (m), the closest approach at least 0.5 m above
    ground (it came back before landing), trim possible (Eqn 65) and the mass in
    ``mass`` (kg). Constraints are scaled: 1 means 1 m, 0.5 m, 0.1 in chi, 10 g."""

    def evaluate(design, throw):
        flight = simulate(design, throw, options)
        r = obj.track_radius(flight)
        return obj.catch_error(flight), {
            "radius_low": radius[0] - r,
            "radius_high": r - radius[1],
            "clearance": obj.ground_clearance_deficit(flight, 0.5) / 0.5,
            "trim": obj.trim_deficit(design, throw) / 0.1,
            "release": obj.release_geometry_deficit(throw) / DEGREE + 0.5,  # 0.5 deg margin
            "mass_low": obj.mass_deficit(design, mass[0]) / 0.01,
            "mass_high": obj.mass_excess(design, mass[1]) / 0.01,
        }

    return evaluate


def redesign(
    design=None,
    iterations=None,
    out="design/out/redesign",
    samples=2048,
    progress=True,
    stage_iterations=None,
):
    """Study 1: redesign the V-boomerang (thickness, camber, chord) and its 60 mph throw
    for a 10-15 m flight path that returns to the hand: a seeded screen of ``samples``
    points, BFGS on the spin-averaged model (stage ``averaged``, 100 iterations), then
    Adam on the time-accurate model from there (stage ``refine``, 40; 0 skips it).
    ``iterations`` sets every stage, ``stage_iterations`` named ones
    (`resolve_iterations`)."""
    counts = resolve_iterations("redesign", iterations, stage_iterations)
    design = load_design("vassberg_v") if design is None else design
    space = redesign_space(design)
    averaged = opt.Problem(space, returning_flight(SimulationOptions(model="averaged")))
    z0, losses = screen(averaged, samples)
    stage1 = opt.bfgs(averaged, iterations=counts["averaged"], z0=z0, progress=progress)
    result = stage1
    if counts["refine"]:
        accurate = opt.Problem(space, returning_flight(SimulationOptions(model="time-accurate")))
        result = opt.adam(
            accurate,
            iterations=counts["refine"],
            learning_rate=0.01,
            rounds=1,
            b2=0.999,  # the time-accurate objective is rougher: average its gradients longer
            z0=stage1.z,
            progress=progress,
        )
    d_before, d_after = space.design, result.design
    extra = {
        "stage_iterations": counts,
        "table_ii_design": flight_numbers(design, hand_throw(design), "averaged"),
        "screen": {"samples": samples, "seed": 0, "best_loss": float(np.min(losses)),
                   "start": space.describe(z0)},
        "averaged_stage": {
            "method": stage1.method, "iterations": int(stage1.history.objective.shape[0]),
            "seconds": stage1.history.seconds, "optimum": space.describe(stage1.z),
            "objective_catch_error_m": stage1.objective, "constraints": stage1.constraints,
            "flight": {m: flight_numbers(stage1.design, stage1.throw, m)
                       for m in ("averaged", "time-accurate")},
        },
        "section_model": {k: float(getattr(space.section, k)) for k in
                          ("camber", "lift_efficiency", "slope_efficiency", "skin_friction")},
        "design_change": {
            "thickness_ratio": [float(d_before.airfoil.thickness_ratio),
                                float(d_after.airfoil.thickness_ratio)],
            "cl0": [float(d_before.airfoil.cl0), float(d_after.airfoil.cl0)],
            "cd0": [float(d_before.airfoil.cd0), float(d_after.airfoil.cd0)],
            "root_chord_in": [float(d_before.planform.root_chord[0]) / INCH,
                              float(d_after.planform.root_chord[0]) / INCH],
            "mass_kg": [float(d_before.mass_properties().mass),
                        float(d_after.mass_properties().mass)],
        },
    }  # fmt: skip
    return _finish_optimisation(
        "redesign",
        result,
        space,
        (space.design, space.throw),
        Path(out),
        extra,
        ("time-accurate", "averaged") if counts["refine"] else ("averaged", "time-accurate"),
    )


# -- study 2: the throw for a design, then the design for a range of throws -----------------
THROW_VARIABLES = (
    Variable("inclination", 40.0, 89.9, "deg"),
    Variable("elevation", -10.0, 45.0, "deg"),
    Variable("chi", 0.6, 1.6),
    Variable("angle_of_attack", -10.0, 10.0, "deg"),
    Variable("aim", 0.0, 180.0, "deg"),
)
#: Throws around the nominal one: speed -10% / +10%, inclination and elevation -3 / +3 deg.
STENCIL = (
    ("nominal", 1.0, 0.0, 0.0),
    ("speed -10%", 0.9, 0.0, 0.0),
    ("speed +10%", 1.1, 0.0, 0.0),
    ("inclination -3 deg", 1.0, -3.0, 0.0),
    ("inclination +3 deg", 1.0, 3.0, 0.0),
    ("elevation -3 deg", 1.0, 0.0, -3.0),
    ("elevation +3 deg", 1.0, 0.0, 3.0),
)


def _perturbed(throw, speed_factor, d_inclination_deg, d_elevation_deg):
    return eqx.tree_at(
        lambda t: (t.speed, t.spin, t.inclination, t.elevation),
        throw,
        (
            throw.speed * speed_factor,
            throw.spin * speed_factor,  # same chi
            jnp.clip(throw.inclination + d_inclination_deg * DEGREE, 1e-3, jnp.pi / 2),
            throw.elevation + d_elevation_deg * DEGREE,
        ),
    )


def _stage(space, result, design, stencil: dict) -> dict:
    """JSON record of one optimisation stage of the joint study."""
    return {
        "optimum": space.describe(result.z),
        "objective_m": result.objective,
        "constraints": result.constraints,
        "feasible": result.feasible,
        "flight": {m: flight_numbers(design, result.throw, m) for m in MODELS},
        "stencil_catch_error_m": stencil,
        "iterations": int(result.history.objective.shape[0]),
    }


def stencil_errors(design, throw, options):
    """Catch errors (m) of the `STENCIL` throws around ``throw`` (vmapped)."""
    factors = jnp.array([s[1:] for s in STENCIL])

    def one(f):
        return simulate(design, _perturbed(throw, f[0], f[1], f[2]), options).catch_error

    return jax.vmap(one)(factors)


def joint(
    design=None,
    iterations=None,
    out="design/out/joint",
    samples=1024,
    progress=True,
    stage_iterations=None,
):
    """Study 2: (a) the throw that returns the design to the hand (release angles and
    spin free, as Hubbard and Moore did by Newton iteration for one boomerang), then (b)
    design and throw together for the smallest RMS catch error over `STENCIL`'s range
    of throws (speed +-10%, inclination and elevation +-3 deg). Both keep study 1's
    constraints on the nominal flight (`returning_flight`: a 10-15 m path that comes
    back above ground): without the path-radius band the optimiser returns the
    boomerang by a vertical loop, up 35 m and back down over the thrower. BFGS in
    both (stages ``throw_only`` and ``design_and_throw``, 100 iterations each;
    ``iterations`` sets both, ``stage_iterations`` named ones: `resolve_iterations`)."""
    from boomerang_jax.plotting import save_figure, subplots, write_json

    counts = resolve_iterations("joint", iterations, stage_iterations)
    design = derived_mass(load_design("vassberg_v") if design is None else design)
    options = SimulationOptions(model="averaged")
    base_throw = hand_throw(design)
    out = Path(out)

    returning = returning_flight(options)
    throw_space = DesignSpace(THROW_VARIABLES, design, base_throw)
    throw_problem = opt.Problem(throw_space, returning)
    z0, _ = screen(throw_problem, samples)
    throw_only = opt.bfgs(throw_problem, iterations=counts["throw_only"], z0=z0, progress=progress)

    def robust(design, throw):
        errors = stencil_errors(design, throw, options)
        _, constraints = returning(design, throw)  # on the nominal throw
        return jnp.sqrt(jnp.mean(errors**2)), constraints

    space = redesign_space(design)
    space = DesignSpace(space.variables, space.design, throw_only.throw, space.section)
    problem = opt.Problem(space, robust)
    z_screen, losses = screen(problem, max(64, samples // 4), seed=1)
    n_constraints = len(opt._constraint_names(problem))
    start_loss = eqx.filter_jit(
        lambda z: opt._lagrangian(problem, z, jnp.zeros(n_constraints), 10.0)[0]
    )
    z1 = min([space.initial(), z_screen], key=lambda z: float(start_loss(z)))
    both = opt.bfgs(problem, iterations=counts["design_and_throw"], z0=z1, progress=progress)
    final_design = validated(both.design)
    validated(throw_only.throw), validated(both.throw)
    design_file = save_design(
        final_design, out / "joint.toml", description="boomerang optimize --study joint"
    )

    factors = np.linspace(0.8, 1.2, 21)
    scan = eqx.filter_jit(
        jax.vmap(lambda d, t, f: simulate(d, _perturbed(t, f, 0.0, 0.0), options).catch_error,
                 in_axes=(None, None, 0))
    )  # fmt: skip
    scans = {
        "(a) throw only": np.asarray(scan(design, throw_only.throw, jnp.asarray(factors))),
        "(b) design + throw": np.asarray(scan(final_design, both.throw, jnp.asarray(factors))),
    }
    fig, (a, b) = subplots(1, 2, figsize=(11, 4.2))
    for label, errors in scans.items():
        a.plot(factors, errors, marker=".", label=label)
    a.axhline(1.0, color="grey", ls="--", lw=0.7, label="1 m")
    a.set(xlabel="release speed / nominal (chi fixed)", ylabel="catch error (m)",
          title="catch error over a range of release speeds", yscale="log")  # fmt: skip
    a.legend(fontsize=8)
    labels = [s[0] for s in STENCIL]
    ea = np.asarray(stencil_errors(design, throw_only.throw, options))
    eb = np.asarray(stencil_errors(final_design, both.throw, options))
    x = np.arange(len(labels))
    b.bar(x - 0.2, ea, 0.4, label="(a) throw only")
    b.bar(x + 0.2, eb, 0.4, label="(b) design + throw")
    b.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    b.set(ylabel="catch error (m)", title="the stencil of throws optimised over", yscale="log")
    b.legend(fontsize=8)
    save_figure(fig, out / "joint_range.png")
    _plot_flights(
        {"(a) throw only": simulate(design, throw_only.throw, options),
         "(b) design + throw": simulate(final_design, both.throw, options)},
        out / "joint_flights.png", "joint study (averaged model)",
    )  # fmt: skip
    _plot_history(both.history, out / "joint_history.png", "joint study (b): bfgs")
    summary = {
        "study": "joint",
        "design": design.name,
        "stage_iterations": counts,
        "throw_only": _stage(
            throw_space, throw_only, design, dict(zip(labels, ea.tolist(), strict=True))
        ),
        "design_and_throw": {
            **_stage(space, both, final_design, dict(zip(labels, eb.tolist(), strict=True))),
            "design_file": str(design_file),
            "reproduce": simulate_command(design_file, both.throw, "averaged"),
        },
        "speed_scan": {"factor": factors.tolist(), **{k: v.tolist() for k, v in scans.items()}},
        "history": both.history.as_dict(),
        "design_file": str(design_file),
    }
    write_json(summary, out / "joint.json")
    return summary


# -- study 3: a vmapped sweep of two design numbers --------------------------------------------
def sweep(
    design=None,
    iterations=None,
    out="design/out/sweep",
    n=15,
    progress=True,
    stage_iterations=None,
):
    """Study 3: Eqn 63's radius, the simulated path radius and the catch error of the
    paper's throw (from chest height) over a grid of C_l0 and mass (``mass`` scales
    Table II's mass and inertia; a design without an override sweeps density), all
    vmapped, with their gradients as arrows. No optimiser: ``iterations`` or
    ``stage_iterations`` given raise `DesignError` (`resolve_iterations`)."""
    from boomerang_jax.plotting import save_figure, subplots, write_json

    resolve_iterations("sweep", iterations, stage_iterations)
    design = load_design("vassberg_v") if design is None else design
    second = "mass" if design.mass_override is not None else "density"
    base = float(design.mass_override.mass) if second == "mass" else float(design.density)
    variables = (Variable("cl0", 0.05, 1.0), Variable(second, 0.4 * base, 1.6 * base))
    space = DesignSpace(variables, design, hand_throw(design))
    options = SimulationOptions(model="averaged")
    cl0 = np.linspace(0.1, 0.9, n)
    second_values = np.linspace(0.5 * base, 1.5 * base, n)
    grid = np.stack(np.meshgrid(cl0, second_values, indexing="xy"), -1).reshape(-1, 2)

    def outcomes(values):
        d, t = space.build(space.unconstrained(values))
        flight = simulate(d, t, options)
        return jnp.stack([obj.theory_radius(d, t), obj.track_radius(flight), flight.catch_error])

    def with_gradients(values):
        return outcomes(values), jax.jacrev(outcomes)(values)

    values, jacobians = eqx.filter_jit(jax.vmap(with_gradients))(jnp.asarray(grid))
    values, jacobians = np.asarray(values), np.asarray(jacobians)
    shape = (n, n)
    unit = 1.0 if second == "density" else 1000.0  # grams for mass
    x, y = cl0, second_values * unit
    titles = ["Eqn 63 path radius (m)", "simulated path radius (m, circle fit)", "catch error (m)"]
    fig, axes = subplots(1, 3, figsize=(16, 4.8))
    for k, ax in enumerate(axes):
        z = values[:, k].reshape(shape)
        levels = np.linspace(np.nanmin(z), np.nanpercentile(z, 98), 15)
        c = ax.contourf(x, y, z, levels=levels, extend="max", cmap="viridis")
        fig.colorbar(c, ax=ax)
        g = jacobians[:, k, :]
        # Arrows: minus the gradient (the descent direction), in axes scaled to the grid.
        gx = -g[:, 0] * (x[-1] - x[0])
        gy = -g[:, 1] * (second_values[-1] - second_values[0])
        norm = np.hypot(gx, gy) + 1e-30
        step = max(1, n // 8)
        sel = (np.arange(n * n).reshape(shape)[::step, ::step]).ravel()
        u, v = (gx / norm)[sel] * (x[-1] - x[0]), (gy / norm)[sel] * (y[-1] - y[0])
        ax.quiver(grid[sel, 0], grid[sel, 1] * unit, u, v, angles="xy", color="white", width=0.004)
        ax.set(xlabel="airfoil C_l0", ylabel="mass (g)" if second == "mass" else "density (kg/m^3)",
               title=titles[k])  # fmt: skip
    fig.suptitle(
        f"{design.name}: sweep of C_l0 and {second}; arrows: descent directions (-gradient)"
    )
    save_figure(fig, Path(out) / "sweep.png")
    summary = {
        "study": "sweep",
        "design": design.name,
        "variables": ["cl0", second],
        "cl0": cl0.tolist(),
        second: second_values.tolist(),
        "eqn63_radius_m": values[:, 0].reshape(shape).tolist(),
        "track_radius_m": values[:, 1].reshape(shape).tolist(),
        "catch_error_m": values[:, 2].reshape(shape).tolist(),
        "gradients": {
            "d_track_radius": jacobians[:, 1, :].reshape(shape + (2,)).tolist(),
            "d_catch_error": jacobians[:, 2, :].reshape(shape + (2,)).tolist(),
        },
        "nan_gradients": int(np.sum(~np.isfinite(jacobians))),
        "json": str(Path(out) / "sweep.json"),
    }
    write_json(summary, Path(out) / "sweep.json")
    return summary


# -- study 4: robust redesign for a thrower's scatter (Monte-Carlo) ------------------------------
def robust(
    design=None,
    iterations=None,
    out="design/out/robust",
    samples=2048,
    crn=64,
    fresh=2000,
    progress=True,
    stage_iterations=None,
):
    """Robust redesign: study 1's returning design and throw (screen + BFGS on the
    averaged model), then design and nominal throw together for the smallest mean
    catch error over ``crn`` common-random-number throws of
    `boomerang_jax.montecarlo.realistic_scatter` (the same offsets from the nominal at
    every iteration, so the gradient is not noise); before and after measured on
    ``fresh`` new throws (another key) with their Wilson intervals. BFGS in both
    (stages ``nominal`` and ``robust``, 40 iterations each; ``iterations`` sets both,
    ``stage_iterations`` named ones: `resolve_iterations`)."""
    from boomerang_jax import montecarlo as mc
    from boomerang_jax.plotting import save_figure, subplots, write_json

    counts = resolve_iterations("robust", iterations, stage_iterations)
    design = load_design("vassberg_v") if design is None else design
    space = redesign_space(design)
    options = SimulationOptions(model="averaged")
    nominal_problem = opt.Problem(space, returning_flight(options))
    z0, _ = screen(nominal_problem, samples)
    nominal = opt.bfgs(nominal_problem, iterations=counts["nominal"], z0=z0, progress=progress)

    scatter = mc.realistic_scatter(nominal.throw, nominal.design)
    drawn = scatter.sample(jax.random.key(0), crn)
    base_numbers = {
        "speed": nominal.throw.speed,
        "chi": obj.spin_ratio(nominal.design, nominal.throw),
        "inclination": nominal.throw.inclination,
        "elevation": nominal.throw.elevation,
        "aim": nominal.throw.aim,
        "release_height": nominal.throw.release_height,
    }
    offsets = {k: drawn[k] - base_numbers[k] for k in base_numbers}
    winds = {k: drawn[k] for k in ("wind_speed", "wind_toward")}
    returning = returning_flight(options)

    def robust_objective(design, throw):
        current = {
            "speed": throw.speed, "chi": obj.spin_ratio(design, throw),
            "inclination": throw.inclination, "elevation": throw.elevation, "aim": throw.aim,
            "release_height": throw.release_height,
        }  # fmt: skip
        numbers = {k: current[k] + offsets[k] for k in offsets} | winds
        # A sampled throw nobody can make (e.g. inclination below elevation) is flown as
        # the nominal throw, so its numbers stay finite, and scored as the worst valid
        # throw: the optimiser gains nothing by pushing samples out of the valid set.
        valid = mc.valid_throws(design, throw, numbers)
        numbers = {
            k: jnp.where(valid, v, current[k]) if k in current else v for k, v in numbers.items()
        }
        errors = mc.catch_errors(design, throw, numbers, options)
        worst = jnp.max(jnp.where(valid, errors, -jnp.inf))
        errors = jnp.where(valid, errors, worst)
        _, constraints = returning(design, throw)
        # The mean catch error, not the smooth catch probability: with a few catches in
        # 64 throws the probability's gradient is nearly flat.
        return jnp.mean(errors), constraints

    problem = opt.Problem(space, robust_objective)
    result = opt.bfgs(problem, iterations=counts["robust"], z0=nominal.z, progress=progress)
    final_design = validated(result.design)
    validated(result.throw)
    out = Path(out)
    design_file = save_design(
        final_design, out / "robust.toml", description="boomerang optimize --study robust"
    )

    def measured(design, throw):
        sc = mc.realistic_scatter(throw, design)
        run = mc.run(design, throw, sc, fresh, jax.random.key(1), options, chunk=1000)
        return run, mc.summarise(run, 1.0, seed=1)

    before_run, before = measured(nominal.design, nominal.throw)
    after_run, after = measured(final_design, result.throw)
    fig, ax = subplots(figsize=(7, 4.2))
    bins = np.linspace(0, 15, 61)
    for label, run, s in (("nominal optimum", before_run, before), ("robust", after_run, after)):
        e = run.outcomes["catch_error"]
        ax.hist(np.clip(e, 0, 15), bins=bins, alpha=0.6,
                label=f"{label}: P(catch) = {s['catch_probability']:.3f}")  # fmt: skip
    ax.axvline(1.0, color="k", ls="--", lw=0.8)
    ax.set(xlabel="catch error (m, clipped at 15)", ylabel="throws",
           title=f"{fresh} fresh scattered throws (averaged model)")  # fmt: skip
    ax.legend(fontsize=8)
    save_figure(fig, out / "robust_catch_error.png")
    keep = ("catch_probability", "catch_probability_ci", "mean_catch_error_m", "failed_solves",
            "catch_error_m")  # fmt: skip
    summary = {
        "study": "robust",
        "stage_iterations": counts,
        "scatter": {"kind": "realistic_scatter", "std_si": scatter.spreads()},
        "common_random_numbers": crn,
        "fresh_samples": fresh,
        "nominal": {
            "optimum": space.describe(nominal.z),
            "catch_error_m": nominal.objective,
            "fresh": {k: before[k] for k in keep},
        },  # fmt: skip
        "robust": {
            "optimum": space.describe(result.z),
            "mean_catch_error_crn_m": result.objective,
            "constraints": result.constraints,
            "feasible": result.feasible,
            "nominal_flight": flight_numbers(final_design, result.throw, "averaged"),
            "fresh": {k: after[k] for k in keep},
        },  # fmt: skip
        "design_file": str(design_file),
        "reproduce": simulate_command(design_file, result.throw, "averaged"),
        "history": result.history.as_dict(),
    }
    write_json(summary, out / "robust.json")
    return summary


def report(summary: dict) -> list[str]:
    """A few lines for the terminal."""
    where = Path(summary.get("design_file", summary.get("json", "."))).parent
    lines = [f"study {summary['study']}: written to {where}"]
    if summary.get("stage_iterations"):
        lines.append("  iterations: " + ", ".join(
            f"{stage} {n}" for stage, n in summary["stage_iterations"].items()))  # fmt: skip
    for stage in ("before", "after"):
        for model, n in summary.get(stage, {}).items():
            lines.append(
                f"  {stage:6s} {model:13s} catch error {n['catch_error_m']:7.2f} m, path radius "
                f"{n['track_radius_m']:6.1f} m, flight {n['flight_time_s']:5.2f} s, "
                f"mass {1000 * n['mass_kg']:5.0f} g ({n['status']})"
            )
    for stage in ("nominal", "robust"):
        if stage in summary and "fresh" in summary[stage]:
            f = summary[stage]["fresh"]
            lo, hi = f["catch_probability_ci"]
            lines.append(f"  {stage}: P(catch) {f['catch_probability']:.4f} [{lo:.4f}, {hi:.4f}], "
                         f"mean catch error {f['mean_catch_error_m']:.2f} m")  # fmt: skip
    if "optimum" in summary:
        lines.append(
            "  optimum: " + ", ".join(f"{k} {v:.4g}" for k, v in summary["optimum"].items())
        )
        first = next(iter(summary["reproduce"].values()))
        lines.append(f"  feasible: {summary['feasible']}; reproduce: {first}")
    return lines


STUDIES = {"redesign": redesign, "joint": joint, "sweep": sweep, "robust": robust}
