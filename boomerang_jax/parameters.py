"""Design variables: which numbers of a design and of a throw are free, and their bounds.

A `Variable` names one number (``"root_chord"``, ``"camber"``, ``"inclination"``, ...,
see `VARIABLES`) with lower and upper bounds in a stated unit. A `DesignSpace` holds a
base design and throw and a tuple of variables, and maps an unconstrained vector
``z`` (what an optimiser moves) to a design and a throw:

    value_i = lower_i + (upper_i - lower_i) * sigmoid(z_i)

a smooth bijection onto the open box, so no optimiser step can produce a negative
chord or a taper above 1. Everything not named stays exactly as in the base design
and throw (the variables are written into copies with ``eqx.tree_at``).

Per-blade numbers (``span``, ``root_chord``, ``taper``, ``sweep``, ``arm_angle``,
``offset``, ``twist``, ``dihedral``) name all blades at once, keeping each blade's sign (the V's
arms sweep +40 and -40 deg: ``sweep = 35 deg`` makes them +35 and -35), or one blade
with an index (``"sweep[1]"``). Mass properties follow geometry when the design derives
them (density times volume, plus ballast); with a ``mass_override`` (e.g. Table II),
``mass`` scales mass and inertia together (same radii of gyration) and
``inertia_scale`` scales the inertia alone, so the triangle inequality keeps holding.
``camber`` needs a `boomerang_jax.section.SectionModel`: with one, ``cl0``,
``cl_alpha`` and ``cd0`` follow thickness and camber.

Throw numbers: ``speed``, ``chi`` (spin ratio: the spin follows the design's
reference radius and the speed), ``spin`` (rad/s), ``inclination``, ``elevation``,
``aim``, ``angle_of_attack``, ``release_height``, and the wind's horizontal components
``wind_x`` and ``wind_y`` (m/s, the direction it blows toward, at its reference height).
Airfoil numbers: ``cl0``, ``cl_alpha``, ``cd0``, ``cd_alpha2``, ``thickness_ratio`` and,
for the section beyond linear, ``cl_max``, ``cm0``, ``cm_alpha``.

The alignment numbers ``track_heading`` (about z), ``track_x``, ``track_y``,
``track_z`` place an observed track's frame in the thrower's; `boomerang_jax.fit.fit`
takes them, a `DesignSpace` refuses them.
"""

import dataclasses
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .design import Design
from .section import SectionModel
from .throw import Throw, spin_from_tip_speed_ratio, tip_speed_ratio
from .units import RATE_UNITS, SPEED_UNITS, UNITS_BY_DIMENSION
from .validation import DesignError

BLADE_NUMBERS = (
    "span", "root_chord", "taper", "sweep", "arm_angle", "offset", "twist", "dihedral",
)  # fmt: skip
_BLADE_ANGLES = ("sweep", "arm_angle", "twist", "dihedral")
AIRFOIL_NUMBERS = (
    "cl0", "cl_alpha", "cd0", "cd_alpha2", "thickness_ratio", "cl_max", "cm0", "cm_alpha",
    "inflow_gain",
)  # fmt: skip
THROW_NUMBERS = (
    "speed", "spin", "inclination", "elevation", "aim", "angle_of_attack", "release_height",
)  # fmt: skip
#: The wind at its reference height (m/s, earth frame, the direction it blows toward).
WIND_NUMBERS = ("wind_x", "wind_y")
#: How a track's frame sits in the thrower's: `boomerang_jax.fit` only (module docstring).
ALIGNMENT_NUMBERS = ("track_heading", "track_x", "track_y", "track_z")

