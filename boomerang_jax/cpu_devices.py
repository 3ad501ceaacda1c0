"""One JAX CPU device per core, so that a batch sharded over devices runs on every core.

XLA runs a program's small operations on one thread: a vmapped batch of adaptive
flights (a while loop over arrays of a few thousand numbers) keeps one core busy
whatever the machine. The Monte-Carlo shards its batch axis over every device JAX sees
(`boomerang_jax.montecarlo`), so with the host's cores as separate CPU devices
(``jax_num_cpu_devices``) each core flies its share of the batch. A single flight, the
theory and the optimiser run on the first device as before. On a GPU host JAX's
devices are the GPUs and this changes nothing they run.

The commands call `use_cores` before JAX computes anything; a script can do the same
right after ``import jax``. What it buys is measured in docs/speed.md (Fast starts).
"""

import os

#: The environment variable that sets the CPU device count (a whole number >= 1).
ENVIRONMENT = "BOOMERANG_JAX_CPU_DEVICES"


def core_count() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def use_cores() -> int | None:
    """Make JAX see ``BOOMERANG_JAX_CPU_DEVICES`` CPU devices (default: `core_count`).

    Returns the count set, or None where it is left as it is: a count chosen already
    (``JAX_NUM_CPU_DEVICES``, or ``--xla_force_host_platform_device_count`` in
    ``XLA_FLAGS``), or JAX started already (the count is fixed when JAX first computes).
    A value of the variable that is not a whole number >= 1 is a `DesignError`."""
    import jax

    from .validation import DesignError

    text = os.environ.get(ENVIRONMENT, "").strip()
    if text:
        try:
            count = int(text)
        except ValueError:
            count = 0
        if count < 1:
            raise DesignError(f"{ENVIRONMENT} = {text!r}; allowed: a whole number >= 1")
    else:
        count = core_count()
    chosen = jax.config.jax_num_cpu_devices != -1
    if chosen or "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return None
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # JAX has computed already: its device count is fixed
        return None
    return count
