"""Flight tracks: reading and writing them, bad files refused in one line, and synthetic
tracks that sample the simulated flight as a tracker would."""

import json

import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax.cli import main
from boomerang_jax.track import (
    MIN_POINTS,
    TrackError,
    load_track,
    synthetic_track,
    track_from_arrays,
    write_track_csv,
)
from boomerang_jax.units import DEGREE

THROW = dict(speed=25.0, spin=2 * np.pi * 10.0, inclination=73 * DEGREE, release_height=1.5)


@pytest.fixture(scope="module")
def flights():
    """The sport boomerang's 73 deg throw, averaged model on Pitt-Peters + C_m, on its
    default save grid (every 50 ms over the 20 s window) and on one every 1/120 s (the
    reference for interpolation: the solver's dense output there)."""
    sport = bj.load_design("sport_twoarm")
    model = bj.SpinAveraged(inflow="pitt-peters", pitching_moment=True)
    throw = bj.Throw(**THROW)
    coarse = bj.simulate(sport, throw, bj.SimulationOptions(model=model))
    fine = bj.simulate(sport, throw, bj.SimulationOptions(model=model, n_save=20 * 120 + 1))
    return coarse, fine


def test_a_noiseless_synthetic_track_lies_on_the_flight(flights):
    """Sampled at 60 Hz, two frames in three between the save points of the 50 ms grid,
    the cubic Hermite of the saved positions and velocities is the flight to a fraction
    of a millimetre (checked against the solver's own dense output at those times)."""
    coarse, fine = flights
    track = synthetic_track(coarse, rate_hz=60.0, noise_m=0.0)
    ok = np.asarray(fine.valid)
    t, p = np.asarray(fine.times)[ok], np.asarray(fine.position)[ok]
    between = np.arange(track.n) % 3 != 0  # 60 Hz frames off the 20 Hz save grid
    index = np.searchsorted(np.round(t, 9), np.round(track.times[between], 9))
    np.testing.assert_allclose(t[index], track.times[between], atol=1e-9)
    error = np.abs(track.positions[between] - p[index]).max()
    assert error < 5e-4
    assert not track.has_sigma and track.missing == 0
    np.testing.assert_allclose(np.diff(track.times), 1 / 60.0, rtol=1e-9)
    assert track.times[-1] <= float(coarse.flight_time)


def test_synthetic_noise_has_the_stated_spread_and_gaps_lose_their_frames(flights):
    coarse, _ = flights
    clean = synthetic_track(coarse, noise_m=0.0)
    noisy = synthetic_track(coarse, noise_m=0.03, seed=3, gaps=[(1.0, 1.5)])
    assert noisy.missing == np.sum((clean.times >= 1.0) & (clean.times <= 1.5)) > 0
    assert not np.any((noisy.times >= 1.0) & (noisy.times <= 1.5))
    kept = np.isin(clean.times, noisy.times)
    residual = (noisy.positions - clean.positions[kept]).ravel()
    n = residual.size
    # The sample standard deviation of n normal draws: within 4 of its standard errors.
    assert abs(residual.std() / 0.03 - 1) < 4 / np.sqrt(2 * n)
    assert abs(residual.mean()) < 4 * 0.03 / np.sqrt(n)
    np.testing.assert_array_equal(noisy.sigma, 0.03)
    again = synthetic_track(coarse, noise_m=0.03, seed=3, gaps=[(1.0, 1.5)])
    np.testing.assert_array_equal(noisy.positions, again.positions)  # seeded


