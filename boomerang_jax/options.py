"""How to simulate a flight: `SimulationOptions`."""

import math

import diffrax as dfx
import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from . import solvers
from .models import AbstractFlightModel, TimeAccurate, as_model
from .status import Status
from .units import SEA_LEVEL_AIR_DENSITY, STANDARD_GRAVITY
from .validation import DesignError, check_range

ADJOINTS = ("replay", "checkpointed", "forward")
SOLVERS = {"tsit5": dfx.Tsit5, "dopri5": dfx.Dopri5, "dopri8": dfx.Dopri8}
UNROLLED = {"tsit5": solvers.Tsit5, "dopri5": solvers.Dopri5, "dopri8": solvers.Dopri8}


def _array(x):
    return jnp.asarray(x, dtype=float)


class SimulationOptions(eqx.Module):
    """How to simulate a flight.

    ``model``: the flight model (`boomerang_jax.models`), or its name
    (``"time-accurate"``, the default, or ``"averaged"``). Settings left ``None`` take
    the model's default (``max_steps``, ``n_save``, ``adjoint``, ``unroll_stages``).
    ``solver``: "dopri5" (default), "tsit5" or "dopri8" (diffrax's tableaus; stages
    written out where ``unrolled``).
    Solver settings are static; ``air_density``, ``gravity`` and ``catch_point`` are
    differentiable leaves. ``catch``: stop at the first entry into the sphere of
    ``catch_radius`` about ``catch_point`` after ``catch_arm_time`` (the outbound leg);
    the ground event is armed after ``ground_arm_time`` (a release from ground level).
    ``adjoint`` (see ``adjoint_method``): "replay" (reverse mode replaying the recorded
    steps, `boomerang_jax.adjoint`), "checkpointed" (diffrax's reverse mode storing
    ``checkpoints`` steps, by default every step up to ``max_steps``) or "forward"
    (forward mode, for a few parameters; ``jax.jvp``/``jacfwd`` need it, the two reverse
    modes define only a VJP). "replay" and "checkpointed" give the same gradients to
    rounding. Fewer checkpoints than steps makes diffrax recompute stretches of the
    adaptive solve, and the recomputation need not retrace the same steps, so its
    gradient can stray from the finite difference (tests/test_simulate.py runs with
    every step stored).
    """

    model: AbstractFlightModel = eqx.field(static=True, converter=as_model, default=TimeAccurate())
    solver: str = eqx.field(static=True, default="dopri5")
    n_per_blade: int = eqx.field(static=True, default=6)
    rtol: float = eqx.field(static=True, default=1e-6)
    atol: float = eqx.field(static=True, default=1e-6)
    max_steps: int | None = eqx.field(static=True, default=None)
    t_max: float = eqx.field(static=True, default=20.0)
    n_save: int | None = eqx.field(static=True, default=None)
    abs_eps: float = eqx.field(static=True, default=0.05)
    catch: bool = eqx.field(static=True, default=False)
    catch_radius: float = eqx.field(static=True, default=1.0)
    catch_arm_time: float = eqx.field(static=True, default=1.0)
    ground_arm_time: float = eqx.field(static=True, default=0.05)
    launch_revolutions: int = eqx.field(static=True, default=2)
    adjoint: str | None = eqx.field(static=True, default=None)
    checkpoints: int | None = eqx.field(static=True, default=None)  # every step
    unroll_stages: bool | None = eqx.field(static=True, default=None)
    air_density: Float[Array, ""] = eqx.field(converter=_array, default=SEA_LEVEL_AIR_DENSITY)
    gravity: Float[Array, ""] = eqx.field(converter=_array, default=STANDARD_GRAVITY)
    catch_point: Float[Array, "3"] = eqx.field(converter=_array, default=(0.0, 0.0, 1.3))

    def __check_init__(self):
        if self.solver not in SOLVERS:
            raise DesignError(f"solver = {self.solver!r}; allowed: {', '.join(SOLVERS)}")
        if self.adjoint is not None and self.adjoint not in ADJOINTS:
            raise DesignError(f"adjoint = {self.adjoint!r}; allowed: {', '.join(ADJOINTS)}")
        for name in ("rtol", "atol", "t_max", "catch_radius"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise DesignError(f"{name} = {value!r}; a finite number > 0 is required")
        check_range("air_density", self.air_density, low=0.0, low_open=False, unit="kg/m^3")
        check_range("gravity", self.gravity, low=0.0, low_open=False, unit="m/s^2")
        if (self.n_save or 3) < 3 or self.n_per_blade < 1 or (self.max_steps or 1) < 1:
            raise DesignError("n_save >= 3, n_per_blade >= 1 and max_steps >= 1 are required")

    @property
    def steps_limit(self) -> int:
        """``max_steps``, or the model's default."""
        return self.model.defaults.max_steps if self.max_steps is None else self.max_steps

    @property
    def save_count(self) -> int:
        """``n_save``, or the model's default (the time-accurate grid resolves the spin's
        wobble, the averaged one its slow path)."""
        return self.model.defaults.save_count if self.n_save is None else self.n_save

    @property
    def launch_count(self) -> int:
        """Points of the launch window (the first ``launch_revolutions`` revolutions) at
        which the launch curvature is averaged."""
        return self.model.defaults.launch_points_per_revolution * self.launch_revolutions

    @property
    def unrolled(self) -> bool:
        """``unroll_stages``, or the model's default: written-out Runge-Kutta stages
        (`boomerang_jax.solvers`) or diffrax's stage loop."""
        return self.model.defaults.unrolled if self.unroll_stages is None else self.unroll_stages

    @property
    def adjoint_method(self) -> str:
        """``adjoint``, or the model's default (why each: docs/speed.md)."""
        return self.model.defaults.adjoint if self.adjoint is None else self.adjoint

    @property
    def checkpoint_count(self) -> int:
        """``checkpoints``, or every step up to ``steps_limit``."""
        return self.steps_limit if self.checkpoints is None else self.checkpoints

    @property
    def events(self) -> tuple[Status, ...]:
        """The terminating events, as the status each ends a flight with, in the order
        of the solution's event mask: ground, the catch (if armed), the model's own."""
        catch = (Status.CAUGHT,) if self.catch else ()
        return (Status.LANDED,) + catch + tuple(self.model.events())
