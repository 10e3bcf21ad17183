"""Facing the audience: the dancer's heading steered softly back towards the camera (+z).

The paper builds its dance from capture clips as they were recorded, and each clip's seam
places the next clip at the heading the previous one ended on (§6, the root alignment of a
transition), so the heading of a long dance wanders: measured on a 90 BPM streaming dance it
was side-on or facing away 96 % of the time. Choreography is performed towards an audience,
so both paths add one correction, a yaw about the root joint, after the dance is built:

- the *heading* of a pose is the yaw of the body's forward axis (up x the left-to-right hip
  vector, as :func:`offline.motion.body.body_frames`), read from the root rotation and the
  rest pose's hip vector;
- the correction ``c(t)`` follows the heading only where it has left a dead zone of
  :data:`DEAD_DEG` around the front, at a rate proportional to the excess
  (:data:`GAIN_PER_S`) and at most :data:`RATE_DEG_S` (or :data:`TURN_SHARE` of the
  clip's own turn rate while it turns faster): a twist or a look to the side is the clip's own and
  stays; a clip that turns and stays turned is brought back within a second or two;
- a spin (a turn one way through :data:`SPIN_MIN_DEG` or more, :func:`spin_mask`) is left
  alone, so it is drawn whole and ends where it began.

The correction turns the body about its standing foot (:func:`steer_pivoted`), so a
planted foot stays planted and the root's path bends around it. :func:`steer_front` is
causal; only :func:`spin_mask` reads ahead, to the end of a turn, which the streaming
picker knows too: it computes the same correction as each move is committed, the move
whole.
"""

from __future__ import annotations

import numpy as np

from offline.errors import ParameterError
from offline.motion.body import map_skeleton
from offline.motion.skeleton import Motion, Skeleton, quat_apply, quat_mul

DEAD_DEG: float = 30.0
"""Heading free of correction on either side of the front [degrees]."""
GAIN_PER_S: float = 1.5
"""Correction rate per radian outside the dead zone [1/s]."""
RATE_DEG_S: float = 90.0
"""Fastest correction outside a turn [degrees/s]."""

PIVOT_SOFT_M: float = 0.02
"""The pivot moves from one ankle to the other as their heights cross, over about this
height difference [m] (:func:`pivots`)."""
FULL_SPEED_M_S: float = 0.4
"""Mean body-point speed at which the correction runs at full rate [m/s]
(:func:`motion_weight`)."""
STILL_WEIGHT: float = 0.0
"""The correction's share when the body is still: none, so that a rest is still (a dancer
resting side-on stays so; measured with 0.1, 9 deg/s, the resting hands moved 8 cm/s)."""
TURN_SHARE: float = 0.4
"""While the clip turns, the correction may add this share of its turn rate: a turn of 360
degrees stays a turn (of 216-504 degrees), and a dancer who turns often still comes back.

Measured with the final weights (:func:`motion_weight`) on two offline CMU salsa dances
and a streamed default-library dance (share of frames within 60 degrees of the camera;
foot skating): uncorrected 0.27 / 0.30 / 0.13 (skating 0.129 / 0.269 / 0.000); with 0.4
of the turn 0.67 / 0.51 / 0.85 (0.137 / 0.293 / 0.000); without 0.60 / 0.49 / 0.85; with
0.6, 0.54 / 0.59 / 0.85. The salsa takes turn a quarter of the time and more, and
stay below 80 %."""

SPIN_RATE_DEG_S: float = 60.0
"""A clip turning faster than this (smoothed over :data:`SPIN_SMOOTH_S`) is in a turn
[degrees/s] (:func:`spin_mask`)..."""
SPIN_MIN_DEG: float = 360.0 - DEAD_DEG
"""...and a turn of at least this much in all, a full turn to within the dead zone, is a
spin, which the correction leaves alone [degrees]: it ends where it began, so it needs no
correction to face front again, and it is drawn whole. A 360-degree jump turn of the default
library (135 deg/s) was opposed at :data:`RATE_DEG_S` and drawn as a turn of 163 degrees,
which left the dancer facing away for the 2-3 s the correction then took. A partial turn
(a half turn that stays, a turn and back) is still brought back to the front as before:
left alone it would end facing away. Measured on the offline default dances (share of
frames within 60 degrees of the camera): coconut_run2 0.79 -> 0.84, keep_on_rolling 0.835
-> 0.840, harp_harmony and tttheme2 unchanged (0.87, 0.83); with 270 degrees, harp_harmony
fell to 0.77 (its step turns of 330 degrees there and back were left alone)."""
SPIN_SMOOTH_S: float = 0.15
"""Window of the turn rate's running mean in :func:`spin_mask` [s]."""
SPIN_GAP_S: float = 0.25
"""A pause in a turn shorter than this does not end it [s]."""

