"""Coverage of `boomerang fit`'s 95% intervals on synthetic tracks.

The built-in ``sport_twoarm`` thrown at 25 m/s, 10 Hz and 73 deg (averaged model,
Pitt-Peters inflow and the section pitching moment) is sampled as a 60 Hz tracker with
3 cm noise sees it, the first 4 s, for seeds 0 to ``N_SEEDS - 1``. Each track is fitted
(`boomerang_jax.fit.fit`) for the speed, the inclination and C_l0, started 2 m/s, 3 deg
and 0.05 off. Reported: per number, the share of the seeds whose interval ``value +-
1.96 SE`` holds the truth (issue 15: 90-99% over 50 seeds), over all seeds and per block
of 50, with Wilson intervals; the mean and spread of the errors in standard errors.

As a check on the covariance itself, the linearised least-squares solution
``(J^T J)^-1 J^T eps`` (J the Jacobian at the truth) for the fitted seeds' noise, and
for the noise of seeds 0 to ``N_LINEAR - 1`` (cheap: no fit), with its own standard
errors (the residual variance of each draw): its spread, and the coverage of its
intervals. Writes ``fit_coverage.json``.

Run from the repository root (about 8 min here)::

    python experiments/fit_coverage.py [--out DIR]
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.fit import FitProblem, fit  # noqa: E402
from boomerang_jax.montecarlo import wilson_interval  # noqa: E402
from boomerang_jax.plotting import experiment_output_dir, write_json  # noqa: E402
from boomerang_jax.track import track_from_arrays  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402

N_SEEDS = 100
BLOCK = 50
N_LINEAR = 2000
NOISE_M = 0.03
RATE_HZ = 60.0
TRACK_S = 4.0
MODEL = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
TRUTH = np.array([25.0, 73.0, 0.546])  # speed m/s, inclination deg, C_l0
Z95 = 1.959963984540054


def throw(speed, inclination_deg):
    return bj.Throw(speed=speed, spin=2 * np.pi * 10.0, inclination=inclination_deg * DEGREE,
                    release_height=1.5)  # fmt: skip


def main():
    out = experiment_output_dir("fit_coverage", __doc__.splitlines()[0])
    start = time.perf_counter()
    sport = bj.load_design("sport_twoarm")
    flight = bj.simulate(sport, throw(25.0, 73.0), bj.SimulationOptions(model=MODEL, n_save=4801))
    clean = bj.synthetic_track(flight, RATE_HZ, 0.0)
    keep = clean.times < TRACK_S
    variables = (
        bj.Variable("speed", 15.0, 35.0, "m/s"),
        bj.Variable("inclination", 50.0, 89.0, "deg"),
        bj.Variable("cl0", 0.3, 0.8),
    )
    start_design = eqx.tree_at(lambda d: d.airfoil.cl0, sport, jnp.asarray(0.496))
    space = bj.DesignSpace(variables, start_design, throw(23.0, 70.0))
    errors, noise = [], []
    for seed in range(N_SEEDS):
        noisy = bj.synthetic_track(flight, RATE_HZ, NOISE_M, seed=seed)
        track = track_from_arrays(noisy.times[keep], noisy.positions[keep], NOISE_M)
        result = fit(space, track, bj.SimulationOptions(model=MODEL))
        errors.append((result.values - TRUTH) / result.std_errors)
        noise.append(((noisy.positions[keep] - clean.positions[keep]) / NOISE_M).reshape(-1))
        print(f"seed {seed:2d}: errors / SE {np.round(errors[-1], 2)}, "
              f"{result.iterations} iterations", flush=True)  # fmt: skip
    errors, noise = np.array(errors), np.array(noise)

    # The linearised solution at the truth: the covariance's own check.
    truth_space = bj.DesignSpace(variables, sport, throw(25.0, 73.0))
    track = track_from_arrays(clean.times[keep], clean.positions[keep], NOISE_M)
    problem = FitProblem.of(truth_space, track, bj.SimulationOptions(model=MODEL))
    z = truth_space.initial()
    jac_z = np.asarray(jax.jacfwd(problem.residuals)(z))
    slope = np.asarray((truth_space.upper - truth_space.lower) * jax.nn.sigmoid(z)
                       * (1 - jax.nn.sigmoid(z)))  # fmt: skip
    jac = jac_z / slope
    projection = np.linalg.pinv(jac)
    spread = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)))
    linear_seeds = (noise @ projection.T) / spread
    draws = np.array([
        ((bj.synthetic_track(flight, RATE_HZ, NOISE_M, seed=seed).positions[keep]
          - clean.positions[keep]) / NOISE_M).reshape(-1)
        for seed in range(N_LINEAR)
    ])  # fmt: skip
    estimate = draws @ projection.T
    left = draws - estimate @ jac.T
    s2 = np.sum(left**2, axis=1) / (jac.shape[0] - jac.shape[1])
    linear = estimate / spread  # in the true standard errors
    linear_covered = np.abs(estimate) < Z95 * spread * np.sqrt(s2)[:, None]
    names = [v.name for v in variables]

    def by_name(values):
        return dict(zip(names, np.asarray(values).tolist(), strict=True))

    covered = np.abs(errors) < Z95

    def coverage(hits):
        n, k = hits.shape[0], hits.sum(axis=0)
        return {name: {"share": float(k[i] / n), "wilson_95": list(wilson_interval(int(k[i]), n))}
                for i, name in enumerate(names)}  # fmt: skip

    summary = {
        "coverage_95": coverage(covered),
        "coverage_95_per_block": {
            f"seeds {b}-{b + BLOCK - 1}": coverage(covered[b : b + BLOCK])
            for b in range(0, N_SEEDS, BLOCK)
        },  # fmt: skip
        "error_over_se_mean": by_name(errors.mean(axis=0)),
        "error_over_se_std": by_name(errors.std(axis=0)),
        "linearised_fitted_seeds_std": by_name(linear_seeds.std(axis=0)),
        "linearised_std": by_name(linear.std(axis=0)),
        "linearised_coverage_95": coverage(linear_covered),
        "linearised_std_per_block": {
            f"seeds {b}-{b + BLOCK - 1}": by_name(linear[b : b + BLOCK].std(axis=0))
            for b in range(0, N_LINEAR, BLOCK)
        },  # fmt: skip
        "fit_minus_linearised_max_se": float(np.abs(errors - linear_seeds).max()),
        "n_seeds": N_SEEDS,
        "n_linear": N_LINEAR,
        "run_s": time.perf_counter() - start,
    }
    write_json(summary, out / "fit_coverage.json")

    def cell(c):
        return f"{c['share']:.0%} [{c['wilson_95'][0]:.0%}, {c['wilson_95'][1]:.0%}]"

    blocks = list(summary["coverage_95_per_block"])
    print(f"| number | coverage, {N_SEEDS} fits | " + " | ".join(blocks)
          + " | error / SE: mean, spread | linearised: coverage, spread |")  # fmt: skip
    print("|---" * (4 + len(blocks)) + "|")
    for n in names:
        per_block = " | ".join(cell(summary["coverage_95_per_block"][b][n]) for b in blocks)
        print(f"| {n} | {cell(summary['coverage_95'][n])} | {per_block} | "
              f"{summary['error_over_se_mean'][n]:+.2f}, {summary['error_over_se_std'][n]:.2f} | "
              f"{cell(summary['linearised_coverage_95'][n])}, "
              f"{summary['linearised_std'][n]:.2f} |")  # fmt: skip
    spreads = np.array([list(v.values()) for v in summary["linearised_std_per_block"].values()])
    print(
        f"linearised spread per block of {BLOCK} seeds ({N_LINEAR} seeds): "
        f"{spreads.min():.2f} to {spreads.max():.2f}"
    )
    print(
        f"fit minus linearised: at most {summary['fit_minus_linearised_max_se']:.2f} SE; "
        f"{summary['run_s']:.0f} s",
        flush=True,
    )


if __name__ == "__main__":
    main()
