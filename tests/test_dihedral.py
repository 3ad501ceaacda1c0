"""Dihedral (coning): the tilted blade lines' mass properties, their revolution-averaged
loads against azimuth quadrature, and the time-accurate loads against the element sum."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import time_accurate_and_element_loads

import boomerang_jax as bj
from boomerang_jax import averaging as av
from boomerang_jax.units import DEGREE


def with_dihedral(design, degrees):
    angles = jnp.full(design.planform.n_blades, degrees * DEGREE)
    return eqx.tree_at(lambda d: d.planform.dihedral, design, angles, is_leaf=lambda x: x is None)


def test_an_untapered_coned_stick_has_its_cg_at_half_the_rise(idealised):
    """Uniform blades: the CG rises by (L / 2) sin(G) plus the section centroid's height
    along the tilted normal, cos(G) z_c t c."""
    flat = idealised.derived_mass_properties()
    for degrees in (5.0, 15.0):
        g = degrees * DEGREE
        coned = with_dihedral(idealised, degrees).derived_mass_properties()
        span = float(idealised.planform.span[0])
        np.testing.assert_allclose(
            coned.cg[2], 0.5 * span * np.sin(g) + float(flat.cg[2]) * np.cos(g), rtol=1e-10
        )
        np.testing.assert_allclose(coned.mass, flat.mass, rtol=1e-12)


@pytest.mark.parametrize("degrees", [6.0, -4.0])
def test_coned_average_equals_azimuth_quadrature(tri_blade, degrees):
    design = with_dihedral(tri_blade, degrees)
    elements = design.elements(4)
    for inflow, pitching in [(None, False), ((1.0, 0.6, -0.4), True)]:
        args = (elements, design.airfoil, 20.0, 0.7, 80.0, 1.225, jnp.zeros(2))
        kw = dict(pitching=pitching, disk_radius=0.15)
        if inflow is not None:
            kw["inflow"] = jnp.array(inflow)
        exact = av.averaged_loads(*args, **kw)
        brute = av.revolution_average_by_quadrature(*args, n_azimuth=4000, **kw)
        for e, b in [(exact.force, brute.force), (exact.moment, brute.moment)]:
            np.testing.assert_allclose(e, b, atol=2e-5 * float(jnp.max(jnp.abs(e))))


def test_coned_time_accurate_loads_are_the_element_sum(tri_blade):
    model = bj.TimeAccurate(pitching_moment=True)
    (force, moment), direct = time_accurate_and_element_loads(with_dihedral(tri_blade, 8.0),
                                                              model, 80.0)  # fmt: skip
    np.testing.assert_allclose(force, direct[0], rtol=1e-12)
    np.testing.assert_allclose(moment, direct[1], rtol=1e-12)
    (flat, _), _ = time_accurate_and_element_loads(tri_blade, model, 80.0)
    assert float(jnp.max(jnp.abs(flat - force))) > 1e-3  # the coning is there


def test_dihedral_is_read_from_the_design_file_and_checked(tmp_path):
    text = (
        bj.design_path("tri_blade")
        .read_text()
        .replace("twist = -2.0", "twist = -2.0\ndihedral = 4.0", 1)
    )
    (tmp_path / "coned.toml").write_text(text)
    coned = bj.load_design(tmp_path / "coned.toml")
    np.testing.assert_allclose(coned.planform.dihedral, [4 * DEGREE, 0.0, 0.0])
    (tmp_path / "bad.toml").write_text(text.replace("dihedral = 4.0", "dihedral = 40.0"))
    with pytest.raises(bj.DesignError, match=r"blades\[0\].dihedral = 40 deg"):
        bj.load_design(tmp_path / "bad.toml")
