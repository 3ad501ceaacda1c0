"""boomerang-jax: differentiable blade-element boomerang flight dynamics in JAX.

After J. C. Vassberg, "Boomerang Flight Dynamics" (AIAA 2012). SI units throughout;
the paper's inch/slug/mph numbers enter through `boomerang_jax.units`.

On import, unless ``XLA_FLAGS`` already names it, this package turns off XLA's
concurrency-optimised CPU scheduler (``--xla_cpu_enable_concurrency_optimized_scheduler
=false``) with jaxlib 0.10, where it was measured (XLA aborts on a flag it does not
know, so other versions are left alone until checked). It only takes effect if no JAX
computation has run yet. On two cores that scheduler made the time-accurate model's
gradient slower (its backward loop is thousands of small sequential steps) and nothing
measurably faster (README, Speed). Scheduling changes the order of execution, not the
arithmetic. Set the flag yourself to keep XLA's default.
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
from . import rotations as rotations  # noqa: E402
from . import theory as theory  # noqa: E402
from . import units as units  # noqa: E402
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
from .validation import DesignError as DesignError  # noqa: E402

__version__ = "0.1.0"


def _source_checkout_designs() -> None:
    """Run from a source checkout (``python -m pytest`` in the repository puts it first
    on ``sys.path``), ``boomerang_jax.designs`` is not installed: it is the repository's
    ``design/`` folder, mapped by ``pyproject.toml``. Register that folder under the
    same name, so ``from boomerang_jax.designs import studies`` works either way."""
    import importlib.util
    import sys
    from pathlib import Path

    if importlib.util.find_spec(f"{__name__}.designs") is not None:
        return
    folder = Path(__file__).resolve().parent.parent / "design"
    if not (folder / "__init__.py").is_file():
        return
    spec = importlib.util.spec_from_file_location(
        f"{__name__}.designs", folder / "__init__.py", submodule_search_locations=[str(folder)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)


_source_checkout_designs()
