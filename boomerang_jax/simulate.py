"""BET-6DOF flight simulation in diffrax: time-accurate and spin-averaged.

Time-accurate model. State: CG position and velocity (earth), body-to-earth unit
quaternion, body angular velocity. The loads are the instantaneous blade-element loads
(`boomerang_jax.aero`) in the air velocity relative to each element (translation,
rotation and wind); gravity acts at the CG; Euler's equations use the full inertia
tensor about the CG (Table II's ``I11 != I22``). It resolves the spin, so a flight takes
thousands of steps. The quaternion is renormalised inside the vector field and a drift
term ``-(|q|^2 - 1) q`` keeps the integrated one on the unit sphere.

Spin-averaged model. State: CG position and velocity, spin axis ``d3`` (earth, unit),
spin rate about it, and the blade azimuth psi (only for output). The loads are the exact
revolution averages of the same blade-element loads (`boomerang_jax.averaging`); the
attitude follows the gyroscopic equations of Sec. III with ``H = I33 omega d3``:
``d omega / dt = M . d3 / I33`` and ``d d3 / dt = (M - (M . d3) d3) / (I33 omega)``
(Eqn 14's precession, the nutation averaged away). Tens to hundreds of steps per flight.

Both use an explicit 5th-order Runge-Kutta pair with an embedded error estimate and an
adaptive (integral) step-size controller: the problems are smooth and non-stiff. The
default is Dopri5 (``solver``), the pair that took the fewest steps on the paper's throw
(README, Speed). The state is integrated as one flat vector, and the time-accurate
model's Runge-Kutta stages are written out (`boomerang_jax.solvers`): diffrax's stage
loop on the state pytree cost more than the small vector field (README, Speed). Ground
contact and the optional catch are continuous `diffrax.Event`s located by an
optimistix Newton root finder, so the event time, and everything measured at it, is
differentiable (without the root finder the event-time gradient would silently be
zero).

Reverse-mode gradients: the time-accurate model replays its recorded steps backward
(`boomerang_jax.adjoint`), the averaged model uses diffrax's checkpointed adjoint
(`SimulationOptions.adjoint_method` says why); both give the same gradient to rounding.
"""

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float

from . import adjoint, rotations, solvers
from .aero import load_matrices, total_loads
from .averaging import disk_geometry, element_moments, loads_from_moments
from .throw import RigidBodyState
from .units import SEA_LEVEL_AIR_DENSITY, STANDARD_GRAVITY
from .validation import DesignError

MODELS = ("time-accurate", "averaged")
ADJOINTS = ("replay", "checkpointed", "forward")
SOLVERS = {"tsit5": dfx.Tsit5, "dopri5": dfx.Dopri5, "dopri8": dfx.Dopri8}
UNROLLED = {"tsit5": solvers.Tsit5, "dopri5": solvers.Dopri5, "dopri8": solvers.Dopri8}


