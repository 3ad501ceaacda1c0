"""Flight animations (`boomerang_jax.animation`): the planform placed in the world, the
attitude between save points on grids coarser than the spin, the stroboscopic frames,
the GIF written, and the output path refused before any flight is computed.

Two flights are compiled: a right-handed time-accurate one (its save grid resolves the
spin) and a left-handed averaged one, both 0.5 s long. A coarse copy of the first (every
400th save point, 50 ms apart, about 0.7 of a revolution) stands for a save grid that
does not resolve the spin; the fine one is its reference.
"""

import math
import shutil

import jax
import numpy as np
import pytest
from PIL import Image, ImageSequence

from boomerang_jax import animation, geometry, rotations
from boomerang_jax.design_io import load_design
from boomerang_jax.options import SimulationOptions
from boomerang_jax.throw import paper_throw
from boomerang_jax.trajectory import simulate
from boomerang_jax.validation import DesignError

COARSE_EVERY = 400  # time-accurate: 4001 points over 0.5 s -> 11 points, 50 ms apart
PHASE = "disk + spin phase"
AVERAGED_COARSE_EVERY = 40  # averaged: 401 points -> 11 (its default grid over 20 s: 50 ms)


@pytest.fixture(scope="module")
def right():
    design = load_design("vassberg_v")
    throw = paper_throw(design)  # 88 rad/s: a revolution every 71 ms
    return design, throw, simulate(design, throw, SimulationOptions(t_max=0.5))


def _thin(flight, every):
    """``flight`` on every ``every``-th save point only (a coarser save grid)."""
    n = flight.times.shape[0]

    def thin(x):
        return x[::every] if np.ndim(x) >= 1 and np.shape(x)[0] == n else x

    return jax.tree_util.tree_map(thin, flight)


@pytest.fixture(scope="module")
def coarse(right):
    """The right-handed flight on every `COARSE_EVERY`-th save point only."""
    design, throw, flight = right
    return design, throw, _thin(flight, COARSE_EVERY)


@pytest.fixture(scope="module")
def left():
    design = load_design("vassberg_v").mirrored()
    throw = paper_throw(design)
    flight = simulate(design, throw, SimulationOptions(model="averaged", t_max=0.5))
    return design, throw, flight


@pytest.fixture(scope="module")
def left_coarse(left):
    """The left-handed flight on every `AVERAGED_COARSE_EVERY`-th save point only."""
    design, throw, flight = left
    return design, throw, _thin(flight, AVERAGED_COARSE_EVERY)


def _body_tips(design):
    """Mid-chord tip points of the blades, body frame (m, from the CG), from the geometry."""
    frames = geometry.blade_frames(design.planform, design.handedness)
    span = np.asarray(design.planform.span)[:, None]
    tips = np.asarray(frames.root + span[..., None] * frames.along)[:, 0, :]
    return tips - np.asarray(design.mass_properties().cg)


def _drawn_tips(world):
    """Tip midpoints of drawn outlines ``(..., blades, 2k, 3)``: mean of points k-1, k."""
    k = world.shape[-2] // 2
    return 0.5 * (world[..., k - 1, :] + world[..., k, :])


def _saved(flight, index):
    """Saved time, CG position and body-to-earth matrix at save point ``index``."""
    matrix = np.asarray(rotations.quat_to_matrix(flight.quaternion[index]))
    return float(flight.times[index]), np.asarray(flight.position[index]), matrix


def _rigid_fit(body, world):
    """Least-squares rotation and translation taking ``body`` points to ``world`` points
    (Kabsch), and the largest residual (m)."""
    b, w = body.reshape(-1, 3), world.reshape(-1, 3)
    cb, cw = b.mean(0), w.mean(0)
    u, _, vt = np.linalg.svd((b - cb).T @ (w - cw))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    translation = cw - rotation @ cb
    residual = np.max(np.linalg.norm(b @ rotation.T + translation - w, axis=-1))
    return rotation, translation, residual


