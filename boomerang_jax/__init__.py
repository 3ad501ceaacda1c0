"""boomerang-jax: differentiable blade-element boomerang flight dynamics in JAX.

After J. C. Vassberg, "Boomerang Flight Dynamics" (AIAA 2012). SI units throughout;
the paper's inch/slug/mph numbers enter through `boomerang_jax.units`.
"""

from . import aero as aero
from . import averaging as averaging
from . import geometry as geometry
from . import mass as mass
from . import rotations as rotations
from . import theory as theory
from . import units as units
from .averaging import Coefficients as Coefficients
from .averaging import averaged_coefficients as averaged_coefficients
from .design import Airfoil as Airfoil
from .design import Ballast as Ballast
from .design import Design as Design
from .design import Planform as Planform
from .design import Reference as Reference
from .design_io import builtin_designs as builtin_designs
from .design_io import design_path as design_path
from .design_io import load_design as load_design
from .mass import MassProperties as MassProperties
from .validation import DesignError as DesignError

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
