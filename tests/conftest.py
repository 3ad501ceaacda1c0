"""Shared fixtures. x64 everywhere: the closed-form checks go to 1e-6 and beyond."""

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import boomerang_jax as bj  # noqa: E402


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
