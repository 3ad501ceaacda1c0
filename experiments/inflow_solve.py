"""Does the quasi-steady inflow solve converge along real flights? The evidence for
`boomerang_jax.inflow.quasi_steady`'s method and its `NEWTON_STEPS`.

    python experiments/inflow_solve.py               # 64 throws, about 2 minutes
    python experiments/inflow_solve.py --throws 16 --json out.json

The sport boomerang's 73 deg throw (`benchmark.sport_throw`), scattered by
`realistic_scatter` (key 3), is flown in the time-accurate model with quasi-steady
Pitt-Peters inflow and the section pitching moment. At every state on the save grids
the inputs of the inflow solve (the loads at zero inflow ``Q0``, their response ``B``,
the in-plane speed and the upflow) are taken, and each solver below solves them. A
state counts as unconverged where the residual of ``rho A v = L V^-1 (Q0 - B v)``
exceeds 1e-8 of the thrust. The rows:

- the shipped solve (``quasi_steady``: Newton steps on each side of the kink at
  ``lambda = 0``) at 3 to 8 steps;
- the solve it replaced: the closed form with ``L V^-1`` frozen at momentum theory's
  estimate, then 3 Newton steps on the whole system across the kink (written out here).

It also counts, where both converge, the states at which the two take different roots.
"""

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax import inflow as inf  # noqa: E402
from boomerang_jax import integrate as ig  # noqa: E402
from boomerang_jax import montecarlo as mc  # noqa: E402
from boomerang_jax import rotations  # noqa: E402
from boomerang_jax.aero import onset  # noqa: E402
from boomerang_jax.options import SimulationOptions  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import benchmark  # noqa: E402

TOLERANCE = 1e-8  # residual over the thrust


def solve_inputs(n_throws: int):
    """The inflow solve's inputs at every saved state of ``n_throws`` scattered throws."""
    design, throw, _ = benchmark.sport_throw()
    model = bj.TimeAccurate(inflow="pitt-peters", pitching_moment=True)
    options = SimulationOptions(model=model)
    samples = mc.realistic_scatter(throw, design).sample(jax.random.key(3), n_throws)
    samples = jax.tree_util.tree_map(np.asarray, samples)
    fly = jax.jit(jax.vmap(lambda x: ig.solve(design, mc.throw_at(throw, design, x), options)))
    solution = fly(samples)
    params = ig.flight_parameters(design, throw, options)
    times = np.asarray(solution.grid_times).ravel()
    kept = np.isfinite(times)
    states = jax.tree_util.tree_map(
        lambda x: np.asarray(x).reshape((-1,) + x.shape[2:])[kept], solution.grid_states
    )

    def inputs(y):
        q = y.quaternion / jnp.linalg.norm(y.quaternion)
        air = rotations.quat_to_matrix(q).T @ (y.velocity - params.wind.at(y.position[2]))
        v_n, v_z = onset(params.loads.matrices, air, y.omega)
        speed, modes = model._wake(params.loads, air)
        weight = params.air_density * params.loads.matrices.scale
        normal, slope = jax.jvp(lambda u: model.section(params, v_n, u)[0], (v_z,),
                                (jnp.ones_like(v_z),))  # fmt: skip
        loads = jnp.sum(modes * (weight * normal), axis=-1)
        stiffness = jnp.sum(modes[:, None] * modes[None] * (weight * slope), axis=-1)
        return loads, stiffness, speed, -air[2]

    return jax.jit(jax.vmap(inputs))(states), params.air_density, params.loads.disk


def replaced_solve(loads, b, speed, upflow, density, disk, steps=3):
    """The solve before this one: the frozen closed form, then Newton on the whole
    system with ``L`` taking the wake's side from the sign of ``lambda``."""
    ra = density * disk.momentum_area
    eye = jnp.eye(3)

    def gain(v0):
        return inf.gain_matrix("pitt-peters", v0, speed, upflow)

    hover = jnp.sqrt(jnp.abs(loads[0]) / (2.0 * ra))
    v0 = loads[0] / (2.0 * ra * jnp.sqrt(speed**2 + upflow**2 + hover**2 + 1e-24) + b[0, 0])
    g = gain(v0)
    v = jnp.linalg.solve(ra * eye + g @ b, g @ loads)
    for _ in range(steps):
        g, slope = jax.jvp(gain, (v[0],), (1.0,))
        rest = loads - b @ v
        jacobian = ra * eye + g @ b - (slope @ rest)[:, None] * eye[0]
        v = v - jnp.linalg.solve(jacobian, ra * v - g @ rest)
    return v


def relative_residual(v, loads, b, speed, upflow, density, disk):
    ra = density * disk.momentum_area
    gain = inf.gain_matrix("pitt-peters", v[0], speed, upflow)
    return jnp.linalg.norm(ra * v - gain @ (loads - b @ v)) / (jnp.abs(loads[0]) + 1e-9)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throws", type=int, default=64)
    parser.add_argument("--json", type=Path, default=None, help="write the counts here")
    args = parser.parse_args()
    (loads, b, speed, upflow), density, disk = solve_inputs(args.throws)
    n = int(speed.shape[0])
    slow = int(np.sum(np.asarray(speed) < 1.0))
    print(f"{n} states of {args.throws} throws ({slow} with in-plane speed under 1 m/s)")

    def measure(solver):
        v = jax.jit(jax.vmap(lambda *x: solver(*x, density, disk)))(loads, b, speed, upflow)
        r = jax.vmap(lambda v, *x: relative_residual(v, *x, density, disk))(
            v, loads, b, speed, upflow
        )
        return np.asarray(v), np.asarray(r)

    rows, shipped = {}, None
    default = inf.NEWTON_STEPS
    for steps in range(3, 9):
        inf.NEWTON_STEPS = steps
        try:
            v, r = measure(lambda *x: inf.quasi_steady("pitt-peters", *x))
        finally:
            inf.NEWTON_STEPS = default
        rows[f"quasi_steady, {steps} steps"] = int(np.sum(~(r <= TOLERANCE)))
        if steps == default:
            shipped = (v, r)
    old_v, old_r = measure(replaced_solve)
    rows["replaced solve, 3 steps"] = int(np.sum(~(old_r <= TOLERANCE)))
    print(f"\n| solver | states unconverged (residual > {TOLERANCE:g} of the thrust) |")
    print("| --- | --- |")
    for name, count in rows.items():
        print(f"| {name} | {count} of {n} ({100 * count / n:.3f}%) |")
    v, r = shipped
    both = (r <= TOLERANCE) & (old_r <= TOLERANCE)
    differ = int(np.sum(both & (np.max(np.abs(v - old_v), axis=1) > 1e-8)))
    print(f"\nWhere both converge ({int(both.sum())} states), they take different roots at "
          f"{differ}.")  # fmt: skip
    if args.json:
        out = {"states": n, "throws": args.throws, "unconverged": rows,
               "different_roots_where_both_converge": differ}  # fmt: skip
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
