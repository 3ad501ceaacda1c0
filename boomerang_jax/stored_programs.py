"""Traced programs kept on disk, so that a warm command neither traces nor lowers.

JAX's persistent compilation cache (`boomerang_jax.cache`) skips XLA's compile, but its
key is the traced program: every process still traces and lowers each flight before
the cache can answer (what that costs: README, Speed, Fast starts). `stored` wraps a
function like ``equinox.filter_jit`` (arrays are its inputs, everything else is static)
and, while a folder is set (`enable`; the commands set one beside the compilation
cache), keeps each traced program as a serialized ``jax.export.Exported`` under a key
over what could change it:

- the function's module and name, and a digest of the package's source files;
- the versions of JAX, jaxlib, equinox, diffrax, optimistix, lineax, optax and NumPy,
  the 64-bit setting and the platform;
- the arguments' tree structure and every static value in it (`describe`: scalars by
  their exact repr, modules field by field, concrete arrays by their bytes), and each
  array input's shape and dtype.

A static value that `describe` cannot name exactly (a lambda, a closure, an object
without a value-complete description) makes the call unstorable: it runs as
``filter_jit`` would. So do calls inside another trace (tracer inputs), calls with
keyword arguments and calls with the inputs on several devices.

Once the program is on disk, a call deserializes it and runs it; its compiled form then
comes from the compilation cache. The first call runs the deserialized program too, so
a warm run computes exactly what the cold run did. The wrapped function must return a
standard pytree (dicts, lists, tuples of arrays), which ``jax.export`` can serialize;
one that does not is run as ``filter_jit`` would, and the call remembered as unstorable
(so is any program ``jax.export`` refuses). Custom calls (LAPACK's) are allowed: their
binary interface may change between jaxlib versions, which are in the key.
A stored file that cannot be read is traced and written again. Deleting the folder is
always safe.
"""

import dataclasses
import enum
import functools
import hashlib
import importlib.metadata
import sys
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

VERSION = 1  # of the key and the file layout
LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax", "optax", "numpy")

_folder: Path | None = None
_programs: dict = {}  # key -> the jitted call of its deserialized program (this process)
_unstorable: set = set()  # keys whose output jax.export cannot serialize


class Unstorable(Exception):
    """A static value without an exact description (the call runs unstored)."""


def enable(folder) -> Path:
    """Keep traced programs in ``folder`` (created) from now on; returns it."""
    global _folder
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    _folder = path
    return path


def disable():
    """Stop keeping programs (calls run as ``filter_jit`` would)."""
    global _folder
    _folder = None
    _programs.clear()


def folder() -> Path | None:
    """The folder programs are kept in, or None where the store is off."""
    return _folder


@functools.cache
def _environment() -> str:
    package = Path(__file__).parent
    digest = hashlib.sha256()
    for source in sorted(package.rglob("*.py")):
        digest.update(str(source.relative_to(package)).encode())
        digest.update(source.read_bytes())
    versions = []
    for name in LIBRARIES:
        try:
            versions.append(f"{name}={importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{name}=none")
    return "|".join([f"v{VERSION}", digest.hexdigest(), *versions, sys.version.split()[0]])


def describe(value) -> str:
    """An exact description of a static value: equal descriptions mean equal values as
    far as a traced program can see (raises `Unstorable` where none can be given)."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
        return f"{type(value).__name__}:{value!r}"
    if isinstance(value, enum.Enum):
        return f"{type(value).__qualname__}.{value.name}"
    if isinstance(value, np.generic):
        return f"{value.dtype}:{value.item()!r}"
    if isinstance(value, (np.ndarray, jax.Array)):
        if isinstance(value, jax.core.Tracer):
            raise Unstorable("a traced array")
        array = np.asarray(value)
        return f"array:{array.dtype}{array.shape}:{hashlib.sha256(array.tobytes()).hexdigest()}"
    if isinstance(value, (tuple, list)):
        inner = ",".join(describe(v) for v in value)
        return f"{type(value).__name__}({inner})"
    if isinstance(value, dict):
        items = ",".join(f"{describe(k)}:{describe(v)}" for k, v in sorted(value.items()))
        return "{" + items + "}"
    if isinstance(value, np.dtype):
        return f"dtype:{value}"
    if isinstance(value, type):
        return f"class:{value.__module__}.{value.__qualname__}"
    if isinstance(value, eqx.Module) or dataclasses.is_dataclass(value):
        kind = type(value)
        fields = ",".join(
            f"{f.name}={describe(getattr(value, f.name, None))}" for f in dataclasses.fields(value)
        )
        return f"{kind.__module__}.{kind.__qualname__}({fields})"
    if callable(value) and getattr(value, "__qualname__", "<").isidentifier():
        # A module-level function or class, named where it lives (its code is covered by
        # the package digest or the library versions).
        module = sys.modules.get(getattr(value, "__module__", ""), None)
        if module is not None and getattr(module, value.__qualname__, None) is value:
            return f"function:{value.__module__}.{value.__qualname__}"
    if type(value).__name__ == "Missing" or repr(value) == "Missing":
        return "Missing"  # equinox's sentinel for a field with no converter
    raise Unstorable(f"no exact description of {type(value).__qualname__}")


def _describe_structure(treedef) -> str:
    """The tree structure with every node's auxiliary (static) data described."""
    if treedef.num_nodes == 1 and treedef.num_leaves == 1:
        return "*"
    data = treedef.node_data()
    children = ",".join(_describe_structure(c) for c in treedef.children())
    if data is None:
        return f"None({children})" if children else "None"
    kind, aux = data
    return f"{kind.__module__}.{kind.__qualname__}[{describe(aux)}]({children})"


