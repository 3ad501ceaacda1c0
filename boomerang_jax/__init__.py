"""boomerang-jax: differentiable blade-element boomerang flight dynamics in JAX.

After J. C. Vassberg, "Boomerang Flight Dynamics" (AIAA 2012). SI units throughout;
the paper's inch/slug/mph numbers enter through `boomerang_jax.units`.

On import, unless ``XLA_FLAGS`` already names it, this package turns off XLA's
concurrency-optimised CPU scheduler (``--xla_cpu_enable_concurrency_optimized_scheduler
=false``) with jaxlib 0.10, the version it was checked on (XLA aborts on a flag it does
not know, so other versions are left alone). It only takes effect if no JAX
computation has run yet. Why: README, Speed (the time-accurate gradient's backward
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

from . import aero as aero  # noqa: E402
from . import averaging as averaging  # noqa: E402
from . import geometry as geometry  # noqa: E402
from . import mass as mass  # noqa: E402
from . import montecarlo as montecarlo  # noqa: E402
from . import objectives as objectives  # noqa: E402
from . import rotations as rotations  # noqa: E402
from . import theory as theory  # noqa: E402
from . import units as units  # noqa: E402
from . import vortex_wake as vortex_wake  # noqa: E402
from .averaging import Coefficients as Coefficients  # noqa: E402
from .averaging import averaged_coefficients as averaged_coefficients  # noqa: E402
from .design import Airfoil as Airfoil  # noqa: E402
from .design import Ballast as Ballast  # noqa: E402
from .design import Design as Design  # noqa: E402
from .design import Planform as Planform  # noqa: E402
from .design import Reference as Reference  # noqa: E402
from .design_io import builtin_designs as builtin_designs  # noqa: E402
from .design_io import design_path as design_path  # noqa: E402
from .design_io import load_design as load_design  # noqa: E402
from .mass import MassProperties as MassProperties  # noqa: E402
from .models import AbstractFlightModel as AbstractFlightModel  # noqa: E402
from .models import SpinAveraged as SpinAveraged  # noqa: E402
from .models import TimeAccurate as TimeAccurate  # noqa: E402
from .optimize import Problem as Problem  # noqa: E402
from .optimize import adam as adam  # noqa: E402
from .optimize import bfgs as bfgs  # noqa: E402
from .options import SimulationOptions as SimulationOptions  # noqa: E402
from .parameters import DesignSpace as DesignSpace  # noqa: E402
from .parameters import Variable as Variable  # noqa: E402
from .section import SectionModel as SectionModel  # noqa: E402
from .status import Status as Status  # noqa: E402
from .throw import Throw as Throw  # noqa: E402
from .throw import Wind as Wind  # noqa: E402
from .throw import horizontal_wind as horizontal_wind  # noqa: E402
from .throw import paper_throw as paper_throw  # noqa: E402
from .track import Track as Track  # noqa: E402
from .track import TrackError as TrackError  # noqa: E402
from .track import load_track as load_track  # noqa: E402
from .track import synthetic_track as synthetic_track  # noqa: E402
from .track import write_track_csv as write_track_csv  # noqa: E402
from .trajectory import Trajectory as Trajectory  # noqa: E402
from .trajectory import simulate as simulate  # noqa: E402
from .validation import DesignError as DesignError  # noqa: E402

__version__ = "0.1.0"
