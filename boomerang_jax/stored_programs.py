"""Traced programs kept on disk, so that a warm command neither traces nor lowers.

JAX's persistent compilation cache (`boomerang_jax.cache`) skips XLA's compile, but its
key is the traced program: every process still traces and lowers each flight before
the cache can answer (what that costs: docs/speed.md, Fast starts). `stored` wraps a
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
keyword arguments and calls whose inputs are spread over devices other than by one
`NamedSharding` mesh. Inputs sharded over one mesh (a Monte-Carlo chunk's batch axis,
``jax.sharding``) are exported with those shardings (the other inputs replicated over
the mesh), and the mesh's shape and each input's partition spec are in the key.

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
import threading
from pathlib import Path

import equinox as eqx
import jax
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

VERSION = 1  # of the key and the file layout
LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax", "optax", "numpy")

_folder: Path | None = None
_programs: dict = {}  # key -> the jitted call of its deserialized program (this process)
_unstorable: set = set()  # keys whose output jax.export cannot serialize
_loading: dict = {}  # key -> the thread loading its program (prefetch)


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


def _key(name: str, leaves, treedef, dynamic, shardings) -> str:
    parts = [
        _environment(),
        name,
        f"x64={jax.config.jax_enable_x64}",
        jax.default_backend(),
        _describe_structure(treedef),
        _describe_shardings(shardings),
    ]
    for leaf, is_input in zip(leaves, dynamic, strict=True):
        if is_input:
            weak = getattr(leaf, "weak_type", False)
            parts.append(f"in:{leaf.dtype}{tuple(leaf.shape)}:{weak}")  # key<fry> too
        else:
            parts.append(describe(leaf))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _single_device(array) -> bool:
    sharding = getattr(array, "sharding", None)
    return sharding is None or len(sharding.device_set) == 1


def _shardings(inputs):
    """``None`` where every input is on one device (a program for any one device), else
    each input's `NamedSharding` over the one mesh of the sharded inputs, the others
    replicated over it; `Unstorable` for any other layout."""
    spread = [x.sharding for x in inputs if not _single_device(x)]
    if not spread:
        return None
    mesh = spread[0].mesh if isinstance(spread[0], NamedSharding) else None
    if mesh is None or any(not isinstance(s, NamedSharding) or s.mesh != mesh for s in spread):
        raise Unstorable("inputs sharded other than over one mesh")
    return [
        NamedSharding(mesh, PartitionSpec()) if _single_device(x) else x.sharding for x in inputs
    ]


def _describe_shardings(shardings) -> str:
    if shardings is None:
        return "one device"
    mesh = shardings[0].mesh
    specs = ";".join(str(tuple(s.spec)) for s in shardings)
    return f"mesh{tuple(mesh.shape.items())}:{specs}"


def _signature(name, args, is_input=eqx.is_array):
    """``(key, leaves, treedef, dynamic, inputs, shardings)`` of a call, or None where it
    cannot be stored (tracer inputs, an undescribable static, an odd sharding)."""
    leaves, treedef = jax.tree_util.tree_flatten(args)
    dynamic = [is_input(leaf) for leaf in leaves]
    inputs = [leaf for leaf, d in zip(leaves, dynamic, strict=True) if d]
    if any(isinstance(x, jax.core.Tracer) for x in inputs):
        return None
    try:
        shardings = _shardings(inputs)
        key = _key(name, leaves, treedef, dynamic, shardings)
    except Unstorable:
        return None
    return key, leaves, treedef, dynamic, inputs, shardings


def stored(fn):
    """``equinox.filter_jit(fn)``, whose traced programs are kept on disk while the
    store is on (module docstring)."""
    jitted = eqx.filter_jit(fn)
    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if _folder is None or kwargs:
            return jitted(*args, **kwargs)
        signature = _signature(name, args)
        if signature is None or signature[0] in _unstorable:
            return jitted(*args)
        key, leaves, treedef, dynamic, inputs, shardings = signature
        loading = _loading.pop(key, None)
        if loading is not None:
            loading.join()
        program = _programs.get(key) or _load(key)
        if program is None:
            program = _export(key, fn, leaves, treedef, dynamic, inputs, shardings)
            if program is None:
                return jitted(*args)
        return program(*inputs)

    call.jitted = jitted
    call.stored_name = name
    return call


def prefetch(call, *args) -> bool:
    """Start loading the stored program of ``call(*args)`` (a `stored` function) in a
    background thread, so that the call, made later, finds it compiled. ``args`` are as
    for the call, with ``jax.ShapeDtypeStruct`` (shape, dtype, sharding) allowed in place
    of any array. Reading, deserializing and compiling (from the compilation cache) run
    outside Python's lock, beside whatever the caller computes meanwhile. Returns whether
    a load was started: never while the store is off, for an unstorable call, or for a
    program not on disk yet (tracing is left to the call itself). A call with other
    arguments is unaffected."""
    if _folder is None:
        return False

    def is_input(leaf):
        return eqx.is_array(leaf) or isinstance(leaf, jax.ShapeDtypeStruct)

    signature = _signature(call.stored_name, args, is_input)
    if signature is None:
        return False
    key, *_, inputs, _ = signature
    if key in _programs or key in _loading or not (_folder / f"{key}.exported").exists():
        return False
    shapes = [_shape(x) for x in inputs]

    def load():
        program = _load(key)
        if program is not None:
            try:
                program.lower(*shapes).compile()
            except Exception:  # the call itself will say what is wrong
                pass

    thread = threading.Thread(target=load, name=f"prefetch {call.stored_name}", daemon=True)
    _loading[key] = thread
    thread.start()
    return True


def _shape(x) -> jax.ShapeDtypeStruct:
    sharding = getattr(x, "sharding", None)
    sharding = None if sharding is None or _single_device(x) else sharding
    return jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=getattr(x, "weak_type", False),
                                sharding=sharding)  # fmt: skip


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


def _export(key, fn, leaves, treedef, dynamic, inputs, shardings):
    statics = [None if d else leaf for leaf, d in zip(leaves, dynamic, strict=True)]

    def flat(*arrays):
        it = iter(arrays)
        full = [next(it) if d else s for s, d in zip(statics, dynamic, strict=True)]
        return fn(*jax.tree_util.tree_unflatten(treedef, full))

    shapes = [_shape(x) for x in inputs]
    # Custom calls (LAPACK's, here) have no ABI guarantee across jaxlib versions; the key
    # holds the exact versions and the platform, so every target is allowed.
    allow = [jax.export.DisabledSafetyCheck.custom_call("ALL")]
    try:
        jitted = jax.jit(flat) if shardings is None else jax.jit(flat, in_shardings=shardings)
        data = jax.export.export(jitted, disabled_checks=allow)(*shapes).serialize()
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
    for thread in list(_loading.values()):
        thread.join()
    _loading.clear()
    _programs.clear()
    _unstorable.clear()
