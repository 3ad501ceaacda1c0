"""Revolution-averaged blade-element loads and coefficients, for any planform.

Frames. The *disk frame* ``(d1, d2, d3)`` does not spin: ``d3 = b3`` is the spin axis,
``d1`` the direction of the CG's velocity relative to the air projected on the rotation
plane, ``d2 = d3 x d1``. The CG moves through the air at ``V (cos(alpha) d1 -
sin(alpha) d3)``: ``alpha > 0`` when the air meets the lower surface.

Exact averages. Seen from the disk frame an element's chordwise onset speed is a
sinusoid plus a constant, ``V_n(phi) = A cos(phi) + B`` with ``A = V cos(alpha)``,
``B = omega (d3 x p) . t`` (phi is the element's own phase, 0 when its chord points
along the flight direction), and ``V_z = V sin(alpha)`` is constant. The sectional
loads are linear in five functions of ``V_n`` (`boomerang_jax.aero.load_basis`), and
their revolution averages, plain and weighted by ``cos(phi)`` (for moment arms and
in-plane directions), are elementary: the paper's Eqns 34 and 48 are the radial
special case. The averages here are exact for the BET model, with no azimuth
quadrature; `revolution_average_by_quadrature` checks them by brute force.

Coefficients (``q = rho V^2 / 2``, reference area ``S`` and radius ``R``) follow the
paper's signs for either handedness ``s`` (+1 counter-clockwise): ``C_L`` lift along
``d3``; ``C_D`` drag against ``d1``; ``C_S`` side force toward the advancing side
``-s d2``; ``C_M`` rolling moment about ``-s d1`` (positive raises the advancing side,
Eqn 45); ``C_Y`` pitching moment about the advancing-side axis ``-s d2`` (Eqn 58);
``C_Q`` spin torque along ``s d3`` (positive spins the boomerang up; negative is spin
damping).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .aero import element_loads
from .design import Airfoil
from .inflow import wake_coordinates
from .rotations import rot_z

_TANGENCY = 1e-9  # |B/A| within this of 1 counts as tangent: keeps arccos' gradient finite


def _cosine_power_integrals(phi, s, c):
    """``int_0^phi cos^n``, n = 0..5, given ``s, c = sin(phi), cos(phi)``."""
    sin2 = 2.0 * s * c
    sin4 = 2.0 * sin2 * (c * c - s * s)
    return [
        phi,
        s,
        0.5 * (phi + s * c),
        s - s**3 / 3.0,
        0.375 * phi + 0.25 * sin2 + sin4 / 32.0,
        s - 2.0 * s**3 / 3.0 + s**5 / 5.0,
    ]


# The same integrals over a half revolution, [0, pi].
_HALF_TURN = [jnp.pi, 0.0, 0.5 * jnp.pi, 0.0, 0.375 * jnp.pi, 0.0]


def _antiderivatives(p, a, b):
    """``G[j][k] = int (a cos + b)^j cos^k``, j = 0..2, k = 0..3, from the cosine-power
    integrals ``p`` (`_cosine_power_integrals` or `_HALF_TURN`)."""
    return [
        [p[k] + 0.0 * a for k in range(4)],
        [a * p[k + 1] + b * p[k] for k in range(4)],
        [a * a * p[k + 2] + 2 * a * b * p[k + 1] + b * b * p[k] for k in range(4)],
    ]


def _basis_columns(a, b):
    """`basis_moments` as nested lists ``[k][f]`` of arrays shaped like ``a``."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a, dtype=float), jnp.asarray(b, dtype=float))
    # x > 0 for phi < phi_c, where a cos(phi_c) + b = 0; phi_c = pi (0) if x never changes
    # sign and is positive (negative).
    moving = a > 0.0
    ratio = jnp.where(moving, -b / jnp.where(moving, a, 1.0), -jnp.sign(b) * 2.0)
    crossing = jnp.abs(ratio) < 1.0 - _TANGENCY
    inside = jnp.where(crossing, ratio, 0.0)
    phi_c = jnp.where(crossing, jnp.arccos(inside), jnp.where(ratio >= 0.0, 0.0, jnp.pi))
    # cos(phi_c) = ratio and sin(phi_c) = sqrt(1 - ratio^2) where x crosses zero; no sin
    # or cos to evaluate.
    sin_c = jnp.where(crossing, jnp.sqrt(1.0 - inside * inside), 0.0)
    cos_c = jnp.where(crossing, inside, jnp.where(ratio >= 0.0, 1.0, -1.0))
    g_c = _antiderivatives(_cosine_power_integrals(phi_c, sin_c, cos_c), a, b)
    g_pi = _antiderivatives(_HALF_TURN, a, b)

    def unsigned(j, k):
        return g_pi[j][k] / jnp.pi

    def signed(j, k):
        return (2.0 * g_c[j][k] - g_pi[j][k]) / jnp.pi

    return [
        [unsigned(2, k), signed(1, k), signed(2, k), unsigned(1, k), signed(0, k)] for k in range(4)
    ]


