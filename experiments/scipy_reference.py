"""An independent NumPy + SciPy implementation of the time-accurate BET-6DOF model.

Two uses: a speed benchmark for `boomerang_jax.integrate.solve` and a correctness
cross-check of it. The library is used only to build the inputs (blade elements, mass
properties, release state) as plain NumPy arrays (`reference_inputs`); the vector field
(`rhs`) is written from scratch in NumPy from the model's definition, not from the
library's code path (no `load_basis`/`section_load_polynomial`):

- state ``y = [position (3), velocity (3), quaternion (4, w x y z, body-to-earth),
  omega (3, body)]``, earth frame with i3 up;
- per element ``v = v_cg,b + omega x p`` (air velocity of the element, body frame),
  ``V_n = v . t`` and ``V_z = -v . b3``;
- ``|V_n| ~ sqrt(V_n^2 + eps^2)``, ``sgn V_n ~ V_n / sqrt(V_n^2 + eps^2)``;
- loads per unit span ``(rho c / 2) [C_l0 V_n^2 + (C_la + C_d0) |V_n| (V_z + tau V_n)]``
  along b3 and ``(rho c / 2) [C_l0 V_n (V_z + tau V_n) - C_d0 V_n |V_n|
  - k (V_z + tau V_n)^2 sgn V_n]`` along t, times the element width;
- ``dv/dt = R F / m + (0, 0, -g)``, ``omega_dot = I^-1 (M - omega x I omega)``,
  ``dq/dt = q * (0, omega) / 2 - (|q|^2 - 1) q`` (q normalised in the first term).

Note on the smoothing. The library expands the in-plane term ``-k (V_z + tau V_n)^2
sgn V_n`` on its five basis functions using ``V_n sgn V_n = |V_n|`` and ``V_n^2 sgn V_n
= V_n |V_n|``, which hold exactly only for ``abs_eps = 0``. With ``abs_eps > 0`` the
two forms differ by ``k eps^2 (2 tau V_z + tau^2 V_n) / sqrt(V_n^2 + eps^2)`` (a
twisted section with induced drag only). This file evaluates the formula as written
above by default; ``inputs.library_basis = True`` switches to the library's expansion
so the two implementations can be compared term for term.

Run from the repository root::

    python experiments/scipy_reference.py
"""

import dataclasses
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402


@dataclasses.dataclass
class ReferenceInputs:
    """Everything `rhs` needs, as plain NumPy arrays and floats (SI)."""

    position: np.ndarray  # (n, 3) element positions from the CG, body frame, m
    chord_dir: np.ndarray  # (n, 3) unit chordwise vectors t (leading edge first)
    chord: np.ndarray  # (n,) m
    width: np.ndarray  # (n,) spanwise quadrature weights, m
    twist: np.ndarray  # (n,) rad
    cl0: float
    cl_alpha: float
    cd0: float
    cd_alpha2: float
    mass: float
    inertia: np.ndarray  # (3, 3), body frame about the CG
    inertia_inv: np.ndarray  # (3, 3)
    wind: np.ndarray  # (3,) uniform wind velocity, earth frame
    air_density: float
    gravity: float
    abs_eps: float
    y0: np.ndarray  # (13,) [position, velocity, quaternion, omega] at release
    ground_arm_time: float
    t_max: float
    library_basis: bool = False  # see the module docstring ("Note on the smoothing")
    kinematics: np.ndarray = dataclasses.field(init=False, repr=False)  # (2n, 6)
    loading: np.ndarray = dataclasses.field(init=False, repr=False)  # (6, 2n)

    def __post_init__(self):
        """The element kinematics and load summation as two constant matrices.

        ``[V_n; V_z] = kinematics @ [vel_b; omega]`` since ``(omega x p) . t =
        omega . (p x t)`` and ``V_z = -(vel_b,z + omega_x p_y - omega_y p_x)``;
        ``[F; M] = loading @ [l_t; l_z]`` (loads per unit span over ``rho c / 2``) since
        ``f = (rho c w / 2) (l_t t + l_z b3)`` and ``p x b3 = (p_y, -p_x, 0)``.
        `body_loads_direct` is the same model written element by element.
        """
        p, t = self.position, self.chord_dir
        n = p.shape[0]
        p_cross_t = _cross(p, t)
        p_cross_b3 = np.stack([p[:, 1], -p[:, 0], np.zeros(n)], axis=-1)
        upflow = np.zeros((n, 6))
        upflow[:, 2] = -1.0
        upflow[:, 3:] = -p_cross_b3
        self.kinematics = np.block([[t, p_cross_t], [upflow]])
        scale = 0.5 * self.air_density * self.chord * self.width
        b3 = np.tile([0.0, 0.0, 1.0], (n, 1))
        self.loading = np.block([[t.T, b3.T], [p_cross_t.T, p_cross_b3.T]]) * np.concatenate(
            [scale, scale]
        )


