"""Reading designs from TOML files (units stated in the file, converted to SI).

A design file has a ``[units]`` table (``length``, ``mass``, ``angle``) that sets the
unit of every plain number; densities are then ``mass/length^3``, areas ``length^2``
and inertias ``mass*length^2``. Any single value may instead be written
``{ value = 0.036, unit = "lbm/in^3" }``. Unknown keys and units are errors, as are
out-of-range numbers (`boomerang_jax.DesignError`, naming the field and the value).
See ``design/vassberg_v.toml`` for a commented example of every table.
"""

import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from .design import Airfoil, Ballast, Design, Planform, Reference, no_ballast
from .mass import MassProperties, mirror_mass_properties
from .units import UNITS_BY_DIMENSION
from .validation import DesignError

BLADE_FIELDS = {
    "span": ("length", None),
    "root_chord": ("length", None),
    "arm_angle": ("angle", None),
    "taper": ("dimensionless", 1.0),
    "sweep": ("angle", 0.0),
    "offset": ("length", 0.0),
    "root_radius": ("length", 0.0),
    "twist": ("angle", 0.0),
}
AIRFOIL_FIELDS = {
    "cl0": ("dimensionless", None),
    "cl_alpha": ("per_radian", None),
    "cd0": ("dimensionless", 0.0),
    "cd_alpha2": ("per_radian_squared", 0.0),
    "thickness_ratio": ("dimensionless", None),
    "max_thickness_x": ("dimensionless", 0.35),
}
REFERENCE_FIELDS = {"chord": ("length", None), "radius": ("length", None), "area": ("area", None)}
MASS_FIELDS = {"mass": ("mass", None), "cg": ("length", None), "inertia": ("inertia", None)}
BALLAST_FIELDS = {"mass": ("mass", None), "position": ("length", None)}
TOP_LEVEL = {
    "name", "description", "source", "handedness", "units", "airfoil", "material",
    "blades", "reference", "mass_override", "ballast",
}  # fmt: skip


