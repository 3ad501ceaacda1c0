"""Shared fixtures. x64 everywhere: the closed-form checks go to 1e-6 and beyond."""

import gc
import os

# The commands' persistent compilation cache (boomerang_jax.cache) stays off in the
# tests: they must not write to the user's cache folder.
os.environ["BOOMERANG_JAX_CACHE"] = "off"

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import boomerang_jax as bj  # noqa: E402

MAPPINGS_BEFORE_CLEARING = 20_000  # of Linux's default limit of 65530


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_code():
    """Drop JAX's compiled executables after a test module once the process holds more
    than `MAPPINGS_BEFORE_CLEARING` memory mappings. Each executable keeps a few until it
    is freed, and a worker that runs the whole suite would pass Linux's default limit of
    65530 mappings per process (``vm.max_map_count``): XLA's next compile then aborts the
    process. Below the threshold the next modules reuse what is compiled (the single
    operations outside a flight, compiled again after every drop, were thousands of
    compiles)."""
    yield
    if _memory_mappings() > MAPPINGS_BEFORE_CLEARING:
        jax.clear_caches()
        gc.collect()


def _memory_mappings() -> int:
    """This process's memory mappings (Linux; elsewhere a count that always clears)."""
    try:
        with open("/proc/self/maps") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return MAPPINGS_BEFORE_CLEARING + 1


@pytest.fixture(scope="session")
def vassberg():
    return bj.load_design("vassberg_v")


@pytest.fixture(scope="session")
def idealised():
    return bj.load_design("idealised_pair")


@pytest.fixture(scope="session")
def tri_blade():
    return bj.load_design("tri_blade")


def central_difference(f, design, where, h):
    """Central finite difference of scalar ``f(design)`` w.r.t. the leaf ``where(design)``,
    element-wise; returns an array shaped like that leaf."""
    leaf = np.asarray(where(design), dtype=float)
    out = np.zeros_like(leaf)
    for index in np.ndindex(leaf.shape):
        step = np.zeros_like(leaf)
        step[index] = h
        up = eqx.tree_at(where, design, leaf + step)
        down = eqx.tree_at(where, design, leaf - step)
        out[index] = (float(f(up)) - float(f(down))) / (2 * h)
    return out


def time_accurate_and_element_loads(design, model, spin):
    """The time-accurate model's body loads at one state, and the same loads summed
    element by element by `boomerang_jax.aero.element_loads` (an independent path)."""
    import jax.numpy as jnp

    throw = bj.Throw(speed=25.0, spin=spin, release_height=1.5)
    params = bj.integrate.flight_parameters(design, throw, bj.SimulationOptions(model=model))
    vel_b, omega_b = jnp.array([20.0, 15.0, -1.0]), jnp.array([0.5, -0.3, spin])
    (force, moment), _ = model.body_loads(params, vel_b, omega_b)
    elements = design.elements(bj.SimulationOptions().n_per_blade)
    pitching = model.pitching_moment
    direct = bj.aero.element_loads(
        elements, design.airfoil, vel_b, omega_b, 1.225, params.abs_eps, pitching=pitching
    ).total()
    return (force, moment), direct