def basis_moments(a, b):
    """Revolution averages ``<f(x) cos^k(phi)>``, ``k = 0..3``, of the five load functions
    ``f`` in ``(x^2, |x|, x |x|, x, sgn x)`` of ``x = a cos(phi) + b``, ``a >= 0``.

    Returns ``(..., 4, 5)`` (``[k, f]``). Exact (no quadrature), finite gradients
    everywhere. Averages weighted by odd powers of ``sin(phi)`` vanish (``x`` is even
    in ``phi``) and ``sin^2 = 1 - cos^2``, so these are all the averages the loads need.
    """
    columns = _basis_columns(a, b)
    return jnp.stack([jnp.stack(row, -1) for row in columns], -2)


class DiskLoads(eqx.Module):
    """Revolution-averaged force (N) and moment about the CG (N m), disk frame."""

    force: Float[Array, "3"]
    moment: Float[Array, "3"]


class DiskGeometry(eqx.Module):
    """Per-element constants of the revolution average (built once per flight): each
    element's position along its chord ``p_t``, normal to it in the plane ``p_n``
    (``d3 x t``) and out of the plane ``p_z``; ``c width / 2``; its twist; the airfoil."""

    p_t: Float[Array, " n"]
    p_n: Float[Array, " n"]
    p_z: Float[Array, " n"]
    scale: Float[Array, " n"]
    twist: Float[Array, " n"]
    airfoil: Airfoil
    pitch_scale: Float[Array, " n"]  # c^2 width / 2
    cos_dihedral: Float[Array, " n"]
    sin_dihedral: Float[Array, " n"]


def disk_geometry(elements, airfoil) -> DiskGeometry:
    p, t = elements.position.reshape(-1, 3), elements.chord_dir.reshape(-1, 3)
    normal = elements.normal.reshape(-1, 3)  # cos(G) d3 - sin(G) u, u = t x d3 = -(d3 x t)
    n = jnp.stack([-t[:, 1], t[:, 0], jnp.zeros_like(t[:, 0])], -1)  # d3 x t
    return DiskGeometry(
        p_t=jnp.sum(p * t, -1),
        p_n=jnp.sum(p * n, -1),
        p_z=p[:, 2],
        scale=0.5 * (elements.chord * elements.width).reshape(-1),
        twist=elements.twist.reshape(-1),
        airfoil=airfoil,
        pitch_scale=0.5 * (elements.chord**2 * elements.width).reshape(-1),
        cos_dihedral=normal[:, 2],
        sin_dihedral=jnp.sum(normal * n, -1),
    )


