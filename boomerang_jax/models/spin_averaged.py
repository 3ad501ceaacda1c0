"""The spin-averaged model: a gyroscope driven by revolution-averaged blade loads.

State (`GyroState`): CG position and velocity, spin axis ``d3`` (earth, unit), spin
rate about it, and the blade azimuth psi (only for output). The loads are the exact
revolution averages of the same blade-element loads as the time-accurate model
(`boomerang_jax.averaging`); the attitude follows the gyroscopic equations of Sec. III
with ``H = I33 omega d3``:

    d omega / dt = M . d3 / I33,   d d3 / dt = (M - (M . d3) d3) / (I33 omega)

(Eqn 14's precession, the nutation averaged away). Tens to hundreds of steps per
flight. The flight ends when the spin falls below ``min_spin``: the gyroscopic
approximation needs spin much faster than the precession.

Its validity domain was measured against the time-accurate model
(`python experiments/averaged_validity.py`: two designs, two throws, 16 spins each):
`AVERAGING_MIN_CHI` and `AVERAGING_MAX_TURN` are the best single thresholds for an
averaged landing point within 20% of the flight's size of the time-accurate one (README,
Simulator, has the misclassification counts).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .. import rotations
from ..averaging import DiskGeometry, disk_geometry, element_moments, loads_from_moments
from ..inflow import ActuatorDisk, Inflow, actuator_disk, as_inflow, quasi_steady
from ..status import Status
from ..throw import tip_speed_ratio
from ..validation import DesignError
from .base import AbstractFlightModel, Attitude, FlightParameters, SolverDefaults

AVERAGING_MIN_CHI = 0.17  # tip-speed ratio omega R / |v_air| along the flight
AVERAGING_MAX_TURN = 0.076  # spin-axis turn rate |d d3/dt| over the spin rate


class GyroState(eqx.Module):
    """State of the spin-averaged model (earth frame, SI)."""

    position: Float[Array, "3"]
    velocity: Float[Array, "3"]
    axis: Float[Array, "3"]  # spin axis b3, unit
    spin: Float[Array, ""]  # rate about the axis, rad/s (negative: clockwise)
    azimuth: Float[Array, ""]  # Euler psi, for output only


def disk_frame(axis, air_velocity):
    """Unit spin axis ``d3``, in-plane flight direction ``d1``, ``d2 = d3 x d1``, the
    in-plane air speed and the upflow ``-v . d3`` (see `boomerang_jax.averaging`)."""
    d3 = axis / jnp.linalg.norm(axis)
    upflow = -jnp.dot(air_velocity, d3)
    in_plane = air_velocity + upflow * d3
    speed = jnp.sqrt(jnp.dot(in_plane, in_plane) + 1e-18)
    d1 = in_plane / speed
    return d1, jnp.cross(d3, d1), d3, speed, upflow


def _precession_rate(d3, d3_dot):
    """phi_dot of the node from the spin axis and its rate (0 when theta = 0)."""
    sin2 = d3[0] ** 2 + d3[1] ** 2
    regular = sin2 > 1e-12
    return jnp.where(
        regular, (d3[0] * d3_dot[1] - d3[1] * d3_dot[0]) / jnp.where(regular, sin2, 1.0), 0.0
    )


def precession_coupled_loads(geometry: DiskGeometry, speed, upflow, spin, spin_momentum, density,
                             pitching: bool = False):  # fmt: skip
    """Revolution-averaged loads (disk frame) of a disk precessing at the rate its own
    moment drives.

    A precessing disk turns about an in-plane axis at ``w = d3 x d(d3)/dt``, and that
    rate changes the loads (aerodynamic damping of the precession). ``w`` and the
    precession are found together: with ``M_perp(w) ~ M_perp(0) + J w`` (J by
    forward-mode autodiff), ``w = S M_perp(w) / (I33 omega)`` (``S`` turns d1 into d2)
    is a 2x2 linear solve. ``spin_momentum``: ``I33 omega`` (kg m^2/s); ``pitching``:
    with the section pitching moment.
    """
    moments = element_moments(geometry, speed, spin, pitching)  # the costly, rate-free part

    def loads(rate):
        return loads_from_moments(
            geometry, moments, upflow, density, rate, speed_inplane=speed, omega=spin
        )

    moment_0, linear = jax.linearize(lambda rate: loads(rate).moment[:2], jnp.zeros(2))
    jacobian = jax.vmap(linear, out_axes=1)(jnp.eye(2))
    # (I33 omega 1 - S J) w = S M_perp(0) with S = [[0, -1], [1, 0]], by Cramer's rule.
    h = spin_momentum
    a11, a12 = h + jacobian[1, 0], jacobian[1, 1]
    a21, a22 = -jacobian[0, 0], h - jacobian[0, 1]
    r1, r2 = -moment_0[1], moment_0[0]
    det = a11 * a22 - a12 * a21
    rate = jnp.stack([r1 * a22 - a12 * r2, a11 * r2 - a21 * r1]) / det
    return loads(rate)


def _solve2(a, b):
    """``a^-1 b`` for a 2x2 ``a`` (Cramer's rule); ``b`` a vector or a matrix."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    adjugate = jnp.stack([jnp.stack([a[1, 1], -a[0, 1]]), jnp.stack([-a[1, 0], a[0, 0]])])
    return adjugate @ b / det


class AveragedLoadData(eqx.Module):
    """The spin-averaged model's load data: the per-element constants of the revolution
    average and the disk the blades sweep (for the inflow)."""

    geometry: DiskGeometry
    disk: ActuatorDisk


def inflow_coupled_loads(data: AveragedLoadData, kind, speed, upflow, spin, spin_momentum,
                         density, pitching: bool = False):  # fmt: skip
    """Revolution-averaged loads (disk frame) of a disk precessing at the rate its own
    moment drives, in the quasi-steady inflow ``kind`` (`boomerang_jax.inflow`) its own
    lift drives, the inflow frozen over the revolution.

    The moments ``M1, M2`` and the thrust are affine in the transverse rate ``w`` and
    the inflow ``v`` (the normal loads are linear in the upflow; the in-plane loads'
    share of ``M1, M2`` through the elements' height is linearised, as in
    `precession_coupled_loads`): one linearisation gives both. The precession
    ``I33 omega w = S M_perp(w, v)`` makes ``w`` affine in ``v``; substituted, the
    inflow's loads are ``Q0 - B v`` and `boomerang_jax.inflow.quasi_steady` solves for
    ``v``.
    """
    g, radius = data.geometry, data.disk.radius
    moments = element_moments(g, speed, spin, pitching)

    def loads(rate, inflow):
        return loads_from_moments(
            g, moments, upflow, density, rate, inflow, radius, speed_inplane=speed, omega=spin
        )

    def driven(u):
        out = loads(u[:2], u[2:])
        return jnp.stack([out.moment[0], out.moment[1], out.force[2]])

    base, linear = jax.linearize(driven, jnp.zeros(5))
    jacobian = jax.vmap(linear, out_axes=1)(jnp.eye(5))  # rows M1, M2, T; columns w, v
    turn = jnp.array([[0.0, -1.0], [1.0, 0.0]])  # S: d1 -> d2
    system = spin_momentum * jnp.eye(2) - turn @ jacobian[:2, :2]
    rate_0 = _solve2(system, turn @ base[:2])
    rate_per_inflow = _solve2(system, turn @ jacobian[:2, 2:])
    # Q = [T, M_c / R, M_s / R] = [T, M2 / R, M1 / R]
    select = jnp.array([[0.0, 0.0, 1.0], [0.0, 1.0 / radius, 0.0], [1.0 / radius, 0.0, 0.0]])
    loads_0 = select @ (base + jacobian[:, :2] @ rate_0)
    stiffness = -select @ (jacobian[:, :2] @ rate_per_inflow + jacobian[:, 2:])
    inflow = quasi_steady(kind, loads_0, stiffness, speed, upflow, density, data.disk)
    return loads(rate_0 + rate_per_inflow @ inflow, inflow)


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


def averaging_indicators(solution, throw, radius):
    """Smallest tip-speed ratio and largest spin-axis turn rate over spin rate along a
    spin-averaged flight, at the solver's nodes (the turn rate over each step: the angle
    between its end axes over its length)."""
    states = solution.step_states
    on_flight = jnp.isfinite(solution.step_times)
    air = states.velocity - jax.vmap(throw.wind.at)(
        jnp.where(on_flight, states.position[:, 2], 0.0)
    )
    chi = tip_speed_ratio(states.spin, radius, jnp.linalg.norm(air, axis=-1))
    axis = states.axis / jnp.linalg.norm(states.axis, axis=-1, keepdims=True)
    cosine = jnp.clip(jnp.sum(axis[1:] * axis[:-1], axis=-1), -1.0, 1.0)
    dt = jnp.diff(solution.step_times)
    spin = 0.5 * (jnp.abs(states.spin[1:]) + jnp.abs(states.spin[:-1]))
    step_ok = on_flight[1:] & (dt > 0)
    turn = jnp.arccos(cosine) / jnp.where(step_ok, dt * spin, 1.0)
    min_chi = jnp.min(jnp.where(on_flight, chi, jnp.inf))
    max_turn = jnp.max(jnp.where(step_ok, turn, 0.0))
    return min_chi, max_turn


class SpinAveraged(AbstractFlightModel):
    """The spin-averaged model (module docstring); ``min_spin`` (rad/s) ends the flight.
    Its defaults: diffrax's stage loop and checkpointed adjoint, chosen for its few
    steps and large vector field (README, Speed).

    Physics switches, off by default: ``inflow`` (quasi-steady kinds only, frozen over
    the revolution: `inflow_coupled_loads`) and ``pitching_moment``, both with exact
    revolution averages; ``stall`` is refused (the averages are exact for the linear
    section only: fly it with the time-accurate model)."""

    min_spin: float = eqx.field(static=True, default=5.0)
    inflow: Inflow = eqx.field(static=True, converter=as_inflow, default=Inflow())
    pitching_moment: bool = eqx.field(static=True, default=False)
    stall: bool = eqx.field(static=True, default=False)

    name = "averaged"
    resolves_spin = False

    def __check_init__(self):
        if self.inflow.dynamic:
            raise DesignError(
                f"inflow = {self.inflow.kind!r} needs the time-accurate model; the averaged "
                "model freezes the inflow over a revolution (use pitt-peters)"
            )
        if self.stall:
            raise DesignError(
                "stall needs the time-accurate model: the averaged model's revolution "
                "averages are exact for the linear section only"
            )

    whole_state_at_nodes = True
    defaults = SolverDefaults(2000, 401, 1e-3, 8, unrolled=False, adjoint="checkpointed")

    def load_data(self, design, n_per_blade: int) -> AveragedLoadData:
        return AveragedLoadData(
            disk_geometry(design.elements(n_per_blade), design.airfoil), actuator_disk(design)
        )

    def initial_state(self, throw) -> GyroState:
        release = throw.release_state()
        body_to_earth = rotations.quat_to_matrix(release.quaternion)
        _, _, psi = rotations.euler_from_matrix(body_to_earth.T)
        return GyroState(
            position=release.position,
            velocity=release.velocity,
            axis=body_to_earth[:, 2],
            spin=release.omega[2],
            azimuth=psi,
        )

    def vector_field(self, t, y: GyroState, params: FlightParameters) -> GyroState:
        p = params
        d1, d2, d3, speed, upflow = disk_frame(y.axis, y.velocity - p.wind.at(y.position[2]))
        spin_inertia = p.inertia[2, 2]
        h = spin_inertia * y.spin
        if self.inflow.active:
            averaged = inflow_coupled_loads(
                p.loads, self.inflow.kind, speed, upflow, y.spin, h, p.air_density,
                self.pitching_moment,
            )  # fmt: skip
        else:
            averaged = precession_coupled_loads(
                p.loads.geometry, speed, upflow, y.spin, h, p.air_density, self.pitching_moment
            )
        f, m = averaged.force, averaged.moment
        force = f[0] * d1 + f[1] * d2 + f[2] * d3
        moment = m[0] * d1 + m[1] * d2 + m[2] * d3
        axial = jnp.dot(moment, d3)
        axis_dot = (moment - axial * d3) / h
        axis_dot = axis_dot - (jnp.dot(y.axis, y.axis) - 1.0) * y.axis
        phi_dot = _precession_rate(d3, axis_dot)
        return GyroState(
            position=y.velocity,
            velocity=force / p.mass + p.gravity_vector,
            axis=axis_dot,
            spin=axial / spin_inertia,
            azimuth=y.spin - phi_dot * d3[2],
        )

    def attitude(self, states: GyroState, times) -> Attitude:
        axis = states.axis / jnp.linalg.norm(states.axis, axis=-1, keepdims=True)
        phi = jnp.arctan2(axis[:, 0], -axis[:, 1])
        theta = jnp.arccos(jnp.clip(axis[:, 2], -1.0, 1.0))
        quaternion = jax.vmap(rotations.quat_from_euler)(phi, theta, states.azimuth)
        return Attitude(
            quaternion=quaternion,
            axis=jax.vmap(rotations.quat_to_matrix)(quaternion)[..., 2],
            euler=jnp.stack([phi, theta, states.azimuth], -1),
            spin=states.spin,
            # The slow model's node moves smoothly: difference it on the save grid.
            precession_rate=_grid_derivative(jnp.unwrap(phi), times),
        )

    def events(self):
        return {Status.SPIN_LOST: lambda state: jnp.abs(state.spin) - self.min_spin}

    @property
    def validity_domain(self) -> str:
        return (
            f"tip-speed ratio >= {AVERAGING_MIN_CHI} and spin-axis turn rate <= "
            f"{AVERAGING_MAX_TURN} of the spin"
        )

    def within_validity(self, solution, throw, radius) -> Bool[Array, ""]:
        """Inside `AVERAGING_MIN_CHI` and `AVERAGING_MAX_TURN` at every solver node."""
        min_chi, max_turn = jax.lax.stop_gradient(averaging_indicators(solution, throw, radius))
        return (min_chi >= AVERAGING_MIN_CHI) & (max_turn <= AVERAGING_MAX_TURN)