def test_csv_and_json_tracks_read_back_exactly(flights, tmp_path):
    coarse, _ = flights
    track = synthetic_track(coarse, rate_hz=30.0, noise_m=0.02, seed=1)
    back = load_track(write_track_csv(track, tmp_path / "flight.csv"))
    for name in ("times", "positions", "sigma"):
        np.testing.assert_array_equal(getattr(back, name), getattr(track, name))
    columns = {"t": track.times.tolist(), "sigma": track.sigma.tolist()}
    columns.update({c: track.positions[:, i].tolist() for i, c in enumerate("xyz")})
    (tmp_path / "columns.json").write_text(json.dumps(columns))
    rows = zip(*columns.values(), strict=True)
    records = [dict(zip(columns, values, strict=True)) for values in rows]
    (tmp_path / "records.json").write_text(json.dumps(records))
    for name in ("columns.json", "records.json"):
        other = load_track(tmp_path / name)
        np.testing.assert_array_equal(other.positions, track.positions)
        np.testing.assert_array_equal(other.times, track.times)


def test_a_track_without_z_is_a_ground_track(tmp_path):
    """No z column (CSV) or field (JSON): a ground track, its heights NaN; it writes
    back without z and reads back equal."""
    path = tmp_path / "ground.csv"
    path.write_text(_csv(["t", "x", "y"], [r[:3] for r in _rows()]))
    track = load_track(path)
    assert track.ground and track.axes == "xy" and track.n == 8
    assert np.all(np.isnan(track.positions[:, 2]))
    np.testing.assert_allclose(track.positions[:, :2], [[k, 2 * k] for k in range(8)])
    again = load_track(write_track_csv(track, tmp_path / "again.csv"))
    assert again.ground
    np.testing.assert_array_equal(again.positions[:, :2], track.positions[:, :2])
    (tmp_path / "ground.json").write_text(
        json.dumps({k: v for k, v in GOOD_COLUMNS.items() if k != "z"})
    )
    assert load_track(tmp_path / "ground.json").ground


def _rows(n=8, overrides=None):
    """``n`` good rows t, x, y, z; ``overrides`` ``{(row, column): text}``."""
    rows = [[f"{0.1 * k:g}", f"{k:g}", f"{2 * k:g}", "1.5"] for k in range(n)]
    for (i, j), value in (overrides or {}).items():
        rows[i][j] = value
    return rows


def _csv(header, rows):
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


HEADER = ["t", "x", "y", "z"]


def test_lost_frames_are_left_out_and_counted(tmp_path):
    rows = _rows(8)
    rows[3][1:] = ["", "", ""]
    path = tmp_path / "lost.csv"
    path.write_text(_csv(["t [s]", "x (m)", "Y", "z[m]"], rows))
    track = load_track(path)
    assert track.n == 7 and track.missing == 1
    np.testing.assert_allclose(track.times, [0.0, 0.1, 0.2, 0.4, 0.5, 0.6, 0.7])


