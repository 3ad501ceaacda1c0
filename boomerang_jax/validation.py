"""Input validation: one clear line per bad number, raised before anything is traced.

Checks run on concrete values only. Inside ``jax.jit``/``grad``/``vmap`` the numbers are
tracers and cannot be inspected; the modules are then rebuilt by JAX from leaves that
were already checked (or by an optimiser that keeps them in range by construction).
"""

import math

import jax
import numpy as np


class DesignError(ValueError):
    """A design, throw or option has a value outside its physical range."""


def concrete(value):
    """``value`` as a NumPy array, or ``None`` if it is a JAX tracer (not inspectable)."""
    if isinstance(value, jax.core.Tracer):
        return None
    return np.asarray(value, dtype=float)


def _describe(value) -> str:
    value = np.asarray(value)
    if value.ndim == 0:
        return f"{float(value):g}"
    return np.array2string(value, precision=6, separator=", ")


def range_text(
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = True,
    high_open: bool = True,
    unit: str = "",
    scale: float = 1.0,
) -> str:
    """`check_range`'s allowed range as text, e.g. ``(0, 1]`` or ``(-80, 80) deg``."""
    left = "(" if low_open else "["
    right = ")" if high_open else "]"
    suffix = f" {unit}" if unit else ""
    return f"{left}{low / scale:g}, {high / scale:g}{right}{suffix}"


def check_range(
    name: str,
    value,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = True,
    high_open: bool = True,
    unit: str = "",
    scale: float = 1.0,
) -> None:
    """Raise `DesignError` unless every entry of ``value`` is finite and in the range.

    The message names the field, the offending value and the allowed range, e.g.
    ``blades[0].taper = 1.2 is outside (0, 1]``. Values and limits are SI; they are shown
    divided by ``scale`` in ``unit`` (e.g. ``scale=DEGREE, unit="deg"`` for angles).
    """
    array = concrete(value)
    if array is None:
        return
    suffix = f" {unit}" if unit else ""
    for index, entry in np.ndenumerate(array):
        label = name + "".join(f"[{i}]" for i in index)
        if not np.isfinite(entry):
            raise DesignError(f"{label} = {entry} is not a finite number")
        below = entry <= low if low_open else entry < low
        above = entry >= high if high_open else entry > high
        if below or above:
            allowed = range_text(low, high, low_open, high_open, unit, scale)
            raise DesignError(f"{label} = {entry / scale:g}{suffix} is outside {allowed}")


def check_finite(name: str, value) -> None:
    """Raise `DesignError` if any entry of ``value`` is NaN or infinite."""
    array = concrete(value)
    if array is not None and not np.all(np.isfinite(array)):
        raise DesignError(f"{name} = {_describe(array)} contains a non-finite number")


def check_inertia(name: str, inertia) -> None:
    """Raise unless ``inertia`` (3x3, kg m^2) is symmetric, positive definite and physical.

    A rigid body's principal moments obey the triangle inequality
    ``I_a + I_b >= I_c`` (equality for a planar body, like Table II's
    ``I11 + I22 = I33``).
    """
    array = concrete(inertia)
    if array is None:
        return
    check_finite(name, array)
    if array.shape != (3, 3):
        raise DesignError(f"{name} has shape {array.shape}; a 3x3 inertia tensor is required")
    scale = max(float(np.max(np.abs(array))), 1e-300)
    if not np.allclose(array, array.T, rtol=0.0, atol=1e-9 * scale):
        raise DesignError(f"{name} = {_describe(array)} is not symmetric")
    moments = np.linalg.eigvalsh(array)
    if moments[0] <= 0.0:
        raise DesignError(
            f"{name} has principal moments {_describe(moments)} kg m^2; all must be > 0"
        )
    i1, i2, i3 = moments
    if i1 + i2 < i3 * (1.0 - 1e-6):
        raise DesignError(
            f"{name} principal moments {_describe(moments)} kg m^2 violate the triangle "
            f"inequality I1 + I2 >= I3 ({i1 + i2:g} < {i3:g})"
        )
