"""Rotations: unit quaternions and the paper's 3-1-3 Euler angles (Sec. II).

Conventions, written once:

- A quaternion is ``(w, x, y, z)`` and rotates body-frame vectors into the earth
  (inertial) frame: ``v_e = quat_rotate(q, v_b)``; ``quat_to_matrix(q)`` is that
  body-to-earth matrix, the paper's ``T^bi`` (Eqn 3).
- Euler angles ``(phi, theta, psi)`` are the classical 3-1-3 set: right ascension of
  the node, inclination of the rotation plane, argument of perigee. ``T^ib`` (Eqn 2)
  takes earth components to body components.
- ``theta = 0`` is singular for the Euler angles (phi and psi are then not separately
  defined); the inverse functions return finite values there (``phi = 0``) and finite
  gradients, never NaN.
"""

import jax.numpy as jnp
from jaxtyping import Array, Float

Quaternion = Float[Array, "4"]
Matrix3 = Float[Array, "3 3"]


def quat_multiply(p: Quaternion, q: Quaternion) -> Quaternion:
    """Hamilton product ``p * q`` (apply ``q`` first, then ``p``)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return jnp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def quat_to_matrix(q: Quaternion) -> Matrix3:
    """Body-to-earth rotation matrix of a unit quaternion (the paper's ``T^bi``)."""
    w, x, y, z = q
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_rotate(q: Quaternion, v_b: Float[Array, "3"]) -> Float[Array, "3"]:
    """Rotate a body-frame vector into the earth frame."""
    return quat_to_matrix(q) @ v_b


def quat_from_axis_angle(axis: Float[Array, "3"], angle) -> Quaternion:
    """Quaternion of a right-handed rotation by ``angle`` (rad) about unit ``axis``."""
    half = 0.5 * angle
    return jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * jnp.asarray(axis)])


def quat_derivative(q: Quaternion, omega_b: Float[Array, "3"]) -> Quaternion:
    """``dq/dt`` for body angular velocity ``omega_b`` (rad/s): ``q * (0, omega_b) / 2``."""
    return 0.5 * quat_multiply(q, jnp.concatenate([jnp.zeros(1), omega_b]))


def euler_to_matrix(phi, theta, psi) -> Matrix3:
    """Earth-to-body matrix ``T^ib`` of the 3-1-3 Euler angles (paper Eqn 2)."""
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    return jnp.array(
        [
            [cf * cp - sf * ct * sp, sf * cp + cf * ct * sp, st * sp],
            [-cf * sp - sf * ct * cp, -sf * sp + cf * ct * cp, st * cp],
            [sf * st, -cf * st, ct],
        ]
    )


def quat_from_euler(phi, theta, psi) -> Quaternion:
    """Body-to-earth quaternion of the 3-1-3 Euler angles (Eqn 1, read backwards).

    Eqn 1 builds ``T^ib = R(psi; b3) R(theta; n) R(phi; i3)``; the body-to-earth
    rotation is its transpose, rotations about z by phi, then x by theta, then z by psi,
    composed intrinsically.
    """
    ez = jnp.array([0.0, 0.0, 1.0])
    ex = jnp.array([1.0, 0.0, 0.0])
    q_phi = quat_from_axis_angle(ez, phi)
    q_theta = quat_from_axis_angle(ex, theta)
    q_psi = quat_from_axis_angle(ez, psi)
    return quat_multiply(quat_multiply(q_phi, q_theta), q_psi)


def euler_from_matrix(t_ib: Matrix3) -> Float[Array, "3"]:
    """Inverse of Eqn 2: ``(phi, theta, psi)`` from the earth-to-body matrix ``T^ib``.

    Uses ``T31 = sin(phi) sin(theta)``, ``T32 = -cos(phi) sin(theta)``,
    ``T13 = sin(theta) sin(psi)``, ``T23 = sin(theta) cos(psi)``, ``T33 = cos(theta)``.
    At ``theta = 0`` the node is undefined: phi is returned as 0 and psi carries the
    whole in-plane angle, with finite gradients.
    """
    s2 = t_ib[2, 0] ** 2 + t_ib[2, 1] ** 2
    regular = s2 > 1e-18
    s_theta = jnp.sqrt(jnp.where(regular, s2, 1.0))  # double-where: finite gradient at 0
    theta = jnp.where(regular, jnp.arctan2(s_theta, t_ib[2, 2]), jnp.arctan2(0.0, t_ib[2, 2]))

    def safe_atan2(y, x):
        return jnp.arctan2(jnp.where(regular, y, 0.0), jnp.where(regular, x, 1.0))

    phi = jnp.where(regular, safe_atan2(t_ib[2, 0], -t_ib[2, 1]), 0.0)
    # Degenerate case: T^ib reduces to a rotation by phi + psi about z (phi := 0).
    psi_degenerate = jnp.arctan2(-t_ib[1, 0], t_ib[0, 0])
    psi = jnp.where(regular, safe_atan2(t_ib[0, 2], t_ib[1, 2]), psi_degenerate)
    return jnp.stack([phi, theta, psi])


def euler_from_quat(q: Quaternion) -> Float[Array, "3"]:
    """3-1-3 Euler angles ``(phi, theta, psi)`` of a body-to-earth quaternion."""
    return euler_from_matrix(quat_to_matrix(q).T)


def body_rates_from_euler_rates(theta, psi, phi_dot, theta_dot, psi_dot) -> Float[Array, "3"]:
    """Body angular velocity ``(omega_1, omega_2, omega_3)`` from Euler rates (Eqn 5)."""
    return jnp.stack(
        [
            phi_dot * jnp.sin(theta) * jnp.sin(psi) + theta_dot * jnp.cos(psi),
            phi_dot * jnp.sin(theta) * jnp.cos(psi) - theta_dot * jnp.sin(psi),
            psi_dot + phi_dot * jnp.cos(theta),
        ]
    )


def euler_rates_from_body_rates(theta, psi, omega_b) -> Float[Array, "3"]:
    """Euler rates ``(phi_dot, theta_dot, psi_dot)`` from body rates (Eqn 5 inverted).

    Singular at ``theta = 0``: there ``phi_dot`` is returned as 0 (all in-plane
    rotation is attributed to ``psi_dot``).
    """
    w1, w2, w3 = omega_b
    s_theta = jnp.sin(theta)
    regular = jnp.abs(s_theta) > 1e-9
    safe_s = jnp.where(regular, s_theta, 1.0)
    phi_dot = jnp.where(regular, (w1 * jnp.sin(psi) + w2 * jnp.cos(psi)) / safe_s, 0.0)
    theta_dot = w1 * jnp.cos(psi) - w2 * jnp.sin(psi)
    psi_dot = w3 - phi_dot * jnp.cos(theta)
    return jnp.stack([phi_dot, theta_dot, psi_dot])


def rot_z(angle):
    """``R_z(angle)``, broadcast over ``angle`` (rad): ``(..., 3, 3)``."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack(
        [jnp.stack([c, -s, zero], -1), jnp.stack([s, c, zero], -1),
         jnp.stack([zero, zero, one], -1)], -2,
    )  # fmt: skip
