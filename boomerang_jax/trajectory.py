"""A simulated flight as a pytree: saved states, the paper's angles, outcome numbers.

`simulate` validates its inputs (before anything is traced), integrates the flight with
the options' flight model (`boomerang_jax.integrate`, `boomerang_jax.models`) and returns
a `Trajectory`. Everything in a `Trajectory` is a differentiable function of the design
and the throw (``jax.grad`` through `simulate`; the event time comes from a root
finder), and `simulate` works under ``jax.vmap``.

Outcomes are measured on the solver's own nodes (its accepted steps) and the cubic
Hermite interpolant between them (`boomerang_jax.extrema`), never on the save grid, so
they do not depend on ``t_max`` or ``n_save``, and they are smooth in the parameters:

- ``flight_time``: time of ground contact (of the CG), of the catch, or ``t_max``;
- ``landing_point``: CG position at ground contact (NaN if it did not land);
- ``max_distance``: largest horizontal distance from the thrower (the origin);
- ``max_height``: largest CG height, reached at ``max_height_time``;
- ``returned``: whether the flight came back: it ends at least one reference radius
  (the tip circle) nearer the thrower than its farthest point;
- ``closest_approach``, ``closest_approach_time`` and ``catch_height``: the smallest
  horizontal distance from the thrower after the farthest point (the return leg), when
  and how high (without a return leg: the end point's);
- ``catch_error``: the smallest distance from the catch point (chest height) on the
  return leg;
- ``launch_curvature``: mean ground-track curvature over the first
  ``launch_revolutions`` spin revolutions (1/m, positive turning left, i.e.
  counter-clockwise seen from above), from the model's own accelerations;
  ``launch_curvature_radius`` is its inverse.
"""

import dataclasses

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from . import extrema
from . import integrate as ig
from .models import AbstractFlightModel
from .options import SimulationOptions
from .status import Status, complete
from .stored_programs import stored
from .throw import tip_speed_ratio
from .validation import DesignError, concrete


class Trajectory(eqx.Module):
    """One flight of ``model``. Series are on the save grid (``times``); entries after
    the end of the flight are NaN and ``valid`` is False there. SI units, angles in
    radians. ``status`` is a `boomerang_jax.Status` code."""

    model: AbstractFlightModel = eqx.field(static=True)
    times: Float[Array, " n"]
    valid: Bool[Array, " n"]
    position: Float[Array, "n 3"]
    velocity: Float[Array, "n 3"]
    quaternion: Float[Array, "n 4"]
    euler: Float[Array, "n 3"]  # phi, theta, psi (Eqns 1-5)
    chi: Float[Array, " n"]
    alpha: Float[Array, " n"]
    precession_rate: Float[Array, " n"]  # phi_dot
    speed: Float[Array, " n"]
    height: Float[Array, " n"]
    flight_time: Float[Array, ""]
    end_position: Float[Array, "3"]
    landing_point: Float[Array, "3"]
    max_distance: Float[Array, ""]
    max_height: Float[Array, ""]
    max_height_time: Float[Array, ""]
    returned: Bool[Array, ""]
    closest_approach: Float[Array, ""]
    closest_approach_time: Float[Array, ""]
    catch_height: Float[Array, ""]
    catch_error: Float[Array, ""]
    launch_curvature: Float[Array, ""]
    launch_curvature_radius: Float[Array, ""]
    steps: Float[Array, ""]
    status: Float[Array, ""]  # a Status code
    within_validity: Bool[Array, ""]  # the model's assumptions hold along the flight

    @property
    def succeeded(self):
        """True where the flight is complete: it landed or was caught. A flight still
        airborne at ``t_max`` is not a success (its outcomes cover only part of it), nor
        is one whose solve failed or whose spin was lost."""
        return complete(self.status)

    def status_name(self) -> str:
        """The status as words (concrete, unbatched trajectories)."""
        return Status(int(self.status)).label


def _root(squared):
    """A distance from its square, with a finite gradient at 0 (a release from the
    point measured from)."""
    return jnp.sqrt(squared + 1e-30)


