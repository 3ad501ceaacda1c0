"""Traced programs kept on disk (`boomerang_jax.stored_programs`): a stored program
computes what ``filter_jit`` computes, is traced once per key and read back in a fresh
process state, and every static value, shape and dtype is part of its key."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax import stored_programs as sp


class Scaled(eqx.Module):
    weight: jax.Array
    power: int = eqx.field(static=True)
    label: str = eqx.field(static=True, default="x")


traces = []


@sp.stored
def _polynomial(module, x, offset):
    traces.append(1)
    return {"y": module.weight * x**module.power + offset, "sum": (jnp.sum(x),)}


@sp.stored
def _as_module(module, x):
    return Scaled(module.weight * x, module.power)


@sp.stored
def _apply(f, x):
    return {"y": f(x)}


@pytest.fixture
def store(tmp_path):
    folder = sp.enable(tmp_path / "programs")
    sp.clear()
    traces.clear()
    yield folder
    sp.disable()
    sp.clear()


def _files(folder):
    return sorted(p.name for p in folder.iterdir())


def test_a_stored_program_is_what_filter_jit_computes_and_is_read_back(store):
    m, x = Scaled(jnp.array(1.5), 3), jnp.linspace(0.0, 2.0, 5)
    first = _polynomial(m, x, 0.25)
    assert len(_files(store)) == 1 and len(traces) == 1
    plain = _polynomial.jitted(m, x, 0.25)
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(plain), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(first["y"], 1.5 * x**3 + 0.25, rtol=1e-15)
    traces.clear()
    sp.clear()  # as a new process: nothing in memory, the file on disk
    again = _polynomial(m, 2 * x, 0.25)  # new values, same key: not traced
    assert traces == [] and len(_files(store)) == 1
    np.testing.assert_allclose(again["y"], 1.5 * (2 * x) ** 3 + 0.25, rtol=1e-15)


@pytest.mark.parametrize(
    "change",
    [
        lambda m, x, c: (Scaled(m.weight, 2), x, c),  # a static field
        lambda m, x, c: (Scaled(m.weight, 3, "y"), x, c),  # a static string
        lambda m, x, c: (m, x, c + 2e-16),  # a static float, one ulp on
        lambda m, x, c: (m, x, jnp.asarray(c)),  # a float turned array input
        lambda m, x, c: (m, x[:4], c),  # a shape
        lambda m, x, c: (m, x.astype(jnp.float32), c),  # a dtype
    ],
)
def test_every_static_value_shape_and_dtype_is_in_the_key(store, change):
    m, x, c = Scaled(jnp.array(1.5), 3), jnp.linspace(0.0, 2.0, 5), 0.25
    _polynomial(m, x, c)
    args = change(m, x, c)
    out = _polynomial(*args)
    assert len(_files(store)) == 2
    plain = _polynomial.jitted(*args)
    np.testing.assert_array_equal(out["y"], plain["y"])


def test_inside_a_trace_and_with_unnameable_statics_it_runs_unstored(store):
    m, x = Scaled(jnp.array(1.5), 3), jnp.linspace(0.0, 2.0, 5)
    batched = jax.vmap(lambda w: _polynomial(Scaled(w, 3), x, 0.25)["y"])(jnp.ones(2))
    np.testing.assert_allclose(batched, np.tile(x**3 + 0.25, (2, 1)))
    with pytest.raises(sp.Unstorable):
        sp.describe(lambda t: t)
    np.testing.assert_array_equal(_apply(lambda t: 2 * t, x)["y"], 2 * x)  # a lambda: unnamed
    np.testing.assert_array_equal(_polynomial(m, x[:, None], 0.0)["y"][:, 0], 1.5 * x**3)
    assert len(_files(store)) == 1  # only the last call was stored


def test_an_output_jax_export_cannot_serialize_runs_unstored(store):
    m, x = Scaled(jnp.array(2.0), 2), jnp.arange(3.0)
    out = _as_module(m, x)
    assert isinstance(out, Scaled) and out.power == 2
    np.testing.assert_array_equal(out.weight, 2.0 * x)
    assert _files(store) == []


def test_a_damaged_file_is_traced_and_written_again(store):
    m, x = Scaled(jnp.array(1.5), 3), jnp.linspace(0.0, 2.0, 5)
    _polynomial(m, x, 0.25)
    (path,) = store.iterdir()
    path.write_bytes(b"not a program")
    sp.clear()
    out = _polynomial(m, x, 0.25)
    np.testing.assert_allclose(out["y"], 1.5 * x**3 + 0.25, rtol=1e-15)
    assert path.read_bytes() != b"not a program"


def test_descriptions_tell_equal_from_different():
    d = sp.describe
    assert d(0.1) != d(0.1 + 2**-56) and d(1) != d(1.0) != d(True)
    assert d(np.array([1.0, 2.0])) != d(np.array([1.0, 2.0 + 1e-15]))
    assert d(Scaled(np.array(1.0), 2)) == d(Scaled(np.array(1.0), 2))
    assert d(Scaled(np.array(1.0), 2)) != d(Scaled(np.array(1.0), 2, "y"))
    assert d(bj.SimulationOptions(model="averaged")) != d(bj.SimulationOptions())
    inflow = bj.SimulationOptions(model=bj.SpinAveraged(inflow="pitt-peters"))
    assert d(inflow) != d(bj.SimulationOptions(model="averaged"))
    assert d(np.sin) != d(np.cos)
    with pytest.raises(sp.Unstorable):
        d(object())


def test_prefetch_loads_in_the_background_what_the_call_then_runs(store, monkeypatch):
    m, x = Scaled(jnp.array(1.5), 3), jnp.linspace(0.0, 2.0, 5)
    shape = jax.ShapeDtypeStruct(x.shape, x.dtype)
    assert not sp.prefetch(_polynomial, m, shape, 0.25)  # not stored yet: nothing to load
    first = _polynomial(m, x, 0.25)
    sp.clear()
    traces.clear()
    loads = []
    load = sp._load
    monkeypatch.setattr(sp, "_load", lambda key: loads.append(key) or load(key))
    assert sp.prefetch(_polynomial, m, shape, 0.25)
    assert not sp.prefetch(_polynomial, m, shape, 0.25)  # loading already
    again = _polynomial(m, x, 0.25)
    assert traces == [] and len(loads) == 1  # loaded once, by the prefetch, not traced
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(again), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not sp.prefetch(_polynomial, m, shape, 0.25)  # in memory already
    sp.disable()
    assert not sp.prefetch(_polynomial, m, shape, 0.25)  # the store off


# Two CPU devices (a fresh process): a batch sharded over a mesh is stored with its
# shardings, computes what filter_jit computes, splits its output over both devices and
# is read back untraced; the same batch on one device is another program.
SHARDED = r"""
import json, sys
import jax
jax.config.update("jax_num_cpu_devices", 2)
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from boomerang_jax import stored_programs as sp
traces = []
@sp.stored
def scaled(weight, x):
    traces.append(1)
    return {"y": weight * jnp.sin(x)}
