"""Study 3: a vmapped sweep of two design numbers (C_l0 and mass or density), with the
gradients of its outcomes. No optimiser."""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from boomerang_jax import objectives as obj
from boomerang_jax.design_io import load_design
from boomerang_jax.options import SimulationOptions
from boomerang_jax.parameters import DesignSpace, Variable
from boomerang_jax.trajectory import simulate

from .common import hand_throw, resolve_iterations

TITLES = ("Eqn 63 path radius (m)", "simulated path radius (m, circle fit)", "catch error (m)")


def sweep(design=None, n=15, out="out/sweep", *,
        iterations=None, stage_iterations=None, progress=True, units=None):  # fmt: skip
    """Study 3: Eqn 63's radius, the simulated path radius and the catch error of the
    paper's throw (from chest height) over a grid of C_l0 and mass (``mass`` scales
    Table II's mass and inertia; a design without an override sweeps density), all
    vmapped, with their gradients as arrows (``units`` is accepted for a common
    signature with the other studies: the sweep writes no design). No optimiser: ``iterations`` or
    ``stage_iterations`` given raise `DesignError` (`resolve_iterations`)."""
    from boomerang_jax.outputs import write_or_fall_back
    from boomerang_jax.plotting import write_json

    resolve_iterations("sweep", iterations, stage_iterations)
    design = load_design("vassberg_v") if design is None else design
    second = "mass" if design.mass_override is not None else "density"
    base = float(design.mass_override.mass) if second == "mass" else float(design.density)
    variables = (Variable("cl0", 0.05, 1.0), Variable(second, 0.4 * base, 1.6 * base))
    space = DesignSpace(variables, design, hand_throw(design))
    cl0 = np.linspace(0.1, 0.9, n)
    second_values = np.linspace(0.5 * base, 1.5 * base, n)
    grid = np.stack(np.meshgrid(cl0, second_values, indexing="xy"), -1).reshape(-1, 2)
    values, jacobians = _outcomes_and_gradients(space, grid)
    shape = (n, n)

    def write(place) -> dict:
        folder = place(Path(out))
        _plot(design.name, second, cl0, second_values, grid, values, jacobians, folder)
        summary = _summary(folder)
        write_json(summary, folder / "sweep.json")
        return summary

    def _summary(folder) -> dict:
        return {
            "study": "sweep",
            "design": design.name,
            "variables": ["cl0", second],
            "cl0": cl0.tolist(),
            second: second_values.tolist(),
            "eqn63_radius_m": values[:, 0].reshape(shape).tolist(),
            "track_radius_m": values[:, 1].reshape(shape).tolist(),
            "catch_error_m": values[:, 2].reshape(shape).tolist(),
            "gradients": {
                "d_track_radius": jacobians[:, 1, :].reshape(shape + (2,)).tolist(),
                "d_catch_error": jacobians[:, 2, :].reshape(shape + (2,)).tolist(),
            },
            "nan_gradients": int(np.sum(~np.isfinite(jacobians))),
            "json": str(folder / "sweep.json"),
        }

    return write_or_fall_back(write, "optimize")


def _outcomes_and_gradients(space: DesignSpace, grid: np.ndarray):
    """Eqn 63's radius, the fitted path radius and the catch error at each row of
    ``grid`` (the free numbers in their units) and their Jacobians there, vmapped, on
    the spin-averaged model. Returns NumPy ``(values (m, 3), jacobians (m, 3, 2))``."""
    options = SimulationOptions(model="averaged")

    def outcomes(values):
        d, t = space.build(space.unconstrained(values))
        flight = simulate(d, t, options)
        return jnp.stack([obj.theory_radius(d, t), obj.track_radius(flight), flight.catch_error])

    def with_gradients(values):
        return outcomes(values), jax.jacrev(outcomes)(values)

    values, jacobians = eqx.filter_jit(jax.vmap(with_gradients))(jnp.asarray(grid))
    return np.asarray(values), np.asarray(jacobians)


def _plot(name, second, cl0, second_values, grid, values, jacobians, out: Path):
    """Contours of the three outcomes over the grid, with descent-direction arrows."""
    from boomerang_jax.plotting import save_figure, subplots

    n = len(cl0)
    shape = (n, n)
    unit = 1.0 if second == "density" else 1000.0  # grams for mass
    x, y = cl0, second_values * unit
    fig, axes = subplots(1, 3, figsize=(16, 4.8))
    for k, ax in enumerate(axes):
        z = values[:, k].reshape(shape)
        levels = np.linspace(np.nanmin(z), np.nanpercentile(z, 98), 15)
        c = ax.contourf(x, y, z, levels=levels, extend="max", cmap="viridis")
        fig.colorbar(c, ax=ax)
        g = jacobians[:, k, :]
        # Arrows: minus the gradient (the descent direction), in axes scaled to the grid.
        gx = -g[:, 0] * (x[-1] - x[0])
        gy = -g[:, 1] * (second_values[-1] - second_values[0])
        norm = np.hypot(gx, gy) + 1e-30
        step = max(1, n // 8)
        sel = (np.arange(n * n).reshape(shape)[::step, ::step]).ravel()
        u, v = (gx / norm)[sel] * (x[-1] - x[0]), (gy / norm)[sel] * (y[-1] - y[0])
        ax.quiver(grid[sel, 0], grid[sel, 1] * unit, u, v, angles="xy", color="white", width=0.004)
        ax.set(xlabel="airfoil C_l0", ylabel="mass (g)" if second == "mass" else "density (kg/m^3)",
               title=TITLES[k])  # fmt: skip
    fig.suptitle(f"{name}: sweep of C_l0 and {second}; arrows: descent directions (-gradient)")
    save_figure(fig, out / "sweep.png")