def _safe_norm(x):
    return _root(jnp.sum(x * x, axis=-1))


def _horizontal_distance(p):
    """Distance from the thrower (the origin) in plan view; finite gradient at 0."""
    return _safe_norm(p[..., :2])


def _ground_track_curvature(velocity, acceleration):
    vx, vy = velocity[..., 0], velocity[..., 1]
    ax, ay = acceleration[..., 0], acceleration[..., 1]
    return (vx * ay - vy * ax) / (vx * vx + vy * vy) ** 1.5


def _on_grid(valid, x, fill):
    """``x`` on the save grid where ``valid``, ``fill`` (broadcast) elsewhere."""
    return jnp.where(valid.reshape(valid.shape + (1,) * (x.ndim - 1)), x, fill)


def _series(throw, options, solution: ig.Solution, params, radius) -> dict:
    """The saved series (NaN after the end) and the launch curvature."""
    model = options.model
    valid = jnp.isfinite(solution.grid_times)
    # After the end the states are copies of the first, so nothing there is non-finite.
    states = jax.tree_util.tree_map(lambda x: _on_grid(valid, x, x[:1]), solution.grid_states)
    attitude = model.attitude(states, solution.grid_times)
    position, velocity = states.position, states.velocity
    air = velocity - jax.vmap(throw.wind.at)(position[:, 2])
    airspeed = jnp.linalg.norm(air, axis=-1)
    alpha = jnp.arcsin(jnp.clip(-jnp.sum(air * attitude.axis, -1) / airspeed, -1.0, 1.0))
    launch_acc = jax.vmap(lambda y: model.vector_field(0.0, y, params).velocity)(
        solution.launch_states
    )
    curvature = jnp.mean(_ground_track_curvature(solution.launch_states.velocity, launch_acc))
    series = {
        "position": position,
        "velocity": velocity,
        "quaternion": attitude.quaternion,
        "euler": attitude.euler,
        "chi": tip_speed_ratio(attitude.spin, radius, airspeed),
        "alpha": alpha,
        "precession_rate": attitude.precession_rate,
        "speed": jnp.linalg.norm(velocity, axis=-1),
        "height": position[:, 2],
    }
    return {
        **{k: _on_grid(valid, v, jnp.nan) for k, v in series.items()},
        "times": jnp.where(valid, solution.grid_times, jnp.nan),
        "valid": valid,
        "launch_curvature": curvature,
        "launch_curvature_radius": 1.0 / jnp.abs(curvature),
    }


def _outcomes(options, solution: ig.Solution, radius) -> dict:
    """Outcome numbers measured on the solver's nodes (module docstring)."""
    end = solution.end_state.position
    nodes = (solution.step_times, solution.step_position, solution.step_velocity)
    count = solution.node_count
    plan = extrema.squared_distance(jnp.zeros(3), horizontal=True)
    to_catch = extrema.squared_distance(options.catch_point)
    # The return leg runs from the farthest node to the end. Where the flight never came
    # back (the farthest point is the end), the leg's numbers are the end's instead
    # (below). All four searches run as one batch (`extrema.node_extrema`).
    farthest = extrema.best_node(plan, solution.step_position, 0, count, maximise=True)
    far, top, close, catch = extrema.node_extrema(
        [plan, extrema.height(), plan, to_catch], *nodes, (0, 0, farthest, farthest),
        (count,) * 4, (True, True, False, False),
    )  # fmt: skip
    max_distance = _root(far.value)
    end_distance = _horizontal_distance(end)
    has_return_leg = end_distance < max_distance
    end_error = _safe_norm(end - options.catch_point)
    return {
        "flight_time": solution.end_time,
        "end_position": end,
        "max_distance": max_distance,
        "max_height": top.value,
        "max_height_time": top.time,
        # A return worth the name: the path's own wobble brings the end a few centimetres
        # nearer than the farthest point of a flight that never turned back.
        "returned": end_distance < max_distance - radius,
        "closest_approach": jnp.where(has_return_leg, _root(close.value), end_distance),
        "closest_approach_time": jnp.where(has_return_leg, close.time, solution.end_time),
        "catch_height": jnp.where(has_return_leg, close.position[2], end[2]),
        "catch_error": jnp.where(has_return_leg, _root(catch.value), end_error),
    }


