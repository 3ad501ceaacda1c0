"""The throw: release state and wind, as differentiable pytrees.

Earth frame: i3 up, origin on the ground below the release point (the thrower's feet).
Directions on the ground are azimuths measured from +X toward +Y.

A right-handed throw (paper Sec. IV) releases the boomerang with its rotation plane
nearly vertical and containing the velocity (``angle_of_attack = 0``), the spin axis b3
tilted from the vertical by the inclination ``theta_0`` (Eqn 16) toward the thrower's
left, so that lift curves the path to the left; the spin is counter-clockwise about
+b3 (the top blade advances). A left-handed throw is the mirror image.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from . import rotations
from .units import DEGREE, MPH
from .validation import DesignError, check_range, concrete

_DEG = dict(unit="deg", scale=DEGREE)

# -- the validity rules of a throw: one list, for one throw and for arrays of them -----------
#: The numbers of a `Wind` and their `check_range` limits (SI), in the order checked.
WIND_RANGES = (
    ("velocity", dict(low=-60.0, high=60.0, unit="m/s")),
    ("exponent", dict(low=0.0, high=1.0, low_open=False)),
    ("reference_height", dict(low=0.0, high=1000.0, unit="m")),
)

#: The numbers of a `Throw` and their `check_range` limits (SI), in the order checked.
THROW_RANGES = (
    ("speed", dict(low=0.0, high=100.0, unit="m/s")),
    ("spin", dict(low=0.0, high=2000.0, unit="rad/s")),
    ("inclination", dict(low=0.0, high=90 * DEGREE, high_open=False, **_DEG)),
    ("elevation", dict(low=-90 * DEGREE, high=90 * DEGREE, **_DEG)),
    ("aim", dict(low=-360 * DEGREE, high=360 * DEGREE, **_DEG)),
    ("angle_of_attack", dict(low=-30 * DEGREE, high=30 * DEGREE, **_DEG)),
    ("release_height", dict(low=0.0, high=10.0, low_open=False, unit="m")),
    ("release_phase", dict(low=-360 * DEGREE, high=360 * DEGREE, **_DEG)),
)


def _inclination_message(incl, elev):
    return (
        f"throw.inclination = {float(incl) / DEGREE:g} deg cannot contain a velocity at "
        f"elevation {float(elev) / DEGREE:g} deg: need inclination >= |elevation|"
    )


def _ground_message(height, elev):
    return (
        f"throw.elevation = {float(elev) / DEGREE:g} deg from release_height = 0 m is a "
        "throw into the ground: aim above the horizon or release higher"
    )


#: Rules that join several numbers of a `Throw`: (rule name, fields, broken(xp, *fields)
#: -> bool array, message(*concrete fields) for one throw), checked after the ranges.
#: ``xp`` is the array namespace: NumPy for a single throw's concrete numbers (no JAX
#: dispatch at construction), ``jax.numpy`` in `throw_violations` (traceable).
_JOINT_RULES = (
    (
        "throw.inclination < |elevation|",
        ("inclination", "elevation"),
        lambda xp, incl, elev: xp.cos(incl) > xp.cos(elev) + 1e-12,
        _inclination_message,
    ),
    (
        "throw.elevation <= 0 from the ground",
        ("release_height", "elevation"),
        lambda xp, height, elev: (xp.asarray(height) == 0.0) & (xp.asarray(elev) <= 0.0),
        _ground_message,
    ),
)


def _outside(value, low=-math.inf, high=math.inf, low_open=True, high_open=True, **_):
    """Where ``value`` breaks `check_range` with these limits (non-finite included)."""
    value = jnp.asarray(value)
    below = value <= low if low_open else value < low
    above = value >= high if high_open else value > high
    return ~jnp.isfinite(value) | below | above


def throw_violations(throw) -> dict:
    """Where ``throw`` breaks each validity rule: ``{rule name: bool array}``, the rules in
    the order a single `Throw` (and its `Wind`) checks them, so the first true entry is
    the error that ``Throw(...)`` would raise. Works on concrete values and inside
    ``jit``/``vmap`` (jnp only, no raise); the leaves of ``throw`` may carry leading batch
    axes (e.g. a batch built under ``jax.vmap``), and each mask then has the batch shape.
    Rule names are the field (``"throw.speed"``, ``"wind.velocity"``) for a range, else
    the keys of the joint rules (``"throw.inclination < |elevation|"``, ...)."""
    batch = jnp.shape(throw.speed)

    def per_throw(mask, rank=0):  # a vector number (rank 1) breaks where any entry does
        mask = jnp.any(mask, axis=tuple(range(mask.ndim - rank, mask.ndim)))
        return jnp.broadcast_to(mask, batch)

    out = {}
    for name, limits in WIND_RANGES:
        rank = 1 if name == "velocity" else 0
        out[f"wind.{name}"] = per_throw(_outside(getattr(throw.wind, name), **limits), rank)
    for name, limits in THROW_RANGES:
        out[f"throw.{name}"] = per_throw(_outside(getattr(throw, name), **limits))
    for rule, fields, broken, _ in _JOINT_RULES:
        out[rule] = per_throw(broken(jnp, *(getattr(throw, f) for f in fields)))
    return out


def _scalar(value):
    return jnp.asarray(value, dtype=float)


class Wind(eqx.Module):
    """Wind: ``velocity`` (m/s, earth frame, the direction it blows toward) at
    ``reference_height``; ``profile`` "uniform" (the same at every height) or "power"
    (``(z / reference_height) ** exponent``, the neutral-atmosphere power law, with
    ``z`` floored at ``floor_height`` so the profile stays differentiable at the ground).
    """

    velocity: Float[Array, "3"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    exponent: Float[Array, ""] = eqx.field(converter=_scalar, default=1.0 / 7.0)
    reference_height: Float[Array, ""] = eqx.field(converter=_scalar, default=2.0)
    profile: str = eqx.field(static=True, default="uniform")
    floor_height: float = eqx.field(static=True, default=0.1)

    def __check_init__(self):
        if self.profile not in ("uniform", "power"):
            raise DesignError(f"wind.profile = {self.profile!r}; allowed: 'uniform', 'power'")
        if self.velocity.shape != (3,):
            raise DesignError(
                f"wind.velocity has shape {self.velocity.shape}; a 3-vector is required"
            )
        for name, limits in WIND_RANGES:
            check_range(f"wind.{name}", getattr(self, name), **limits)

    def at(self, height) -> Float[Array, "3"]:
        """Wind velocity (m/s) at ``height`` (m)."""
        if self.profile == "uniform":
            return self.velocity
        z = jnp.maximum(height, self.floor_height)
        return self.velocity * (z / self.reference_height) ** self.exponent


def tip_speed_ratio(spin, radius, speed):
    """``chi = |omega| R / V`` (Eqn 17, Table I): blade-tip speed from the spin rate
    (rad/s) at radius ``R`` (m) over the flight speed ``V`` (m/s)."""
    return abs(spin) * radius / speed  # abs, not jnp.abs: floats stay floats


def spin_from_tip_speed_ratio(chi, radius, speed):
    """The spin rate (rad/s) of tip-speed ratio ``chi`` at radius ``R`` (m) and speed
    ``V`` (m/s): the inverse of `tip_speed_ratio`, ``omega = chi V / R``."""
    return chi * speed / radius


def calm() -> Wind:
    """No wind."""
    return Wind(velocity=jnp.zeros(3))


def horizontal_wind(speed, toward) -> Wind:
    """Uniform horizontal wind of ``speed`` (m/s) blowing toward azimuth ``toward`` (rad).
    Concrete numbers are combined in NumPy (no JAX dispatch), traced ones in JAX."""
    traced = any(isinstance(x, jax.core.Tracer) for x in (speed, toward))
    xp = jnp if traced else np
    return Wind(velocity=xp.stack([speed * xp.cos(toward), speed * xp.sin(toward), 0.0 * speed]))


class ReleaseState(eqx.Module):
    """The body at release: position and velocity of the CG (earth, m and m/s),
    body-to-earth unit quaternion, body angular velocity (rad/s). Each flight model
    starts its own state from it."""

    position: Float[Array, "3"]
    velocity: Float[Array, "3"]
    quaternion: Float[Array, "4"]
    omega: Float[Array, "3"]


class Throw(eqx.Module):
    """Release conditions, SI.

    ``speed`` of the CG (m/s) and ``spin`` rate (rad/s, magnitude; the direction follows
    ``handedness``), ``inclination`` theta_0 of the rotation plane from the horizontal
    (= of b3 from the vertical), ``elevation`` of the velocity above the horizon, ``aim``
    azimuth of the velocity, ``angle_of_attack`` of the rotation plane to the velocity
    (the disk tilted back so the air meets its lower surface), ``release_height`` of the
    CG, ``release_phase`` of the blades in the rotation plane (b1 from the velocity), and
    the ``wind``. Build from a tip-speed ratio with `Throw.from_chi`.

    A throw checks itself against `THROW_RANGES` and the joint rules (inclination >=
    |elevation|; not into the ground from zero height); `throw_violations` evaluates the
    same rules, without raising, on traced or batched throws (e.g. Monte-Carlo samples).
    """

    speed: Float[Array, ""] = eqx.field(converter=_scalar)
    spin: Float[Array, ""] = eqx.field(converter=_scalar)
    inclination: Float[Array, ""] = eqx.field(converter=_scalar, default=75.0 * DEGREE)
    elevation: Float[Array, ""] = eqx.field(converter=_scalar, default=0.0)
    aim: Float[Array, ""] = eqx.field(converter=_scalar, default=90.0 * DEGREE)
    angle_of_attack: Float[Array, ""] = eqx.field(converter=_scalar, default=0.0)
    release_height: Float[Array, ""] = eqx.field(converter=_scalar, default=0.0)
    release_phase: Float[Array, ""] = eqx.field(converter=_scalar, default=0.0)
    wind: Wind = eqx.field(default_factory=calm)
    handedness: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if self.handedness not in (1, -1):
            raise DesignError(f"throw.handedness = {self.handedness!r}; allowed: 1, -1")
        for name, limits in THROW_RANGES:
            check_range(f"throw.{name}", getattr(self, name), **limits)
        for _, fields, broken, message in _JOINT_RULES:
            values = [concrete(getattr(self, f)) for f in fields]
            if all(v is not None for v in values) and bool(broken(np, *values)):
                raise DesignError(message(*values))

    @classmethod
    def from_chi(cls, design, speed, chi=0.85, **kwargs) -> "Throw":
        """A throw with spin ``chi * speed / R_ref`` (Eqns 17-18: chi_0 = 0.85 by default)."""
        check_range("throw.chi", chi, low=0.0, high=20.0)
        radius = design.reference_quantities().radius
        spin = spin_from_tip_speed_ratio(chi, radius, speed)
        return cls(speed=speed, spin=spin, handedness=design.handedness, **kwargs)

    def release_state(self) -> ReleaseState:
        """The body's state at release: position, velocity, attitude and spin."""
        ce, se = jnp.cos(self.elevation), jnp.sin(self.elevation)
        ca, sa = jnp.cos(self.aim), jnp.sin(self.aim)
        direction = jnp.stack([ce * ca, ce * sa, se])
        up = jnp.stack([-se * ca, -se * sa, ce])  # normal to the velocity, in its vertical plane
        left = jnp.stack([-sa, ca, 0.0 * sa])
        # b3 normal to the velocity with cos(b3, i3) = cos(theta_0): the tilt beta from `up`.
        cos_beta = jnp.clip(jnp.cos(self.inclination) / ce, -1.0, 1.0)
        sin_beta = jnp.sqrt(jnp.maximum(1.0 - cos_beta**2, 1e-30))
        axis = cos_beta * up + self.handedness * sin_beta * left
        # Angle of attack: tilt the disk back so the air meets the lower surface.
        axis = jnp.cos(self.angle_of_attack) * axis - jnp.sin(self.angle_of_attack) * direction
        in_plane = direction - jnp.dot(direction, axis) * axis
        in_plane = in_plane / jnp.linalg.norm(in_plane)
        c, s = jnp.cos(self.release_phase), jnp.sin(self.release_phase)
        b1 = c * in_plane + s * jnp.cross(axis, in_plane)
        b2 = jnp.cross(axis, b1)
        body_to_earth = jnp.stack([b1, b2, axis], axis=1)
        quaternion = rotations.quat_from_euler(*rotations.euler_from_matrix(body_to_earth.T))
        return ReleaseState(
            position=jnp.stack([0.0 * ca, 0.0 * ca, self.release_height]),
            velocity=self.speed * direction,
            quaternion=quaternion,
            omega=jnp.stack([0.0 * ca, 0.0 * ca, self.handedness * self.spin]),
        )


def paper_throw(design) -> Throw:
    """The CFD-6DOF throw of the paper's Sec. XII (Fig. 42): 60 mph, 88 rad/s (chi_0 = 1),
    theta_0 = 75 deg, 30 deg up, aimed along +Y, a 5 mph wind along +X, right-handed,
    released from the origin."""
    return Throw(
        speed=60 * MPH,
        spin=88.0,
        inclination=75 * DEGREE,
        elevation=30 * DEGREE,
        aim=90 * DEGREE,
        wind=horizontal_wind(5 * MPH, 0.0),
        handedness=design.handedness,
    )
