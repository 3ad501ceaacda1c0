"""Animated flights: the spinning planform along its path in 3D (``boomerang simulate
--animate flight.gif``, or ``.mp4`` where ffmpeg is on PATH).

Three layers, each usable alone:

- `FlightPoses`: the CG position and the body-to-earth attitude of a simulated flight at
  any time between its first and last valid save-grid point (NumPy, concrete values);
  `planform_in_world` places the blade outlines (`planform_outline`) there.
- `frame_times`: when the frames are taken (`Playback`), stroboscopic by default.
- `animate_flight`: draws and writes the animation (matplotlib, imported only there);
  `check_animation_path` refuses a bad output path before a flight is computed.

**Where the attitude between save points comes from.** The spin (~10 Hz) is faster than
anything else in a flight, and a save grid may be coarser than it: the averaged model's
default grid is (its spacing is ``t_max`` over its `SolverDefaults.save_count`), and
its state does not resolve the spin at all (it carries the spin axis and an
integrated azimuth). Interpolating such quaternions would draw the blades turning the
shortest way between samples, often backwards. So `FlightPoses` uses one of two sources,
named in its ``method``:

- ``"slerp"``: spherical linear interpolation of the saved quaternions, only for a model
  whose series resolve the spin (`AbstractFlightModel.resolves_spin`, the time-accurate
  model) on a grid that turns the body by at most `SLERP_MAX_TURN` per save interval;
- ``"disk + spin phase"`` (otherwise, and always for the averaged model): the disk
  orientation, the spin axis b3, from the saved attitude (moved between two save points
  along the great circle joining them), and the spin phase about b3 from the spin rate.
  The spin rate is ``omega_3 = handedness * chi * V_air / R`` (the saved tip-speed ratio
  ``chi`` of `boomerang_jax.Trajectory`, the airspeed from the saved velocity and the
  throw's wind, the design's reference radius). The phase is pinned to the saved attitude
  at every save point (exact there, modulo whole turns); the whole turns between two save
  points are those of the trapezoidal integral of ``omega_3``, and in between the phase
  follows the cubic Hermite curve with slopes ``omega_3`` at both ends. At every save
  point the drawn attitude is therefore the saved one exactly; between them the
  time-accurate model's small twice-per-revolution wobble of b3 is not drawn. (Turning
  b3 along the great circle adds no rotation about b3, so the phase's rate is the body's
  spin rate about b3.)

Whether a time-accurate grid is slerped follows from its spacing and the spin alone
(`SLERP_MAX_TURN`): its default grid at the default ``t_max`` is, a larger ``t_max`` or a
smaller ``n_save`` may not be, and then takes the second source, as does the averaged
model always.

The CG position between save points is the cubic Hermite interpolant of the saved
positions and velocities. The animation ends at the last valid save point (ground
contact lies at most one save interval later).
"""

import math
import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import geometry
from .outputs import check_file
from .rotations import quat_to_matrix, rot_z
from .units import DEGREE
from .validation import DesignError

#: Output formats of `animate_flight`, by file suffix.
ANIMATION_SUFFIXES = (".gif", ".mp4")
#: Largest body rotation per save interval (rad) at which the saved quaternions are
#: slerped: the shortest-way rotation between samples is then the true one.
SLERP_MAX_TURN = 0.5 * math.pi
#: Default apparent turn of the blades from one frame to the next (rad): small enough to
#: read the spin sense, also for a three-blade planform (120 deg symmetric).
DEFAULT_SPIN_STEP = 24.0 * DEGREE


# --- the output path ------------------------------------------------------------------
def check_animation_path(path, flag: str = "animation path") -> Path:
    """Refuse an animation path that cannot be written, before any flight is computed.

    Raises a one-line `boomerang_jax.DesignError` naming ``flag`` where
    `boomerang_jax.outputs.check_file` refuses ``path`` (a folder, a suffix other than
    ``.gif`` or ``.mp4``, in any case, a folder that does not exist or cannot be
    written) and for an ``.mp4`` without ``ffmpeg`` on PATH. Returns ``path`` as a
    `pathlib.Path`.
    """
    path = check_file(path, flag, ANIMATION_SUFFIXES)
    if path.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise DesignError(
            f"{flag} {path}: .mp4 needs ffmpeg on PATH, which is not there; write a .gif instead"
        )
    return path


