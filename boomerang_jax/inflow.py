"""Induced inflow through the spinning disk: momentum theory and Pitt-Peters.

The blades sweep a disk of radius ``R`` (the tip radius about the CG) and area
``A = pi R^2``. Their lift pushes the air down through it: an induced velocity ``v``
along ``-d3`` that every element sees as less upflow, ``V_z - v``. The paper's BET has
none (Sec. VI: "In order to achieve a non-zero C_Y, downwash and/or wake effects must be
included"); this module adds it.

Disk-wake frame. ``d3`` is the spin axis, ``d1`` the in-plane direction of the CG's
velocity relative to the air, ``d2 = d3 x d1``; the wake leaves downstream, along
``-d1``. An element at ``p`` (from the CG) has the wake coordinates
``x = -(p . d1) / R`` (toward downstream: ``(r/R) cos psi_w`` with the rotor azimuth
``psi_w`` measured from downstream) and ``y = (p . d2) / R`` (``+-(r/R) sin psi_w``, the
sign set by the sense of rotation; the model is symmetric in ``y -> -y``, so the sense
does not enter). The inflow is linear over the disk,

    v(x, y) = v0 + vc x + vs y        (m/s, positive down through the disk).

What drives it is the lift distribution's mean and first moments,
``Q = [T, M_c / R, M_s / R] = sum_e N_e [1, x_e, y_e]`` (N: an element's force along
``d3``); in terms of the aerodynamic moment about the CG in the disk frame,
``M_c = M . d2`` and ``M_s = M . d1``.

Quasi-steady Pitt-Peters (D. M. Pitt and D. A. Peters, "Theoretical prediction of
dynamic-inflow derivatives", Vertica 5, 1981; in the form of D. A. Peters and
N. HaQuang, "Dynamic inflow for practical applications", J. AHS 33(4), 1988),
dimensional: ``rho A [v0, vc, vs] = L V^-1 Q`` with

    L = [[1/2,          -15 pi X / 64,               0                 ],
         [15 pi X / 64,  4 cos(chi) / (1 + cos(chi)), 0                 ],
         [0,             0,                           4 / (1 + cos(chi))]],
    V = diag(V_T, V_m, V_m),

``lambda = v0 - V_z`` the through-flow (down), ``V_T = sqrt(V_par^2 + lambda^2)`` the
total speed at the disk, ``V_m = (V_par^2 + lambda (lambda + v0)) / V_T = d(v0 V_T) /
dv0`` the mass-flow parameter of the moments, ``chi`` the wake skew angle from the disk
normal on the side the wake leaves (``tan chi = V_par / |lambda|``, 0 to 90 deg) and
``X = tan(chi / 2) = V_par / (V_T + |lambda|)``.

Which side the wake leaves. Pitt and Peters derive ``L`` for a helicopter's through-flow,
``lambda > 0``, the wake below the disk. A boomerang's disk flies at a positive angle of
attack, where the upflow exceeds the induced velocity: ``lambda < 0``, the air goes up
through the disk and the wake leaves above it (a few degrees of incidence at flight
speed give metres per second of upflow, several times the induced velocity). Seen from
above, flipped upside down, that is a helicopter state with ``Q`` and ``v`` both
reversed; ``L V^-1`` is even in that flip (``V_T`` and ``V_m`` are), so it takes ``chi``
from the normal on the wake's side, ``|lambda|``. (Measured from the lower normal
instead, ``chi`` passes 90 deg, ``cos chi`` and the c-mode's self-gain turn negative,
and ``1 + cos chi`` tends to 0 as the flow turns axial.) Momentum theory itself has no
solution in the vortex-ring state (axial descent slower than twice the hover induced
velocity, ``V_m`` reaching 0), which is not treated specially.

The signs: ``Q`` weights the lift by each inflow mode itself (lift toward downstream drives
downwash there, so the diagonal is positive). In the helicopter convention, a pitching
moment positive nose-up (``C_M = -M_c``, lift toward upstream), ``L`` is the symmetric
matrix Peters and HaQuang print (with ``-4 cos(chi) / (1 + cos(chi))`` on its diagonal);
here the coupling of ``v0`` and ``M_c`` changes sign. (Reading the symmetric matrix
with the mode signs instead would make ``L`` singular near ``chi = 78 deg``, in the
middle of boomerang flight; with the right signs its ``(0, c)`` block has determinant
``1 - X^2 + (15 pi X / 64)^2``, positive for every ``chi`` up to 90 deg.)

The kinds, in order of what they add:

- ``"none"``: no inflow (the paper's BET).
- ``"uniform"``: ``v0`` alone, Glauert's momentum theory for a disk in oblique flow,
  ``v0 = T / (2 rho A V_T)`` (hover: ``sqrt(T / (2 rho A))``; edgewise, ``V_par >> v0``:
  ``T / (2 rho A V_par)``).
- ``"linear"``: the thrust-driven column of ``L``: ``v0`` as above and the skewed-wake
  gradient ``vc = kx v0``, ``kx = 15 pi X / 32`` (Pitt-Peters; Coleman's ``kx = X``,
  R. P. Coleman et al., NACA Rep. 800, 1945, is 0.68 of it). Drees' fit,
  ``kx = 4/3 (1 - cos chi - 1.8 mu^2) / sin chi``, changes sign near ``mu ~ 0.75`` and
  is unusable at a boomerang's ``mu = V / (omega R) ~ 1-3``.
- ``"pitt-peters"``: all of ``L``: the roll and pitch moments drive the gradients too.
- ``"dynamic-pitt-peters"`` (time-accurate model only): the same with the inflow as
  three states, ``rho A R M dv/dt = Q - rho A (L V^-1)^-1 v``, Pitt and Peters' apparent
  masses ``M = diag(128 / (75 pi), 16 / (45 pi), 16 / (45 pi))`` (in the mode signs);
  its steady state is the quasi-steady model. The time constants ``R M_k (L V^-1)_kk``
  are a few milliseconds at boomerang speeds, under a tenth of a revolution.
- ``"vortex-wake"`` (spin-averaged model only): not an actuator disk but the blades'
  own prescribed vortex wake, periodic over the revolution
  (`boomerang_jax.vortex_wake`).

Solving it. The loads depend on the inflow; for the linear BET the normal loads are
affine in it, ``Q(v) = Q0 - B v``, and the caller supplies ``Q0`` and ``B``. With ``L``
frozen the system is linear (the closed form); ``L`` depends on ``v0`` through ``V_T``,
``V_m`` and ``chi``, so the solve is one scalar equation in ``v0``, with a kink where the
through-flow ``lambda`` changes sign (`quasi_steady`: Newton steps on the root's side of
it). The gradient is the implicit one: a last Newton step from the converged,
gradient-stopped point carries the derivative ``dv/dtheta = -J^-1 dR/dtheta`` exactly
(at convergence).
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .validation import DesignError

INFLOW_KINDS = (
    "none", "uniform", "linear", "pitt-peters", "dynamic-pitt-peters", "vortex-wake"
)  # fmt: skip
DISK_KINDS = ("uniform", "linear", "pitt-peters")  # the quasi-steady actuator-disk models
NEWTON_STEPS = 4  # on each side of the kink (`quasi_steady`; experiments/inflow_solve.py)
CONVERGED = 1e-6  # m/s over (1 + |v0|): a root on the first side (`quasi_steady`)
APPARENT_MASS = (128.0 / (75.0 * math.pi), 16.0 / (45.0 * math.pi), 16.0 / (45.0 * math.pi))


class ActuatorDisk(eqx.Module):
    """The disk the blades sweep: tip radius about the CG (m), area ``pi R^2`` (m^2), and
    the design's inflow gain ``kappa`` (`boomerang_jax.Airfoil.inflow_gain`), which
    multiplies the gain ``L V^-1``: the momentum balance sees the area over ``kappa``."""

    radius: Float[Array, ""]
    area: Float[Array, ""]
    gain: Float[Array, ""] = 1.0

    @property
    def momentum_area(self) -> Float[Array, ""]:
        """``A / kappa`` (m^2), the area the momentum balance uses."""
        return self.area / self.gain


def actuator_disk(design) -> ActuatorDisk:
    """The disk of ``design``: radius the largest in-plane distance of a blade tip's
    mid-chord point from the CG."""
    from .geometry import blade_tips

    tips = blade_tips(design.planform, design.handedness)
    cg = design.mass_properties().cg
    radius = jnp.max(jnp.linalg.norm(tips - cg[:2], axis=-1))
    return ActuatorDisk(radius=radius, area=jnp.pi * radius**2, gain=design.airfoil.inflow_gain)


class Inflow(eqx.Module):
    """Which induced-inflow model (module docstring): ``kind`` one of `INFLOW_KINDS`."""

    kind: str = eqx.field(static=True, default="none")

    def __check_init__(self):
        if self.kind not in INFLOW_KINDS:
            raise DesignError(f"inflow = {self.kind!r}; allowed: {', '.join(INFLOW_KINDS)}")

    @property
    def active(self) -> bool:
        return self.kind != "none"

    @property
    def dynamic(self) -> bool:
        """Whether the inflow is a state (``"dynamic-pitt-peters"``)."""
        return self.kind == "dynamic-pitt-peters"

    @property
    def prescribed_wake(self) -> bool:
        """Whether it is the blades' own vortex wake (``"vortex-wake"``,
        `boomerang_jax.vortex_wake`; the spin-averaged model only)."""
        return self.kind == "vortex-wake"

    @property
    def quasi_steady(self) -> "Inflow":
        """The quasi-steady model with the same steady state (itself if it is one)."""
        return Inflow("pitt-peters") if self.dynamic else self

    def __str__(self) -> str:
        return self.kind


def as_inflow(inflow: "Inflow | str") -> Inflow:
    """An inflow model given as itself or by its kind."""
    return inflow if isinstance(inflow, Inflow) else Inflow(inflow)


def _safe_div(num, den, tiny=1e-12):
    ok = jnp.abs(den) > tiny
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def _gain_entries(kind: str, v0, speed_inplane, upflow, side=None):
    """The entries of ``L V^-1`` that can be nonzero, ``(g00, g01, g10, g11, g22)``
    (s/m; `gain_matrix`)."""
    through = v0 - upflow
    total = jnp.sqrt(speed_inplane**2 + through**2 + 1e-24)
    # The wake leaves on the side the flow leaves.
    wake_side = jnp.abs(through) if side is None else side * through
    per_total = 1.0 / total
    cos_chi = wake_side * per_total
    # tan(chi/2) = V_par / (V_T + |lambda|) = V_par / (V_T (1 + cos chi))
    per_cos = 1.0 / (1.0 + cos_chi)
    coupling = 15.0 * math.pi / 64.0 * speed_inplane * per_total * per_cos
    zero = 0.0 * total
    if kind == "uniform":
        return 0.5 * per_total, zero, zero, zero, zero
    if kind == "linear":
        return 0.5 * per_total, zero, coupling * per_total, zero, zero
    if kind == "pitt-peters":
        per_mass = total / (speed_inplane**2 + through * (through + v0))
        skew = 4.0 * per_cos * per_mass
        return 0.5 * per_total, -coupling * per_mass, coupling * per_total, cos_chi * skew, skew
    raise DesignError(f"inflow = {kind!r}; allowed: {', '.join(DISK_KINDS)} here")


def gain_matrix(kind: str, v0, speed_inplane, upflow, side=None) -> Float[Array, "3 3"]:
    """``L V^-1`` of the module docstring (s/m), with the columns and rows ``kind``
    leaves out set to zero; ``v0`` the uniform inflow (m/s), ``speed_inplane`` ``V_par``
    and ``upflow`` ``V_z`` (m/s). ``side`` (None, or +-1: the sign of ``lambda`` on a
    branch) takes the wake's side as given instead of from the sign of ``lambda``: the
    smooth branch on that side, continued past ``lambda = 0`` (`quasi_steady`)."""
    g00, g01, g10, g11, g22 = _gain_entries(kind, v0, speed_inplane, upflow, side)
    zero = 0.0 * g00
    return jnp.stack(
        [jnp.stack(r) for r in [[g00, g01, zero], [g10, g11, zero], [zero, zero, g22]]]
    )


# The solve's 3x3 algebra on scalars (tuples of arrays), not arrays of matrices: it is all
# elementwise, so over a batch of flights XLA vectorises it across the batch, and it has no
# small matrix products, each a kernel of its own on a CPU (docs/speed.md).
def _mat_vec(a, x):
    return tuple(sum(r * y for r, y in zip(row, x, strict=True)) for row in a)


def _system(gain, b, rho_a):
    """``M = rho A 1 + G B`` for ``G`` given by its entries (`_gain_entries`)."""
    g00, g01, g10, g11, g22 = gain
    b0, b1, b2 = b
    eye = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    rows = (
        [g00 * x + g01 * y for x, y in zip(b0, b1, strict=True)],
        [g10 * x + g11 * y for x, y in zip(b0, b1, strict=True)],
        [g22 * x for x in b2],
    )
    return tuple(
        tuple(rho_a * e + m for e, m in zip(er, r, strict=True))
        for er, r in zip(eye, rows, strict=True)
    )


def _gain_times(gain, x):
    """``G x`` for ``G`` given by its entries."""
    g00, g01, g10, g11, g22 = gain
    return g00 * x[0] + g01 * x[1], g10 * x[0] + g11 * x[1], g22 * x[2]


def _adjugate(m):
    """The adjugate of a 3x3 ``m`` (rows of scalars) and its determinant."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    adjugate = (
        (m11 * m22 - m12 * m21, m02 * m21 - m01 * m22, m01 * m12 - m02 * m11),
        (m12 * m20 - m10 * m22, m00 * m22 - m02 * m20, m02 * m10 - m00 * m12),
        (m10 * m21 - m11 * m20, m01 * m20 - m00 * m21, m00 * m11 - m01 * m10),
    )
    return adjugate, m00 * adjugate[0][0] + m01 * adjugate[1][0] + m02 * adjugate[2][0]


