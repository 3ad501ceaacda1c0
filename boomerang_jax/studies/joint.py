"""Study 2: the throw for a design, then the design and throw together for a range of
throws (`STENCIL`)."""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from boomerang_jax import optimize as opt
from boomerang_jax.design_io import design_units, load_design
from boomerang_jax.options import SimulationOptions
from boomerang_jax.parameters import DesignSpace, Variable, validated
from boomerang_jax.trajectory import simulate
from boomerang_jax.units import DEGREE

from .common import (
    MODELS,
    derived_mass,
    flight_numbers,
    hand_throw,
    plot_flights,
    plot_history,
    redesign_space,
    resolve_iterations,
    returning_flight,
    save_study_design,
    screen,
    simulate_command,
)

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


def stencil_errors(design, throw, options):
    """Catch errors (m) of the `STENCIL` throws around ``throw`` (vmapped)."""
    factors = jnp.array([s[1:] for s in STENCIL])

    def one(f):
        return simulate(design, _perturbed(throw, f[0], f[1], f[2]), options).catch_error

    return jax.vmap(one)(factors)


def _stencil_objective(returning, options):
    """``evaluate`` of stage (b): the RMS catch error over `STENCIL`, with
    ``returning``'s constraints on the nominal throw."""

    def evaluate(design, throw):
        errors = stencil_errors(design, throw, options)
        _, constraints = returning(design, throw)  # on the nominal throw
        return jnp.sqrt(jnp.mean(errors**2)), constraints

    return evaluate


def _design_and_throw(design, throw, evaluate, samples, iterations, progress):
    """Stage (b): study 1's space around the throw found in (a), from the better of
    that throw and a screen of the box; BFGS. Returns ``(space, result)``."""
    space = redesign_space(design)
    space = DesignSpace(space.variables, space.design, throw, space.section)
    problem = opt.Problem(space, evaluate)
    z_screen, _ = screen(problem, max(64, samples // 4), seed=1)
    start_loss = eqx.filter_jit(opt.penalised_loss(problem, 10.0))
    z1 = min([space.initial(), z_screen], key=lambda z: float(start_loss(z)))
    return space, opt.bfgs(problem, iterations=iterations, z0=z1, progress=progress)


def joint(design=None, samples=1024, out="out/joint", *,
        iterations=None, stage_iterations=None, progress=True, units=None):  # fmt: skip
    """Study 2: (a) the throw that returns the design to the hand (release angles and
    spin free, as Hubbard and Moore did by Newton iteration for one boomerang), then (b)
    design and throw together for the smallest RMS catch error over `STENCIL`'s range
    of throws (speed +-10%, inclination and elevation +-3 deg). Both keep study 1's
    constraints on the nominal flight (`returning_flight`: a 10-15 m path that comes
    back above ground): without the path-radius band the optimiser returns the
    boomerang by a vertical loop, up 35 m and back down over the thrower. BFGS in
    both (stages ``throw_only`` and ``design_and_throw``, 100 iterations each;
    ``iterations`` sets both, ``stage_iterations`` named ones: `resolve_iterations`)."""
    from boomerang_jax.outputs import write_or_fall_back

    counts = resolve_iterations("joint", iterations, stage_iterations)
    if design is None:
        design, units = load_design("vassberg_v"), design_units("vassberg_v")
    design = derived_mass(design)
    options = SimulationOptions(model="averaged")
    out = Path(out)

    returning = returning_flight(options)
    throw_space = DesignSpace(THROW_VARIABLES, design, hand_throw(design))
    throw_problem = opt.Problem(throw_space, returning)
    z0, _ = screen(throw_problem, samples)
    throw_only = opt.bfgs(throw_problem, iterations=counts["throw_only"], z0=z0, progress=progress)
    space, both = _design_and_throw(
        design, throw_only.throw, _stencil_objective(returning, options), samples,
        counts["design_and_throw"], progress,
    )  # fmt: skip
    final_design = validated(both.design)
    validated(throw_only.throw), validated(both.throw)
    flights = {"(a) throw only": (design, throw_only.throw),
               "(b) design + throw": (final_design, both.throw)}  # fmt: skip
    return write_or_fall_back(
        lambda place: _write(place(out), design, final_design, flights, counts, throw_space,
                             throw_only, space, both, options, units),
        "optimize",
    )  # fmt: skip


def _write(out: Path, design, final_design, flights, counts, throw_space, throw_only, space,
           both, options, units) -> dict:  # fmt: skip
    """The joint study's design file, figures and JSON in ``out``."""
    from boomerang_jax.plotting import write_json

    design_file = save_study_design(final_design, design, "joint", out, units)
    factors, scans, stencil = _plot_range(flights, options, out / "joint_range.png")
    plot_flights(
        {label: simulate(d, t, options) for label, (d, t) in flights.items()},
        out / "joint_flights.png", "joint study (averaged model)",
    )  # fmt: skip
    plot_history({"(a) throw only": throw_only.history, "(b) design + throw": both.history},
                 out / "joint_history.png", "joint study: bfgs, both stages")  # fmt: skip
    summary = {
        "study": "joint",
        "design": design.name,
        "stage_iterations": counts,
        "throw_only": _stage(throw_space, throw_only, design, stencil["(a) throw only"]),
        "design_and_throw": {
            **_stage(space, both, final_design, stencil["(b) design + throw"]),
            "design_file": str(design_file),
            "reproduce": simulate_command(design_file, both.throw, "averaged"),
        },
        "speed_scan": {"factor": factors.tolist(), **{k: v.tolist() for k, v in scans.items()}},
        "history": both.history.as_dict(),
        "design_file": str(design_file),
    }
    write_json(summary, out / "joint.json")
    return summary


def _plot_range(flights: dict, options, path):
    """The catch error over a scan of release speeds and over `STENCIL` of each
    ``{label: (design, throw)}``, plotted side by side. Returns ``(factors, {label:
    scan}, {label: {stencil throw: catch error}})``."""
    from boomerang_jax.plotting import save_figure, subplots

    factors = np.linspace(0.8, 1.2, 21)
    scan = eqx.filter_jit(
        jax.vmap(lambda d, t, f: simulate(d, _perturbed(t, f, 0.0, 0.0), options).catch_error,
                 in_axes=(None, None, 0))
    )  # fmt: skip
    scans = {label: np.asarray(scan(d, t, jnp.asarray(factors)))
             for label, (d, t) in flights.items()}  # fmt: skip
    fig, (a, b) = subplots(1, 2, figsize=(11, 4.2))
    for label, errors in scans.items():
        a.plot(factors, errors, marker=".", label=label)
    a.axhline(1.0, color="grey", ls="--", lw=0.7, label="1 m")
    a.set(xlabel="release speed / nominal (chi fixed)", ylabel="catch error (m)",
          title="catch error over a range of release speeds", yscale="log")  # fmt: skip
    a.legend(fontsize=8)
    labels = [s[0] for s in STENCIL]
    x = np.arange(len(labels))
    stencil = {}
    for (label, (d, t)), shift in zip(flights.items(), (-0.2, 0.2), strict=True):
        errors = np.asarray(stencil_errors(d, t, options))
        b.bar(x + shift, errors, 0.4, label=label)
        stencil[label] = dict(zip(labels, errors.tolist(), strict=True))
    b.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    b.set(ylabel="catch error (m)", title="the stencil of throws optimised over", yscale="log")
    b.legend(fontsize=8)
    save_figure(fig, path)
    return factors, scans, stencil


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
