"""A simulated flight as a pytree: saved states, the paper's angles, outcome numbers.

`simulate` validates its inputs (before anything is traced), integrates the flight
(`boomerang_jax.simulate`) and returns a `Trajectory`. Everything in a `Trajectory` is
a differentiable function of the design and the throw (``jax.grad`` through `simulate`;
the event time comes from a root finder), and `simulate` works under ``jax.vmap``.

Outcomes are measured on the solver's own nodes (its accepted steps) and the cubic
Hermite interpolant between them (`boomerang_jax.extrema`), never on the save grid, so
they do not depend on ``t_max`` or ``n_save``, and they are smooth in the parameters:

- ``flight_time``: time of ground contact (of the CG), of the catch, or ``t_max``;
- ``landing_point``: CG position at ground contact (NaN if it did not land);
- ``max_distance``: largest horizontal distance from the thrower (the origin);
- ``max_height``: largest CG height, reached at ``max_height_time``;
- ``returned``: whether the flight came back: it ends at least one reference radius
  (the tip circle) nearer the thrower than its farthest point;
- ``closest_approach`` and ``catch_height``: the smallest horizontal distance from the
  thrower after the farthest point (the return leg), and the height there;
- ``catch_error``: the smallest distance from the catch point (chest height) on the
  return leg;
- ``launch_curvature``: mean ground-track curvature over the first
  ``launch_revolutions`` spin revolutions (1/m, positive turning left, i.e.
  counter-clockwise seen from above), from the model's own accelerations;
  ``launch_curvature_radius`` is its inverse.
"""

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from . import extrema, rotations
from . import simulate as sim
from .validation import DesignError

# The spin-averaged model's validity domain, measured against the time-accurate model
# (`python experiments/averaged_validity.py`: two designs, two throws, 16 spins each):
# the best single thresholds for an averaged landing point within 20% of the flight's
# size of the time-accurate one. No threshold holds for both designs at 10% (README,
# Simulator, has the misclassification counts).
AVERAGING_MIN_CHI = 0.17  # tip-speed ratio omega R / |v_air| along the flight
AVERAGING_MAX_TURN = 0.076  # spin-axis turn rate |d d3/dt| over the spin rate

STATUS = (
    "landed",
    "caught",
    "airborne at t_max",
    "max steps reached",
    "non-finite state",
    "solver failed",
    "spin lost",
)


class Trajectory(eqx.Module):
    """One flight. Series are on the save grid (``times``); entries after the end of the
    flight are NaN and ``valid`` is False there. SI units, angles in radians."""

    model: str = eqx.field(static=True)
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
    catch_height: Float[Array, ""]
    catch_error: Float[Array, ""]
    launch_curvature: Float[Array, ""]
    launch_curvature_radius: Float[Array, ""]
    steps: Float[Array, ""]
    status: Float[Array, ""]  # index into STATUS
    within_validity: Bool[Array, ""]  # the model's assumptions hold along the flight

    @property
    def succeeded(self):
        """True where the flight is complete: it landed or was caught. A flight still
        airborne at ``t_max`` is not a success (its outcomes cover only part of it), nor
        is one whose solve failed or whose spin was lost."""
        return self.status <= 1

    def status_name(self) -> str:
        """The status as words (concrete, unbatched trajectories)."""
        return STATUS[int(self.status)]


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


def _grid_derivative(values, times):
    """d values / dt on the uniform save grid: central differences inside the flight,
    one-sided at its ends (``times`` is inf after the end)."""
    valid = jnp.isfinite(times)
    dt = times[1] - times[0]
    forward = (jnp.roll(values, -1) - values) / dt
    backward = (values - jnp.roll(values, 1)) / dt
    has_next = jnp.roll(valid, -1).at[-1].set(False)
    has_previous = jnp.roll(valid, 1).at[0].set(False)
    return jnp.where(
        has_next & has_previous,
        0.5 * (forward + backward),
        jnp.where(has_previous, backward, forward),
    )