def _designs_folder() -> Path:
    """The built-in design files: the installed ``boomerang_jax.designs`` package, or the
    repository's ``design/`` folder when running from a source checkout."""
    try:
        return Path(str(resources.files("boomerang_jax.designs")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent / "design"


def builtin_designs() -> list[str]:
    """Names of the built-in designs."""
    return sorted(p.stem for p in _designs_folder().glob("*.toml"))


def design_path(name: str) -> Path:
    """Path of a built-in design by name (``"vassberg_v"``, ``"idealised_pair"``, ...)."""
    path = _designs_folder() / f"{name}.toml"
    if not path.is_file():
        available = ", ".join(builtin_designs())
        raise DesignError(f"no built-in design {name!r}; available: {available}")
    return path


class _Reader:
    """Converts one file's numbers to SI, with errors that name the key."""

    def __init__(self, units: dict, where: str):
        self.where = where
        self.as_written: dict[str, str] = {}  # key -> value and unit as in the file
        unknown = set(units) - {"length", "mass", "angle"}
        if unknown:
            raise DesignError(f"{where}: unknown key units.{sorted(unknown)[0]}")
        self.default = {
            "length": self._unit_name("length", units.get("length", "m")),
            "mass": self._unit_name("mass", units.get("mass", "kg")),
            "angle": self._unit_name("angle", units.get("angle", "rad")),
        }
        length, mass = self.default["length"], self.default["mass"]
        self.default.update(
            area=f"{length}^2",
            density=f"{mass}/{length}^3",
            inertia=f"{mass}*{length}^2",
            dimensionless="1",
            per_radian="1/rad",
            per_radian_squared="1/rad^2",
        )

    def _unit_name(self, dimension: str, unit: str) -> str:
        if unit not in UNITS_BY_DIMENSION[dimension]:
            allowed = ", ".join(UNITS_BY_DIMENSION[dimension])
            raise DesignError(
                f"{self.where}: unknown {dimension} unit {unit!r}; allowed: {allowed}"
            )
        return unit

    def value(self, key: str, raw, dimension: str) -> np.ndarray:
        unit = self.default[dimension]
        if isinstance(raw, dict):
            extra = set(raw) - {"value", "unit"}
            if extra or "value" not in raw or "unit" not in raw:
                raise DesignError(
                    f"{self.where}: {key} must be a number or {{ value = ..., unit = ... }}"
                )
            unit, raw = raw["unit"], raw["value"]
        factors = dict(UNITS_BY_DIMENSION[dimension])
        if dimension == "per_radian":
            factors["1/deg"] = 180.0 / np.pi
        if unit not in factors:
            raise DesignError(
                f"{self.where}: {key} has unknown unit {unit!r}; allowed: {', '.join(factors)}"
            )
        try:
            array = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise DesignError(f"{self.where}: {key} = {raw!r} is not a number") from None
        shown_unit = "" if unit == "1" else f" {unit}"
        self.as_written[key] = (f"{raw:g}" if array.ndim == 0 else f"{raw}") + shown_unit
        return array * factors[unit]

    def explain(self, message: str) -> str:
        """Add the value as written in the file to a range error about that key."""
        key, sep, rest = message.partition(" = ")
        if sep and key in self.as_written and " is " in rest:
            si_value, _, tail = rest.partition(" is ")
            if tail.startswith("outside") and si_value != self.as_written[key]:
                return f"{key} = {self.as_written[key]} ({si_value}) is {tail}"
        return message

    def table(self, prefix: str, raw: dict, fields: dict) -> dict:
        if not isinstance(raw, dict):
            raise DesignError(f"{self.where}: {prefix} must be a table")
        unknown = set(raw) - set(fields)
        if unknown:
            raise DesignError(
                f"{self.where}: unknown key {prefix}.{sorted(unknown)[0]}; "
                f"allowed: {', '.join(fields)}"
            )
        out = {}
        for name, (dimension, default) in fields.items():
            if name in raw:
                out[name] = self.value(f"{prefix}.{name}", raw[name], dimension)
            elif default is None:
                raise DesignError(f"{self.where}: missing {prefix}.{name}")
            else:
                out[name] = np.asarray(default, dtype=float)
        return out


def load_design(source, coefficient_set: str | None = None) -> Design:
    """Load a design from a TOML file path, or a built-in design by name.

    ``coefficient_set`` picks one of the file's ``[airfoil.coefficient_sets.*]``
    (e.g. ``"2d"`` or ``"3d"`` for the paper's Eqns 74 and 75); by default the file's
    ``airfoil.coefficient_set``.
    """
    path = Path(source)
    if not path.suffix and not path.exists():
        path = design_path(str(source))
    where = path.name
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise DesignError(f"design file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as error:
        raise DesignError(f"{where}: not valid TOML ({error})") from None
    unknown = set(data) - TOP_LEVEL
    if unknown:
        allowed = ", ".join(sorted(TOP_LEVEL))
        raise DesignError(f"{where}: unknown key {sorted(unknown)[0]!r}; allowed: {allowed}")
    reader = _Reader(data.get("units", {}), where)
    try:
        return _design_from_dict(data, reader, coefficient_set)
    except DesignError as error:
        message = str(error)
        if not message.startswith(where):
            message = f"{where}: {reader.explain(message)}"
        raise DesignError(message) from None


def _design_from_dict(data: dict, reader: _Reader, coefficient_set: str | None) -> Design:
    where = reader.where
    handedness = {"right": 1, "left": -1}.get(data.get("handedness", "right"))
    if handedness is None:
        raise DesignError(f"{where}: handedness = {data['handedness']!r}; allowed: 'right', 'left'")

    airfoil_raw = dict(data.get("airfoil", {}))
    sets = airfoil_raw.pop("coefficient_sets", None)
    chosen = airfoil_raw.pop("coefficient_set", None)
    if sets is not None:
        name = coefficient_set or chosen
        if name not in sets:
            raise DesignError(
                f"coefficient set {name!r} is not in airfoil.coefficient_sets "
                f"(available: {', '.join(sets)})"
            )
        airfoil_raw.update(sets[name])
        set_label = name
    elif coefficient_set is not None:
        raise DesignError(f"coefficient set {coefficient_set!r} requested but none defined")
    else:
        set_label = "default"
    airfoil = Airfoil(**reader.table("airfoil", airfoil_raw, AIRFOIL_FIELDS))

    blades_raw = data.get("blades")
    if not blades_raw:
        raise DesignError(f"{where}: at least one [[blades]] entry is required")
    blades = [reader.table(f"blades[{i}]", b, BLADE_FIELDS) for i, b in enumerate(blades_raw)]
    planform = Planform(**{k: np.stack([b[k] for b in blades]) for k in BLADE_FIELDS})

    material = reader.table("material", data.get("material", {}), {"density": ("density", None)})

    ballast = no_ballast()
    if data.get("ballast"):
        entries = [
            reader.table(f"ballast[{i}]", b, BALLAST_FIELDS) for i, b in enumerate(data["ballast"])
        ]
        ballast = Ballast(
            mass=np.stack([e["mass"] for e in entries]),
            position=np.stack([e["position"].reshape(3) for e in entries]),
        )

    reference = None
    if "reference" in data:
        reference = Reference(**reader.table("reference", data["reference"], REFERENCE_FIELDS))

    mass_override = None
    if "mass_override" in data:
        props = reader.table("mass_override", data["mass_override"], MASS_FIELDS)
        inertia = props["inertia"]
        if inertia.shape not in [(3,), (3, 3)]:
            raise DesignError("mass_override.inertia must be 3 principal moments or a 3x3 table")
        if props["cg"].shape != (3,):
            raise DesignError("mass_override.cg must be a 3-vector")
        mass_override = MassProperties(mass=props["mass"], cg=props["cg"], inertia=inertia)
        if handedness < 0:
            mass_override = mirror_mass_properties(mass_override)

    name = data.get("name", where.removesuffix(".toml"))
    return Design(
        planform=planform,
        airfoil=airfoil,
        density=material["density"],
        ballast=ballast,
        reference=reference,
        mass_override=mass_override,
        handedness=handedness,
        name=f"{name} ({set_label})" if sets is not None else name,
    )


def _toml_value(x) -> str:
    array = np.asarray(x, dtype=float)
    if array.ndim == 0:
        return repr(float(array))
    return "[" + ", ".join(_toml_value(v) for v in array) + "]"


def design_to_toml(design: Design, description: str = "", source: str = "") -> str:
    """The design as a design file (SI units, every number written exactly), readable
    by `load_design`."""
    design = jax_to_numpy(design)
    lines = [f"name = {_quote(design.name)}"]
    if description:
        lines.append(f"description = {_quote(description)}")
    if source:
        lines.append(f"source = {_quote(source)}")
    lines += [
        f'handedness = "{"right" if design.handedness > 0 else "left"}"',
        "",
        "[units]",
        'length = "m"',
        'mass = "kg"',
        'angle = "rad"',
        "",
        "[airfoil]",
    ]
    lines += [f"{k} = {_toml_value(getattr(design.airfoil, k))}" for k in AIRFOIL_FIELDS]
    lines += ["", "[material]", f"density = {_toml_value(design.density)}"]
    p = design.planform
    for i in range(p.n_blades):
        lines += ["", "[[blades]]"]
        lines += [f"{k} = {_toml_value(getattr(p, k)[i])}" for k in BLADE_FIELDS]
    if design.reference is not None:
        lines += ["", "[reference]"]
        lines += [f"{k} = {_toml_value(getattr(design.reference, k))}" for k in REFERENCE_FIELDS]
    if design.mass_override is not None:
        override = design.mass_override
        if design.handedness < 0:  # stored mirrored; the file holds the right-handed form
            override = mirror_mass_properties(override)
        lines += ["", "[mass_override]"]
        lines += [f"{k} = {_toml_value(getattr(override, k))}" for k in MASS_FIELDS]
    for m, position in zip(design.ballast.mass, design.ballast.position, strict=True):
        lines += ["", "[[ballast]]", f"mass = {_toml_value(m)}"]
        lines.append(f"position = {_toml_value(position)}")
    return "\n".join(lines) + "\n"


def save_design(design: Design, path, description: str = "", source: str = "") -> Path:
    """Write ``design`` to a design file at ``path`` (see `design_to_toml`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(design_to_toml(design, description, source))
    return path


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def jax_to_numpy(tree):
    """Every array leaf of a pytree as a NumPy array (concrete values only)."""
    import jax

    return jax.tree_util.tree_map(lambda x: np.asarray(x) if hasattr(x, "shape") else x, tree)