def _unspent(loads_0, b, v):
    """``Q0 - B v``: the loads the inflow ``v`` leaves (scalars)."""
    return tuple(q - bv for q, bv in zip(loads_0, _mat_vec(b, v), strict=True))


def _scalars(a):
    """An array's entries as (nested) tuples of scalars: a vector's, or a matrix's rows."""
    return tuple(_scalars(x) if x.ndim else x for x in a)


def _solve3(a, b):
    """``a^-1 b`` for a 3x3 ``a`` and a 3-vector ``b`` (arrays), by the adjugate."""
    adjugate, det = _adjugate(tuple(tuple(a[i, j] for j in range(3)) for i in range(3)))
    return jnp.stack(_mat_vec(adjugate, tuple(b[i] for i in range(3)))) / det


def quasi_steady(kind: str, loads_0, stiffness, speed_inplane, upflow, density, disk):
    """The inflow ``[v0, vc, vs]`` (m/s) solving ``rho A v = L V^-1 (Q0 - B v)``.

    With ``v0`` given, the system is linear in ``v`` (``L V^-1`` moves with ``v0``
    alone): ``v = phi(v0)``, the closed form. So it is one scalar equation,
    ``F(v0) = v0 - phi_0(v0) = 0``. ``phi`` is smooth except at ``lambda = v0 - V_z = 0``,
    where the wake changes side and ``|lambda|`` in ``L`` has a kink. Near hover and in
    slow descent the root lies close to it, and Newton steps across the kink need not
    converge. So each side of the kink is solved on its own smooth branch
    (`gain_matrix`'s ``side``), by `NEWTON_STEPS` Newton steps that stay on it (a step
    that would leave it halves the distance to the kink instead): the side ``v0 = 0`` is
    on, from the closed form at momentum theory's estimate, and the other side, from the
    kink. The root is the first one's where it converges, else the second's: the root
    nearest zero inflow in the direction of the thrust, the one that grows continuously
    from zero load. Where momentum theory has several roots (descending axially faster
    than twice the hover induced velocity), that is the windmill-brake one.

    In the vortex-ring state (slow, nearly axial descent, about ``v_h < V_z < 2 v_h``)
    momentum theory has no root of its own; the moments' coupling may give one, and a
    state deep in it may not converge. It is not treated specially (module docstring).
    The gradient is the implicit one: a last Newton step on the whole residual from the
    converged, gradient-stopped point.

    Args:
        kind: one of `INFLOW_KINDS` except "none".
        loads_0: ``Q0 = [T, M_c / R, M_s / R]`` at zero inflow (N).
        stiffness: ``B = -dQ/dv`` (N s/m), the loads' response to the inflow.
        speed_inplane, upflow: ``V_par`` and ``V_z`` of the CG (m/s).
        density: air density (kg/m^3).
        disk: `ActuatorDisk`.
    """
    kind = Inflow(kind).quasi_steady.kind
    rho_a = density * disk.momentum_area
    args = (loads_0, stiffness, speed_inplane, upflow, rho_a)
    q0, b, speed, up, ra = jax.lax.stop_gradient(args)
    q0, b = _scalars(q0), _scalars(b)

    def gain_and_slope(v0, side):
        """``G = L V^-1`` on ``side``'s branch and ``G' = dG/dv0``, by their entries."""
        return jax.jvp(lambda x: _gain_entries(kind, x, speed, up, side), (v0,),
                       (jnp.ones_like(v0),))  # fmt: skip

    def excess(v0, side):
        """``F(v0)``, its slope ``1 - e0 . M^-1 G' (Q0 - B phi)`` (``M = rho A 1 + G B``),
        and ``phi(v0)``."""
        gain, slope = gain_and_slope(v0, side)
        adjugate, det = _adjugate(_system(gain, b, ra))
        v = tuple(x / det for x in _mat_vec(adjugate, _gain_times(gain, q0)))
        dv0 = _mat_vec(adjugate[:1], _gain_times(slope, _unspent(q0, b, v)))[0] / det
        return v0 - v[0], 1.0 - dv0, v

    def newton(start, side):
        v0 = start
        for _ in range(NEWTON_STEPS):
            value, derivative, _ = excess(v0, side)
            step = v0 - _safe_div(value, derivative)
            v0 = jnp.where(side * (step - kink) >= 0.0, step, 0.5 * (v0 + kink))
        value, _, v = excess(v0, side)
        return value, jnp.stack(v)

    kink = up  # lambda = 0
    first = jnp.where(kink > 0.0, -1.0, 1.0)  # the side v0 = 0 is on
    # On the first side: momentum theory's estimate if it lies there, else half-way from
    # zero to the kink.
    hover = jnp.sqrt(jnp.abs(q0[0]) / (2.0 * ra))
    guess = q0[0] / (2.0 * ra * jnp.sqrt(speed**2 + up**2 + hover**2 + 1e-24) + b[0][0])
    start = jnp.where(first * (guess - kink) > 0.0, guess, 0.5 * kink)
    # Then the closed form there (the fixed-point step), kept if it stays on that side.
    frozen = excess(start, first)[2][0]
    start = jnp.where(first * (frozen - kink) > 0.0, frozen, 0.5 * (start + kink))
    # Both sides at once (a batch of two: one pass of fused kernels, not two).
    left, v = jax.vmap(newton)(jnp.stack([start, kink]), jnp.stack([first, -first]))
    near = jnp.abs(left[0]) <= CONVERGED * (1.0 + jnp.abs(v[0, 0]))
    side = jnp.where(near, first, -first)
    v = _scalars(jnp.where(near, v[0], v[1]))

    def residual(q0, b, speed, up, ra):
        """``R(v) = rho A v - G (Q0 - B v)`` at the solution, in the inputs."""
        driven = _gain_times(_gain_entries(kind, v[0], speed, up, side), _unspent(q0, b, v))
        return tuple(ra * x - g for x, g in zip(v, driven, strict=True))

    # dR/dv = M - (G' (Q0 - B v)) e0^T at the gradient-stopped point; the last Newton
    # step's residual carries the gradient.
    gain, slope = gain_and_slope(v[0], side)
    column = _gain_times(slope, _unspent(q0, b, v))
    m = _system(gain, b, ra)
    jacobian = tuple((r[0] - c,) + tuple(r[1:]) for r, c in zip(m, column, strict=True))
    adjugate, det = _adjugate(jacobian)
    r = residual(_scalars(loads_0), _scalars(stiffness), speed_inplane, upflow, rho_a)
    return jnp.stack([x - y / det for x, y in zip(v, _mat_vec(adjugate, r), strict=True)])


def wake_coordinates(positions_xy, d1_xy, radius):
    """Wake coordinates ``(x, y)`` of in-plane positions (module docstring): ``x``
    downstream, ``y`` along ``d2 = d3 x d1``, both over ``R``."""
    d2 = jnp.stack([-d1_xy[1], d1_xy[0]])
    px, py = positions_xy[..., 0], positions_xy[..., 1]
    return -(px * d1_xy[0] + py * d1_xy[1]) / radius, (px * d2[0] + py * d2[1]) / radius


def dynamic_rate(loads, v, speed_inplane, upflow, density, disk):
    """``dv/dt`` (m/s^2) of the dynamic Pitt-Peters inflow ``v = [v0, vc, vs]`` under the
    loads ``Q = [T, M_c / R, M_s / R]`` (N): ``rho A R M dv/dt = Q - rho A (L V^-1)^-1 v``
    (module docstring)."""
    rho_a = density * disk.momentum_area
    gain = gain_matrix("pitt-peters", v[0], speed_inplane, upflow)
    return (loads - rho_a * _solve3(gain, v)) / (rho_a * disk.radius * jnp.asarray(APPARENT_MASS))
