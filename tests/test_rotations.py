"""Quaternions and the paper's 3-1-3 Euler angles (Sec. II)."""

import jax
import jax.numpy as jnp
import numpy as np

from boomerang_jax import rotations as rot

ANGLES = [(0.3, 1.2, -2.0), (-2.5, 0.4, 0.9), (1.0, 2.8, 3.0), (0.0, 1.3089969, 0.0)]


def test_quaternion_of_euler_angles_is_the_transpose_of_eqn_2():
    for phi, theta, psi in ANGLES:
        q = rot.quat_from_euler(phi, theta, psi)
        np.testing.assert_allclose(jnp.linalg.norm(q), 1.0, rtol=1e-14)
        np.testing.assert_allclose(
            rot.quat_to_matrix(q), rot.euler_to_matrix(phi, theta, psi).T, atol=1e-14
        )


def test_eqn_2_is_the_product_of_eqn_1_rotations():
    """T^ib = R(psi; b3) R(theta; n) R(phi; i3), each a frame (passive) rotation."""

    def frame_z(a):
        return jnp.array([[jnp.cos(a), jnp.sin(a), 0], [-jnp.sin(a), jnp.cos(a), 0], [0, 0, 1.0]])

    def frame_x(a):
        return jnp.array([[1.0, 0, 0], [0, jnp.cos(a), jnp.sin(a)], [0, -jnp.sin(a), jnp.cos(a)]])

    for phi, theta, psi in ANGLES:
        np.testing.assert_allclose(
            rot.euler_to_matrix(phi, theta, psi),
            frame_z(psi) @ frame_x(theta) @ frame_z(phi),
            atol=1e-14,
        )


def test_euler_angles_round_trip():
    for phi, theta, psi in ANGLES:
        angles = rot.euler_from_quat(rot.quat_from_euler(phi, theta, psi))
        wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
        np.testing.assert_allclose(wrap(angles - jnp.array([phi, theta, psi])), 0.0, atol=1e-12)


def test_euler_angles_finite_at_theta_zero():
    """Flat disk: the node is undefined; phi := 0 and psi carries the in-plane angle."""
    q = rot.quat_from_euler(0.7, 0.0, 0.2)
    angles = rot.euler_from_quat(q)
    np.testing.assert_allclose(angles, [0.0, 0.0, 0.9], atol=1e-12)
    jac = jax.jacobian(rot.euler_from_quat)(q)
    assert bool(jnp.all(jnp.isfinite(jac)))


def test_eqn_5_rates_round_trip_and_match_the_quaternion_kinematics():
    phi, theta, psi = 0.3, 1.1, -0.4
    rates = jnp.array([0.5, -0.2, 80.0])
    omega_b = rot.body_rates_from_euler_rates(theta, psi, *rates)
    np.testing.assert_allclose(
        rot.euler_rates_from_body_rates(theta, psi, omega_b), rates, rtol=1e-12
    )
    # d/dt of the Euler angles through the quaternion equals the Eqn 5 rates.
    q = rot.quat_from_euler(phi, theta, psi)
    dq = rot.quat_derivative(q, omega_b)
    d_angles = jax.jvp(rot.euler_from_quat, (q,), (dq,))[1]
    np.testing.assert_allclose(d_angles, rates, rtol=1e-10)


def test_constant_spin_quaternion_is_the_axis_angle_rotation():
    axis, rate, t, n = jnp.array([0.0, 0.6, 0.8]), 3.0, 1.0, 2000
    h = t / n

    def rk4(_, q):  # dq/dt = q (0, omega) / 2
        f = lambda q: rot.quat_derivative(q, rate * axis)  # noqa: E731
        k1 = f(q)
        k2 = f(q + 0.5 * h * k1)
        k3 = f(q + 0.5 * h * k2)
        k4 = f(q + h * k3)
        return q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    q = jax.lax.fori_loop(0, n, rk4, jnp.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(q, rot.quat_from_axis_angle(axis, rate * t), atol=1e-12)
