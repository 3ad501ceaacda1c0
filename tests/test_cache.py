"""The commands' persistent compilation cache: where it lives, how it is turned off,
that a command run from the cache prints what it printed when it compiled and compiles
nothing new, and that the commands' programs can be stored at all (JAX does not store a
program with a host callback: `boomerang_jax.cache`)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from boomerang_jax import cache
from boomerang_jax.cli import main


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(cache.ENVIRONMENT, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.folder() == tmp_path / "xdg" / "boomerang-jax" / "jax"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.folder() == tmp_path / "home" / ".cache" / "boomerang-jax" / "jax"
    monkeypatch.setenv(cache.ENVIRONMENT, str(tmp_path / "mine"))
    assert cache.folder() == tmp_path / "mine"
    for off in ("off", "OFF", "0", "no", "false"):
        monkeypatch.setenv(cache.ENVIRONMENT, off)
        assert cache.folder() is None and cache.enable() is None


def test_an_unwritable_cache_folder_leaves_the_cache_off(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.ENVIRONMENT, str(blocker / "jax"))
    assert cache.enable() is None


def test_a_launch_window_past_t_max_is_refused_before_anything_is_traced(capsys):
    """diffrax's check that the launch window's save times lie in ``[0, t_max]`` is not
    in the cached programs (`boomerang_jax.cache`): `check_inputs` makes it, and says
    what to change (at 88 rad/s two revolutions take 0.14 s)."""
    assert main(["simulate", "--model", "averaged", "--t-max", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "t_max = 0.1 s ends before the launch window" in err and "\n" not in err


def _command(argv, folder):
    env = {**os.environ, cache.ENVIRONMENT: str(folder)}
    run = [sys.executable, "-m", "boomerang_jax.cli", *argv]
    return subprocess.run(run, env=env, capture_output=True, text=True, check=False)


def _stored(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*") if p.is_file())


@pytest.mark.slow
def test_a_command_from_the_cache_prints_what_it_printed_and_compiles_nothing(tmp_path):
    """Two fresh processes of the same command: the first stores its programs, the
    flight's traced program among them (`boomerang_jax.stored_programs`) and its
    compiled form; the second prints the same and stores nothing new, so every program
    it ran came from the cache (a program compiled again would be stored again: every
    program is stored, `cache.MIN_COMPILE_S`), and the flight was not traced again."""
    folder = tmp_path / "cache"
    argv = ["simulate", "--model", "averaged", "--t-max", "2", "--json"]
    first = _command(argv, folder)
    stored = _stored(folder)
    second = _command(argv, folder)
    assert first.returncode in (0, 1) and first.stdout, first.stderr
    traced = [name for name in stored if name.startswith(f"{cache.PROGRAMS}/")]
    assert len(traced) == 1 and traced[0].endswith(".exported"), stored
    assert any(name.startswith("jit_call-") for name in stored), stored  # its compiled form
    assert second.returncode == first.returncode
    assert second.stdout == first.stdout
    assert _stored(folder) == stored  # nothing compiled: all read from the cache


# With the cache on (as the commands run): the host callbacks in the commands' programs,
# and a solve that fails (3 steps allowed).
PROBE = r"""
import json, os, sys
import jax
import jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
import boomerang_jax as bj
from boomerang_jax import cache, montecarlo as mc, summary, trajectory
assert cache.enable() is not None
from equinox import _errors
design = bj.load_design("vassberg_v")
throw = bj.paper_throw(design)
averaged = bj.SimulationOptions(model="averaged")
numbers = {"speed": jnp.full(2, 25.0), "spin": jnp.full(2, 60.0)}
programs = {
    "simulate": trajectory._simulate.jitted.lower(design, throw, bj.SimulationOptions()),
    "simulate averaged": trajectory._simulate.jitted.lower(design, throw, averaged),
    "montecarlo flights": mc._fly.jitted.lower(design, throw, numbers, averaged),
    "montecarlo sensitivities": mc._catch_error_gradients.jitted.lower(
        design, throw, numbers, averaged
    ),
    "theory": summary._numbers.jitted.lower(design, *jnp.ones(3), 16),
}
failed = trajectory.simulate(design, throw, bj.SimulationOptions(model="averaged", max_steps=3))
print(json.dumps({
    "mode": _errors.EQX_ON_ERROR,
    "callbacks": {name: p.as_text().count("callback") for name, p in programs.items()},
    "status": failed.status_name(),
    "succeeded": bool(failed.succeeded),
}))
"""


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    env = {**os.environ, cache.ENVIRONMENT: str(tmp_path_factory.mktemp("cache"))}
    env.pop("EQX_ON_ERROR", None)
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=False)  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.splitlines()[-1])


@pytest.mark.slow
def test_the_commands_programs_have_no_host_callbacks(probe):
    """Each would be compiled in every process: JAX does not store a program that calls
    back into Python (diffrax's save-time checks did, through equinox's error_if)."""
    assert probe["mode"] == cache.ON_ERROR
    assert probe["callbacks"] == dict.fromkeys(probe["callbacks"], 0)


@pytest.mark.slow
def test_with_the_cache_on_a_failed_solve_still_says_so(probe):
    """Equinox's ``nan`` mode changes what a failed run-time check does, not how a solve
    reports its end: solves run with ``throw=False`` and give a status code."""
    assert probe["status"] == "max steps reached" and not probe["succeeded"]


def test_a_chosen_eqx_on_error_is_left_alone(tmp_path):
    env = {**os.environ, cache.ENVIRONMENT: str(tmp_path), "EQX_ON_ERROR": "raise"}
    code = "from boomerang_jax import cache; from equinox import _errors; cache.enable(); "
    code += "print(_errors.EQX_ON_ERROR)"
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=False)  # fmt: skip
    assert run.stdout.strip() == "raise", run.stderr[-2000:]