#: Every variable name and its dimension (which sets the units its bounds may use).
VARIABLES = {
    **{name: "angle" if name in _BLADE_ANGLES else "length"
       for name in BLADE_NUMBERS},
    "taper": "dimensionless",
    "cl0": "dimensionless",
    "cl_alpha": "per_radian",
    "cd0": "dimensionless",
    "cd_alpha2": "per_radian_squared",
    "thickness_ratio": "dimensionless",
    "cl_max": "dimensionless",
    "cm0": "dimensionless",
    "cm_alpha": "per_radian",
    "inflow_gain": "dimensionless",
    "camber": "dimensionless",
    "density": "density",
    "mass": "mass",
    "inertia_scale": "dimensionless",
    "ballast_mass": "mass",
    "ballast_radius": "length",
    "speed": "speed",
    "spin": "rate",
    "chi": "dimensionless",
    "inclination": "angle",
    "elevation": "angle",
    "aim": "angle",
    "angle_of_attack": "angle",
    "release_height": "length",
    "wind_x": "speed",
    "wind_y": "speed",
    "track_heading": "angle",
    "track_x": "length",
    "track_y": "length",
    "track_z": "length",
}  # fmt: skip
_EXTRA_UNITS = {"speed": SPEED_UNITS, "rate": RATE_UNITS}
_NAME = re.compile(r"^([a-z_0-9]+)(?:\[(\d+)\])?$")


def _units(dimension: str) -> dict[str, float]:
    return _EXTRA_UNITS.get(dimension) or UNITS_BY_DIMENSION[dimension]


class Variable(eqx.Module):
    """One free number: ``name`` (see `VARIABLES`, optionally ``"name[i]"`` for blade
    ``i``), bounds in ``unit`` (default SI for the dimension), stored in SI."""

    name: str = eqx.field(static=True)
    lower: float = eqx.field(static=True)
    upper: float = eqx.field(static=True)
    unit: str = eqx.field(static=True)

    def __init__(self, name: str, lower: float, upper: float, unit: str | None = None):
        match = _NAME.match(name)
        if match is None or match.group(1) not in VARIABLES:
            raise DesignError(f"unknown design variable {name!r}; allowed: {', '.join(VARIABLES)}")
        base, index = match.groups()
        if index is not None and base not in BLADE_NUMBERS:
            raise DesignError(f"design variable {name!r}: only blade numbers take an index")
        units = _units(VARIABLES[base])
        unit = next(iter(units)) if unit is None else unit
        if unit not in units:
            raise DesignError(
                f"design variable {name!r}: unknown unit {unit!r}; allowed: {', '.join(units)}"
            )
        if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
            raise DesignError(
                f"design variable {name!r}: bounds ({lower!r}, {upper!r}) {unit} must be finite "
                "with lower < upper"
            )
        self.name, self.unit = name, unit
        self.lower, self.upper = float(lower) * units[unit], float(upper) * units[unit]

    @property
    def base_name(self) -> str:
        return _NAME.match(self.name).group(1)

    @property
    def blade(self) -> int | None:
        index = _NAME.match(self.name).group(2)
        return None if index is None else int(index)

    @property
    def scale(self) -> float:
        """SI per unit of ``unit``."""
        return _units(VARIABLES[self.base_name])[self.unit]

    def describe(self) -> str:
        s = self.scale
        return f"{self.name} in ({self.lower / s:g}, {self.upper / s:g}) {self.unit}"


def _signs(values):
    return jnp.where(values < 0, -1.0, 1.0)


def _blade_values(planform, name: str):
    """A per-blade number of ``planform`` (a dihedral not given is zero)."""
    return planform.dihedral_angles if name == "dihedral" else getattr(planform, name)


