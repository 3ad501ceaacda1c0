"""Study 4: robust redesign for a thrower's scatter (Monte-Carlo): study 1's returning
design and throw, then the design and throw with the smallest mean catch error over a
fixed sample of scattered throws."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from boomerang_jax import objectives as obj
from boomerang_jax import optimize as opt
from boomerang_jax.design_io import design_units, load_design
from boomerang_jax.options import SimulationOptions
from boomerang_jax.parameters import validated

from .common import (
    flight_numbers,
    redesign_space,
    resolve_iterations,
    returning_flight,
    save_study_design,
    screen,
    simulate_command,
)

#: The numbers of `summarise` kept in the JSON for each design's fresh throws.
KEEP = ("catch_probability", "catch_probability_ci", "mean_catch_error_m", "failed_solves",
        "catch_error_m")  # fmt: skip


def robust(design=None, samples=2048, crn=64, fresh=2000, out="out/robust", *,
        iterations=None, stage_iterations=None, progress=True, units=None):  # fmt: skip
    """Robust redesign: study 1's returning design and throw (screen + BFGS on the
    averaged model), then design and nominal throw together for the smallest mean
    catch error over ``crn`` common-random-number throws of
    `boomerang_jax.montecarlo.realistic_scatter` (the same offsets from the nominal at
    every iteration, so the gradient is not noise); before and after measured on
    ``fresh`` new throws (another key) with their Wilson intervals. BFGS in both
    (stages ``nominal`` and ``robust``, 40 iterations each; ``iterations`` sets both,
    ``stage_iterations`` named ones: `resolve_iterations`)."""
    from boomerang_jax import montecarlo as mc
    from boomerang_jax.outputs import write_or_fall_back
    from boomerang_jax.plotting import write_json

    counts = resolve_iterations("robust", iterations, stage_iterations)
    if design is None:
        design, units = load_design("vassberg_v"), design_units("vassberg_v")
    space = redesign_space(design)
    options = SimulationOptions(model="averaged")
    nominal_problem = opt.Problem(space, returning_flight(options))
    z0, _ = screen(nominal_problem, samples)
    nominal = opt.bfgs(nominal_problem, iterations=counts["nominal"], z0=z0, progress=progress)

    scatter = mc.realistic_scatter(nominal.throw, nominal.design)
    problem = opt.Problem(space, _mean_catch_error(nominal, scatter, crn, options))
    result = opt.bfgs(problem, iterations=counts["robust"], z0=nominal.z, progress=progress)
    final_design = validated(result.design)
    validated(result.throw)
    before_run, before = _measured(nominal.design, nominal.throw, fresh, options)
    after_run, after = _measured(final_design, result.throw, fresh, options)
    nominal_flight = flight_numbers(final_design, result.throw, "averaged")

    def write(place) -> dict:
        folder = place(Path(out))
        design_file = save_study_design(final_design, design, "robust", folder, units)
        _plot_catch_errors(
            (("nominal optimum", before_run, before), ("robust", after_run, after)), fresh,
            folder / "robust_catch_error.png",
        )  # fmt: skip
        summary = _summary(design_file)
        write_json(summary, folder / "robust.json")
        return summary

    def _summary(design_file) -> dict:
        return {
            "study": "robust",
            "stage_iterations": counts,
            "scatter": {"kind": "realistic_scatter", "std_si": scatter.spreads()},
            "common_random_numbers": crn,
            "fresh_samples": fresh,
            "nominal": {
                "optimum": space.describe(nominal.z),
                "catch_error_m": nominal.objective,
                "fresh": {k: before[k] for k in KEEP},
            },  # fmt: skip
            "robust": {
                "optimum": space.describe(result.z),
                "mean_catch_error_crn_m": result.objective,
                "constraints": result.constraints,
                "feasible": result.feasible,
                "nominal_flight": nominal_flight,
                "fresh": {k: after[k] for k in KEEP},
            },  # fmt: skip
            "design_file": str(design_file),
            "reproduce": simulate_command(design_file, result.throw, "averaged"),
            "history": result.history.as_dict(),
        }

    return write_or_fall_back(write, "optimize")


def _throw_numbers(design, throw) -> dict:
    """The scattered numbers of a throw (`realistic_scatter`'s), SI."""
    return {
        "speed": throw.speed, "chi": obj.spin_ratio(design, throw),
        "inclination": throw.inclination, "elevation": throw.elevation, "aim": throw.aim,
        "release_height": throw.release_height,
    }  # fmt: skip


def _mean_catch_error(nominal: opt.Result, scatter, crn: int, options):
    """``evaluate`` of the robust stage: the mean catch error over ``crn`` throws drawn
    once (key 0) from ``scatter``, as offsets from the nominal throw, so every iteration
    flies the same scatter about the current throw; study 1's constraints on the
    nominal flight."""
    from boomerang_jax import montecarlo as mc

    drawn = scatter.sample(jax.random.key(0), crn)
    base_numbers = _throw_numbers(nominal.design, nominal.throw)
    offsets = {k: drawn[k] - base_numbers[k] for k in base_numbers}
    winds = {k: drawn[k] for k in ("wind_speed", "wind_toward")}
    returning = returning_flight(options)

    def evaluate(design, throw):
        current = _throw_numbers(design, throw)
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

    return evaluate


def _measured(design, throw, fresh: int, options):
    """``fresh`` new scattered throws (key 1) about ``throw``: the run and its summary."""
    from boomerang_jax import montecarlo as mc

    sc = mc.realistic_scatter(throw, design)
    run = mc.run(design, throw, sc, fresh, jax.random.key(1), options, chunk=1000)
    return run, mc.summarise(run, 1.0, seed=1)


def _plot_catch_errors(runs, fresh: int, path):
    """Histograms of the catch errors of ``(label, run, summary)`` runs."""
    from boomerang_jax.plotting import save_figure, subplots

    fig, ax = subplots(figsize=(7, 4.2))
    bins = np.linspace(0, 15, 61)
    for label, run, s in runs:
        e = run.outcomes["catch_error"]
        ax.hist(np.clip(e, 0, 15), bins=bins, alpha=0.6,
                label=f"{label}: P(catch) = {s['catch_probability']:.3f}")  # fmt: skip
    ax.axvline(1.0, color="k", ls="--", lw=0.8)
    ax.set(xlabel="catch error (m, clipped at 15)", ylabel="throws",
           title=f"{fresh} fresh scattered throws (averaged model)")  # fmt: skip
    ax.legend(fontsize=8)
    save_figure(fig, path)