# --- poses ----------------------------------------------------------------------------
def _quat_matrices(q):
    """Body-to-earth matrices ``(n, 3, 3)`` of unit quaternions ``(n, 4)`` (w, x, y, z):
    `boomerang_jax.rotations.quat_to_matrix`, batched, as NumPy."""
    import jax

    return np.asarray(jax.vmap(quat_to_matrix)(np.asarray(q)))


def _axis_angle(axis, angle):
    """Rotation matrices ``(n, 3, 3)`` by ``angle`` (rad, ``(n,)``) about unit ``axis``
    ``(n, 3)`` (Rodrigues)."""
    x, y, z = np.moveaxis(axis, -1, 0)
    zero = np.zeros_like(x)
    k = np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)],
        -2,
    )
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _about_z(angle):
    """Rotation matrices ``(n, 3, 3)`` by ``angle`` (rad) about the body axis b3
    (`boomerang_jax.rotations.rot_z`, as NumPy)."""
    return np.asarray(rot_z(np.asarray(angle)))


def _hermite(s, h, y0, y1, d0, d1):
    """Cubic Hermite interpolant at ``s`` in [0, 1] of an interval of length ``h`` with
    values ``y0, y1`` and derivatives ``d0, d1`` (per unit time) at its ends."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    if np.ndim(y0) > np.ndim(s):
        h00, h10, h01, h11, h = (a[..., None] for a in (h00, h10, h01, h11, h))
    return h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1


def _wind_at(wind, heights):
    """Wind velocity ``(n, 3)`` (m/s) at ``heights`` (m) of a `boomerang_jax.Wind`."""
    heights = np.asarray(heights, dtype=float)
    return np.broadcast_to(np.asarray(wind.at(heights[:, None]), dtype=float), heights.shape + (3,))


class FlightPoses:
    """CG position (m, earth frame) and body-to-earth attitude of one flight at any time
    (s) between its first and last valid save-grid points; how, see the module docstring.

    Built from a concrete, unbatched `boomerang_jax.Trajectory` of ``design`` thrown as
    ``throw`` (its wind gives the airspeed behind the spin rate). Attributes: ``method``
    (``"slerp"`` or ``"disk + spin phase"``), ``t_start`` and ``t_end`` (s), ``handedness``
    (+1: the blades turn counter-clockwise about +b3), and on the valid save points
    ``times`` (s), ``positions`` (m), ``matrices`` (body to earth), ``spin_rate``
    (``omega_3``, rad/s, signed) and ``phase`` (the spin phase about b3, rad, unwrapped,
    0 at ``t_start``).
    """

    def __init__(self, design, throw, flight, slerp_max_turn: float = SLERP_MAX_TURN):
        if np.ndim(flight.position) != 2:
            raise DesignError(
                f"the flight is batched (position shape {np.shape(flight.position)}): "
                "animate one flight at a time"
            )
        valid = np.asarray(flight.valid, dtype=bool) & np.isfinite(np.asarray(flight.times))
        if valid.sum() < 2:
            raise DesignError("the flight has fewer than 2 valid save points: nothing to animate")
        self.handedness = int(design.handedness)
        t = np.asarray(flight.times, dtype=float)[valid]
        self.times, self.t_start, self.t_end = t, float(t[0]), float(t[-1])
        self.positions = np.asarray(flight.position, dtype=float)[valid]
        self.velocities = np.asarray(flight.velocity, dtype=float)[valid]
        q = np.asarray(flight.quaternion, dtype=float)[valid]
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        self.matrices = _quat_matrices(q)
        radius = float(design.reference_quantities().radius)
        air = self.velocities - _wind_at(throw.wind, self.positions[:, 2])
        chi = np.asarray(flight.chi, dtype=float)[valid]
        self.spin_rate = self.handedness * chi * np.linalg.norm(air, axis=-1) / radius
        h = np.diff(t)
        self._h = h
        turn = np.max(np.abs(self.spin_rate[:-1]) * h, initial=0.0)
        self.method = (
            "slerp"
            if flight.model.resolves_spin and turn <= slerp_max_turn
            else "disk + spin phase"
        )
        # Quaternions of each interval's far end on the near end's side (shortest way).
        q1 = q[1:] * np.where(np.sum(q[:-1] * q[1:], -1) < 0.0, -1.0, 1.0)[:, None]
        self._q0, self._q1 = q[:-1], q1
        # The disk: b3 moves along the great circle from one save point to the next, by
        # the rotation of angle tilt about tilt_axis (perpendicular to both axes).
        a0, a1 = self.matrices[:-1, :, 2], self.matrices[1:, :, 2]
        cross = np.cross(a0, a1)
        sin_t = np.linalg.norm(cross, axis=-1)
        self._tilt = np.arctan2(sin_t, np.sum(a0 * a1, -1))
        fallback = self.matrices[:-1, :, 0]  # any unit vector normal to b3 (no tilt there)
        self._tilt_axis = np.where(
            sin_t[:, None] > 1e-12, cross / np.maximum(sin_t, 1e-300)[:, None], fallback
        )
        # The spin phase gained over each interval: its fraction of a turn from the saved
        # attitudes (after removing the tilt, what is left is a rotation about b3), its
        # whole turns from the trapezoidal integral of the spin rate.
        tilt_full = _axis_angle(self._tilt_axis, self._tilt)
        rest = np.swapaxes(self.matrices[:-1], -1, -2) @ np.swapaxes(tilt_full, -1, -2)
        rest = rest @ self.matrices[1:]
        wrapped = np.arctan2(rest[:, 1, 0], rest[:, 0, 0])
        predicted = 0.5 * (self.spin_rate[:-1] + self.spin_rate[1:]) * h
        self._gain = wrapped + 2 * np.pi * np.round((predicted - wrapped) / (2 * np.pi))
        self.phase = np.concatenate([[0.0], np.cumsum(self._gain)])

    def _locate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = 1e-9 * max(1.0, abs(self.t_end))
        if (
            np.any(~np.isfinite(t))
            or np.any(t < self.t_start - span)
            or np.any(t > self.t_end + span)
        ):
            raise ValueError(
                f"times must lie in the flight's saved span [{self.t_start:g}, {self.t_end:g}] s"
            )
        t = np.clip(t, self.t_start, self.t_end)
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        return i, (t - self.times[i]) / self._h[i]

    def position(self, t):
        """CG position (m, earth frame), ``(n, 3)`` for times ``t`` (s, scalar or ``(n,)``)."""
        i, s = self._locate(t)
        p, v = self.positions, self.velocities
        return _hermite(s, self._h[i], p[i], p[i + 1], v[i], v[i + 1])

    def spin_phase(self, t):
        """Spin phase about b3 (rad, unwrapped, 0 at ``t_start``; positive
        counter-clockwise about +b3), ``(n,)`` for times ``t`` (s)."""
        i, s = self._locate(t)
        w = self.spin_rate
        return self.phase[i] + _hermite(s, self._h[i], 0.0, self._gain[i], w[i], w[i + 1])

    def attitude(self, t):
        """Body-to-earth matrices ``(n, 3, 3)`` for times ``t`` (s): column 3 is b3."""
        i, s = self._locate(t)
        if self.method == "slerp":
            q0, q1 = self._q0[i], self._q1[i]
            dot = np.clip(np.sum(q0 * q1, -1), -1.0, 1.0)
            angle = np.arccos(dot)
            small = angle < 1e-9
            sin_a = np.where(small, 1.0, np.sin(angle))
            w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * angle) / sin_a)
            w1 = np.where(small, s, np.sin(s * angle) / sin_a)
            q = w0[:, None] * q0 + w1[:, None] * q1
            return _quat_matrices(q / np.linalg.norm(q, axis=-1, keepdims=True))
        w = self.spin_rate
        twist = _hermite(s, self._h[i], 0.0, self._gain[i], w[i], w[i + 1])
        tilt = _axis_angle(self._tilt_axis[i], s * self._tilt[i])
        return tilt @ self.matrices[i] @ _about_z(twist)


def planform_outline(design, points_per_edge: int = 12):
    """Blade outlines in the body frame (m, origin at the CG), ``(blades, 2 k, 3)`` with
    ``k = points_per_edge``: each blade's leading edge from root to tip (points ``0 ..
    k-1``), then its trailing edge from tip to root (``k .. 2k-1``); a closed polygon.

    The blades are `boomerang_jax.geometry`'s strips: half the local chord either side of
    the mid-chord line along the chordwise direction, the line tilted by the dihedral.
    The tip's mid-chord point is the mean of points ``k-1`` and ``k``.
    """
    planform = design.planform
    frames = geometry.blade_frames(planform, design.handedness)
    span = np.asarray(planform.span, dtype=float)
    s = np.linspace(0.0, 1.0, points_per_edge)[None, :] * span[:, None]
    chord = np.asarray(geometry.local_chord(planform, s), dtype=float)
    cg = np.asarray(design.mass_properties().cg, dtype=float)
    root, along = np.asarray(frames.root, dtype=float), np.asarray(frames.along, dtype=float)
    chord_dir = np.asarray(frames.chord_dir, dtype=float)
    line = root + s[..., None] * along - cg
    leading = line + 0.5 * chord[..., None] * chord_dir
    trailing = line - 0.5 * chord[..., None] * chord_dir
    return np.concatenate([leading, trailing[:, ::-1]], axis=1)


def planform_in_world(design, throw, flight, t, poses: FlightPoses | None = None):
    """The blade outlines of `planform_outline` placed at time ``t`` (s) of ``flight``
    (a `boomerang_jax.Trajectory` of ``design`` thrown as ``throw``): earth frame, m,
    ``(blades, points, 3)``, or ``(n, blades, points, 3)`` for ``n`` times. The body
    origin (the CG) sits at the flight's position, the outline turned by its attitude
    (`FlightPoses`; pass ``poses`` to reuse one built for this flight)."""
    poses = FlightPoses(design, throw, flight) if poses is None else poses
    body = planform_outline(design)
    position, attitude = poses.position(t), poses.attitude(t)
    world = position[:, None, None, :] + np.einsum("nij,bpj->nbpi", attitude, body)
    return world[0] if np.ndim(t) == 0 else world


# --- frame times ----------------------------------------------------------------------
class Playback(NamedTuple):
    """When the frames are taken and how they play.

    ``times``: flight time of each frame (s); ``fps``: frames per second of animation;
    ``speed``: mean playback speed, flight seconds per second of animation;
    ``stroboscopic``: whether the frames are locked to the spin phase;
    ``turns_per_frame``: the whole spin revolutions skipped between frames (stroboscopic
    only, else 0); ``spin_step``: the apparent turn of the blades from one frame to the
    next (rad; for even frames, the mean true turn)."""

    times: np.ndarray
    fps: float
    speed: float
    stroboscopic: bool
    turns_per_frame: int
    spin_step: float


#: The frame rate of even frames, and the most a stroboscope plays at (frames/s).
DEFAULT_FPS = 30.0


def _check_positive(name, value):
    if not (value > 0 and math.isfinite(value)):
        raise DesignError(f"animation {name} = {value!r}; a finite number > 0 is required")


def frame_times(
    poses: FlightPoses,
    *,
    fps: float | None = None,
    speed: float | None = None,
    max_frames: int = 150,
    spin_step: float = DEFAULT_SPIN_STEP,
) -> Playback:
    """Frame times of an animation of ``poses``'s flight, from ``t_start`` to ``t_end``.

    ``speed`` given (a fraction of real time): even frames every ``speed / fps`` flight
    seconds, plus the end, played at ``fps`` (default `DEFAULT_FPS`); a
    `boomerang_jax.DesignError` if that needs more than ``max_frames`` frames.

    ``speed=None`` (the default): a stroboscope locked to the spin. A frame is taken each
    time the spin phase has advanced by ``m`` whole turns plus ``spin_step`` (rad), with
    the smallest ``m >= 0`` that fits the whole flight into ``max_frames`` frames (the end
    is added as a last frame), played at ``fps``, by default the rate that shows the path
    at real time, at most `DEFAULT_FPS` (slow motion where that is reached). Why: a ~10 Hz
    spin needs ~100 frames a second of flight to be followed by eye, which a bounded
    frame count cannot give a flight of seconds; frames at even times would alias it into
    a random-looking or backward turn. The stroboscope shows the true attitude at every
    frame time, yet the blades appear to turn slowly in their true sense, by
    ``spin_step`` a frame; the frame count is then about the flight's revolutions (``m >=
    1``) or ``1 / spin_step`` per radian of spin (a short flight, ``m = 0``: slow motion).
    """
    if max_frames < 2:
        raise DesignError(f"animation max_frames = {max_frames!r}; at least 2 are required")
    if fps is not None:
        _check_positive("fps", fps)
    t0, t1 = poses.t_start, poses.t_end
    duration = t1 - t0
    spin = poses.handedness * (poses.phase[-1] - poses.phase[0])
    if speed is not None:
        _check_positive("speed", speed)
        fps = DEFAULT_FPS if fps is None else fps
        step = speed / fps
        times = t0 + step * np.arange(int(math.floor(duration / step + 1e-9)) + 1)
        if t1 - times[-1] > 1e-6 * step:
            times = np.append(times, t1)
        if len(times) > max_frames:
            raise DesignError(
                f"animation speed = {speed:g} x real time at {fps:g} fps needs {len(times)} "
                f"frames for this {duration:.3g} s flight, more than max_frames = "
                f"{max_frames}: raise max_frames or speed, or leave speed unset (stroboscopic)"
            )
        turn = spin / max(len(times) - 1, 1)
        return Playback(times, float(fps), float(speed), False, 0, float(turn))
    if not (0.0 < spin_step < math.pi):
        raise DesignError(f"animation spin_step = {spin_step!r} rad; 0 < spin_step < pi needed")
    if not spin > spin_step:  # the spin lost, or too short a flight: even frames
        times = np.linspace(t0, t1, max_frames)
    else:
        turns = max(0, math.ceil((spin / (max_frames - 2) - spin_step) / (2 * np.pi)))
        advance = 2 * np.pi * turns + spin_step
        targets = advance * np.arange(int(math.floor(spin / advance + 1e-9)) + 1)
        # Invert the phase on a grid fine enough for the cubic between save points.
        fine = np.linspace(t0, t1, 16 * len(poses.times))
        phase = np.maximum.accumulate(poses.handedness * poses.spin_phase(fine))
        times = np.interp(targets, phase, fine)
        if t1 - times[-1] > 1e-9 * max(1.0, t1):
            times = np.append(times, t1)
    if fps is None:
        fps = min(DEFAULT_FPS, (len(times) - 1) / duration)
    speed = duration * fps / (len(times) - 1)
    if spin > spin_step:
        return Playback(times, float(fps), speed, True, turns, float(spin_step))
    return Playback(times, float(fps), speed, False, 0, spin / (len(times) - 1))


# --- drawing --------------------------------------------------------------------------
def _nice_scale(x: float) -> float:
    """The smallest of 1, 2, 5, 10, 20, ... not below ``x`` (at least 1)."""
    if x <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(x))
    return next(decade * m for m in (1.0, 2.0, 5.0, 10.0) if decade * m >= x * (1 - 1e-12))


def _thrower(height: float, aim: float):
    """A stick figure ``height`` m tall standing at the origin facing azimuth ``aim``
    (rad): lines as ``(k, 3)`` arrays, and the head's centre and radius (m)."""
    side = np.array([-np.sin(aim), np.cos(aim), 0.0])  # the thrower's left
    up = np.array([0.0, 0.0, 1.0])
    hip, neck = 0.53 * height * up, 0.82 * height * up
    foot = 0.12 * height * side
    hand = 0.2 * height * side
    shoulder = neck - 0.06 * height * up
    lines = [
        np.array([-foot, hip, foot]),  # legs
        np.array([hip, neck]),  # body
        np.array(
            [shoulder - hand - 0.2 * height * up, shoulder, shoulder + hand + 0.15 * height * up]
        ),
    ]
    return lines, neck + 0.09 * height * up, 0.07 * height