BAD_CSV = {
    "nan": (_csv(HEADER, _rows(8, {(2, 1): "nan"})), "x = 'nan'"),
    "text": (_csv(HEADER, _rows(8, {(2, 3): "high"})), "z = 'high' is not a number"),
    "backwards": (_csv(HEADER, _rows(8, {(4, 0): "0.25"})), "must increase strictly"),
    "repeated": (_csv(HEADER, _rows(8, {(4, 0): "0.3"})), "must increase strictly"),
    "too few": (_csv(HEADER, _rows(MIN_POINTS - 1)), f"at least {MIN_POINTS}"),
    "column": (_csv(["t", "x", "y", "height"], _rows()), "'height' is not a track column"),
    "feet": (_csv(["t", "x [ft]", "y", "z"], _rows()), "must be in m"),
    "milliseconds": (_csv(["t (ms)", "x", "y", "z"], _rows()), "t must be in s"),
    "no y": (_csv(["t", "x", "z"], [r[:2] + r[3:] for r in _rows()]), "no column y"),
    "twice": (_csv(["t", "x", "x", "z"], _rows()), "appears twice"),
    "partial": (_csv(HEADER, _rows(8, {(2, 2): ""})), "give all or none"),
    "no time": (_csv(HEADER, _rows(8, {(2, 0): ""})), "t is empty"),
    "short row": (_csv(HEADER, _rows()) + "0.9,1\n", "2 fields; the header has 4"),
    "empty": ("", "the file is empty"),
    "sigma": (_csv(HEADER + ["sigma"], [r + ["0"] for r in _rows()]), "sigma = 0 m"),
    "some sigma": (
        _csv(HEADER + ["sigma"], [r + ["0.03" if i else ""] for i, r in enumerate(_rows())]),
        "sigma is given for some points only",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_tracks_are_refused_in_one_line(tmp_path, case):
    text, expected = BAD_CSV[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrackError) as caught:
        load_track(path)
    message = str(caught.value)
    assert expected in message and "\n" not in message and message.startswith("bad.csv")


GOOD_COLUMNS = {"t": [0.0, 0.1, 0.2, 0.3, 0.4], "x": [0, 1, 2, 3, 4], "y": [0] * 5, "z": [1] * 5}
BAD_JSON = {
    "unknown field": ({**GOOD_COLUMNS, "vx": [0] * 5}, "unknown field 'vx'"),
    "lengths": ({**GOOD_COLUMNS, "z": [1] * 4}, "lists of one length"),
    "string": ({**GOOD_COLUMNS, "y": [0, 0, "1", 0, 0]}, "y = '1' at point 3 is not a number"),
    "null time": ({**GOOD_COLUMNS, "t": [0.0, None, 0.2, 0.3, 0.4]}, "t is null at point 2"),
    "no x": ({k: v for k, v in GOOD_COLUMNS.items() if k != "x"}, "no field x"),
    "not an object": ([1, 2, 3], "a list of records"),
}


@pytest.mark.parametrize("case", sorted(BAD_JSON))
def test_bad_json_tracks_are_refused_in_one_line(tmp_path, case):
    data, expected = BAD_JSON[case]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(TrackError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        load_track(path)


def test_files_that_are_not_tracks_are_refused(tmp_path):
    (tmp_path / "latin1.csv").write_bytes("t,x,y,z\n0,\xe9,0,0\n".encode("latin-1"))
    (tmp_path / "broken.json").write_text("{")
    (tmp_path / "track.txt").write_text("t,x,y,z\n")
    cases = {
        "latin1.csv": "not a UTF-8 text file",
        "broken.json": "not valid JSON",
        "track.txt": "must end in .csv or .json",
        "absent.csv": "not found",
        ".": "a directory",
    }
    for name, expected in cases.items():
        with pytest.raises(TrackError, match=expected):
            load_track(tmp_path / name)
    with pytest.raises(TrackError, match="positions"):
        track_from_arrays(np.arange(6.0), np.zeros((6, 4)))


@pytest.mark.slow
def test_simulate_writes_a_track_the_reader_takes(tmp_path, capsys):
    # The `flights` fixture's model and solver settings (the throw's numbers are no
    # compile's): the command runs the flight program the fixture compiled.
    path = tmp_path / "throw.csv"
    argv = ["simulate", "--model", "averaged", "--inflow", "pitt-peters", "--pitching-moment",
            "--design", "sport_twoarm", "--json", "--track-csv", str(path),
            "--track-rate-hz", "30", "--seed", "2"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    track = load_track(path)
    assert track.n == result["track_points"]
    # Frames from the release to the last save point before the landing, at 30 Hz.
    assert abs(track.n - 30 * result["flight_time_s"]) <= 2
    np.testing.assert_array_equal(track.sigma, 0.03)


def test_simulate_refuses_bad_track_options_before_flying(tmp_path, capsys):
    cases = {
        ("--track-rate-hz", "0"): "--track-rate-hz = 0; must be > 0",
        ("--track-noise-m", "-1"): "--track-noise-m = -1",
    }
    for (flag, value), expected in cases.items():
        argv = ["simulate", "--track-csv", str(tmp_path / "t.csv"), flag, value]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1
    assert main(["simulate", "--track-csv", str(tmp_path / "no" / "t.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