def reference_inputs(design, throw, options) -> ReferenceInputs:
    """Plain-NumPy inputs for `rhs`, built with the library's own preprocessing.

    Only a uniform wind is supported (the power-law profile is not reimplemented).
    """
    from boomerang_jax import integrate

    if throw.wind.profile != "uniform":
        raise ValueError(
            f"wind profile {throw.wind.profile!r} is not supported here (uniform only)"
        )
    params = integrate.flight_parameters(design, throw, options)
    el = design.elements(options.n_per_blade)
    release = throw.release_state()
    airfoil = design.airfoil
    inertia = np.asarray(params.inertia, dtype=float)
    y0 = np.concatenate(
        [
            np.asarray(release.position, dtype=float),
            np.asarray(release.velocity, dtype=float),
            np.asarray(release.quaternion, dtype=float),
            np.asarray(release.omega, dtype=float),
        ]
    )
    return ReferenceInputs(
        position=np.asarray(el.position, dtype=float).reshape(-1, 3),
        chord_dir=np.asarray(el.chord_dir, dtype=float).reshape(-1, 3),
        chord=np.asarray(el.chord, dtype=float).reshape(-1),
        width=np.asarray(el.width, dtype=float).reshape(-1),
        twist=np.asarray(el.twist, dtype=float).reshape(-1),
        cl0=float(airfoil.cl0),
        cl_alpha=float(airfoil.cl_alpha),
        cd0=float(airfoil.cd0),
        cd_alpha2=float(airfoil.cd_alpha2),
        mass=float(params.mass),
        inertia=inertia,
        inertia_inv=np.linalg.inv(inertia),
        wind=np.asarray(throw.wind.velocity, dtype=float),
        air_density=float(params.air_density),
        gravity=float(params.gravity),
        abs_eps=float(params.abs_eps),
        y0=y0,
        ground_arm_time=float(options.ground_arm_time),
        t_max=float(options.t_max),
    )


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Body-to-earth rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _cross(a, b):
    """``a x b`` for (..., 3) arrays, written out (`np.cross` has a large per-call
    overhead on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def section_loads(v_n, v_z, inputs: ReferenceInputs):
    """Normal (+b3) and in-plane (+t) loads per unit span divided by ``rho c / 2``."""
    eps = inputs.abs_eps
    tau = inputs.twist
    if eps > 0:
        abs_vn = np.sqrt(v_n * v_n + eps * eps)
        sgn_vn = v_n / abs_vn
    else:
        abs_vn, sgn_vn = np.abs(v_n), np.sign(v_n)
    upflow = v_z + tau * v_n  # the section's upflow, twist included
    cl0, cd0, k = inputs.cl0, inputs.cd0, inputs.cd_alpha2
    normal = cl0 * v_n * v_n + (inputs.cl_alpha + cd0) * abs_vn * upflow
    if inputs.library_basis:
        # (V_z + tau V_n)^2 sgn V_n expanded with V_n sgn = |V_n|, V_n^2 sgn = V_n |V_n|.
        induced = v_z * v_z * sgn_vn + 2 * tau * v_z * abs_vn + tau * tau * v_n * abs_vn
    else:
        induced = upflow * upflow * sgn_vn
    inplane = cl0 * v_n * upflow - cd0 * v_n * abs_vn - k * induced
    return normal, inplane


def body_loads_direct(vel_b, omega_b, inputs: ReferenceInputs):
    """Total aerodynamic force and moment about the CG, body frame, element by element
    (the definition; `body_loads` is the same with precomputed matrices)."""
    p, t = inputs.position, inputs.chord_dir
    v = vel_b + _cross(omega_b, p)  # (n, 3) air velocity of each element
    v_n = np.einsum("ij,ij->i", v, t)
    v_z = -v[:, 2]
    normal, inplane = section_loads(v_n, v_z, inputs)
    scale = 0.5 * inputs.air_density * inputs.chord * inputs.width
    force = (scale * inplane)[:, None] * t
    force[:, 2] += scale * normal
    return force.sum(axis=0), _cross(p, force).sum(axis=0)


def body_loads(vel_b, omega_b, inputs: ReferenceInputs):
    """Total aerodynamic force and moment about the CG, body frame (fast form)."""
    n = inputs.chord.shape[0]
    speeds = inputs.kinematics @ np.concatenate([vel_b, omega_b])
    normal, inplane = section_loads(speeds[:n], speeds[n:], inputs)
    loads = inputs.loading @ np.concatenate([inplane, normal])
    return loads[:3], loads[3:]


def rhs(t, y, inputs: ReferenceInputs) -> np.ndarray:
    """Time-accurate 6DOF vector field, flat 13-vector in and out."""
    velocity, quat, omega = y[3:6], y[6:10], y[10:13]
    q = quat / np.sqrt(quat @ quat)
    body_to_earth = quaternion_matrix(q)
    vel_b = body_to_earth.T @ (velocity - inputs.wind)
    force_b, moment_b = body_loads(vel_b, omega, inputs)
    inertia = inputs.inertia
    h = inertia @ omega
    gyro = np.array(
        [
            omega[1] * h[2] - omega[2] * h[1],
            omega[2] * h[0] - omega[0] * h[2],
            omega[0] * h[1] - omega[1] * h[0],
        ]
    )
    omega_dot = inputs.inertia_inv @ (moment_b - gyro)
    accel = body_to_earth @ force_b / inputs.mass
    accel[2] -= inputs.gravity
    w, x, yq, z = q
    o1, o2, o3 = omega
    q_dot = 0.5 * np.array(
        [
            -x * o1 - yq * o2 - z * o3,
            w * o1 + yq * o3 - z * o2,
            w * o2 + z * o1 - x * o3,
            w * o3 + x * o2 - yq * o1,
        ]
    )
    q_dot -= (quat @ quat - 1.0) * quat
    out = np.empty(13)
    out[0:3] = velocity
    out[3:6] = accel
    out[6:10] = q_dot
    out[10:13] = omega_dot
    return out


@dataclasses.dataclass
class ScipyFlight:
    """Result of `simulate_scipy`."""

    flight_time: float  # landing time, or t_max if the boomerang did not land
    final_state: np.ndarray  # (13,) at flight_time
    landed: bool
    nfev: int
    t: np.ndarray  # accepted step times
    y: np.ndarray  # (13, n_steps) states at those times
    solution: object  # the `scipy.integrate.OdeSolution` when dense output was asked
    status: int
    message: str


def simulate_scipy(
    inputs: ReferenceInputs,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    method: str = "RK45",
    dense_output: bool = False,
    first_step: float | None = 1e-4,
) -> ScipyFlight:
    """Integrate the flight with `scipy.integrate.solve_ivp` until the ground or t_max.

    The ground event is the CG height crossing zero downward, armed after
    ``inputs.ground_arm_time`` (before that the event function is a constant 1).
    """

    def ground(t, y, inputs):
        return y[2] if t > inputs.ground_arm_time else 1.0

    ground.terminal = True
    ground.direction = -1.0

    sol = solve_ivp(
        rhs,
        (0.0, inputs.t_max),
        inputs.y0,
        method=method,
        rtol=rtol,
        atol=atol,
        events=ground,
        args=(inputs,),
        dense_output=dense_output,
        first_step=first_step,
    )
    if sol.status < 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    landed = sol.status == 1 and len(sol.t_events[0]) > 0
    if landed:
        flight_time, final_state = float(sol.t_events[0][0]), sol.y_events[0][0]
    else:
        flight_time, final_state = float(sol.t[-1]), sol.y[:, -1]
    return ScipyFlight(
        flight_time=flight_time,
        final_state=np.array(final_state),
        landed=landed,
        nfev=int(sol.nfev),
        t=sol.t,
        y=sol.y,
        solution=sol.sol,
        status=int(sol.status),
        message=sol.message,
    )


def library_flight(design, throw, options):
    """The library's `integrate.solve` (jitted), its compile+run and run wall times."""
    import equinox as eqx

    from boomerang_jax import integrate

    solve = eqx.filter_jit(integrate.solve)
    start = time.perf_counter()
    sol = jax.block_until_ready(solve(design, throw, options))
    first = time.perf_counter() - start
    start = time.perf_counter()
    sol = jax.block_until_ready(solve(design, throw, options))
    second = time.perf_counter() - start
    return sol, first, second