class SimulationOptions(eqx.Module):
    """How to simulate a flight.

    ``solver``: "dopri5" (default), "tsit5" or "dopri8" (diffrax's tableaus; stages
    written out for the time-accurate model, see ``unrolled``).
    Solver settings are static; ``air_density``, ``gravity`` and ``catch_point`` are
    differentiable leaves. ``catch``: stop at the first entry into the sphere of
    ``catch_radius`` about ``catch_point`` after ``catch_arm_time`` (the outbound leg);
    the ground event is armed after ``ground_arm_time`` (a release from ground level).
    The spin-averaged model also stops when the spin falls below ``min_spin`` (rad/s):
    the gyroscopic approximation needs spin much faster than the precession.
    ``adjoint`` (see ``adjoint_method``): "replay" (reverse mode replaying the recorded
    steps, `boomerang_jax.adjoint`), "checkpointed" (diffrax's reverse mode storing
    ``checkpoints`` steps, by default every step up to ``max_steps``) or "forward"
    (forward mode, for a few parameters; ``jax.jvp``/``jacfwd`` need it, the two reverse
    modes define only a VJP). "replay" and "checkpointed" give the same gradients to
    rounding.
    Fewer checkpoints than steps makes diffrax recompute stretches of the adaptive solve,
    and the recomputation need not retrace the same steps: with 4096 checkpoints and
    ~14000 steps the landing-point gradient was 0.4% off its finite difference, as
    DESIGN.md warned (tests/test_simulate.py runs with every step stored).
    """

    model: str = eqx.field(static=True, default="time-accurate")
    solver: str = eqx.field(static=True, default="dopri5")
    n_per_blade: int = eqx.field(static=True, default=6)
    rtol: float = eqx.field(static=True, default=1e-6)
    atol: float = eqx.field(static=True, default=1e-6)
    max_steps: int | None = eqx.field(static=True, default=None)  # 16384 / 2000 by model
    t_max: float = eqx.field(static=True, default=20.0)
    n_save: int | None = eqx.field(static=True, default=None)  # 4001 / 401 by model
    abs_eps: float = eqx.field(static=True, default=0.05)
    catch: bool = eqx.field(static=True, default=False)
    catch_radius: float = eqx.field(static=True, default=1.0)
    catch_arm_time: float = eqx.field(static=True, default=1.0)
    ground_arm_time: float = eqx.field(static=True, default=0.05)
    min_spin: float = eqx.field(static=True, default=5.0)
    launch_revolutions: int = eqx.field(static=True, default=2)
    adjoint: str | None = eqx.field(static=True, default=None)  # by model
    checkpoints: int | None = eqx.field(static=True, default=None)  # every step
    unroll_stages: bool | None = eqx.field(static=True, default=None)  # by model
    air_density: Float[Array, ""] = eqx.field(
        converter=lambda x: jnp.asarray(x, dtype=float), default=SEA_LEVEL_AIR_DENSITY
    )
    gravity: Float[Array, ""] = eqx.field(
        converter=lambda x: jnp.asarray(x, dtype=float), default=STANDARD_GRAVITY
    )
    catch_point: Float[Array, "3"] = eqx.field(
        converter=lambda x: jnp.asarray(x, dtype=float), default=(0.0, 0.0, 1.3)
    )

    def __check_init__(self):
        if self.model not in MODELS:
            raise DesignError(f"model = {self.model!r}; allowed: {', '.join(MODELS)}")
        if self.solver not in SOLVERS:
            raise DesignError(f"solver = {self.solver!r}; allowed: {', '.join(SOLVERS)}")
        if self.adjoint is not None and self.adjoint not in ADJOINTS:
            raise DesignError(f"adjoint = {self.adjoint!r}; allowed: {', '.join(ADJOINTS)}")
        for name in ("rtol", "atol", "t_max", "catch_radius"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise DesignError(f"{name} = {value!r}; a finite number > 0 is required")
        if (self.n_save or 3) < 3 or self.n_per_blade < 1 or (self.max_steps or 1) < 1:
            raise DesignError("n_save >= 3, n_per_blade >= 1 and max_steps >= 1 are required")

    @property
    def steps_limit(self) -> int:
        """``max_steps``, or its default for the model."""
        if self.max_steps is not None:
            return self.max_steps
        return 16384 if self.model == "time-accurate" else 2000

    @property
    def save_count(self) -> int:
        """``n_save``, or its default for the model: the time-accurate grid resolves the
        spin's wobble (5 ms at the default ``t_max``), the averaged one its slow path."""
        if self.n_save is not None:
            return self.n_save
        return 4001 if self.model == "time-accurate" else 401

    @property
    def launch_count(self) -> int:
        """Points of the launch window (the first ``launch_revolutions`` revolutions) at
        which the launch curvature is averaged: 48 per revolution for the time-accurate
        model (it resolves the spin's wobble), 8 for the averaged one (smooth)."""
        per_revolution = 48 if self.model == "time-accurate" else 8
        return per_revolution * self.launch_revolutions

    @property
    def unrolled(self) -> bool:
        """``unroll_stages``, or its default for the model: written-out Runge-Kutta stages
        (`boomerang_jax.solvers`) for the time-accurate model, whose small vector field
        and thousands of steps make diffrax's stage loop the larger cost; diffrax's loop
        for the averaged one, whose larger field written out seven times compiled much
        slower and ran no faster (README, Speed)."""
        if self.unroll_stages is not None:
            return self.unroll_stages
        return self.model == "time-accurate"

    @property
    def adjoint_method(self) -> str:
        """``adjoint``, or its default for the model, the faster one measured
        (`experiments/benchmark.py`, README Speed): "replay" for the time-accurate model
        (thousands of small steps), "checkpointed" for the averaged one (a few dozen
        steps, each a large vector field whose written-out step VJP XLA compiles
        badly)."""
        if self.adjoint is not None:
            return self.adjoint
        return "replay" if self.model == "time-accurate" else "checkpointed"

    @property
    def checkpoint_count(self) -> int:
        """``checkpoints``, or its default for the model."""
        return self.steps_limit if self.checkpoints is None else self.checkpoints

    @property
    def event_names(self) -> tuple[str, ...]:
        """The terminating events, in the order of the solution's event mask."""
        names = ("ground",) + (("catch",) if self.catch else ())
        return names + (("spin lost",) if self.model == "averaged" else ())


class FlightParameters(eqx.Module):
    """Everything the vector fields need, precomputed once per flight."""

    elements: object
    load_matrices: object
    disk_geometry: object
    airfoil: object
    mass: Float[Array, ""]
    inertia: Float[Array, "3 3"]
    inertia_inv: Float[Array, "3 3"]
    wind: object
    air_density: Float[Array, ""]
    gravity: Float[Array, ""]
    catch_point: Float[Array, "3"]  # for the catch event
    abs_eps: float = eqx.field(static=True)
    # Optional extra moment about the CG, earth frame: ``f(t, state) -> (3,)`` N m (tests
    # apply a gravity-top torque with it).
    external_moment: object = eqx.field(static=True, default=None)


def flight_parameters(design, throw, options) -> FlightParameters:
    props = design.mass_properties()
    elements = design.elements(options.n_per_blade)
    return FlightParameters(
        elements=elements,
        load_matrices=load_matrices(elements),
        disk_geometry=disk_geometry(elements, design.airfoil),
        airfoil=design.airfoil,
        mass=props.mass,
        inertia=props.inertia,
        inertia_inv=jnp.linalg.inv(props.inertia),
        wind=throw.wind,
        air_density=options.air_density,
        gravity=options.gravity,
        catch_point=options.catch_point,
        abs_eps=options.abs_eps,
    )


def _gravity(p):
    return jnp.stack([0.0 * p.gravity, 0.0 * p.gravity, -p.gravity])


def rigid_body_field(t, y: RigidBodyState, p: FlightParameters) -> RigidBodyState:
    """Time-accurate 6DOF vector field."""
    q = y.quaternion / jnp.linalg.norm(y.quaternion)
    body_to_earth = rotations.quat_to_matrix(q)
    air_velocity_b = body_to_earth.T @ (y.velocity - p.wind.at(y.position[2]))
    force_b, moment_b = total_loads(
        p.load_matrices, p.airfoil, air_velocity_b, y.omega, p.air_density, p.abs_eps
    )
    if p.external_moment is not None:
        moment_b = moment_b + body_to_earth.T @ p.external_moment(t, y)
    omega_dot = p.inertia_inv @ (moment_b - jnp.cross(y.omega, p.inertia @ y.omega))
    drift = jnp.dot(y.quaternion, y.quaternion) - 1.0
    return RigidBodyState(
        position=y.velocity,
        velocity=body_to_earth @ force_b / p.mass + _gravity(p),
        quaternion=rotations.quat_derivative(q, y.omega) - drift * y.quaternion,
        omega=omega_dot,
    )


class GyroState(eqx.Module):
    """State of the spin-averaged model (earth frame, SI)."""

    position: Float[Array, "3"]
    velocity: Float[Array, "3"]
    axis: Float[Array, "3"]  # spin axis b3, unit
    spin: Float[Array, ""]  # rate about the axis, rad/s (negative: clockwise)
    azimuth: Float[Array, ""]  # Euler psi, for output only


def disk_frame(axis, air_velocity):
    """Unit spin axis ``d3``, in-plane flight direction ``d1``, ``d2 = d3 x d1``, the
    in-plane air speed and the upflow ``-v . d3`` (see `boomerang_jax.averaging`)."""
    d3 = axis / jnp.linalg.norm(axis)
    upflow = -jnp.dot(air_velocity, d3)
    in_plane = air_velocity + upflow * d3
    speed = jnp.sqrt(jnp.dot(in_plane, in_plane) + 1e-18)
    d1 = in_plane / speed
    return d1, jnp.cross(d3, d1), d3, speed, upflow


def _precession_rate(d3, d3_dot):
    """phi_dot of the node from the spin axis and its rate (0 when theta = 0)."""
    sin2 = d3[0] ** 2 + d3[1] ** 2
    regular = sin2 > 1e-12
    return jnp.where(
        regular, (d3[0] * d3_dot[1] - d3[1] * d3_dot[0]) / jnp.where(regular, sin2, 1.0), 0.0
    )


def gyroscope_field(t, y: GyroState, p: FlightParameters) -> GyroState:
    """Spin-averaged vector field (Sec. III gyroscope driven by revolution-averaged BET).

    A precessing disk turns about an in-plane axis at ``w = d3 x d(d3)/dt``, and that
    rate changes the loads (aerodynamic damping of the precession). ``w`` and the
    precession are found together: with ``M_perp(w) ~ M_perp(0) + J w`` (J by forward-mode
    autodiff), ``w = S M_perp(w) / (I33 omega)`` (``S`` turns d1 into d2) is a 2x2 linear
    solve.
    """
    d1, d2, d3, speed, upflow = disk_frame(y.axis, y.velocity - p.wind.at(y.position[2]))
    spin_inertia = p.inertia[2, 2]
    moments = element_moments(p.disk_geometry, speed, y.spin)  # the costly, rate-free part

    def loads(rate):
        return loads_from_moments(p.disk_geometry, moments, upflow, p.air_density, rate)

    moment_0, linear = jax.linearize(lambda rate: loads(rate).moment[:2], jnp.zeros(2))
    jacobian = jax.vmap(linear, out_axes=1)(jnp.eye(2))
    # (I33 omega 1 - S J) w = S M_perp(0) with S = [[0, -1], [1, 0]], solved explicitly
    # (a LAPACK call per evaluation cost more than the rest of the 2x2 algebra).
    h = spin_inertia * y.spin
    a11, a12 = h + jacobian[1, 0], jacobian[1, 1]
    a21, a22 = -jacobian[0, 0], h - jacobian[0, 1]
    r1, r2 = -moment_0[1], moment_0[0]
    det = a11 * a22 - a12 * a21
    rate = jnp.stack([r1 * a22 - a12 * r2, a11 * r2 - a21 * r1]) / det
    averaged = loads(rate)
    f, m = averaged.force, averaged.moment
    force = f[0] * d1 + f[1] * d2 + f[2] * d3
    moment = m[0] * d1 + m[1] * d2 + m[2] * d3
    axial = jnp.dot(moment, d3)
    axis_dot = (moment - axial * d3) / h
    axis_dot = axis_dot - (jnp.dot(y.axis, y.axis) - 1.0) * y.axis
    phi_dot = _precession_rate(d3, axis_dot)
    return GyroState(
        position=y.velocity,
        velocity=force / p.mass + _gravity(p),
        axis=axis_dot,
        spin=axial / spin_inertia,
        azimuth=y.spin - phi_dot * d3[2],
    )


def initial_state(throw, model: str):
    """The model's state at release."""
    release = throw.release_state()
    if model == "time-accurate":
        return release
    body_to_earth = rotations.quat_to_matrix(release.quaternion)
    _, _, psi = rotations.euler_from_matrix(body_to_earth.T)
    return GyroState(
        position=release.position,
        velocity=release.velocity,
        axis=body_to_earth[:, 2],
        spin=release.omega[2],
        azimuth=psi,
    )


def flat_problem(throw, model: str):
    """The model's vector field and release state on one flat vector: ``(term, y0,
    unravel)``, ``unravel`` turning a flat state back into the model's state pytree
    (`RigidBodyState` or `GyroState`). The solvers work on the flat vector: per-leaf
    bookkeeping (stage sums, error norm, step selection, interpolation, checkpoints) made
    the time-accurate solve slower with the state as a pytree of four arrays (README,
    Speed)."""
    field = rigid_body_field if model == "time-accurate" else gyroscope_field
    y0, unravel = ravel_pytree(initial_state(throw, model))

    def flat_field(t, y, args):
        return ravel_pytree(field(t, unravel(y), args))[0]

    return dfx.ODETerm(flat_field), y0, unravel


def _event_conditions(options, unravel):
    """The terminating events' condition functions (``args``: `FlightParameters`), in the
    order of `SimulationOptions.event_names`."""

    def ground(t, y, args, **kwargs):
        return jnp.where(t > options.ground_arm_time, unravel(y).position[2], 1.0)

    def catch(t, y, args, **kwargs):
        gap = jnp.linalg.norm(unravel(y).position - args.catch_point) - options.catch_radius
        return jnp.where(t > options.catch_arm_time, gap, 1.0)

    def spin_lost(t, y, args, **kwargs):
        return jnp.abs(unravel(y).spin) - options.min_spin

    conditions = {"ground": ground, "catch": catch, "spin lost": spin_lost}
    return tuple(conditions[name] for name in options.event_names)


EVENT_ROOT_FINDER = optx.Newton(rtol=1e-10, atol=1e-10)


# Both models' flat states start with the CG position and velocity (earth, SI); the
# nodes keep those alone for the time-accurate model (thousands of steps) and the whole
# state for the averaged one (its validity is checked along the flight).
OBSERVED = 6


def node_size(model: str, y0) -> int:
    """How many leading components of the flat state are kept at the solver's nodes."""
    return OBSERVED if model == "time-accurate" else y0.shape[0]


class Solution(eqx.Module):
    """Raw solver output: states on the save grid (``inf`` after the flight ends), the
    states over the first revolutions (for the launch curvature), the CG position and
    velocity at release and at the end of every accepted step (the solution's own nodes:
    ``inf`` after the last, which is the end point) and the state at the end."""

    grid_times: Float[Array, " n"]
    grid_states: object
    launch_times: Float[Array, " m"]
    launch_states: object
    step_times: Float[Array, " k"]
    step_position: Float[Array, "k 3"]
    step_velocity: Float[Array, "k 3"]
    step_states: object  # the whole state at the nodes (averaged model), else None
    end_time: Float[Array, ""]
    end_state: object
    event_mask: object
    result: object
    steps: Float[Array, ""]


def solve(
    design, throw, options: SimulationOptions, params: FlightParameters | None = None
) -> Solution:
    """Integrate one flight of ``design`` thrown as ``throw`` (no validation, traceable)."""
    if params is None:
        params = flight_parameters(design, throw, options)
    term, y0, unravel = flat_problem(throw, options.model)
    grid = np.linspace(0.0, options.t_max, options.save_count)
    period = 2.0 * jnp.pi / throw.spin
    n_launch = options.launch_count
    # Midpoints of equal intervals over whole revolutions: the mean over the window.
    launch = period * options.launch_revolutions * (jnp.arange(n_launch) + 0.5) / n_launch
    kept = node_size(options.model, y0)
    solver = (UNROLLED if options.unrolled else SOLVERS)[options.solver]()
    dt0 = 1e-3 if options.model == "averaged" else 1e-4
    # The plain I controller: a PI controller (pcoeff 0.3, icoeff 0.4) took 13% fewer
    # steps but its finite differences strayed 0.4% from the gradients.
    controller = dfx.PIDController(rtol=options.rtol, atol=options.atol)
    conditions = _event_conditions(options, unravel)
    if options.adjoint_method == "replay":
        solve_replayed = adjoint.replay_solver(
            term, solver, SOLVERS[options.solver].tableau, t_max=options.t_max, dt0=dt0,
            controller=controller, conditions=conditions, root_finder=EVENT_ROOT_FINDER,
            max_steps=options.steps_limit, fixed_ts=(grid,), step_size=kept,
        )  # fmt: skip
        out = solve_replayed(params, y0, (launch,))
        end_time, end_y, event_mask = out.end_time, out.end_state, out.event_mask
        # As diffrax reports them: inf for the times after the end.
        grid_ts, launch_ts = (jnp.where(ts <= end_time, ts, jnp.inf) for ts in (grid, launch))
        (grid_ys,), (launch_ys,) = out.fixed_ys, out.moving_ys
        result, steps = out.result, out.steps
        step_ts, step_ys = out.step_ts, out.step_ys
    else:
        if options.adjoint_method == "forward":
            adjoint_ = dfx.ForwardMode()
        else:
            adjoint_ = dfx.RecursiveCheckpointAdjoint(checkpoints=options.checkpoint_count)
        saveat = dfx.SaveAt(
            subs=[
                dfx.SubSaveAt(ts=grid),
                dfx.SubSaveAt(ts=launch),
                dfx.SubSaveAt(steps=True, fn=lambda t, y, args: y[:kept]),
                dfx.SubSaveAt(t1=True),
            ]
        )
        sol = dfx.diffeqsolve(
            term, solver, t0=0.0, t1=options.t_max, dt0=dt0, y0=y0, args=params,
            saveat=saveat, stepsize_controller=controller,
            event=dfx.Event(conditions, root_finder=EVENT_ROOT_FINDER),
            max_steps=options.steps_limit, adjoint=adjoint_, throw=False,
        )  # fmt: skip
        (grid_ts, launch_ts, step_ts, end_ts) = sol.ts
        (grid_ys, launch_ys, step_ys, end_ys) = sol.ys
        end_time, end_y, event_mask = end_ts[-1], end_ys[-1], sol.event_mask
        result, steps = sol.result, sol.stats["num_steps"]
    # The release point is the first node and the end point the last (at the event time,
    # differentiable through the root finder); the other nodes' times are the step-size
    # controller's (not differentiated, as in diffrax).
    accepted = jnp.sum(jnp.isfinite(step_ts))
    is_end = jnp.arange(step_ts.shape[0]) == jnp.maximum(accepted - 1, 0)
    step_ts = jnp.where(is_end, end_time, jax.lax.stop_gradient(step_ts))
    step_ys = jnp.where(is_end[:, None], end_y[:kept], step_ys)
    step_ts = jnp.concatenate([jnp.zeros(1, dtype=step_ts.dtype), step_ts])
    step_ys = jnp.concatenate([y0[None, :kept], step_ys])
    return Solution(
        grid_times=grid_ts,
        grid_states=jax.vmap(unravel)(grid_ys),
        launch_times=launch_ts,
        launch_states=jax.vmap(unravel)(launch_ys),
        step_times=step_ts,
        step_position=step_ys[:, :3],
        step_velocity=step_ys[:, 3:OBSERVED],
        step_states=jax.vmap(unravel)(step_ys) if kept == y0.shape[0] else None,
        end_time=end_time,
        end_state=unravel(end_y),
        event_mask=event_mask,
        result=result,
        steps=steps,
    )