SPIN_MATCH_DEG_S: float = 180.0
"""A seam between two clips needs their headings turning at rates this close [degrees/s]
(:func:`heading_rates_deg_s`): the velocity similarity of Eq. 24 is taken in the body's own
frame and misses a spin, so a seam could cut out of a spin and leave the body turned away
(offline, a 360-degree jump turn cut after 170 degrees, then the next clip danced with the
back to the camera), or start one mid-turn; streaming, a seam out of a salsa turn at 990
deg/s moved the hands 28 cm in a frame. Both paths apply it."""

_UP = 1  # y


def heading_rates_deg_s(
    motion: Motion, times_s: np.ndarray, *, h_s: float = 1.0 / 60.0
) -> np.ndarray:
    """How fast the root's heading turns at clip times ``times_s`` [degrees/s], ``(N,)``.

    A central difference of :func:`root_yaw_rad` over +-``h_s`` (clamped to the clip).
    """
    t = np.asarray(times_s, dtype=np.float64)
    lo = motion.sample(np.clip(t - h_s, 0.0, motion.duration_s)).rotations[:, 0]
    hi = motion.sample(np.clip(t + h_s, 0.0, motion.duration_s)).rotations[:, 0]
    turn = np.angle(np.exp(1j * (root_yaw_rad(hi) - root_yaw_rad(lo))))
    return np.degrees(turn) / (2.0 * h_s)


def rest_heading_rad(skeleton: Skeleton) -> float:
    """Heading of the rest pose (every rotation the identity) [rad], 0 facing +z.

    The forward axis is ``up x (right hip - left hip)`` (y up); its yaw is
    ``atan2(forward_x, forward_z)``. A pose's heading is this plus the yaw of its root
    rotation (:func:`headings_rad`).
    """
    one = np.zeros((1, skeleton.n_joints, 4))
    one[..., 3] = 1.0
    rest = Motion(skeleton, 30.0, np.zeros((1, 3)), one, name="rest")
    pts = map_skeleton(skeleton).points(rest)
    across = pts["r_hip"][0] - pts["l_hip"][0]
    forward = np.cross([0.0, 1.0, 0.0], across)
    return float(np.arctan2(forward[0], forward[2]))


def root_yaw_rad(root_quats: np.ndarray) -> np.ndarray:
    """Yaw about the vertical of root rotations ``(T, 4)`` (x, y, z, w) [rad], ``(T,)``."""
    q = np.asarray(root_quats, dtype=np.float64)
    return 2.0 * np.arctan2(q[..., _UP], q[..., 3])


def headings_rad(root_quats: np.ndarray, rest_rad: float) -> np.ndarray:
    """Body heading [rad] of poses with these root rotations ``(T, 4)``: ``(T,)``, wrapped."""
    h = root_yaw_rad(root_quats) + rest_rad
    return np.angle(np.exp(1j * h))


def spin_mask(headings: np.ndarray, dt_s: float) -> np.ndarray:
    """Which samples of a heading ``(T,)`` [rad] (every ``dt_s`` [s]) are inside a spin.

    A turn is a run of samples turning one way faster than :data:`SPIN_RATE_DEG_S` (the
    rate's running mean over :data:`SPIN_SMOOTH_S`), pauses shorter than
    :data:`SPIN_GAP_S` included, a turn the other way not; a turn through
    :data:`SPIN_MIN_DEG` or more is a spin. It reads the whole array (a turn's end decides
    it), which both callers have: the offline dance whole, the streaming picker each
    committed move to its end.

    Returns
    -------
    np.ndarray [shape=(T,)], bool
    """
    h = np.unwrap(np.asarray(headings, dtype=np.float64))
    out = np.zeros(h.size, dtype=bool)
    if h.size < 2 or not dt_s > 0:
        return out
    k = max(1, round(SPIN_SMOOTH_S / dt_s))
    rate = np.convolve(np.gradient(h) / dt_s, np.full(k, 1.0 / k), mode="same")
    fast = np.radians(SPIN_RATE_DEG_S)
    gap = max(1, round(SPIN_GAP_S / dt_s))
    for sign in (1.0, -1.0):  # a turn one way, then back, is two turns
        idx = np.flatnonzero(sign * rate > fast)
        if idx.size == 0:
            continue
        # close short pauses, unless the body turned the other way in between
        apart = np.diff(idx) > 1
        for j in np.flatnonzero(apart):
            a, b = idx[j], idx[j + 1]
            if b - a > gap or np.any(-sign * rate[a:b] > fast):
                continue
            apart[j] = False
        breaks = np.flatnonzero(apart)
        starts = np.concatenate([[idx[0]], idx[breaks + 1]])
        ends = np.concatenate([idx[breaks], [idx[-1]]])
        for a, b in zip(starts, ends, strict=True):
            if sign * (h[b] - h[a]) >= np.radians(SPIN_MIN_DEG):
                out[a : b + 1] = True
    return out


