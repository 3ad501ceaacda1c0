"""boomerang-jax: differentiable blade-element boomerang flight dynamics in JAX.

After J. C. Vassberg, "Boomerang Flight Dynamics" (AIAA 2012). SI units throughout;
the paper's inch/slug/mph numbers enter through `boomerang_jax.units`.

On import, unless ``XLA_FLAGS`` already names it, this package turns off XLA's
concurrency-optimised CPU scheduler (``--xla_cpu_enable_concurrency_optimized_scheduler
=false``) with jaxlib 0.10, the version it was checked on (XLA aborts on a flag it does
not know, so other versions are left alone). It only takes effect if no JAX
computation has run yet. Why: docs/speed.md (the time-accurate gradient's backward
loop is thousands of small sequential steps). Scheduling changes the order of
execution, not the arithmetic. Set the flag yourself to keep XLA's default.
"""

import os as _os
from importlib import metadata as _metadata

_SCHEDULER_FLAG = "xla_cpu_enable_concurrency_optimized_scheduler"
_JAXLIB_MINOR = tuple(_metadata.version("jaxlib").split(".")[:2])
if _JAXLIB_MINOR == ("0", "10") and _SCHEDULER_FLAG not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (
        _os.environ.get("XLA_FLAGS", "") + f" --{_SCHEDULER_FLAG}=false"
    ).strip()

# The public names are imported on first use (PEP 562), not here: `import boomerang_jax`
# then costs only JAX's own import where a command needs no diffrax, optax or
# optimistix (docs/speed.md, Fast starts). ``bj.X`` and ``from boomerang_jax import X``
# work as before.
_SUBMODULES = (
    "aero",
    "averaging",
    "geometry",
    "mass",
    "montecarlo",
    "objectives",
    "rotations",
    "theory",
    "units",
    "vortex_wake",
)
_NAMES = {  # public name: the submodule that defines it
    "Coefficients": "averaging",
    "averaged_coefficients": "averaging",
    "Airfoil": "design",
    "Ballast": "design",
    "Design": "design",
    "Planform": "design",
    "Reference": "design",
    "builtin_designs": "design_io",
    "design_path": "design_io",
    "load_design": "design_io",
    "MassProperties": "mass",
    "AbstractFlightModel": "models",
    "SpinAveraged": "models",
    "TimeAccurate": "models",
    "Problem": "optimize",
    "adam": "optimize",
    "bfgs": "optimize",
    "SimulationOptions": "options",
    "DesignSpace": "parameters",
    "Variable": "parameters",
    "SectionModel": "section",
    "Status": "status",
    "Throw": "throw",
    "Wind": "throw",
    "horizontal_wind": "throw",
    "paper_throw": "throw",
    "Track": "track",
    "TrackError": "track",
    "load_track": "track",
    "synthetic_track": "track",
    "write_track_csv": "track",
    "Trajectory": "trajectory",
    "simulate": "trajectory",
    "DesignError": "validation",
}

__all__ = sorted([*_SUBMODULES, *_NAMES, "__version__"])


def __getattr__(name: str):
    from importlib import import_module, util

    if name in _NAMES:
        value = getattr(import_module(f".{_NAMES[name]}", __name__), name)
    elif name in _SUBMODULES or (
        not name.startswith("_") and util.find_spec(f".{name}", __name__) is not None
    ):  # any submodule, as when the package imported them all (``bj.integrate``)
        value = import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # found once: later look-ups do not come here
    return value


def __dir__():
    return sorted({*globals(), *__all__})


__version__ = "0.1.0"