def element_moments(geometry: DiskGeometry, speed_inplane, omega, pitching: bool = False):
    """The rate-free, costly part of the revolution average, per element.

    With ``V_n = A cos(phi) + B`` (``A`` the in-plane speed, ``B = omega (d3 x p) . t =
    -omega p_n``), `basis_moments` ``<f cos^k>`` contracted with the sectional load
    polynomials P (`boomerang_jax.aero.section_load_polynomial`):
    ``C[l][m][k] = sum_f P_l[m, f] <f cos^k>`` for the normal (``l = 0``) and in-plane
    (``l = 1``) loads, the ``V_z^m`` coefficient, ``k = 0..3``; nested lists of
    per-element arrays (the normal ``m = 2`` entries are 0). With ``pitching``, a third
    entry (``l = 2``) holds the linear section's pitching moment
    (`boomerang_jax.aero.linear_pitching_moment`) alike.

    P is sparse and written out here (tests/test_averaging.py checks it against the
    dense contraction). Per-element arrays with the small axes unrolled, not one
    broadcast product, whose CPU fusion by XLA recomputes the basis moments for every
    output entry (docs/speed.md).
    """
    m = _basis_columns(speed_inplane + 0.0 * geometry.p_n, -omega * geometry.p_n)
    foil, tau = geometry.airfoil, geometry.twist
    cl0, cd0, kd = foil.cl0, foil.cd0, foil.cd_alpha2
    cla = foil.cl_alpha + cd0
    # basis f: 0 x^2, 1 |x|, 2 x|x|, 3 x, 4 sgn x
    normal = [
        [cl0 * m[k][0] + cla * tau * m[k][2] for k in range(4)],
        [cla * m[k][1] for k in range(4)],
        [0.0] * 4,
    ]
    inplane = [
        [cl0 * tau * m[k][0] - (cd0 + kd * tau**2) * m[k][2] for k in range(4)],
        [-2.0 * kd * tau * m[k][1] + cl0 * m[k][3] for k in range(4)],
        [-kd * m[k][4] for k in range(4)],
    ]
    if not pitching:
        return [normal, inplane]
    cm0 = foil.cm0 + 0.25 * cl0
    cma = foil.cm_alpha + 0.25 * foil.cl_alpha
    moment = [  # (C_m0 + C_l0/4) x|x| + (C_ma + C_la/4) x (V_z + tau x)
        [cm0 * m[k][2] + cma * tau * m[k][0] for k in range(4)],
        [cma * m[k][3] for k in range(4)],
        [0.0] * 4,
    ]
    return [normal, inplane, moment]


def loads_from_moments(geometry: DiskGeometry, moments, upflow, air_density,
                       transverse_rate=None, inflow=None, disk_radius=None, *,
                       speed_inplane, omega):  # fmt: skip
    """The revolution-averaged loads from `element_moments` (made at ``speed_inplane``
    and ``omega``), for an upflow (m/s), an optional transverse rate ``(w1, w2)``
    (rad/s) of the disk and an optional frozen inflow ``(v0, vc, vs)`` (m/s) over a disk
    of radius ``disk_radius`` (m) (see `averaged_loads`).

    The element's upflow is ``z = z0 + zc cos(phi) + zs sin(phi)``; averages weighted by
    odd powers of ``sin`` vanish and ``sin^2 = 1 - cos^2``, so ``<l w>`` for the weights
    ``w = (1, cos, sin)`` are short sums of the ``C[l][m][k]``. With dihedral ``G`` the
    section normal is ``n = cos(G) d3 - sin(G) u`` (``u`` the in-plane span direction,
    ``sin(phi) d1 - cos(phi) d2``): the upflow ``-v . n`` becomes ``cos(G) z +
    sin(G) (A sin(phi) - omega p_t)``, still of that form, and the normal load acts along
    ``n`` (the rate's share through ``sin(G)``, second order, is neglected).
    """
    g = geometry
    z0, zc, zs = upflow, 0.0, 0.0
    if transverse_rate is not None:
        w1, w2 = transverse_rate[0], transverse_rate[1]
        zc, zs = -(g.p_n * w1 - g.p_t * w2), -(g.p_n * w2 + g.p_t * w1)
    if inflow is not None:
        # v = v0 + vc x + vs y with x = -(p . d1) / R, y = (p . d2) / R, and at phase phi
        # p . d1 = p_t cos(phi) - p_n sin(phi), p . d2 = p_t sin(phi) + p_n cos(phi).
        v0, vc, vs = inflow[0], inflow[1], inflow[2]
        z0 = z0 - v0
        zc = zc + (vc * g.p_t - vs * g.p_n) / disk_radius
        zs = zs - (vc * g.p_n + vs * g.p_t) / disk_radius
    cos_g, sin_g = g.cos_dihedral, g.sin_dihedral
    z0 = cos_g * z0 - sin_g * omega * g.p_t
    zc = cos_g * zc
    zs = cos_g * zs + sin_g * speed_inplane

    def weighted(c, k):
        """``<l cos^k>`` for ``l = sum_m C_m z^m`` (k = 0: the mean, 1: the cosine)."""
        return (
            c[0][k]
            + z0 * c[1][k]
            + zc * c[1][k + 1]
            + z0 * z0 * c[2][k]
            + 2 * z0 * zc * c[2][k + 1]
            + zc * zc * c[2][k + 2]
            + zs * zs * (c[2][k] - c[2][k + 2])
        )

    def sine(c):
        return zs * (
            c[1][0] - c[1][2] + 2 * z0 * (c[2][0] - c[2][2]) + 2 * zc * (c[2][1] - c[2][3])
        )

    scale = air_density * g.scale
    normal, inplane = moments[:2]
    mean_n, cos_n, sin_n = (
        scale * x for x in (weighted(normal, 0), weighted(normal, 1), sine(normal))
    )
    mean_i, cos_i, sin_i = (
        scale * x for x in (weighted(inplane, 0), weighted(inplane, 1), sine(inplane))
    )
    # The normal load along n = cos(G) d3 - sin(G) u: p x u = -p_t d3 + p_z t.
    force = jnp.stack(
        [
            jnp.sum(cos_i - sin_g * sin_n),
            jnp.sum(sin_i + sin_g * cos_n),
            jnp.sum(cos_g * mean_n),
        ]
    )
    moment = jnp.stack(
        [
            jnp.sum(cos_g * (g.p_n * cos_n + g.p_t * sin_n) - g.p_z * (sin_i + sin_g * cos_n)),
            jnp.sum(cos_g * (g.p_n * sin_n - g.p_t * cos_n) + g.p_z * (cos_i - sin_g * sin_n)),
            jnp.sum(-g.p_n * mean_i + sin_g * g.p_t * mean_n),
        ]
    )
    if len(moments) == 3:  # the pitching moment m about the span cos(G) u + sin(G) d3
        pitch = air_density * g.pitch_scale
        m_sin, m_cos = pitch * sine(moments[2]), pitch * weighted(moments[2], 1)
        m_mean = pitch * weighted(moments[2], 0)
        moment = moment + jnp.stack(
            [jnp.sum(cos_g * m_sin), -jnp.sum(cos_g * m_cos), jnp.sum(sin_g * m_mean)]
        )
    return DiskLoads(force=force, moment=moment)