def steer_front(
    headings: np.ndarray,
    dt_s: float,
    c0_rad: float = 0.0,
    weight: np.ndarray | None = None,
    spin: np.ndarray | None = None,
) -> np.ndarray:
    """The correction ``c`` [rad] for a heading sampled every ``dt_s`` [s], from ``c0_rad``.

    ``c[k] = c[k-1] + dt * clip(GAIN * excess, +-RATE)`` where ``excess`` is how far the
    corrected heading ``h[k] - c[k-1]`` (wrapped) lies outside +-:data:`DEAD_DEG`; while
    the clip turns faster than ``RATE / TURN_SHARE``, the step is up to
    :data:`TURN_SHARE` of its own turn instead.

    Parameters
    ----------
    headings : np.ndarray [shape=(T,)] [rad]
    dt_s : float > 0 [s]
    c0_rad : float [rad]
        The correction before the first sample (continuity across calls).
    weight : np.ndarray [shape=(T,)] in [0, 1], optional
        Scales each step (:func:`motion_weight`: no correction while the body is still).
    spin : np.ndarray [shape=(T,)], bool, optional
        Samples inside a spin (:func:`spin_mask`), where the correction holds still.

    Returns
    -------
    np.ndarray [shape=(T,)] [rad], not wrapped
    """
    if not dt_s > 0:
        raise ParameterError(f"dt_s={dt_s!r} must be > 0 [s]")
    h = np.asarray(headings, dtype=np.float64)
    out = np.empty_like(h)
    dead = np.radians(DEAD_DEG)
    # the clip's own turn rate [rad per sample]: a turn may carry more correction
    turn = np.abs(np.angle(np.exp(1j * np.diff(h, prepend=h[:1]))))
    step = np.maximum(np.radians(RATE_DEG_S) * dt_s, TURN_SHARE * turn)
    if weight is not None:
        step = step * np.clip(np.asarray(weight, dtype=np.float64), 0.0, 1.0)
    if spin is not None:
        step = np.where(np.asarray(spin, dtype=bool), 0.0, step)
    c = float(c0_rad)
    for k in range(h.size):
        d = float(np.angle(np.exp(1j * (h[k] - c))))
        excess = max(0.0, abs(d) - dead)
        if excess > 0.0:
            grow = max(GAIN_PER_S * excess * dt_s, TURN_SHARE * float(turn[k]))
            c += float(np.sign(d)) * min(float(step[k]), grow)
        out[k] = c
    return out


def yaw_quats(angles_rad: np.ndarray) -> np.ndarray:
    """Rotations about the vertical by ``angles_rad`` ``(T,)``: ``(T, 4)`` (x, y, z, w)."""
    a = 0.5 * np.asarray(angles_rad, dtype=np.float64)
    q = np.zeros((*a.shape, 4))
    q[..., _UP] = np.sin(a)
    q[..., 3] = np.cos(a)
    return q


def motion_weight(points_m: np.ndarray, dt_s: float) -> np.ndarray:
    """How much correction each sample may carry: the body's own speed, ``(T,)`` in [0, 1].

    The mean speed of the body points ``(T, P, 3)`` [m] (backward differences) over
    :data:`FULL_SPEED_M_S`, clipped to [:data:`STILL_WEIGHT`, 1]. A key-pose is a stop of
    the whole body (Laban's weight effort, §4.2); turning the body there moves the hands,
    0.5 m from the axis, at 0.8 m/s per 90 deg/s and blurs the stop, so the correction is
    carried by the motion itself. Measured on six streamed default-library dances and an
    offline one (beat alignment of the drawn motion, music -> motion, mean; front share
    min / mean): uncorrected 0.892 (0.09 / 0.51); full rate at 1.6 m/s 0.890 (0.64 /
    0.87: a step turn that keeps turning slowly outran it); at 0.4 m/s 0.889 (0.83 /
    0.94); at 0.25 m/s 0.885. Unweighted, on the six streamed ones: 0.874 against 0.883.
    """
    p = np.asarray(points_m, dtype=np.float64)
    if p.shape[0] < 2:
        return np.full(p.shape[0], STILL_WEIGHT)
    v = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=1) / dt_s
    return np.clip(np.concatenate([v[:1], v]) / FULL_SPEED_M_S, STILL_WEIGHT, 1.0)


