"""A prescribed-wake vortex lattice: the blades' own wake, periodic over a revolution.

The actuator-disk inflows (`boomerang_jax.inflow`) spread the lift over the disk the
blades sweep. A boomerang's blades fly through one another's wake: tip and root
vortices, shed vorticity, blade-vortex passages. This module models that discrete wake
as an unsteady lifting line with a prescribed wake (J. Katz and A. Plotkin,
*Low-Speed Aerodynamics*, 2nd ed., 2001, ch. 13, the unsteady vortex-ring lattice and
the Biot-Savart law of a straight segment; J. G. Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., 2006, ch. 10, prescribed wakes and vortex cores), for a flight
state frozen over the revolution: the spin-averaged model's own assumption
(`boomerang_jax.models.SpinAveraged`, ``inflow="vortex-wake"``).

Disk frame (`boomerang_jax.averaging`): ``d3`` the spin axis, ``d1`` along the in-plane
part of the CG's velocity relative to the air, ``V_d = (A, 0, -V_z)``; the body turns
about ``d3`` by the azimuth ``psi`` (body to disk: ``R_z(psi)``).

1. Bound circulation from Kutta-Joukowski, ``L' = rho Gamma V_n`` along the section
   normal: ``Gamma = (c / 2) N V_n / (V_n^2 + eps^2)`` (m^2/s), ``N`` the section's
   normal load over ``rho c / 2`` (`boomerang_jax.aero.sectional_loads`), ``eps``
   (`VortexWake.gamma_eps`) a smoothing of ``1 / V_n`` at the reversed-flow circle, a
   stated choice that changes ``Gamma`` only where ``|V_n|`` is a few m/s, where the
   load is itself small.
2. The lattice on the library's own elements: each blade's straight mid-chord line cut
   at the element boundaries (the element widths laid end to end; each element's node,
   where its load and induced velocity are taken, lies inside its panel). Every time
   step ``dt = 2 pi / (N |omega|)`` each element sheds a vortex ring between its two
   boundary points at consecutive steps; the ring of age ``j`` carries the element's
   ``Gamma`` when its front edge left the blade, the age-0 ring's front edge is the
   bound vortex. Shared edges give the trailed and the shed vorticity. Periodic flight:
   the same revolution's ``Gamma(psi)`` for each of the ``revolutions`` kept.
3. The wake is prescribed in the air frame: a wake point stays where it was shed and
   drifts down through the disk with a mean induced velocity ``v0`` (the caller's:
   the spin-averaged model takes momentum theory's, `boomerang_jax.inflow`'s
   ``"uniform"``). The point of blade boundary ``p`` shed ``tau`` ago is, from the CG
   now, ``R_z(psi - omega tau) p - (V_d + v0 d3) tau``: the time march in closed form.
   The disk's precession and the wake's self-induced distortion are left out.
4. The induced velocity at each element node from every wake segment and the other
   blades' bound lines (a straight lifting line induces nothing along itself, so a
   blade's own bound segments are left out: the blades must be straight, as the
   planforms here are). Straight segments with the Vatistas ``n = 2`` core (Bagai and
   Leishman; Leishman ch. 10): the Biot-Savart velocity times ``h^2 / sqrt(r_c^4 +
   h^4)``, ``h`` the distance from the segment's line, core radius ``r_c`` =
   `VortexWake.core_chords` mean chords (0.1 c: of the order of the young tip-vortex
   cores Leishman ch. 10 discusses; not fitted to anything). ``w = -(u . n)``: down
   along the section normal, the sign of `boomerang_jax.inflow`.
5. ``Gamma`` depends on ``w`` and ``w = K Gamma`` over the revolution's samples. For
   the linear section ``Gamma`` is affine in ``w``, ``Gamma = Gamma_0 + S w``, so the
   fixed point is one linear solve, ``(1 - S K) Gamma = Gamma_0`` (the plain
   fixed-point iteration diverges: its map's spectral radius is several, from the
   newest shed vortices a few cores from their elements; `experiments/blade_wake.py`).

`experiments/blade_wake.py` measures what this wake changes against Pitt-Peters at
frozen states, with its convergence in time step, wake length, core and elements.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .rotations import rot_z

PARTS = ("own trailed", "own shed", "other bound", "other wake")


class VortexWake(eqx.Module):
    """Settings of the prescribed-wake lattice (module docstring): ``n_azimuth`` time
    steps per revolution (the azimuth samples of the revolution average),
    ``revolutions`` of wake kept, the vortex core radius in mean chords
    ``core_chords``, and the smoothing ``gamma_eps`` (m/s) of ``1 / V_n`` in
    Kutta-Joukowski. Below about 96 samples a revolution the lay-over moment is not
    converged and, in flight, rough enough in the state to exhaust the solver's steps
    (docs/induced-flow.md, The blades' own wake in flight)."""

    n_azimuth: int = eqx.field(static=True, default=96)
    revolutions: int = eqx.field(static=True, default=1)
    core_chords: float = eqx.field(static=True, default=0.1)
    gamma_eps: float = eqx.field(static=True, default=0.5)

    def __check_init__(self):
        from .validation import DesignError

        for name, low in (("n_azimuth", 4), ("revolutions", 1)):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= low):
                raise DesignError(f"vortex_wake.{name} = {value!r}; allowed: an integer >= {low}")
        for name in ("core_chords", "gamma_eps"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise DesignError(f"vortex_wake.{name} = {value!r}; allowed: a number > 0")


def segment_velocity(point, start, end, core):
    """Velocity (m/s) induced at ``point`` by a straight vortex segment from ``start`` to
    ``end`` of unit circulation (m^2/s; positive by the right-hand rule about
    ``end - start``), all broadcast, the last axis 3 (m).

    Katz and Plotkin's vector form, ``u = (r1 x r2) / (4 pi |r1 x r2|^2) r0 . (r1 / |r1| -
    r2 / |r2|)``, ``r0 = end - start``, ``r1 = point - start``, ``r2 = point - end``,
    times the Vatistas ``n = 2`` core factor ``h^2 / sqrt(r_c^4 + h^4)`` (``h = |r1 x
    r2| / |r0|``, the distance from the segment's line; ``core`` ``r_c`` in m), which
    folds into the denominator ``sqrt((r_c^2 |r0|^2)^2 + |r1 x r2|^4)``. Finite on the
    line (0 there) for ``r_c > 0``; a zero-length segment induces nothing.
    """
    r1, r2 = point - start, point - end
    r0 = end - start
    cross = jnp.cross(r1, r2)
    cross_sq = jnp.sum(cross * cross, axis=-1)
    n1 = jnp.sqrt(jnp.sum(r1 * r1, axis=-1) + 1e-30)
    n2 = jnp.sqrt(jnp.sum(r2 * r2, axis=-1) + 1e-30)
    along = jnp.sum(r0 * (r1 / n1[..., None] - r2 / n2[..., None]), axis=-1)
    length_sq = jnp.sum(r0 * r0, axis=-1)
    den = jnp.sqrt((core**2 * length_sq) ** 2 + cross_sq**2) + 1e-30
    return cross * (along / (4.0 * jnp.pi * den))[..., None]


class Lattice(eqx.Module):
    """The lifting lines on a design's elements, body frame from the CG (m):
    ``bounds`` ``(blades, n + 1, 3)``, each blade's element boundaries; ``nodes``
    ``(blades * n, 3)`` the element positions; ``normals`` ``(blades * n, 3)``;
    ``chord`` ``(blades * n,)``; ``mean_chord`` (planform area / span, m);
    ``area_weight`` ``r dr`` of each element's annulus (m^2 per rad of azimuth), the
    weights of a disk mean; ``sense`` +1 where the circulation's direction, the
    mid-chord line ``t x n`` of Kutta-Joukowski, runs root to tip (a right-handed
    blade), -1 where it runs tip to root (a left-handed one)."""

    bounds: Float[Array, "blades cuts 3"]
    nodes: Float[Array, "n 3"]
    normals: Float[Array, "n 3"]
    chord: Float[Array, " n"]
    mean_chord: Float[Array, ""]
    area_weight: Float[Array, " n"]
    sense: Float[Array, " n"]


def lattice(design, n_per_blade: int) -> Lattice:
    """The `Lattice` of ``design`` with ``n_per_blade`` elements per blade."""
    from .geometry import blade_frames

    elements = design.elements(n_per_blade)
    frames = blade_frames(design.planform, design.handedness)
    cg = design.mass_properties().cg
    cuts = jnp.concatenate(
        [jnp.zeros((elements.width.shape[0], 1)), jnp.cumsum(elements.width, axis=1)], axis=1
    )
    bounds = frames.root + cuts[..., None] * frames.along - cg
    radii = jnp.linalg.norm(bounds[..., :2], axis=-1)
    node_r = jnp.linalg.norm(elements.position[..., :2], axis=-1)
    span_dir = jnp.cross(elements.chord_dir, elements.normal)
    sense = jnp.sign(jnp.sum(jnp.diff(bounds, axis=1) * span_dir, axis=-1))
    return Lattice(
        bounds=bounds,
        nodes=elements.position.reshape(-1, 3),
        normals=elements.normal.reshape(-1, 3),
        chord=elements.chord.reshape(-1),
        mean_chord=design.planform_area() / jnp.sum(design.planform.span),
        area_weight=(node_r * jnp.abs(jnp.diff(radii, axis=1))).reshape(-1),
        sense=sense.reshape(-1),
    )


def ring_parts(target, normal, wake, same, core):
    """The downwash (m/s, ``-(u . n)``) at ``target`` ``(n, 3)`` (normals ``(n, 3)``) from
    unit circulation of every wake ring, split by `PARTS` ``(4, n, J, m)``: the ring of
    age ``j`` of source element ``f`` has the corners ``a, b`` (its front edge, root to
    tip) at ``wake[j]`` and ``c, d`` at ``wake[j + 1]`` (``wake`` ``(J + 1, blades, n_b +
    1, 3)``, m). Trailed: the edges ``b c`` and ``d a``; shed: ``a b`` and ``c d``, less
    the age-0 ``a b``, the bound line, which counts for the other blades only (``same``
    ``(n, m)``, 1 where target and source are on one blade; module docstring, 4).

    Neighbouring rings share their edges: each straight segment is evaluated once, the
    trailed ones ``wake[j, :, i] -> wake[j + 1, :, i]`` at every cut ``i`` and the shed
    ones ``wake[j, :, f] -> wake[j, :, f + 1]`` at every age, and each ring takes the
    differences of its two."""
    n = target.shape[0]
    p = target[:, None, None, None]

    def down(u):
        return -jnp.einsum("ejlia,ea->ejli", u, normal)

    trailed_cut = down(segment_velocity(p, wake[None, :-1], wake[None, 1:], core))
    shed_age = down(segment_velocity(p, wake[None, :, :, :-1], wake[None, :, :, 1:], core))
    trailed = (trailed_cut[..., 1:] - trailed_cut[..., :-1]).reshape(n, wake.shape[0] - 1, -1)
    front = shed_age[:, :-1].reshape(n, wake.shape[0] - 1, -1)
    back = -shed_age[:, 1:].reshape(n, wake.shape[0] - 1, -1)
    bound = jnp.zeros_like(front).at[:, 0].set(front[:, 0])
    shed = front - bound + back
    same = same[:, None]
    return jnp.stack(
        [same * trailed, same * shed, (1 - same) * bound, (1 - same) * (trailed + shed)]
    )


def sample_azimuths(n_azimuth: int, spin) -> Float[Array, " N"]:
    """The body azimuths ``psi_k = omega t_k`` (rad) of the revolution's ``n_azimuth``
    time steps, ``t_k = k 2 pi / (N |omega|)``: decreasing for a clockwise spin."""
    return jnp.sign(spin) * 2 * jnp.pi * jnp.arange(n_azimuth) / n_azimuth


def influence(lat: Lattice, n_azimuth: int, revolutions: int, spin, recession, core):
    """The wake's influence matrices ``K`` ``(4, N, n, N, n)`` (1/m: m/s of ``w`` per
    m^2/s of ``Gamma``), one per `PARTS`: ``w[k, e] = sum K[:, k, e, m, f] Gamma[m, f]``
    is the induced velocity down along element ``e``'s normal at azimuth sample ``k``
    (`sample_azimuths`) from element ``f``'s rings shed at sample ``m``, every kept
    revolution folded in (module docstring, 2-4).

    ``spin`` omega (rad/s, either sign), ``recession`` the velocity of the air relative
    to the CG, disk frame, ``-(V_d + v0 d3)`` (m/s), ``core`` r_c (m).
    """
    blades, cuts = lat.bounds.shape[0], lat.bounds.shape[1]
    n = blades * (cuts - 1)
    ages = jnp.arange(n_azimuth * revolutions + 1)
    dt = 2 * jnp.pi / (n_azimuth * jnp.abs(spin))
    turn = jnp.sign(spin) * 2 * jnp.pi / n_azimuth
    blade_of = jnp.repeat(jnp.arange(blades), cuts - 1)
    same = (blade_of[:, None] == blade_of[None, :]).astype(float)

    def row(k):
        # shed tau = j dt ago: R_z(psi - omega tau) p - (V_d + v0 d3) tau (module docstring)
        wake = jnp.einsum(
            "jab,lib->jlia", rot_z(turn * (k - ages)), lat.bounds
        ) + (ages * dt)[:, None, None, None] * recession  # fmt: skip
        rot = rot_z(turn * k)
        w = ring_parts(lat.nodes @ rot.T, lat.normals @ rot.T, wake, same, core)
        w = w.reshape(4, n, revolutions, n_azimuth, n).sum(axis=2)  # by the age mod N
        # the ring of age j carries Gamma at sample m = k - j (mod N), its sense the
        # circulation's (`Lattice.sense`)
        return w[:, :, (k - jnp.arange(n_azimuth)) % n_azimuth, :] * lat.sense

    return jnp.moveaxis(jax.vmap(row)(jnp.arange(n_azimuth)), 0, 1)


def circulation(chord, v_n, normal, eps):
    """Kutta-Joukowski ``Gamma = (c / 2) N V_n / (V_n^2 + eps^2)`` (m^2/s; module
    docstring, 1): ``chord`` c (m), ``v_n`` (m/s), ``normal`` N over ``rho c / 2``
    (m^2/s^2), ``eps`` (m/s)."""
    return 0.5 * chord * normal * v_n / (v_n**2 + eps**2)


def wake_circulation(kernel, gamma_0, slope):
    """The lattice's circulation ``Gamma`` (m^2/s, flat over samples and elements) of
    ``(1 - S K) Gamma = Gamma_0`` (module docstring, 5): ``kernel`` K ``(M, M)``,
    ``gamma_0`` the circulation without induced velocity and ``slope`` S its change per
    m/s of downwash, both ``(M,)``."""
    system = jnp.eye(kernel.shape[0]) - slope[:, None] * kernel
    return jnp.linalg.solve(system, gamma_0)