def averaged_loads(
    elements, airfoil, speed_inplane, upflow, omega, air_density, transverse_rate=None,
    inflow=None, disk_radius=None, pitching: bool = False,
) -> DiskLoads:  # fmt: skip
    """Exact revolution average of the blade-element loads.

    Args:
        elements: `boomerang_jax.geometry.BladeElements`.
        airfoil: `boomerang_jax.Airfoil`.
        speed_inplane: ``V cos(alpha)``, the CG's in-plane speed relative to air (m/s, >= 0).
        upflow: ``V sin(alpha)``, air velocity through the disk from below (m/s).
        omega: spin rate about +b3 (rad/s; negative for clockwise).
        air_density: kg/m^3.
        transverse_rate: optional ``(w1, w2)``, the disk's angular velocity about d1 and d2
            (rad/s; a precessing disk turns about an in-plane axis). It adds
            ``-(w x p) . d3`` to each element's upflow, a sinusoid in its phase: the
            aerodynamic damping of precession and nutation. Its small in-plane effect
            through the elements' height above the CG plane is neglected.
        inflow: optional ``(v0, vc, vs)`` (m/s), an induced velocity down through the
            disk frozen over the revolution, ``v0 + vc x + vs y`` at wake coordinates
            ``x = -(p . d1) / R``, ``y = (p . d2) / R`` (`boomerang_jax.inflow`), over a
            disk of radius ``disk_radius`` (m). It, too, is a sinusoid in each element's
            phase, so the average stays exact.
        pitching: add the linear section's pitching moment (exact too).
    """
    geometry = disk_geometry(elements, airfoil)
    moments = element_moments(geometry, speed_inplane, omega, pitching)
    return loads_from_moments(
        geometry, moments, upflow, air_density, transverse_rate, inflow, disk_radius,
        speed_inplane=speed_inplane, omega=omega,
    )  # fmt: skip


class Coefficients(eqx.Module):
    """Revolution-averaged force and moment coefficients (see the module docstring)."""

    lift: Float[Array, "..."]
    drag: Float[Array, "..."]
    side: Float[Array, "..."]
    rolling: Float[Array, "..."]
    pitching: Float[Array, "..."]
    spin: Float[Array, "..."]