def pivots(l_ankle: np.ndarray, r_ankle: np.ndarray) -> np.ndarray:
    """The point the correction turns about: the lower ankle, on the floor, ``(T, 3)`` [m].

    A soft choice (a logistic weight of the height difference, :data:`PIVOT_SOFT_M`), so
    the pivot glides from foot to foot instead of jumping: both ankles ``(T, 3)``, y up.
    """
    lo, ro = np.asarray(l_ankle, dtype=np.float64), np.asarray(r_ankle, dtype=np.float64)
    z = np.clip((lo[:, 1] - ro[:, 1]) / PIVOT_SOFT_M, -50.0, 50.0)
    w = 1.0 / (1.0 + np.exp(z))  # the left foot's share: 1 when it is the lower one
    out = w[:, None] * lo + (1.0 - w[:, None]) * ro
    out[:, 1] = 0.0
    return out


def steer_pivoted(
    headings: np.ndarray,
    pivot_m: np.ndarray,
    dt_s: float,
    *,
    c0_rad: float | None = None,
    shift0_m: np.ndarray | None = None,
    pivot0_m: np.ndarray | None = None,
    weight: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The correction's yaw ``c`` [rad] and shift ``tau`` [m] for each sample.

    A pose ``p`` is drawn at ``R(-c) p + tau``. Each step turns the body by the change of
    ``c`` about the pivot (:func:`pivots`) of the previous sample, so a planted foot stays
    where it is and the root moves around it, as a dancer turns on the standing foot:
    ``tau_k = tau_{k-1} + (R(-c_{k-1}) - R(-c_k)) f_{k-1}``. (Turning about the root
    instead made the CMU salsa dances slide their feet on 0.39-0.61 of the frames, against
    0.13-0.27 uncorrected.)

    Parameters
    ----------
    headings : np.ndarray [shape=(T,)] [rad]
    pivot_m : np.ndarray [shape=(T, 3)] [m]
    dt_s : float > 0 [s]
    c0_rad : float [rad], optional
        The correction before the first sample (continuing an earlier call). Default: a
        start, where the first pose faces front and stays where it stands (``c0`` is its
        heading, the shift turns it about its pivot).
    shift0_m : np.ndarray [shape=(3,)] [m], optional
        The shift before the first sample (with ``c0_rad``; default for a start).
    pivot0_m : np.ndarray [shape=(3,)] [m], optional
        The pivot before the first sample (default: the first sample's).
    weight : np.ndarray [shape=(T,)], optional
        :func:`steer_front`'s.

    Returns
    -------
    c : np.ndarray [shape=(T,)] [rad]
    tau : np.ndarray [shape=(T, 3)] [m]
    """
    f = np.asarray(pivot_m, dtype=np.float64)
    if c0_rad is None:  # a start: the first pose faces front where it stands
        c0_rad = float(np.asarray(headings)[0])
        shift0_m = f[0] - quat_apply(yaw_quats(np.array(-c0_rad)), f[0])
    elif shift0_m is None:
        raise ParameterError("steer_pivoted: shift0_m must come with c0_rad")
    c = steer_front(headings, dt_s, c0_rad, weight, spin_mask(headings, dt_s))
    f_prev = np.concatenate([f[:1] if pivot0_m is None else np.asarray(pivot0_m)[None], f[:-1]])
    c_prev = np.concatenate([[c0_rad], c[:-1]])
    step = quat_apply(yaw_quats(-c_prev), f_prev) - quat_apply(yaw_quats(-c), f_prev)
    tau = np.asarray(shift0_m, dtype=np.float64)[None, :] + np.cumsum(step, axis=0)
    return c, tau


def face_front(motion: Motion) -> Motion:
    """``motion`` turned so that it faces the camera (+z) (module notes).

    Parameters
    ----------
    motion : Motion
        y up; its root joint is joint 0.

    Returns
    -------
    Motion
        Same skeleton and frame rate; each frame turned by ``-c(t)`` about the standing
        foot (:func:`steer_pivoted`), ``c`` starting at the first pose's heading (it faces
        front).
    """
    if motion.n_frames == 0:
        return motion
    body = map_skeleton(motion.skeleton, name=motion.name)
    pts = body.points(motion)
    h = headings_rad(motion.rotations[:, 0], rest_heading_rad(motion.skeleton))
    piv = pivots(pts["l_ankle"], pts["r_ankle"])
    w = motion_weight(np.stack(list(pts.values()), axis=1), 1.0 / motion.fps)
    c, tau = steer_pivoted(h, piv, 1.0 / motion.fps, weight=w)
    turn = yaw_quats(-c)
    rot = motion.rotations.copy()
    rot[:, 0] = quat_mul(turn, rot[:, 0])
    root = quat_apply(turn, motion.root_positions) + tau
    return motion._with(rotations=rot, root_positions=root)
