"""Prototype: a replay adjoint for the time-accurate solve, against diffrax's.

    python experiments/replay_adjoint.py

Reverse mode through `diffrax.RecursiveCheckpointAdjoint` differentiates diffrax's whole
loop (carry, step-size bookkeeping, nested stage loop): about 40-60 us per step here,
where one written-out Dopri5 step costs 3 us. A replay adjoint records the accepted steps
in the forward solve and, backward, runs the VJP of each step map
``y_{i+1} = Phi(y_i, t_i, t_{i+1}, p)`` with the step sizes held fixed (as diffrax holds
them: its step-size controller is under ``stop_gradient``), so the two gradients must
agree to rounding.

The prototype covers the state at a fixed end time only (no saved points, no event):
enough to measure the cost, not a library adjoint. It prints the largest relative
difference between the two gradients (w.r.t. every flight parameter and the release
state) and the times of forward, diffrax gradient and replay gradient (medians after
compilation).
"""

import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import diffrax as dfx  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from jax.flatten_util import ravel_pytree  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax import simulate as sim  # noqa: E402
from boomerang_jax import solvers  # noqa: E402
from boomerang_jax.throw import paper_throw  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from benchmark import median_time  # noqa: E402

END_TIME = 2.9  # s, just before the paper's throw lands
MAX_STEPS = 16384


def main():
    design = bj.load_design("vassberg_v")
    throw = paper_throw(design)
    params = sim.flight_parameters(design, throw, sim.SimulationOptions())
    term, y0, _ = sim.flat_problem(throw, "time-accurate")
    dynamic, static = eqx.partition(params, eqx.is_inexact_array)
    p0, unravel_params = ravel_pytree(dynamic)
    build = lambda p: eqx.combine(unravel_params(p), static)  # noqa: E731
    solver = solvers.Dopri5()

    def solve(p, y, saveat):
        return dfx.diffeqsolve(
            term, solver, 0.0, END_TIME, 1e-4, y, build(p), saveat=saveat,
            stepsize_controller=dfx.PIDController(rtol=1e-6, atol=1e-6), max_steps=MAX_STEPS,
            adjoint=dfx.RecursiveCheckpointAdjoint(checkpoints=MAX_STEPS), throw=False,
        )  # fmt: skip

    def step(y, t0, t1, p):
        args = build(p)
        return solver.step(term, t0, t1, y, args, term.vf(t0, y, args), False)[0]

    @jax.custom_vjp
    def end_state(p, y):
        return solve(p, y, dfx.SaveAt(t1=True)).ys[-1]

    def end_state_forward(p, y):
        sol = solve(p, y, dfx.SaveAt(steps=True))
        n = sol.stats["num_accepted_steps"]
        times = jnp.concatenate([jnp.zeros(1), sol.ts])  # step boundaries
        states = jnp.concatenate([y[None], sol.ys])
        return states[n], (p, times, states, n)

    def end_state_backward(residuals, cotangent):
        p, times, states, n = residuals

        def body(j, carry):
            y_bar, p_bar = carry
            i = n - 1 - j
            _, pullback = jax.vjp(lambda y, q: step(y, times[i], times[i + 1], q), states[i], p)
            dy, dp = pullback(y_bar)
            return dy, p_bar + dp

        y_bar, p_bar = jax.lax.fori_loop(0, n, body, (cotangent, jnp.zeros_like(p)))
        return p_bar, y_bar

    end_state.defvjp(end_state_forward, end_state_backward)

    def objective_diffrax(p, y):
        return jnp.sum(solve(p, y, dfx.SaveAt(t1=True)).ys[-1][:2] ** 2)

    def objective_replay(p, y):
        return jnp.sum(end_state(p, y)[:2] ** 2)

    forward = jax.jit(objective_diffrax)
    grad_diffrax = jax.jit(jax.grad(objective_diffrax, argnums=(0, 1)))
    grad_replay = jax.jit(jax.grad(objective_replay, argnums=(0, 1)))
    for f in (forward, grad_diffrax, grad_replay):
        jax.block_until_ready(f(p0, y0))
    worst = max(
        float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(a)))
        for a, b in zip(grad_diffrax(p0, y0), grad_replay(p0, y0), strict=True)
    )
    t_forward = median_time(lambda: forward(p0, y0), 15)
    t_diffrax = median_time(lambda: grad_diffrax(p0, y0), 7)
    t_replay = median_time(lambda: grad_replay(p0, y0), 7)
    print(f"gradients w.r.t. {p0.size} flight parameters and the 13 release-state numbers")
    print(f"largest relative difference, replay vs diffrax: {worst:.1e}")
    print(f"forward solve            {t_forward * 1e3:7.2f} ms")
    print(f"diffrax gradient         {t_diffrax * 1e3:7.2f} ms ({t_diffrax / t_forward:.1f}x)")
    print(f"replay gradient          {t_replay * 1e3:7.2f} ms ({t_replay / t_forward:.1f}x)")


if __name__ == "__main__":
    main()