folder = sp.enable(sys.argv[1])
mesh = Mesh(np.array(jax.devices()), ("batch",))
x = jax.device_put(np.linspace(0.0, 3.0, 8), NamedSharding(mesh, PartitionSpec("batch")))
first = scaled(jnp.asarray(2.0), x)
plain = scaled.jitted(jnp.asarray(2.0), x)
sp.clear()
traces.clear()
again = scaled(jnp.asarray(3.0), x)
one = scaled(jnp.asarray(2.0), np.linspace(0.0, 3.0, 8))
print(json.dumps({
    "equal": bool(np.array_equal(first["y"], plain["y"])),
    "devices": len(first["y"].sharding.device_set),
    "again": np.asarray(again["y"]).tolist(),
    "traces_again": len(traces),
    "one_device_equal": bool(np.array_equal(one["y"], first["y"])),
    "files": len(list(folder.iterdir())),
}))
"""


def test_inputs_sharded_over_a_mesh_are_stored_with_their_shardings(tmp_path):
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", SHARDED, str(tmp_path / "programs")],
                         capture_output=True, text=True, check=True)  # fmt: skip
    out = json.loads(run.stdout)
    assert out["equal"] and out["devices"] == 2
    np.testing.assert_allclose(out["again"], 3.0 * np.sin(np.linspace(0.0, 3.0, 8)), rtol=1e-6)
    assert out["traces_again"] == 1  # the one-device call only: the sharded one was read back
    assert out["one_device_equal"] and out["files"] == 2
