"""Unit conversions into SI.

Everything inside boomerang-jax is SI (m, kg, s, rad). The paper's inch/slug/mph
numbers enter only through these factors: multiply a value in the named unit by the
factor to get SI, divide to go back (``12 * INCH`` is 0.3048 m).
"""

import math

INCH = 0.0254  # m
FOOT = 0.3048  # m
CENTIMETRE = 0.01  # m
MILLIMETRE = 0.001  # m
SLUG = 14.593902937206364  # kg (1 lbf s^2 / ft)
POUND_MASS = 0.45359237  # kg
GRAM = 0.001  # kg
MPH = 0.44704  # m/s
KILOMETRE_PER_HOUR = 1 / 3.6  # m/s
DEGREE = math.pi / 180.0  # rad
REVOLUTION = 2 * math.pi  # rad
STANDARD_GRAVITY = 9.80665  # m/s^2
SEA_LEVEL_AIR_DENSITY = 1.225  # kg/m^3 (ISA); the paper's 1.3755e-6 slug/in^3 is 1.2250

LENGTH_UNITS = {"m": 1.0, "cm": CENTIMETRE, "mm": MILLIMETRE, "in": INCH, "ft": FOOT}
MASS_UNITS = {"kg": 1.0, "g": GRAM, "slug": SLUG, "lbm": POUND_MASS}
ANGLE_UNITS = {"rad": 1.0, "deg": DEGREE}
SPEED_UNITS = {"m/s": 1.0, "mph": MPH, "km/h": KILOMETRE_PER_HOUR}
RATE_UNITS = {"rad/s": 1.0, "rev/s": REVOLUTION}


def _compound(numerator: dict[str, float], denominator: dict[str, float], power: int, sep: str):
    return {
        f"{m}{sep}{l}^{power}": mv * lv ** (power if sep == "*" else -power)
        for m, mv in numerator.items()
        for l, lv in denominator.items()
    }


#: Density units, "<mass>/<length>^3", e.g. "lbm/in^3".
DENSITY_UNITS = _compound(MASS_UNITS, LENGTH_UNITS, 3, "/")
#: Moment-of-inertia units, "<mass>*<length>^2", e.g. "slug*in^2".
INERTIA_UNITS = _compound(MASS_UNITS, LENGTH_UNITS, 2, "*")
#: Area units, "<length>^2".
AREA_UNITS = {f"{l}^2": v**2 for l, v in LENGTH_UNITS.items()}

UNITS_BY_DIMENSION = {
    "length": LENGTH_UNITS,
    "mass": MASS_UNITS,
    "angle": ANGLE_UNITS,
    "area": AREA_UNITS,
    "density": DENSITY_UNITS,
    "inertia": INERTIA_UNITS,
    "dimensionless": {"1": 1.0},
    "per_radian": {"1/rad": 1.0},
    "per_radian_squared": {"1/rad^2": 1.0},
}