def library_end_state(sol) -> np.ndarray:
    """The library's end state as a flat 13-vector."""
    e = sol.end_state
    return np.concatenate(
        [np.asarray(x, dtype=float) for x in (e.position, e.velocity, e.quaternion, e.omega)]
    )


def main():
    from boomerang_jax import SimulationOptions, load_design
    from boomerang_jax.throw import paper_throw

    design = load_design("vassberg_v")
    throw = paper_throw(design)
    options = SimulationOptions()
    inputs = reference_inputs(design, throw, options)
    print(f"elements: {inputs.position.shape[0]}, abs_eps = {inputs.abs_eps} m/s")

    y = inputs.y0
    vel_b, omega_b = quaternion_matrix(y[6:10]).T @ (y[3:6] - inputs.wind), y[10:13]
    fast, direct = body_loads(vel_b, omega_b, inputs), body_loads_direct(vel_b, omega_b, inputs)
    gap = max(np.max(np.abs(a - b)) for a, b in zip(fast, direct, strict=True))
    print(f"body_loads vs body_loads_direct at release: max |difference| {gap:.1e}")
    n_calls = 5000
    for name, f in [("rhs", lambda: rhs(0.0, y, inputs))] + [
        (g.__name__, lambda g=g: g(vel_b, omega_b, inputs)) for g in (body_loads, body_loads_direct)
    ]:
        f()
        start = time.perf_counter()
        for _ in range(n_calls):
            f()
        print(f"  {name}: {(time.perf_counter() - start) / n_calls * 1e6:.1f} us per call")

    start = time.perf_counter()
    flight = simulate_scipy(inputs, rtol=options.rtol, atol=options.atol)
    wall = time.perf_counter() - start
    x = flight.final_state
    print(
        f"SciPy RK45 (rtol={options.rtol:g}, atol={options.atol:g}): flight time "
        f"{flight.flight_time:.4f} s (landed: {flight.landed}), landing point "
        f"({x[0]:+.4f}, {x[1]:+.4f}, {x[2]:+.2e}) m, nfev {flight.nfev}, "
        f"steps {len(flight.t) - 1}, wall {wall:.2f} s"
    )

    sol, first, second = library_flight(design, throw, options)
    y_lib = library_end_state(sol)
    t_lib = float(sol.end_time)
    print(
        f"library {options.solver}: flight time {t_lib:.4f} s, landing point "
        f"({y_lib[0]:+.4f}, {y_lib[1]:+.4f}, {y_lib[2]:+.2e}) m, steps {int(sol.steps)}, "
        f"wall {first:.2f} s (compile + run), {second:.3f} s (run)"
    )
    print(
        f"difference (SciPy - library): flight time {flight.flight_time - t_lib:+.2e} s, "
        f"landing point {np.array2string(x[:3] - y_lib[:3], precision=3)} m, "
        f"|d| = {np.linalg.norm(x[:2] - y_lib[:2]):.3e} m"
    )

    # The same flight tightly, on both sides: the difference is then the model's.
    start = time.perf_counter()
    fine = simulate_scipy(inputs, rtol=1e-10, atol=1e-10, method="DOP853")
    wall_fine = time.perf_counter() - start
    xf = fine.final_state
    print(
        f"SciPy DOP853 (rtol=atol=1e-10): flight time {fine.flight_time:.6f} s, landing "
        f"({xf[0]:+.6f}, {xf[1]:+.6f}) m, nfev {fine.nfev}, wall {wall_fine:.2f} s"
    )
    print(
        f"  error of the default runs against it: SciPy "
        f"{flight.flight_time - fine.flight_time:+.2e} s, {np.linalg.norm(x[:2] - xf[:2]):.3e} m; "
        f"library {t_lib - fine.flight_time:+.2e} s, {np.linalg.norm(y_lib[:2] - xf[:2]):.3e} m"
    )
    tight = SimulationOptions(rtol=1e-10, atol=1e-10, max_steps=100_000)
    sol_fine, _, run_fine = library_flight(design, throw, tight)
    yf = library_end_state(sol_fine)
    t_fine = float(sol_fine.end_time)
    print(
        f"library {tight.solver} (rtol=atol=1e-10): flight time {t_fine:.6f} s, landing "
        f"({yf[0]:+.6f}, {yf[1]:+.6f}) m, steps {int(sol_fine.steps)}, run {run_fine:.2f} s"
    )
    print(
        f"  tight SciPy - tight library: flight time {fine.flight_time - t_fine:+.2e} s, "
        f"landing point {np.linalg.norm(xf[:2] - yf[:2]):.2e} m, velocity "
        f"{np.linalg.norm(xf[3:6] - yf[3:6]):.2e} m/s, omega "
        f"{np.linalg.norm(xf[10:13] - yf[10:13]):.2e} rad/s"
    )


if __name__ == "__main__":
    main()