def _get(design: Design, throw: Throw, section: SectionModel | None, v: Variable):
    """The variable's value in the base design and throw (SI)."""
    name, blade = v.base_name, v.blade
    if name in BLADE_NUMBERS:
        values = np.abs(np.asarray(_blade_values(design.planform, name)))
        if blade is not None:
            if blade >= values.shape[0]:
                raise DesignError(
                    f"design variable {v.name!r}: the design has {values.shape[0]} blades"
                )
            return values[blade]
        if not np.allclose(values, values[0], rtol=1e-9, atol=1e-12):
            raise DesignError(
                f"design variable {v.name!r}: the blades differ ({values.tolist()} SI); "
                f"free them one at a time as {name}[0], {name}[1], ..."
            )
        return values[0]
    if name in AIRFOIL_NUMBERS:
        if section is not None and name in ("cl0", "cl_alpha", "cd0"):
            raise DesignError(
                f"design variable {name!r} is derived by the section model; free 'camber' or "
                "'thickness_ratio' instead, or drop the section model"
            )
        return np.asarray(getattr(design.airfoil, name))
    if name == "camber":
        if section is None:
            raise DesignError("design variable 'camber' needs a section model (SectionModel)")
        return np.asarray(section.camber)
    if name == "density":
        return np.asarray(design.density)
    if name in ("mass", "inertia_scale"):
        if design.mass_override is None:
            raise DesignError(
                f"design variable {name!r} needs a mass_override; this design derives its mass "
                "from geometry: free density, thickness_ratio, root_chord or ballast instead"
            )
        return np.asarray(design.mass_override.mass) if name == "mass" else np.asarray(1.0)
    if name in ("ballast_mass", "ballast_radius"):
        ballast = design.ballast
        if ballast.mass.shape[0] == 0:
            raise DesignError(f"design variable {name!r}: the design has no ballast points")
        values = (
            np.asarray(ballast.mass)
            if name == "ballast_mass"
            else np.linalg.norm(np.asarray(ballast.position), axis=-1)
        )
        if not np.allclose(values, values[0], rtol=1e-9):
            raise DesignError(f"design variable {name!r}: the ballast points differ ({values})")
        return values[0]
    if name == "chi":
        radius = design.reference_quantities().radius
        return np.asarray(tip_speed_ratio(throw.spin, radius, throw.speed))
    if name in WIND_NUMBERS:
        return np.asarray(throw.wind.velocity[WIND_NUMBERS.index(name)])
    return np.asarray(getattr(throw, name))


def _set_design(design: Design, v: Variable, value) -> Design:
    name, blade = v.base_name, v.blade
    if name in BLADE_NUMBERS:
        current = _blade_values(design.planform, name)
        signs = _signs(current)
        if blade is None:
            new = signs * value
        else:
            new = current.at[blade].set(signs[blade] * value)
        return eqx.tree_at(
            lambda d: getattr(d.planform, name), design, new, is_leaf=lambda x: x is None
        )
    if name in AIRFOIL_NUMBERS:
        return eqx.tree_at(lambda d: getattr(d.airfoil, name), design, value)
    if name == "density":
        return eqx.tree_at(lambda d: d.density, design, value)
    if name == "mass":
        o = design.mass_override
        factor = value / o.mass
        return eqx.tree_at(
            lambda d: (d.mass_override.mass, d.mass_override.inertia),
            design,
            (value, o.inertia * factor),
        )
    if name == "inertia_scale":
        return eqx.tree_at(
            lambda d: d.mass_override.inertia, design, design.mass_override.inertia * value
        )
    if name == "ballast_mass":
        b = design.ballast
        return eqx.tree_at(lambda d: d.ballast.mass, design, jnp.full_like(b.mass, 1.0) * value)
    if name == "ballast_radius":
        p = design.ballast.position
        unit = p / jnp.linalg.norm(p, axis=-1, keepdims=True)
        return eqx.tree_at(lambda d: d.ballast.position, design, unit * value)
    raise AssertionError(name)