def _slerped(design, throw, flight):
    """`animation.FlightPoses` forced to slerp the saved quaternions, however coarse."""
    poses = animation.FlightPoses(design, throw, flight, slerp_max_turn=math.inf)
    poses.method = "slerp"
    return poses


def _radius(design):
    return float(design.reference_quantities().radius)


def _spin_period(design, throw, flight, t):
    """One revolution (s) at time ``t`` from the saved tip-speed ratio and airspeed."""
    times = np.asarray(flight.times)
    air = np.asarray(flight.velocity) - np.asarray(throw.wind.velocity)
    rate = np.asarray(flight.chi) * np.linalg.norm(air, axis=-1) / _radius(design)
    return 2 * np.pi / np.interp(t, times, rate)


def test_outline_is_the_geometry_blades(right):
    """The body-frame outline: tip midpoints on the geometry's blade tips, the chord at
    the root the root chord, the leading edge on the side the blade turns toward."""
    design = right[0]
    outline = animation.planform_outline(design)
    np.testing.assert_allclose(_drawn_tips(outline), _body_tips(design), atol=1e-12)
    k = outline.shape[1] // 2
    root_chord = np.linalg.norm(outline[:, 0] - outline[:, -1], axis=-1)
    np.testing.assert_allclose(root_chord, np.asarray(design.planform.root_chord), rtol=1e-12)
    # Counter-clockwise about +b3 (right-handed): the leading edge is ahead, z x r.
    mid = outline[:, k // 2]
    ahead = np.cross([0.0, 0.0, 1.0], _drawn_tips(outline))
    assert np.all(np.sum((mid - outline[:, -1 - k // 2]) * ahead, -1) > 0)


@pytest.mark.parametrize("which", ["right", "coarse", "left", "left_coarse"])
def test_planform_is_the_rigid_body_at_the_saved_pose(which, request):
    """At save points: the drawn outline is the body outline moved rigidly (no mirror),
    its CG at the saved position, its disk normal the saved b3, the tips at their body
    radii from the CG."""
    design, throw, flight = request.getfixturevalue(which)
    body = animation.planform_outline(design)
    tip_radii = np.linalg.norm(_body_tips(design), axis=-1)
    n = int(np.sum(np.asarray(flight.valid)))
    for index in (0, n // 3, n - 2):
        t, position, matrix = _saved(flight, index)
        world = animation.planform_in_world(design, throw, flight, t)
        rotation, translation, residual = _rigid_fit(body, world)
        assert residual < 1e-9
        assert np.linalg.det(rotation) > 0.999
        np.testing.assert_allclose(translation, position, atol=1e-9)
        np.testing.assert_allclose(rotation[:, 2], matrix[:, 2], atol=1e-9)
        np.testing.assert_allclose(rotation, matrix, atol=1e-9)
        radii = np.linalg.norm(_drawn_tips(world) - position, axis=-1)
        np.testing.assert_allclose(radii, tip_radii, rtol=1e-9)


@pytest.mark.parametrize(
    "fine_name, every, fine_method, tolerance",
    [("right", COARSE_EVERY, "slerp", 0.05), ("left", AVERAGED_COARSE_EVERY, PHASE, 0.005)],
)
def test_coarse_grid_draws_the_fine_flight_between_save_points(
    fine_name, every, fine_method, tolerance, request
):
    """Between the coarse grid's save points (0.7 revolution apart) the disk + spin phase
    attitude draws the flight as its fine grid (0.6 deg apart for the time-accurate flight,
    slerped; 6 deg for the averaged one) does: the CG within 1 mm of the flight's
    position, the tips at their body radii from it, b3 the flight's b3, the outline within
    ``tolerance`` of the tip radius (the time-accurate b3's twice-per-revolution wobble is
    not drawn). Slerping the coarse quaternions instead puts the blades a radius off."""
    design, throw, fine = request.getfixturevalue(fine_name)
    coarse = _thin(fine, every)
    poses = animation.FlightPoses(design, throw, coarse)
    assert animation.FlightPoses(design, throw, fine).method == fine_method
    assert poses.method == PHASE
    radius = _radius(design)
    n = fine.times.shape[0]
    between = [i for i in range(n // 500 + 3, n - every // 2, max(1, n // 60)) if i % every]
    times = np.asarray(fine.times)[between]
    drawn = animation.planform_in_world(design, throw, coarse, times, poses=poses)
    centres = poses.position(times)
    assert np.max(np.linalg.norm(centres - np.asarray(fine.position)[between], axis=-1)) < 1e-3
    radii = np.linalg.norm(_drawn_tips(drawn) - centres[:, None], axis=-1)
    tip_radii = np.linalg.norm(_body_tips(design), axis=-1)
    np.testing.assert_allclose(radii, np.broadcast_to(tip_radii, radii.shape), rtol=1e-9)
    b3 = np.stack([_saved(fine, i)[2][:, 2] for i in between])
    b3_drawn = poses.attitude(times)[:, :, 2]
    angle = np.degrees(np.arccos(np.clip(np.sum(b3 * b3_drawn, -1), -1.0, 1.0)))
    assert np.max(angle) < 60 * tolerance
    reference = animation.planform_in_world(design, throw, fine, times)
    error = np.max(np.linalg.norm(drawn - reference, axis=-1)) / radius
    assert error < tolerance
    naive = _slerped(design, throw, coarse)
    wrong = animation.planform_in_world(design, throw, coarse, times, poses=naive)
    assert np.max(np.linalg.norm(wrong - reference, axis=-1)) / radius > 0.5


@pytest.mark.parametrize("which", ["right", "coarse", "left", "left_coarse"])
def test_tip_returns_after_one_revolution_turning_the_design_s_way(which, request):
    """Over one spin period the drawn tip comes back to its place relative to the CG
    (within the disk's own slow turn), half a period later it is across the disk, and it
    turns counter-clockwise about +b3 for a right-handed design, clockwise for a
    left-handed one, by one full turn."""
    design, throw, flight = request.getfixturevalue(which)
    poses = animation.FlightPoses(design, throw, flight)
    t = 0.23
    period = _spin_period(design, throw, flight, t)
    times = t + period * np.linspace(0.0, 1.0, 25)
    tips = _drawn_tips(animation.planform_in_world(design, throw, flight, times, poses=poses))
    relative = tips[:, 0] - poses.position(times)
    size = np.linalg.norm(relative[0])
    assert np.linalg.norm(relative[-1] - relative[0]) < 0.05 * size
    assert np.linalg.norm(relative[12] - relative[0]) > 1.5 * size
    b3 = poses.attitude(t)[0, :, 2]
    steps = np.einsum("i,ni->n", b3, np.cross(relative[:-1], relative[1:]))
    cosines = np.sum(relative[:-1] * relative[1:], -1)
    turn = np.arctan2(steps, cosines)
    assert np.all(np.sign(turn) == design.handedness)
    assert abs(np.sum(turn) - design.handedness * 2 * np.pi) < 0.1


@pytest.mark.parametrize("which", ["right", "left", "left_coarse"])
def test_stroboscope_advances_the_blades_by_the_step(which, request):
    """Default frames: each frame the blades have turned by whole revolutions plus the
    spin step, in the spin's sense, within the frame budget; fewer frames allowed, the
    stroboscope skips whole turns and still shows the same apparent step."""
    design, throw, flight = request.getfixturevalue(which)
    poses = animation.FlightPoses(design, throw, flight)
    step = animation.DEFAULT_SPIN_STEP
    for max_frames, skipped in ((150, 0), (20, 1)):
        playback = animation.frame_times(poses, max_frames=max_frames)
        assert playback.stroboscopic and playback.turns_per_frame == skipped
        assert 5 < len(playback.times) <= max_frames
        assert playback.times[0] == poses.t_start and playback.times[-1] == poses.t_end
        tips = _drawn_tips(
            animation.planform_in_world(design, throw, flight, playback.times, poses=poses)
        )
        relative = tips[:-1, 0] - poses.position(playback.times[:-1])  # the end: off-beat
        b3 = poses.attitude(playback.times[:-1])[:, :, 2]
        turn = np.arctan2(
            np.sum(b3[1:] * np.cross(relative[:-1], relative[1:]), -1),
            np.sum(relative[:-1] * relative[1:], -1),
        )
        np.testing.assert_allclose(turn, design.handedness * step, atol=0.02)
        true_interval = np.diff(playback.times[:-1])
        period = _spin_period(design, throw, flight, playback.times[:-2])
        np.testing.assert_allclose(true_interval / period, skipped + step / (2 * np.pi), rtol=0.02)


def test_even_frames_beyond_the_budget_are_refused(right):
    design, throw, flight = right
    poses = animation.FlightPoses(design, throw, flight)
    playback = animation.frame_times(poses, speed=0.5, fps=20)
    np.testing.assert_allclose(np.diff(playback.times), 0.5 / 20)
    assert len(playback.times) == 21 and not playback.stroboscopic
    with pytest.raises(DesignError, match="needs 201 frames .* more than max_frames = 150"):
        animation.frame_times(poses, speed=0.05, fps=20)


def test_gif_has_the_frames_and_each_differs(right, tmp_path):
    """0.5 s at real time and 12 fps: 7 frames (0, 1/12, ..., 0.5 s), read back with PIL,
    each different from the one before; written atomically (nothing else left in the
    folder), reporting progress after each frame."""
    design, throw, flight = right
    calls = []
    path = animation.animate_flight(
        design, throw, flight, tmp_path / "flight.gif", fps=12, speed=1.0, dpi=40,
        progress=lambda done, total: calls.append((done, total)),
    )  # fmt: skip
    assert path == tmp_path / "flight.gif"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.gif"]
    assert calls == [(k, 7) for k in range(1, 8)]
    with Image.open(path) as image:
        assert image.format == "GIF" and image.n_frames == 7
        frames = [np.asarray(f.convert("RGB"), dtype=int) for f in ImageSequence.Iterator(image)]
    for before, after in zip(frames[:-1], frames[1:], strict=True):
        changed = np.any(before != after, axis=-1)
        assert changed.mean() > 0.01  # more than the time stamp's digits


def test_bad_animation_paths_are_refused_in_one_line(tmp_path, monkeypatch):
    (tmp_path / "folder.gif").mkdir()
    (tmp_path / "file.txt").write_text("")
    cases = {
        tmp_path / "flight.png": "the file type '.png' is not one of .gif, .mp4",
        tmp_path / "flight": "the file type '\\(none\\)' is not one of .gif, .mp4",
        tmp_path / "missing" / "flight.gif": "does not exist",
        tmp_path / "file.txt" / "flight.gif": "is a file, not a folder",
        tmp_path: "is a folder",
        tmp_path / "folder.gif": "is a folder",
    }
    for path, message in cases.items():
        with pytest.raises(DesignError, match=message) as error:
            animation.check_animation_path(path)
        assert "\n" not in str(error.value)
    assert animation.check_animation_path(tmp_path / "a.GIF") == tmp_path / "a.GIF"
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(DesignError, match="needs ffmpeg on PATH.*write a .gif instead") as error:
        animation.check_animation_path(tmp_path / "flight.mp4")
    assert "\n" not in str(error.value)
    monkeypatch.setattr(shutil, "which", lambda name: f"/usr/bin/{name}")
    assert animation.check_animation_path(tmp_path / "flight.mp4") == tmp_path / "flight.mp4"


def test_animate_refuses_a_bad_path_before_drawing(right, tmp_path):
    design, throw, flight = right
    with pytest.raises(DesignError, match="is not one of .gif, .mp4"):
        animation.animate_flight(design, throw, flight, tmp_path / "flight.png")
    assert list(tmp_path.iterdir()) == []


def test_times_outside_the_flight_and_batches_are_refused(right):
    design, throw, flight = right
    with pytest.raises(ValueError, match=r"saved span \[0, 0.5\] s"):
        animation.planform_in_world(design, throw, flight, 0.6)
    batch = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], flight)
    with pytest.raises(DesignError, match="animate one flight at a time"):
        animation.FlightPoses(design, throw, batch)
