"""Study 1, the paper's redesign as an optimisation: the V-boomerang's section and
chord and its 60 mph throw, for a 10-15 m flight path that returns to the hand."""

from pathlib import Path

import numpy as np

from boomerang_jax import optimize as opt
from boomerang_jax.design_io import design_units, load_design
from boomerang_jax.options import SimulationOptions
from boomerang_jax.units import INCH

from .common import (
    finish_optimisation,
    flight_numbers,
    hand_throw,
    redesign_space,
    resolve_iterations,
    returning_flight,
    screen,
)


def redesign(design=None, samples=2048, out="out/redesign", *,
        iterations=None, stage_iterations=None, progress=True, units=None):  # fmt: skip
    """Study 1: redesign the V-boomerang (thickness, camber, chord) and its 60 mph throw
    for a 10-15 m flight path that returns to the hand: a seeded screen of ``samples``
    points, BFGS on the spin-averaged model (stage ``averaged``, 100 iterations), then
    Adam on the time-accurate model from there (stage ``refine``, 40; 0 skips it).
    ``iterations`` sets every stage, ``stage_iterations`` named ones
    (`resolve_iterations`)."""
    counts = resolve_iterations("redesign", iterations, stage_iterations)
    if design is None:
        design, units = load_design("vassberg_v"), design_units("vassberg_v")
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
    extra = {
        "stage_iterations": counts,
        "table_ii_design": flight_numbers(design, hand_throw(design), "averaged"),
        "screen": {"samples": samples, "seed": 0, "best_loss": float(np.min(losses)),
                   "start": space.describe(z0)},
        "averaged_stage": _averaged_stage(space, stage1),
        "section_model": {k: float(getattr(space.section, k)) for k in
                          ("camber", "lift_efficiency", "slope_efficiency", "skin_friction")},
        "design_change": _design_change(space.design, result.design),
    }  # fmt: skip
    return finish_optimisation(
        "redesign",
        result,
        space,
        (space.design, space.throw),
        Path(out),
        extra,
        ("time-accurate", "averaged") if counts["refine"] else ("averaged", "time-accurate"),
        units=units,
        stages={"averaged (bfgs)": stage1.history}
        | ({"refine (adam, time-accurate)": result.history} if counts["refine"] else {}),
    )


def _averaged_stage(space, stage1: opt.Result) -> dict:
    """JSON record of the BFGS stage on the spin-averaged model."""
    return {
        "method": stage1.method, "iterations": int(stage1.history.objective.shape[0]),
        "seconds": stage1.history.seconds, "optimum": space.describe(stage1.z),
        "objective_catch_error_m": stage1.objective, "constraints": stage1.constraints,
        "flight": {m: flight_numbers(stage1.design, stage1.throw, m)
                   for m in ("averaged", "time-accurate")},
    }  # fmt: skip


def _design_change(before, after) -> dict:
    """The section, chord and mass numbers of the design before and after."""
    return {
        "thickness_ratio": [float(before.airfoil.thickness_ratio),
                            float(after.airfoil.thickness_ratio)],
        "cl0": [float(before.airfoil.cl0), float(after.airfoil.cl0)],
        "cd0": [float(before.airfoil.cd0), float(after.airfoil.cd0)],
        "root_chord_in": [float(before.planform.root_chord[0]) / INCH,
                          float(after.planform.root_chord[0]) / INCH],
        "mass_kg": [float(before.mass_properties().mass), float(after.mass_properties().mass)],
    }  # fmt: skip
