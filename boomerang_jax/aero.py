"""Blade-element aerodynamics (paper Sec. VI, generalised to any planform).

Each element sees the air velocity relative to itself, from the body's translation
relative to the air (wind included) and its rotation: the element velocity relative
to the air is ``v = vel_b + omega_b x p``. In the section (normal to the mid-chord line)

- ``V_n = v . t``: chordwise onset speed, positive when the leading edge goes first
  (Eqn 27 for the paper's radial blade: ``V cos(psi) + omega r``);
- ``V_z = -v . b3``: upflow through the rotation plane, positive when the air meets
  the lower surface (Eqn 29, ``V_z = V sin(alpha)``); a nose-up twist ``tau`` adds
  ``tau V_n`` (the onset turned into section axes).

Spanwise flow is ignored (independence principle). The sectional model is the paper's
linearised BET, consistent to first order in ``V_z / |V_n|`` (Eqns 26, 30, 31):

- lift ``(rho c / 2) [C_l0 V_n^2 + C_la |V_n| V_z]`` normal to the rotation plane,
  tilted with the onset flow, which gives the in-plane component
  ``(rho c / 2) C_l0 V_n V_z`` (the autorotative thrust of an upflow);
- drag ``(rho c / 2) U^2 (C_d0 + k alpha^2)`` along the onset, ``U ~ |V_n|``,
  ``alpha ~ V_z / |V_n|``: in-plane ``-(rho c / 2)(C_d0 V_n |V_n| + k V_z^2 sgn V_n)``,
  normal ``(rho c / 2) C_d0 |V_n| V_z``.

Every load is then a linear combination of five functions of ``V_n`` (``V_n^2``,
``|V_n|``, ``V_n |V_n|``, ``V_n``, ``sgn V_n``) with coefficients that depend on
``V_z``, twist and the airfoil; the revolution average (`boomerang_jax.averaging`) uses
the same coefficients with exact averages of those five functions.

``|V_n|`` has a kink where the retreating blade meets reversed flow (``V_n = 0``, the
circle of Figs 8-10). ``abs_eps`` (m/s) smooths each of the five functions: ``|x|``
becomes ``sqrt(x^2 + eps^2)``, ``x |x|`` becomes ``x sqrt(x^2 + eps^2)`` and ``sgn x``
becomes ``x / sqrt(x^2 + eps^2)``, so the loads are smooth for ODE solvers (the products
of the loads above are expanded on the basis before smoothing, which changes a twisted
section's in-plane load by ``O(k eps^2)``); with ``abs_eps = 0`` the exact functions are
used (their gradients stay finite: 0 at 0).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float


def smooth_abs(x, eps: float):
    """``|x|``, or ``sqrt(x^2 + eps^2)`` when ``eps > 0`` (smooth through 0)."""
    return jnp.abs(x) if eps == 0.0 else jnp.sqrt(x * x + eps * eps)


def smooth_sign(x, eps: float):
    """``sgn x``, or ``x / sqrt(x^2 + eps^2)`` when ``eps > 0``."""
    return jnp.sign(x) if eps == 0.0 else x / jnp.sqrt(x * x + eps * eps)


def load_basis(v_n, eps: float = 0.0) -> Float[Array, "... 5"]:
    """The five functions of ``V_n`` the sectional loads are built from."""
    a = smooth_abs(v_n, eps)
    return jnp.stack([v_n * v_n, a, v_n * a, v_n, smooth_sign(v_n, eps)], axis=-1)


def section_load_polynomial(airfoil, twist):
    """The sectional loads' coefficients on `load_basis`, as polynomials in ``V_z``.

    Returns ``(normal, inplane)``, each ``(3, ..., 5)``: the coefficient of basis function
    ``f`` is ``p[0, ..., f] + p[1, ..., f] V_z + p[2, ..., f] V_z^2``. Multiplied by
    ``rho c / 2`` and dotted with ``load_basis(V_n)`` they give the force per unit span
    (N/m) normal to the rotation plane (+b3) and along the chord (toward the leading
    edge). With twist ``tau`` the section sees ``V_z + tau V_n`` (module docstring):

    - normal: ``C_l0 V_n^2 + C_la' |V_n| (V_z + tau V_n)``, ``C_la' = C_la + C_d0``;
    - in-plane: ``C_l0 V_n (V_z + tau V_n) - C_d0 V_n |V_n| - k (V_z + tau V_n)^2 sgn V_n``.
    """
    cl0, cd0, k = airfoil.cl0, airfoil.cd0, airfoil.cd_alpha2
    cla = airfoil.cl_alpha + cd0  # the drag's upflow component adds to the lift slope
    tau = jnp.asarray(twist, dtype=float)
    zero = jnp.zeros_like(tau)

    def row(*entries):
        return jnp.stack([zero + e for e in entries], axis=-1)

    normal = jnp.stack(
        [row(cl0, 0.0, cla * tau, 0.0, 0.0), row(0.0, cla, 0.0, 0.0, 0.0), row(0, 0, 0, 0, 0)]
    )
    inplane = jnp.stack(
        [
            row(cl0 * tau, 0.0, -(cd0 + k * tau**2), 0.0, 0.0),
            row(0.0, -2.0 * k * tau, 0.0, cl0, 0.0),
            row(0.0, 0.0, 0.0, 0.0, -k),
        ]
    )
    return normal, inplane


def sectional_loads(airfoil, v_n, v_z, twist, eps: float = 0.0):
    """Normal (+b3) and in-plane (toward the leading edge) loads per unit span, divided by
    ``rho c / 2``, at onset ``V_n`` and upflow ``V_z`` (m/s); ``twist`` in rad.

    The same numbers as `section_load_polynomial` on `load_basis` (smoothed alike), in
    direct form: this is the time-accurate model's hot path.
    """
    cl0, cd0, k = airfoil.cl0, airfoil.cd0, airfoil.cd_alpha2
    cla = airfoil.cl_alpha + cd0
    a = smooth_abs(v_n, eps)
    upflow = v_z + twist * v_n
    normal = cl0 * v_n * v_n + cla * a * upflow
    inplane = (
        cl0 * v_n * upflow
        - cd0 * v_n * a
        - k * (v_z * v_z * smooth_sign(v_n, eps) + (2 * v_z + twist * v_n) * twist * a)
    )
    return normal, inplane


class ElementLoads(eqx.Module):
    """Per-element aerodynamic force and moment about the CG, body frame (N, N m)."""

    force: Float[Array, "blades n 3"]
    moment: Float[Array, "blades n 3"]

    def total(self) -> tuple[Float[Array, "3"], Float[Array, "3"]]:
        """Force and moment on the whole body."""
        return jnp.sum(self.force, axis=(0, 1)), jnp.sum(self.moment, axis=(0, 1))


def element_loads(
    elements, airfoil, vel_b, omega_b, air_density, abs_eps: float = 0.0, induced=None
) -> ElementLoads:
    """Instantaneous blade-element loads.

    Args:
        elements: `boomerang_jax.geometry.BladeElements` (body frame, from the CG).
        airfoil: `boomerang_jax.Airfoil`.
        vel_b: velocity of the CG relative to the air, body frame (m/s).
        omega_b: body angular velocity, body frame (rad/s).
        air_density: kg/m^3.
        abs_eps: smoothing of ``|V_n|`` (m/s), see the module docstring.
        induced: optional induced velocity down through the rotation plane at every
            element (m/s, `boomerang_jax.inflow`), taken off its upflow.
    """
    p = elements.position
    v = vel_b + jnp.cross(omega_b, p)
    v_n = jnp.sum(v * elements.chord_dir, axis=-1)
    v_z = -v[..., 2] if induced is None else -v[..., 2] - induced
    normal, inplane = sectional_loads(airfoil, v_n, v_z, elements.twist, abs_eps)
    scale = 0.5 * air_density * elements.chord * elements.width
    force = (scale * normal)[..., None] * jnp.array([0.0, 0.0, 1.0]) + (scale * inplane)[
        ..., None
    ] * elements.chord_dir
    return ElementLoads(force=force, moment=jnp.cross(p, force))


class LoadMatrices(eqx.Module):
    """`element_loads` summed over a rigid set of elements, as two constant matrices.

    ``onset @ [vel_b, omega_b]`` gives every element's ``(V_n, V_z)`` (using
    ``(omega x p) . t = omega . (p x t)``), and ``assembly @ [l_t, l_z]`` the body force
    and moment (``p x (l t) = l (p x t)``). Built once per flight; the time-accurate
    vector field then costs two small matrix products plus the sectional formulas.
    """

    onset: Float[Array, "2 n 6"]
    assembly: Float[Array, "6 2 n"]
    scale: Float[Array, " n"]  # c * width / 2 (times air density at use)
    twist: Float[Array, " n"]


def load_matrices(elements) -> LoadMatrices:
    p = elements.position.reshape(-1, 3)
    t = elements.chord_dir.reshape(-1, 3)
    z = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0]), p.shape)
    p_cross_t, p_cross_z = jnp.cross(p, t), jnp.cross(p, z)
    onset = jnp.stack([jnp.concatenate([t, p_cross_t], -1), -jnp.concatenate([z, p_cross_z], -1)])
    assembly = jnp.stack(
        [jnp.concatenate([t, p_cross_t], -1).T, jnp.concatenate([z, p_cross_z], -1).T], 1
    )
    return LoadMatrices(
        onset=onset,
        assembly=assembly,
        scale=0.5 * (elements.chord * elements.width).reshape(-1),
        twist=elements.twist.reshape(-1),
    )


def onset(matrices: LoadMatrices, vel_b, omega_b):
    """Every element's onset speed ``V_n`` and upflow ``V_z`` (m/s)."""
    return matrices.onset @ jnp.concatenate([vel_b, omega_b])


def assemble(matrices: LoadMatrices, normal, inplane, air_density):
    """Body force and moment about the CG (N, N m) from the `sectional_loads`."""
    scale = air_density * matrices.scale
    loads = jnp.einsum("ijn,jn->i", matrices.assembly, jnp.stack([inplane, normal]) * scale)
    return loads[:3], loads[3:]


def total_loads(matrices: LoadMatrices, airfoil, vel_b, omega_b, air_density, abs_eps: float):
    """Body force and moment about the CG (N, N m): the sum of `element_loads`."""
    v_n, v_z = onset(matrices, vel_b, omega_b)
    normal, inplane = sectional_loads(airfoil, v_n, v_z, matrices.twist, abs_eps)
    return assemble(matrices, normal, inplane, air_density)
