"""What a ground track (no heights) determines: C_l0 beside the release angle of attack.

Issue 15 names C_l0 and the release angle of attack from a ground track alone as an
example of numbers a track cannot separate. This script measures it: the built-in
``sport_twoarm`` thrown at 25 m/s, 10 Hz, inclination 73 deg, angle of attack 0, from
1.5 m (spin-averaged model, Pitt-Peters inflow and the section pitching moment); its
first 4 s as a 60 Hz tracker with 3 cm noise sees it (seed 7); C_l0 and the angle of
attack fitted from C_l0 0.50 and 1 deg, once with the heights and once without them (a
ground track). Reported: the values, standard errors, their correlation, the weighted
Jacobian's singular values and the identifiability flags. Writes ``ground_track.json``
and prints a Markdown table (docs/calibration.md).

Run from the repository root (about 1.5 minutes here)::

    python experiments/ground_track.py [--out DIR]
"""

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import boomerang_jax as bj  # noqa: E402
from boomerang_jax.fit import fit  # noqa: E402
from boomerang_jax.plotting import experiment_output_dir, write_json  # noqa: E402
from boomerang_jax.track import track_from_arrays  # noqa: E402
from boomerang_jax.units import DEGREE  # noqa: E402

MODEL = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
THROW = dict(speed=25.0, spin=2 * np.pi * 10.0, inclination=73 * DEGREE, release_height=1.5)


def main():
    out = experiment_output_dir("ground_track", __doc__.splitlines()[0])
    sport = bj.load_design("sport_twoarm")
    flight = bj.simulate(sport, bj.Throw(**THROW), bj.SimulationOptions(model=MODEL))
    track = bj.synthetic_track(flight, 60.0, 0.03, seed=7)
    keep = track.times < 4.0
    start = eqx.tree_at(lambda d: d.airfoil.cl0, sport, jnp.asarray(0.50))
    variables = (bj.Variable("cl0", 0.3, 0.8), bj.Variable("angle_of_attack", -10.0, 10.0, "deg"))
    space = bj.DesignSpace(variables, start, bj.Throw(**THROW, angle_of_attack=1 * DEGREE))
    rows = {}
    for label, positions in (("with heights", track.positions[keep]),
                             ("ground track", track.positions[keep][:, :2])):  # fmt: skip
        tr = track_from_arrays(track.times[keep], positions, 0.03, label)
        r = fit(space, tr, bj.SimulationOptions(model=MODEL))
        rows[label] = {
            "values": dict(zip(r.names, map(float, r.values), strict=True)),
            "std_errors": dict(zip(r.names, map(float, r.std_errors), strict=True)),
            "correlation": float(r.correlation[0, 1]),
            "singular_values": np.asarray(r.singular_values).tolist(),
            "identifiable": dict(zip(r.names, map(bool, r.identifiable), strict=True)),
            "unidentified": list(r.unidentified),
            "converged": bool(r.converged),
        }
    write_json({"truth": {"cl0": 0.546, "angle_of_attack": 0.0}, "fits": rows},
               out / "ground_track.json")  # fmt: skip
    print("| track | C_l0 | angle of attack (deg) | correlation | both identifiable |")
    print("|---|---|---|---|---|")
    for label, r in rows.items():
        v, e = r["values"], r["std_errors"]
        print(f"| {label} | {v['cl0']:.6f} +- {e['cl0']:.2g} | {v['angle_of_attack']:.4f} +- "
              f"{e['angle_of_attack']:.2g} | {r['correlation']:.2f} | "
              f"{all(r['identifiable'].values())} |")  # fmt: skip
    print(f"written: {out / 'ground_track.json'}")


if __name__ == "__main__":
    main()