def averaging_indicators(solution: sim.Solution, throw, radius):
    """Smallest tip-speed ratio and largest spin-axis turn rate over spin rate along a
    spin-averaged flight, at the solver's nodes (the turn rate over each step: the angle
    between its end axes over its length)."""
    states = solution.step_states
    on_flight = jnp.isfinite(solution.step_times)
    air = states.velocity - jax.vmap(throw.wind.at)(
        jnp.where(on_flight, states.position[:, 2], 0.0)
    )
    chi = jnp.abs(states.spin) * radius / jnp.linalg.norm(air, axis=-1)
    axis = states.axis / jnp.linalg.norm(states.axis, axis=-1, keepdims=True)
    cosine = jnp.clip(jnp.sum(axis[1:] * axis[:-1], axis=-1), -1.0, 1.0)
    dt = jnp.diff(solution.step_times)
    spin = 0.5 * (jnp.abs(states.spin[1:]) + jnp.abs(states.spin[:-1]))
    step_ok = on_flight[1:] & (dt > 0)
    turn = jnp.arccos(cosine) / jnp.where(step_ok, dt * spin, 1.0)
    min_chi = jnp.min(jnp.where(on_flight, chi, jnp.inf))
    max_turn = jnp.max(jnp.where(step_ok, turn, 0.0))
    return min_chi, max_turn


def _within_validity(solution: sim.Solution, throw, radius):
    """Whether the flight stays where its model holds: always for the time-accurate
    model; inside `AVERAGING_MIN_CHI` and `AVERAGING_MAX_TURN` for the averaged one."""
    if solution.step_states is None:
        return jnp.array(True)
    min_chi, max_turn = jax.lax.stop_gradient(averaging_indicators(solution, throw, radius))
    return (min_chi >= AVERAGING_MIN_CHI) & (max_turn <= AVERAGING_MAX_TURN)


def _model_series(solution: sim.Solution, params, model: str):
    """Quaternion, spin axis, body spin rate, precession rate on the grid; launch
    accelerations."""
    states = solution.grid_states
    if model == "time-accurate":
        quaternion = states.quaternion / jnp.linalg.norm(states.quaternion, axis=-1, keepdims=True)
        matrices = jax.vmap(rotations.quat_to_matrix)(quaternion)
        euler = jax.vmap(lambda m: rotations.euler_from_matrix(m.T))(matrices)
        rates = jax.vmap(rotations.euler_rates_from_body_rates)(
            euler[:, 1], euler[:, 2], states.omega
        )
        spin, precession = states.omega[:, 2], rates[:, 0]
        field = sim.rigid_body_field
    else:
        axis = states.axis / jnp.linalg.norm(states.axis, axis=-1, keepdims=True)
        phi = jnp.arctan2(axis[:, 0], -axis[:, 1])
        theta = jnp.arccos(jnp.clip(axis[:, 2], -1.0, 1.0))
        euler = jnp.stack([phi, theta, states.azimuth], -1)
        quaternion = jax.vmap(rotations.quat_from_euler)(phi, theta, states.azimuth)
        matrices = jax.vmap(rotations.quat_to_matrix)(quaternion)
        # The slow model's node moves smoothly: difference it on the save grid.
        precession = _grid_derivative(jnp.unwrap(phi), solution.grid_times)
        spin = states.spin
        field = sim.gyroscope_field
    launch_acceleration = jax.vmap(lambda y: field(0.0, y, params).velocity)(solution.launch_states)
    return quaternion, matrices[..., 2], euler, spin, precession, launch_acceleration