class DesignSpace(eqx.Module):
    """Free numbers of a design and a throw, with bounds (see the module docstring).

    ``design``, ``throw`` and ``section`` are the base (ordinary pytrees: their other
    numbers are carried through unchanged, and stay differentiable leaves).
    """

    variables: tuple[Variable, ...] = eqx.field(static=True)
    design: Design
    throw: Throw
    section: SectionModel | None = None

    def __check_init__(self):
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise DesignError(f"design variables repeat: {names}")
        if "chi" in names and "spin" in names:
            raise DesignError("free 'chi' or 'spin', not both")
        for name in names:
            if name in ALIGNMENT_NUMBERS:
                raise DesignError(
                    f"design variable {name!r} places a track's frame, not the design or the "
                    "throw: only a fit takes it (boomerang_jax.fit.fit's alignment)"
                )
        for v, value in zip(self.variables, self.base_values(), strict=True):
            if not v.lower < value < v.upper:
                s = v.scale
                raise DesignError(
                    f"design variable {v.name} = {value / s:g} {v.unit} in the base design/throw "
                    f"is outside its bounds ({v.lower / s:g}, {v.upper / s:g}) {v.unit}"
                )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def lower(self):
        return jnp.array([v.lower for v in self.variables])

    @property
    def upper(self):
        return jnp.array([v.upper for v in self.variables])

    def base_values(self) -> np.ndarray:
        """The variables' values in the base design and throw (SI)."""
        return np.array(
            [float(_get(self.design, self.throw, self.section, v)) for v in self.variables]
        )

    def initial(self) -> Float[Array, " n"]:
        """``z`` of the base design and throw."""
        return self.unconstrained(self.base_values())

    def unconstrained(self, values) -> Float[Array, " n"]:
        """``z`` of given values (SI), the inverse of `values`."""
        fraction = (jnp.asarray(values) - self.lower) / (self.upper - self.lower)
        return jnp.log(fraction) - jnp.log1p(-fraction)

    def values(self, z) -> Float[Array, " n"]:
        """Values (SI) of the free numbers at ``z``: always strictly inside the bounds."""
        return self.lower + (self.upper - self.lower) * jax.nn.sigmoid(z)

    def build(self, z) -> tuple[Design, Throw]:
        """The design and throw at ``z`` (traceable)."""
        values = self.values(z)
        design, throw = self.design, self.throw
        section = self.section
        chi = None
        for v, value in zip(self.variables, values, strict=True):
            name = v.base_name
            if name == "camber":
                section = eqx.tree_at(lambda s: s.camber, section, value)
            elif name == "chi":
                chi = value
            elif name in THROW_NUMBERS:
                throw = eqx.tree_at(lambda t, n=name: getattr(t, n), throw, value)
            elif name in WIND_NUMBERS:
                wind = throw.wind.velocity.at[WIND_NUMBERS.index(name)].set(value)
                throw = eqx.tree_at(lambda t: t.wind.velocity, throw, wind)
            else:
                design = _set_design(design, v, value)
        if section is not None:
            design = eqx.tree_at(lambda d: d.airfoil, design, section.airfoil(design.airfoil))
        if chi is not None:
            radius = design.reference_quantities().radius
            spin = spin_from_tip_speed_ratio(chi, radius, throw.speed)
            throw = eqx.tree_at(lambda t: t.spin, throw, spin)
        return design, throw

    def describe(self, z=None) -> dict[str, float]:
        """``{name: value in its unit}`` at ``z`` (default: the base)."""
        values = self.base_values() if z is None else np.asarray(self.values(z))
        return {v.name: float(x) / v.scale for v, x in zip(self.variables, values, strict=True)}


def validated(module):
    """Rebuild every ``eqx.Module`` in a concrete pytree through its constructor, so its
    checks run (designs built by `DesignSpace.build` skip them); raises
    `boomerang_jax.DesignError` if any number is out of range."""
    if isinstance(module, eqx.Module):
        changes = {}
        for field in dataclasses.fields(module):
            if field.init and not field.metadata.get("static", False):
                value = getattr(module, field.name)
                if isinstance(value, eqx.Module):
                    changes[field.name] = validated(value)
        return dataclasses.replace(module, **changes)
    return module
