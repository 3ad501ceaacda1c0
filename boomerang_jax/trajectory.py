"""A simulated flight as a pytree: saved states, the paper's angles, outcome numbers.

`simulate` validates its inputs (before anything is traced), integrates the flight
(`boomerang_jax.simulate`) and returns a `Trajectory`. Everything in a `Trajectory` is
a differentiable function of the design and the throw (``jax.grad`` through `simulate`;
the event time comes from a root finder), and `simulate` works under ``jax.vmap``.

Outcomes, measured on the save grid plus the end point; extrema are refined by a
parabola through the best grid point and its neighbours, so they are smooth in the
parameters (not stuck to grid points):

- ``flight_time``: time of ground contact (of the CG), of the catch, or ``t_max``;
- ``landing_point``: CG position at ground contact (NaN if it did not land);
- ``max_distance``: largest horizontal distance from the thrower (the origin);
- ``max_height``: largest CG height;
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

from . import rotations
from . import simulate as sim
from .validation import DesignError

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
    closest_approach: Float[Array, ""]
    catch_height: Float[Array, ""]
    catch_error: Float[Array, ""]
    launch_curvature: Float[Array, ""]
    launch_curvature_radius: Float[Array, ""]
    steps: Float[Array, ""]
    status: Float[Array, ""]  # index into STATUS

    @property
    def succeeded(self):
        """True where the solve ended normally (landed, caught or reached t_max)."""
        return self.status <= 2

    def status_name(self) -> str:
        """The status as words (concrete, unbatched trajectories)."""
        return STATUS[int(self.status)]


def _refined_extremum(values, valid, maximise: bool):
    """Extremum of ``values`` over ``valid`` grid points, refined by a parabola.

    Returns ``(value, index, offset)``: the extremum, the best grid index and the
    parabola vertex offset from it in grid steps (in [-1, 1])."""
    sign = 1.0 if maximise else -1.0
    score = jnp.where(valid, sign * values, -jnp.inf)
    k = jnp.argmax(score)
    n = values.shape[0]
    km, kp = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
    f0, fm, fp = values[k], values[km], values[kp]
    curvature = fp - 2.0 * f0 + fm
    ok = valid[km] & valid[kp] & (km != k) & (kp != k) & (sign * curvature < 0)
    safe = jnp.where(ok, curvature, -sign)
    offset = jnp.where(ok, jnp.clip(-(fp - fm) / (2.0 * safe), -1.0, 1.0), 0.0)
    value = f0 + offset * (fp - fm) / 2.0 + offset**2 * curvature / 2.0
    return jnp.where(ok, value, f0), k, offset


def _interpolate(values, k, offset):
    """Quadratic interpolation of grid ``values`` at ``k + offset``."""
    n = values.shape[0]
    km, kp = jnp.maximum(k - 1, 0), jnp.minimum(k + 1, n - 1)
    f0, fm, fp = values[k], values[km], values[kp]
    return f0 + offset * (fp - fm) / 2.0 + offset**2 * (fp - 2.0 * f0 + fm) / 2.0


def _safe_norm(x):
    return jnp.sqrt(jnp.sum(x * x, axis=-1) + 1e-30)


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
    distance = _safe_norm(position[:, :2])  # 0 at release: keep its gradient finite
    end_distance = _safe_norm(end[:2])
    grid_far, k_far, _ = _refined_extremum(distance, valid, maximise=True)
    max_distance = jnp.maximum(grid_far, end_distance)
    max_height, _, _ = _refined_extremum(position[:, 2], valid, maximise=True)
    max_height = jnp.maximum(max_height, end[2])
    # The return leg starts at the farthest point; if that is the end (it never came
    # back), the return leg is the end point alone.
    returning = valid & (jnp.arange(valid.shape[0]) >= k_far) & (end_distance < grid_far)
    closest, k_close, offset = _refined_extremum(distance, returning, maximise=False)
    catch_height = _interpolate(position[:, 2], k_close, offset)
    closest_is_end = ~jnp.any(returning) | (end_distance < closest)
    closest = jnp.where(closest_is_end, end_distance, closest)
    catch_height = jnp.where(closest_is_end, end[2], catch_height)
    gap = _safe_norm(position - options.catch_point)  # 0 at a release from the catch point
    grid_error, _, _ = _refined_extremum(gap, returning, maximise=False)
    end_error = _safe_norm(end - options.catch_point)
    catch_error = jnp.where(jnp.any(returning), jnp.minimum(grid_error, end_error), end_error)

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
        max_height=max_height,
        closest_approach=closest,
        catch_height=catch_height,
        catch_error=catch_error,
        launch_curvature=curvature,
        launch_curvature_radius=1.0 / jnp.abs(curvature),
        steps=solution.steps,
        status=status,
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
