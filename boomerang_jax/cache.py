"""JAX's persistent compilation cache for the ``boomerang`` commands.

Every command compiles its flights with XLA, which takes seconds; JAX can keep the
compiled programs on disk and reuse them in the next process with the same program,
JAX version and machine. The command line turns this on (`enable`) in a per-user cache
folder:

- ``$BOOMERANG_JAX_CACHE`` if set: a folder, or ``off`` (also ``0``, ``no``, ``false``)
  to turn the cache off;
- otherwise ``$XDG_CACHE_HOME/boomerang-jax/jax`` (XDG Base Directory Specification),
  with ``XDG_CACHE_HOME`` defaulting to ``~/.cache``.

JAX's cache key is the traced program, so a process still traces and lowers every
program before the cache can answer. `enable` therefore also keeps the traced programs
of the commands' main entry points (a flight, a Monte-Carlo chunk and its sensitivities,
the theory numbers) in the subfolder ``programs`` (`boomerang_jax.stored_programs`);
``BOOMERANG_JAX_STORED_PROGRAMS=off`` leaves them out (every process traces again).

The library itself leaves JAX's settings alone: a script opts in by calling `enable`,
before it runs anything in JAX. A cached program computes exactly what a fresh compile
would; only the compile is skipped. Every program is stored (`MIN_COMPILE_S` is 0): a
command also runs dozens of single operations outside its compiled flights (loading the
design, building the throw, the outcome numbers), each its own small program, and
reading one from the cache is quicker than compiling it (docs/speed.md, Fast starts). The
folder holds a few hundred kB to a few MB per command and set of options; JAX never
deletes from it, and deleting it is always safe.

Host callbacks. JAX does not store a program that calls back into Python, and
equinox's run-time checks (``equinox.error_if``) are such callbacks in its default
mode (``EQX_ON_ERROR=raise``). The only ones in the commands' programs are diffrax's
checks of the save times (``SaveAt(ts=...)``: increasing and inside ``[t0, t1]``, once
for the save grid and once for the launch window of `boomerang_jax.integrate`); every
solve and root find runs with ``throw=False`` and reports its result as a status code,
so nothing else raises from inside a program. So `enable` switches equinox's checks to
its ``nan`` mode (a failed check makes the checked value NaN instead of raising: here
the save times, whose states then stay unsaved) unless ``EQX_ON_ERROR`` is set; the save
times are checked before tracing instead (`boomerang_jax.trajectory.check_inputs`).
equinox reads ``EQX_ON_ERROR`` once, when it is imported, and the package imports it
before any command runs: `enable` therefore sets equinox's module-level setting
(``equinox._errors.EQX_ON_ERROR``) directly, which acts on programs traced after it.
"""

import os
from pathlib import Path

ENVIRONMENT = "BOOMERANG_JAX_CACHE"
OFF = ("off", "0", "no", "false")
MIN_COMPILE_S = 0.0  # store every program (module docstring)
ON_ERROR = "nan"  # equinox's mode for run-time checks while the cache is on
PROGRAMS = "programs"  # the subfolder of traced programs (boomerang_jax.stored_programs)
PROGRAMS_ENVIRONMENT = "BOOMERANG_JAX_STORED_PROGRAMS"  # "off": trace in every process


def folder() -> Path | None:
    """The cache folder the environment selects, or None where it is turned off."""
    chosen = os.environ.get(ENVIRONMENT, "").strip()
    if chosen.lower() in OFF:
        return None
    if chosen:
        return Path(chosen).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or Path.home() / ".cache"
    return Path(base) / "boomerang-jax" / "jax"


def checks_without_callbacks() -> bool:
    """Make equinox's run-time checks traced from now on host-callback free (its
    ``nan`` mode, module docstring), unless ``EQX_ON_ERROR`` chooses a mode; returns
    whether the mode is now ``nan`` (False also where equinox lacks the setting)."""
    from equinox import _errors

    if "EQX_ON_ERROR" in os.environ or not hasattr(_errors, "EQX_ON_ERROR"):
        return getattr(_errors, "EQX_ON_ERROR", None) == ON_ERROR
    _errors.EQX_ON_ERROR = ON_ERROR
    return True


def enable() -> Path | None:
    """Point JAX's persistent compilation cache at `folder` (created) and make the
    programs storable (`checks_without_callbacks`); returns the folder, or None where the
    cache is off or the folder cannot be created (then nothing changes: the command
    compiles as without a cache)."""
    import jax

    path = folder()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(path, os.W_OK):
        return None
    from jax.experimental.compilation_cache import compilation_cache

    from . import stored_programs

    checks_without_callbacks()
    if os.environ.get(PROGRAMS_ENVIRONMENT, "").strip().lower() not in OFF:
        stored_programs.enable(path / PROGRAMS)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    # JAX settles its cache at its first compile. The commands call this before they
    # compile anything (importing the package compiles nothing); a script that already
    # has needs the cache started again with the folder above.
    compilation_cache.reset_cache()
    return path
