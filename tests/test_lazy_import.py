"""The package's lazy public names (PEP 562) and the light choice lists (docs/speed.md,
Fast starts)."""

import subprocess
import sys

import boomerang_jax as bj
from boomerang_jax import choices


def test_every_public_name_resolves_and_is_listed():
    for name in bj.__all__:
        assert getattr(bj, name) is not None, name
    assert set(bj.__all__) <= set(dir(bj))
    from boomerang_jax import Throw, simulate  # noqa: F401  (the from-import form)


def test_importing_the_package_imports_no_solver_or_optimiser():
    code = (
        "import sys, boomerang_jax, boomerang_jax.jsonio, boomerang_jax.choices\n"
        "heavy = [m for m in ('diffrax', 'optax', 'optimistix', 'jax') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_choice_lists_match_their_modules():
    from boomerang_jax import fit, montecarlo, studies

    assert fit.LOSSES == choices.LOSSES and fit.SCREEN_KEPT == choices.SCREEN_KEPT
    assert tuple(studies.STUDIES) == choices.STUDIES
    assert tuple(montecarlo.FIDELITIES) == choices.FIDELITIES


def test_any_submodule_is_an_attribute():
    assert bj.integrate.flight_parameters is not None  # not in __all__, imported on use
    assert bj.throw.calm is not None
    try:
        bj.no_such_name  # noqa: B018
    except AttributeError:
        pass
    else:
        raise AssertionError("bj.no_such_name did not raise AttributeError")
