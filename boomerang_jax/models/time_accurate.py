"""The time-accurate BET-6DOF model: a rigid body under instantaneous blade loads.

State (`RigidBodyState`): CG position and velocity (earth), body-to-earth unit
quaternion, body angular velocity. The loads are the instantaneous blade-element loads
(`boomerang_jax.aero`) in the air velocity relative to each element (translation,
rotation and wind); gravity acts at the CG; Euler's equations use the full inertia
tensor about the CG (Table II's ``I11 != I22``):

    m dv/dt = R F_b + m g,   I dw/dt = M_b - w x I w,   dq/dt = q (x) (0, w) / 2.

It resolves the spin, so a flight takes thousands of steps. The quaternion is
renormalised inside the vector field and a drift term ``-(|q|^2 - 1) q`` keeps the
integrated one on the unit sphere.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .. import rotations
from ..aero import LoadMatrices, load_matrices, total_loads
from ..design import Airfoil
from .base import AbstractFlightModel, Attitude, FlightParameters, SolverDefaults
from .spin_averaged import SpinAveraged


class RigidBodyState(eqx.Module):
    """Position and velocity of the CG (earth, m and m/s), body-to-earth unit quaternion,
    body angular velocity (rad/s)."""

    position: Float[Array, "3"]
    velocity: Float[Array, "3"]
    quaternion: Float[Array, "4"]
    omega: Float[Array, "3"]


class BladeLoadData(eqx.Module):
    """The time-accurate model's load data: the design's elements as constant load
    matrices (`boomerang_jax.aero.LoadMatrices`) and its airfoil."""

    matrices: LoadMatrices
    airfoil: Airfoil


class TimeAccurate(AbstractFlightModel):
    """The time-accurate BET-6DOF model (module docstring). Its defaults: written-out
    Runge-Kutta stages and the replay adjoint (`boomerang_jax.adjoint`), both chosen for
    its small vector field and thousands of steps (README, Speed); a save grid that
    resolves the spin's wobble."""

    name = "time-accurate"
    resolves_spin = True
    whole_state_at_nodes = False
    defaults = SolverDefaults(16384, 4001, 1e-4, 48, unrolled=True, adjoint="replay")

    def load_data(self, design, n_per_blade: int) -> BladeLoadData:
        return BladeLoadData(load_matrices(design.elements(n_per_blade)), design.airfoil)

    def initial_state(self, throw) -> RigidBodyState:
        release = throw.release_state()
        return RigidBodyState(
            position=release.position,
            velocity=release.velocity,
            quaternion=release.quaternion,
            omega=release.omega,
        )

    def vector_field(self, t, y: RigidBodyState, params: FlightParameters) -> RigidBodyState:
        p = params
        q = y.quaternion / jnp.linalg.norm(y.quaternion)
        body_to_earth = rotations.quat_to_matrix(q)
        air_velocity_b = body_to_earth.T @ (y.velocity - p.wind.at(y.position[2]))
        force_b, moment_b = total_loads(
            p.loads.matrices, p.loads.airfoil, air_velocity_b, y.omega, p.air_density, p.abs_eps
        )
        if p.external_moment is not None:
            moment_b = moment_b + body_to_earth.T @ p.external_moment(t, y)
        omega_dot = p.inertia_inv @ (moment_b - jnp.cross(y.omega, p.inertia @ y.omega))
        drift = jnp.dot(y.quaternion, y.quaternion) - 1.0
        return RigidBodyState(
            position=y.velocity,
            velocity=body_to_earth @ force_b / p.mass + p.gravity_vector,
            quaternion=rotations.quat_derivative(q, y.omega) - drift * y.quaternion,
            omega=omega_dot,
        )

    def attitude(self, states: RigidBodyState, times) -> Attitude:
        quaternion = states.quaternion / jnp.linalg.norm(states.quaternion, axis=-1, keepdims=True)
        matrices = jax.vmap(rotations.quat_to_matrix)(quaternion)
        euler = jax.vmap(lambda m: rotations.euler_from_matrix(m.T))(matrices)
        rates = jax.vmap(rotations.euler_rates_from_body_rates)(
            euler[:, 1], euler[:, 2], states.omega
        )
        return Attitude(
            quaternion=quaternion,
            axis=matrices[..., 2],
            euler=euler,
            spin=states.omega[:, 2],
            precession_rate=rates[:, 0],
        )

    @property
    def pilot(self) -> SpinAveraged:
        """The spin-averaged model of the same flight (a fraction of the cost)."""
        return SpinAveraged()