def _square(limits, z=0.0):
    """The rectangle ``limits`` (x and y pairs) at height ``z``, ``(4, 3)``."""
    (x0, x1), (y0, y1) = limits[0], limits[1]
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])


def _in_box(points, centre, half):
    """``points`` with those outside the cube about ``centre`` set to NaN (breaks lines;
    mplot3d does not clip to the axes)."""
    out = np.array(points, dtype=float)
    out[np.any(np.abs(out - centre) > half, axis=-1)] = np.nan
    return out


def _style_3d(ax, limits, unit="m", zoom=1.0):
    for k, axis in enumerate("xyz"):
        getattr(ax, f"set_{axis}lim")(*limits[k])
        getattr(ax, f"set_{axis}label")(f"{axis.upper()} ({unit})", fontsize=8, labelpad=0)
    ax.set_box_aspect([limits[k][1] - limits[k][0] for k in range(3)], zoom=zoom)
    ax.tick_params(labelsize=7, pad=0)
    ax.locator_params(nbins=5)
    ax.view_init(elev=20, azim=-125)


def animate_flight(
    design,
    throw,
    flight,
    path,
    *,
    fps: float | None = None,
    speed: float | None = None,
    max_frames: int = 150,
    spin_step: float = DEFAULT_SPIN_STEP,
    thrower_height: float = 1.8,
    dpi: float = 80.0,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write an animation of ``flight`` (a concrete `boomerang_jax.Trajectory` of
    ``design`` thrown as ``throw``) to ``path`` (``.gif``, or ``.mp4`` with ffmpeg on PATH;
    checked first by `check_animation_path`) and return ``path``.

    Two 3D views, equal aspect, metres: the whole flight (ground plane z = 0 and the
    path's shadow on it, the thrower as a ``thrower_height`` m stick figure standing at
    the origin and facing the aim, the path so far, the planform at the current position
    and attitude, enlarged by the factor in the panel's title so it can be seen at the
    flight's scale), and a close-up that follows the CG with the planform at true size and
    its spin axis b3. The title gives the design, the model, the playback speed and the
    frame scheme; a time stamp shows the flight time.

    Frames and playback (`frame_times`, which says why): ``speed`` (a fraction of real
    time) gives even slow-motion frames at ``fps`` (default 30). The default, ``speed=None``,
    is a stroboscope locked to the spin: the blades appear to turn by ``spin_step`` (rad)
    a frame in their true sense while the whole flight fits in ``max_frames`` frames, and
    ``fps=None`` plays them at the rate that shows the path at real time (at most 30 fps;
    slow motion where that cap is reached, as in a flight shorter than about a second).
    For the paper's 3 s throw, 88 rad/s: about 36 frames at 12 fps, one every revolution + 24
    deg, so the 14 Hz spin is seen turning at 0.8 Hz. The playback speed and the frame
    scheme are in the title. The attitude at each frame time is the flight's
    (`FlightPoses`: slerp or disk + spin phase, named in the figure's footer).

    Written atomically: rendered to a temporary file in the same folder, then moved over
    ``path`` with `os.replace` (removed on failure). Prints nothing; ``progress(done,
    total)`` is called after each frame.
    """
    path = check_animation_path(path)
    poses = FlightPoses(design, throw, flight)
    playback = frame_times(poses, fps=fps, speed=speed, max_frames=max_frames, spin_step=spin_step)
    # A fresh name beside the target (the writers create it with the usual permissions).
    temporary = path.with_name(f".{path.stem}.{uuid.uuid4().hex[:12]}.partial{path.suffix}")
    try:
        _render(design, throw, flight, poses, playback, temporary, thrower_height, dpi,
                progress)  # fmt: skip
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def _scene_limits(poses, flight, thrower_height, margin):
    """Axis limits ``(3, 2)`` (m) holding the path, the thrower and ``margin`` around."""
    path = poses.positions
    end = np.asarray(flight.end_position, dtype=float)
    points = [path, np.zeros((1, 3)), [[0.0, 0.0, thrower_height]]]
    if np.all(np.isfinite(end)):
        points.append(end[None])
    points = np.vstack(points)
    low, high = points.min(0) - margin, points.max(0) + margin
    low[2] = 0.0
    return np.stack([low, high], -1)


def _render(design, throw, flight, poses, playback, outfile, thrower_height, dpi,
            progress):  # fmt: skip
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from PIL import Image

    from . import plotting  # selects the Agg backend

    class _PaletteWriter(animation.PillowWriter):
        """PillowWriter keeping each frame as a 256-colour image (what the GIF holds
        anyway), not as full RGBA: a tenth of the memory for long animations."""

        def grab_frame(self, **savefig_kwargs):
            super().grab_frame(**savefig_kwargs)
            self._frames[-1] = (
                self._frames[-1].convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
            )

    body = planform_outline(design)
    tip_radius = float(np.max(np.linalg.norm(body, axis=-1)))
    size = float(np.max(np.ptp(poses.positions, axis=0), initial=1.0))
    scale = _nice_scale(0.06 * max(size, thrower_height) / tip_radius)
    limits = _scene_limits(poses, flight, thrower_height, margin=1.2 * scale * tip_radius + 0.3)
    half = 1.6 * tip_radius  # the close-up's half width

    fig = plt.figure(figsize=(11.0, 5.4), dpi=dpi)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.5, 1.0), left=0.01, right=0.97, top=0.86,
                            bottom=0.02, wspace=0.02)  # fmt: skip
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    close = fig.add_subplot(grid[0, 1], projection="3d")
    close.patch.set_alpha(0.0)  # the flight view may reach under it
    _style_3d(ax, limits, zoom=1.1)
    colour, face = plotting.FLIGHT_COLOURS[0], plotting.FLIGHT_COLOURS[1]

    ax.add_collection3d(
        Poly3DCollection([_square(limits)], facecolor=(0.45, 0.7, 0.35, 0.22), edgecolor="0.6")
    )
    lines, head, head_radius = _thrower(thrower_height, float(throw.aim))
    for line in lines:
        ax.plot(*line.T, color="k", lw=1.5)
    angle = np.linspace(0, 2 * np.pi, 25)
    side = np.array([-np.sin(float(throw.aim)), np.cos(float(throw.aim)), 0.0])
    ring = head + head_radius * (np.cos(angle)[:, None] * side + np.sin(angle)[:, None] * [0, 0, 1])
    ax.plot(*ring.T, color="k", lw=1.5)
    end = np.asarray(flight.end_position, dtype=float)
    (path_line,) = ax.plot([], [], [], color=colour, lw=1.6)
    (shadow,) = ax.plot([], [], [], color=colour, lw=0.8, alpha=0.35)
    blades = Poly3DCollection([], facecolor=face, edgecolor="k", linewidths=0.6, alpha=0.95)
    ax.add_collection3d(blades)
    ax.set_title(f"flight (planform drawn {scale:g}x size)", fontsize=9, pad=0)

    _style_3d(close, [(-half, half)] * 3, zoom=0.95)
    close.set_title("close-up following the CG (true size)", fontsize=9, pad=0)
    (close_path,) = close.plot([], [], [], color=colour, lw=1.4)
    (axis_line,) = close.plot([], [], [], color="tab:red", lw=1.4)
    axis_label = close.text(0, 0, 0, "b3", color="tab:red", fontsize=8)
    close_ground = Poly3DCollection([], facecolor=(0.45, 0.7, 0.35, 0.3), edgecolor="none")
    close.add_collection3d(close_ground)
    close_blades = Poly3DCollection([], facecolor=face, edgecolor="k", linewidths=0.8)
    close.add_collection3d(close_blades)
    (close_cg,) = close.plot([], [], [], "k+", ms=6)

    if playback.stroboscopic and playback.turns_per_frame > 0:
        turns = playback.turns_per_frame
        scheme = (
            f"stroboscopic: a frame every {'' if turns == 1 else f'{turns} '}"
            f"spin turn{'' if turns == 1 else 's'} + {playback.spin_step / DEGREE:.0f} deg"
        )
    elif playback.stroboscopic:
        scheme = f"spin slowed to {playback.spin_step / DEGREE:.0f} deg a frame"
    else:
        scheme = "even frames"
    hand = "right" if design.handedness > 0 else "left"
    fig.suptitle(
        f"{design.name} ({hand}-handed), {flight.model.name} model\nplayback "
        f"{playback.speed:.2g}x real time at {playback.fps:.3g} fps; {scheme}",
        fontsize=10,
    )
    fig.text(0.01, 0.01, f"attitude between save points: {poses.method}", fontsize=7,
             color="0.4")  # fmt: skip
    stamp = fig.text(0.02, 0.80, "", fontsize=11, family="monospace")

    times = playback.times
    world = planform_in_world(design, throw, flight, times, poses=poses)
    centres = poses.position(times)
    spin_axes = poses.attitude(times)[:, :, 2]
    if Path(outfile).suffix.lower() == ".gif":
        writer = _PaletteWriter(fps=playback.fps)
    else:
        writer = animation.FFMpegWriter(fps=playback.fps, bitrate=2400)
    total = len(times)
    try:
        with writer.saving(fig, str(outfile), dpi):
            for k, t in enumerate(times):
                centre = centres[k]
                so_far = np.vstack([poses.positions[poses.times < t], centre])
                if k == total - 1 and np.all(np.isfinite(end)) and t >= poses.t_end:
                    so_far = np.vstack([so_far, end])
                path_line.set_data_3d(*so_far.T)
                shadow.set_data_3d(so_far[:, 0], so_far[:, 1], 0.0 * so_far[:, 2])
                blades.set_verts(list(centre + scale * (world[k] - centre)))
                box = [(c - half, c + half) for c in centre]
                for j, axis in enumerate("xyz"):
                    getattr(close, f"set_{axis}lim")(*box[j])
                close.set_box_aspect((1, 1, 1), zoom=0.95)
                close_path.set_data_3d(*_in_box(so_far, centre, half).T)
                close_blades.set_verts(list(world[k]))
                tip = centre + 0.9 * half * spin_axes[k]
                axis_line.set_data_3d(*np.stack([centre, tip]).T)
                axis_label.set_position_3d(centre + 0.97 * half * spin_axes[k])
                close_cg.set_data_3d([centre[0]], [centre[1]], [centre[2]])
                ground = centre[2] - half <= 0.0
                close_ground.set_verts([_square(box)] if ground else [])
                stamp.set_text(f"t = {t:6.3f} s\nz = {centre[2]:6.2f} m")
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, total)
    finally:
        plt.close(fig)