def coefficients_from_loads(loads: DiskLoads, q_area, radius, handedness) -> Coefficients:
    """Nondimensionalise disk-frame loads by ``q S`` and ``q S R``."""
    s = handedness
    f, m = loads.force, loads.moment
    qsr = q_area * radius
    return Coefficients(
        lift=f[..., 2] / q_area,
        drag=-f[..., 0] / q_area,
        side=-s * f[..., 1] / q_area,
        rolling=-s * m[..., 0] / qsr,
        pitching=-s * m[..., 1] / qsr,
        spin=s * m[..., 2] / qsr,
    )


def averaged_coefficients(design, chi, alpha, n_per_blade: int = 16) -> Coefficients:
    """Revolution-averaged coefficients of ``design`` at tip-speed ratio ``chi`` and
    angle of attack ``alpha`` (rad), from its blade elements (exact in azimuth,
    Gauss-Legendre in span). Independent of speed and air density (linear BET)."""
    ref = design.reference_quantities()
    elements = design.elements(n_per_blade)
    omega = design.handedness * chi / ref.radius  # at unit speed
    loads = averaged_loads(elements, design.airfoil, jnp.cos(alpha), jnp.sin(alpha), omega, 1.0)
    return coefficients_from_loads(loads, 0.5 * ref.area, ref.radius, design.handedness)


def azimuth_sweep(elements, airfoil, speed_inplane, upflow, omega, air_density, azimuths,
                  transverse_rate=(0.0, 0.0), inflow=None, disk_radius=None,
                  pitching: bool = False):  # fmt: skip
    """Instantaneous loads per blade as the body turns through ``azimuths`` (rad).

    The body is rotated by each azimuth about d3 (from its planform orientation, b1 =
    d1), spinning at ``omega`` about d3 and ``transverse_rate`` about (d1, d2), in an
    optional inflow ``(v0, vc, vs)`` fixed in the disk frame (see `averaged_loads`);
    returns `DiskLoads` with arrays ``(n_azimuth, n_blades, 3)`` in the disk frame.
    """
    vel_d = jnp.stack([speed_inplane, 0.0 * speed_inplane, -upflow])
    omega_d = jnp.stack([transverse_rate[0] + 0.0 * omega, transverse_rate[1] + 0.0 * omega, omega])

    def at(psi):
        body_to_disk = rot_z(psi)
        induced = None
        if inflow is not None:
            p_d = elements.position[..., :2] @ body_to_disk[:2, :2].T  # in-plane, disk frame
            x, y = wake_coordinates(p_d, jnp.array([1.0, 0.0]), disk_radius)
            induced = inflow[0] + inflow[1] * x + inflow[2] * y
        loads = element_loads(
            elements, airfoil, body_to_disk.T @ vel_d, body_to_disk.T @ omega_d, air_density,
            induced=induced, pitching=pitching,
        )  # fmt: skip
        per_blade = lambda x: jnp.sum(x, axis=1) @ body_to_disk.T  # noqa: E731
        return per_blade(loads.force), per_blade(loads.moment)

    force, moment = jax.vmap(at)(azimuths)
    return DiskLoads(force=force, moment=moment)


def revolution_average_by_quadrature(elements, airfoil, speed_inplane, upflow, omega,
        air_density, transverse_rate=(0.0, 0.0), n_azimuth: int = 720, inflow=None,
        disk_radius=None, pitching: bool = False) -> DiskLoads:  # fmt: skip
    """Brute-force revolution average: instantaneous loads at ``n_azimuth`` equally spaced
    body azimuths (periodic trapezoid rule). An independent check of `averaged_loads`;
    it converges as ``n_azimuth^-2`` because of the ``|V_n|`` kinks."""
    azimuths = 2.0 * jnp.pi * jnp.arange(n_azimuth) / n_azimuth
    sweep = azimuth_sweep(
        elements, airfoil, speed_inplane, upflow, omega, air_density, azimuths, transverse_rate,
        inflow, disk_radius, pitching,
    )  # fmt: skip
    return DiskLoads(
        force=jnp.mean(jnp.sum(sweep.force, 1), 0), moment=jnp.mean(jnp.sum(sweep.moment, 1), 0)
    )