def _key(name: str, leaves, treedef, dynamic) -> str:
    parts = [
        _environment(),
        name,
        f"x64={jax.config.jax_enable_x64}",
        jax.default_backend(),
        _describe_structure(treedef),
    ]
    for leaf, is_input in zip(leaves, dynamic, strict=True):
        if is_input:
            weak = getattr(leaf, "weak_type", False)
            parts.append(f"in:{np.dtype(leaf.dtype)}{tuple(leaf.shape)}:{weak}")
        else:
            parts.append(describe(leaf))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _single_device(array) -> bool:
    sharding = getattr(array, "sharding", None)
    return sharding is None or len(sharding.device_set) == 1


def stored(fn):
    """``equinox.filter_jit(fn)``, whose traced programs are kept on disk while the
    store is on (module docstring)."""
    jitted = eqx.filter_jit(fn)
    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if _folder is None or kwargs or len(jax.devices()) > 1:
            return jitted(*args, **kwargs)
        leaves, treedef = jax.tree_util.tree_flatten(args)
        dynamic = [eqx.is_array(leaf) for leaf in leaves]
        inputs = [leaf for leaf, d in zip(leaves, dynamic, strict=True) if d]
        if any(isinstance(x, jax.core.Tracer) or not _single_device(x) for x in inputs):
            return jitted(*args)
        try:
            key = _key(name, leaves, treedef, dynamic)
        except Unstorable:
            return jitted(*args)
        if key in _unstorable:
            return jitted(*args)
        program = _programs.get(key) or _load(key)
        if program is None:
            program = _export(key, fn, leaves, treedef, dynamic, inputs)
            if program is None:
                return jitted(*args)
        return program(*inputs)

    call.jitted = jitted
    return call


def _load(key):
    path = _folder / f"{key}.exported"
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        program = jax.jit(jax.export.deserialize(bytearray(data)).call)
    except Exception:  # a damaged or foreign file: trace and write it again
        return None
    _programs[key] = program
    return program


def _export(key, fn, leaves, treedef, dynamic, inputs):
    statics = [None if d else leaf for leaf, d in zip(leaves, dynamic, strict=True)]

    def flat(*arrays):
        it = iter(arrays)
        full = [next(it) if d else s for s, d in zip(statics, dynamic, strict=True)]
        return fn(*jax.tree_util.tree_unflatten(treedef, full))

    shapes = [jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=getattr(x, "weak_type", False))
              for x in inputs]  # fmt: skip
    # Custom calls (LAPACK's, here) have no ABI guarantee across jaxlib versions; the key
    # holds the exact versions and the platform, so every target is allowed.
    allow = [jax.export.DisabledSafetyCheck.custom_call("ALL")]
    try:
        data = jax.export.export(jax.jit(flat), disabled_checks=allow)(*shapes).serialize()
    except Exception:  # e.g. an output jax.export cannot serialize (module docstring)
        _unstorable.add(key)
        return None
    from .outputs import atomic_path

    try:
        with atomic_path(_folder / f"{key}.exported") as place:
            Path(place).write_bytes(bytes(data))
    except OSError:
        pass  # a folder that cannot be written: the program still runs, unstored
    program = jax.jit(jax.export.deserialize(data).call)
    _programs[key] = program
    return program


def clear():
    """Forget the programs loaded in this process (the files stay)."""
    _programs.clear()
    _unstorable.clear()