def _status(solution: ig.Solution, ends: dict, position_ok):
    """The `Status` code: a failure first, then the event that ended the flight
    (``ends``: status -> fired), else airborne at ``t_max``."""
    result = solution.result
    failures = {
        Status.NON_FINITE: ~(jnp.all(jnp.isfinite(solution.end_state.position)) & position_ok),
        Status.MAX_STEPS: result == dfx.RESULTS.max_steps_reached,
        Status.SOLVER_FAILED: (result != dfx.RESULTS.successful)
        & (result != dfx.RESULTS.event_occurred),
    }
    cases = {**failures, **ends}
    return jnp.select(list(cases.values()), [int(s) for s in cases], default=int(Status.AIRBORNE))


def make_trajectory(design, throw, options, solution: ig.Solution, params) -> Trajectory:
    """Derived series and outcome numbers of a solved flight (traceable)."""
    radius = design.reference_quantities().radius
    series = _series(throw, options, solution, params, radius)
    outcomes = _outcomes(options, solution, radius)
    valid = series["valid"]
    position_ok = jnp.all(jnp.isfinite(jnp.where(valid[:, None], series["position"], 0.0)))
    ends = dict(zip(options.events, solution.event_mask, strict=True))
    return Trajectory(
        model=options.model,
        **series,
        **outcomes,
        landing_point=jnp.where(ends[Status.LANDED], outcomes["end_position"], jnp.nan),
        steps=solution.steps,
        status=_status(solution, ends, position_ok),
        within_validity=options.model.within_validity(solution, throw, radius),
    )


def check_inputs(design, throw, options) -> None:
    """Consistency checks across design, throw and options (each validates itself),
    whether the flight model can fly the design (`AbstractFlightModel.check_design`),
    and that the launch window (`boomerang_jax.integrate.launch_times`) ends by
    ``t_max``: diffrax's own check of it is not in the commands' compiled programs
    (`boomerang_jax.cache`)."""
    options.model.check_design(design)
    if throw.handedness != design.handedness:
        hand = {1: "right", -1: "left"}
        raise DesignError(
            f"throw.handedness = {throw.handedness} ({hand[throw.handedness]}-handed) but the "
            f"design is {hand[design.handedness]}-handed: throw it with its own hand"
        )
    spin = concrete(throw.spin)
    if spin is not None and np.all(spin > 0):
        last = float(np.max(ig.launch_times(spin, options, np)))
        if last > options.t_max:
            raise DesignError(
                f"t_max = {options.t_max:g} s ends before the launch window (the first "
                f"{options.launch_revolutions} revolutions at spin {float(np.min(spin)):g} "
                f"rad/s, to {last:.3g} s) over which the launch curvature is measured: "
                "raise t_max or lower launch_revolutions"
            )


@stored
def _simulate(design, throw, options) -> dict:
    """The flight's `Trajectory` fields but its model, as a dict (a standard pytree, so
    that its traced program can be kept on disk: `boomerang_jax.stored_programs`)."""
    params = ig.flight_parameters(design, throw, options)
    solution = ig.solve(design, throw, options, params)
    flight = make_trajectory(design, throw, options, solution, params)
    fields = (f.name for f in dataclasses.fields(flight) if f.name != "model")
    return {name: getattr(flight, name) for name in fields}


def simulate(design, throw, options: SimulationOptions | None = None) -> Trajectory:
    """Simulate one flight (or a batch, under ``jax.vmap``) of ``design`` thrown as
    ``throw`` with ``options`` (default: the time-accurate model): validated, jitted."""
    options = SimulationOptions() if options is None else options
    check_inputs(design, throw, options)
    return Trajectory(model=options.model, **_simulate(design, throw, options))