def make_trajectory(design, throw, options, solution: sim.Solution, params) -> Trajectory:
    """Derived series and outcome numbers of a solved flight (traceable)."""
    valid = jnp.isfinite(solution.grid_times)
    clean = lambda x: jnp.where(valid.reshape(valid.shape + (1,) * (x.ndim - 1)), x, jnp.nan)  # noqa: E731
    safe_states = jax.tree_util.tree_map(
        lambda x: jnp.where(valid.reshape(valid.shape + (1,) * (x.ndim - 1)), x, x[:1]),
        solution.grid_states,
    )
    safe_solution = eqx.tree_at(lambda s: s.grid_states, solution, safe_states)
    quaternion, axis, euler, spin, precession, launch_acc = _model_series(
        safe_solution, params, options.model
    )
    position, velocity = safe_states.position, safe_states.velocity
    air = velocity - jax.vmap(throw.wind.at)(position[:, 2])
    airspeed = jnp.linalg.norm(air, axis=-1)
    radius = design.reference_quantities().radius
    alpha = jnp.arcsin(jnp.clip(-jnp.sum(air * axis, -1) / airspeed, -1.0, 1.0))

    end = solution.end_state.position
    nodes = (solution.step_times, solution.step_position, solution.step_velocity)
    on_flight = jnp.isfinite(solution.step_times)
    plan = extrema.squared_distance(jnp.zeros(3), horizontal=True)
    far = extrema.node_extremum(plan, *nodes, on_flight, maximise=True)
    top = extrema.node_extremum(extrema.height(), *nodes, on_flight, maximise=True)
    max_distance = _root(far.value)
    # The return leg starts at the farthest point; if that is the end (it never came
    # back), the return leg is the end point alone.
    end_distance = _horizontal_distance(end)
    has_return_leg = end_distance < max_distance
    index = jnp.arange(on_flight.shape[0])
    returning = on_flight & (index >= far.index) & has_return_leg
    close = extrema.node_extremum(plan, *nodes, returning, maximise=False)
    closest = jnp.where(has_return_leg, _root(close.value), end_distance)
    catch_height = jnp.where(has_return_leg, close.position[2], end[2])
    to_catch = extrema.squared_distance(options.catch_point)
    catch = extrema.node_extremum(to_catch, *nodes, returning, maximise=False)
    end_error = _safe_norm(end - options.catch_point)
    catch_error = jnp.where(has_return_leg, _root(catch.value), end_error)
    # A return worth the name: the path's own wobble brings the end a few centimetres
    # nearer than the farthest point of a flight that never turned back.
    returned = end_distance < max_distance - radius

    curvature = jnp.mean(_ground_track_curvature(solution.launch_states.velocity, launch_acc))

    mask = dict(zip(options.event_names, solution.event_mask, strict=True))
    landed = mask["ground"]
    caught = mask.get("catch", jnp.array(False))
    spin_lost = mask.get("spin lost", jnp.array(False))
    finite = jnp.all(jnp.isfinite(end)) & jnp.all(
        jnp.isfinite(jnp.where(valid[:, None], position, 0.0))
    )
    result = solution.result
    status = jnp.select(
        [
            ~finite,
            result == dfx.RESULTS.max_steps_reached,
            (result != dfx.RESULTS.successful) & (result != dfx.RESULTS.event_occurred),
            landed,
            caught,
            spin_lost,
        ],
        [4, 3, 5, 0, 1, 6],
        default=2,
    )
    return Trajectory(
        model=options.model,
        times=jnp.where(valid, solution.grid_times, jnp.nan),
        valid=valid,
        position=clean(position),
        velocity=clean(velocity),
        quaternion=clean(quaternion),
        euler=clean(euler),
        chi=clean(jnp.abs(spin) * radius / airspeed),
        alpha=clean(alpha),
        precession_rate=clean(precession),
        speed=clean(jnp.linalg.norm(velocity, axis=-1)),
        height=clean(position[:, 2]),
        flight_time=solution.end_time,
        end_position=end,
        landing_point=jnp.where(landed, end, jnp.nan),
        max_distance=max_distance,
        max_height=top.value,
        max_height_time=top.time,
        returned=returned,
        closest_approach=closest,
        catch_height=catch_height,
        catch_error=catch_error,
        launch_curvature=curvature,
        launch_curvature_radius=1.0 / jnp.abs(curvature),
        steps=solution.steps,
        status=status,
        within_validity=_within_validity(solution, throw, radius),
    )


def check_inputs(design, throw, options) -> None:
    """Consistency checks across design, throw and options (each validates itself)."""
    if throw.handedness != design.handedness:
        hand = {1: "right", -1: "left"}
        raise DesignError(
            f"throw.handedness = {throw.handedness} ({hand[throw.handedness]}-handed) but the "
            f"design is {hand[design.handedness]}-handed: throw it with its own hand"
        )


@eqx.filter_jit
def _simulate(design, throw, options):
    params = sim.flight_parameters(design, throw, options)
    solution = sim.solve(design, throw, options, params)
    return make_trajectory(design, throw, options, solution, params)


def simulate(design, throw, options: sim.SimulationOptions | None = None) -> Trajectory:
    """Simulate one flight (or a batch, under ``jax.vmap``): validated, jitted."""
    options = sim.SimulationOptions() if options is None else options
    check_inputs(design, throw, options)
    return _simulate(design, throw, options)
