"""The CPU device count the commands ask JAX for (`boomerang_jax.cpu_devices`)."""

import json
import os
import subprocess
import sys

import pytest

from boomerang_jax import cpu_devices
from boomerang_jax.validation import DesignError

# What a fresh process sees after `use_cores`: the count set and JAX's device count.
PROBE = r"""
import json
import jax
from boomerang_jax import cpu_devices
count = cpu_devices.use_cores()
print(json.dumps({"set": count, "devices": len(jax.devices()), "again": cpu_devices.use_cores()}))
"""


def _probe(**environment) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES", cpu_devices.ENVIRONMENT)}  # fmt: skip
    env.update(environment, JAX_PLATFORMS="cpu")
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=True)  # fmt: skip
    return json.loads(run.stdout)


def test_one_device_per_core_unless_a_count_is_chosen():
    cores = cpu_devices.core_count()
    assert _probe() == {"set": cores, "devices": cores, "again": None}  # fixed once JAX runs
    assert _probe(**{cpu_devices.ENVIRONMENT: "3"}) == {"set": 3, "devices": 3, "again": None}
    # A count chosen through JAX's own settings is left as it is.
    assert _probe(JAX_NUM_CPU_DEVICES="2")["set"] is None
    forced = _probe(XLA_FLAGS="--xla_force_host_platform_device_count=2")
    assert forced == {"set": None, "devices": 2, "again": None}


@pytest.mark.parametrize("text", ["0", "-1", "two", "1.5"])
def test_a_bad_count_is_refused_in_one_line(monkeypatch, text):
    monkeypatch.setenv(cpu_devices.ENVIRONMENT, text)
    with pytest.raises(DesignError, match=f"BOOMERANG_JAX_CPU_DEVICES = '{text}'; allowed: a"):
        cpu_devices.use_cores()
