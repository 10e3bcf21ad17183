"""A clip made fit to dance with: capture glitches repaired, the floor at height 0.

Motion capture carries two faults that a dance built from it copies (measured on the 14 CMU
salsa takes at 120 Hz):

- *glitches*: frames where a marker swap or a T-pose at the take's start moves a joint
  further in one frame than a body can (every take's first two or three frames, 22-28 m/s;
  take 60_04 at 2.9 s, 39 m/s), where the takes' 99th percentile of the fastest joint is
  4.4-7.1 m/s;
- *the floor*: each take stands at its own height (the two dancers' feet 2-3 cm apart, a
  clip's lowest foot 4 cm under another's), so a dance that joins them sinks into the floor
  or hovers.

:func:`clean_clip` finds the glitches (:func:`glitch_frames`), replaces them by the motion
interpolated between the clean frames either side (:func:`repair`), and shifts the clip so
that its feet stand at height 0 (:func:`floor_height`). The library does it once, when it
analyses a clip, so that every path (the offline synthesis, the streaming picker) dances
the cleaned clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offline.errors import DanceError
from offline.motion.skeleton import Motion, quat_slerp

GLITCH_MIN_M_S: float = 15.0
"""A joint faster than this in one frame [m/s] is a glitch, if also ..."""
GLITCH_RATIO: float = 3.0
"""... faster than this many times the clip's 99th percentile of its fastest joint (a
clip of fast kicks keeps its kicks)."""
GLITCH_PAD: int = 1
"""Frames either side of a glitch that are repaired too."""
FLOOR_PERCENTILE: float = 1.0
"""The floor is this percentile over frames of the lowest foot point (ankle or toe):
robust to a few frames of capture noise below it."""


@dataclass(frozen=True)
class Cleanup:
    """What :func:`clean_clip` changed.

    Attributes
    ----------
    repaired_frames : int
        Frames replaced by interpolation (glitches and their padding).
    floor_shift_m : float [m]
        How far the clip was lowered (negative: raised) to put its floor at 0.
    """

    repaired_frames: int = 0
    floor_shift_m: float = 0.0


def frame_speeds(motion: Motion) -> np.ndarray:
    """The fastest joint of each step between frames [m/s], ``(T - 1,)``."""
    pos = motion.positions()
    return np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1) * motion.fps


def glitch_frames(motion: Motion) -> np.ndarray:
    """Frames a glitch touches, ``(T,)`` bool (module notes).

    A step between two frames is a glitch where its fastest joint exceeds both
    :data:`GLITCH_MIN_M_S` and :data:`GLITCH_RATIO` times the clip's 99th percentile; both
    frames of the step are marked, and :data:`GLITCH_PAD` more on either side.
    """
    n = motion.n_frames
    bad = np.zeros(n, dtype=bool)
    if n < 3:
        return bad
    speed = frame_speeds(motion)
    limit = max(GLITCH_MIN_M_S, GLITCH_RATIO * float(np.percentile(speed, 99)))
    steps = np.flatnonzero(speed > limit)
    for k in steps:
        bad[max(0, k - GLITCH_PAD) : min(n, k + 2 + GLITCH_PAD)] = True
    return bad


def repair(motion: Motion, bad: np.ndarray) -> Motion:
    """``motion`` with the ``bad`` frames replaced by the clean motion either side.

    Each run of bad frames is interpolated between the clean frames that bracket it:
    rotations by slerp, root position (and joint translations) linearly; a run at the
    clip's start or end holds the nearest clean frame. Returns ``motion`` itself when
    nothing is bad, or when nothing is clean (there is nothing to interpolate from).
    """
    bad = np.asarray(bad, dtype=bool)
    if not bad.any() or bad.all():
        return motion
    rot = motion.rotations.copy()
    root = motion.root_positions.copy()
    trans = None if motion.translations is None else motion.translations.copy()
    n = motion.n_frames
    k = 0
    while k < n:
        if not bad[k]:
            k += 1
            continue
        end = k
        while end < n and bad[end]:
            end += 1
        a, b = k - 1, end  # the clean frames either side (-1 or n where there is none)
        a_ = a if a >= 0 else b
        b_ = b if b < n else a
        w = (np.arange(k, end) - a) / max(1, b - a) if a >= 0 and b < n else np.zeros(end - k)
        rot[k:end] = quat_slerp(
            np.broadcast_to(rot[a_], rot[k:end].shape),
            np.broadcast_to(rot[b_], rot[k:end].shape),
            w[:, None],
        )
        root[k:end] = (1.0 - w)[:, None] * root[a_] + w[:, None] * root[b_]
        if trans is not None:
            trans[k:end] = (1.0 - w)[:, None, None] * trans[a_] + w[:, None, None] * trans[b_]
        k = end
    return motion._with(rotations=rot, root_positions=root, translations=trans)


def floor_height(motion: Motion) -> float | None:
    """Where the clip's feet stand [m]: :data:`FLOOR_PERCENTILE` of the lowest foot point
    per frame; None for a rig without recognisable feet."""
    from offline.metrics import foot_points

    try:
        feet = foot_points(motion)  # (2, 2, T, 3)
    except (DanceError, KeyError):
        return None
    lowest = feet[..., 1].reshape(-1, motion.n_frames).min(axis=0)
    return float(np.percentile(lowest, FLOOR_PERCENTILE))


CLEAN_PASSES: int = 3
"""Rounds of :func:`glitch_frames` and :func:`repair`: a large glitch raises the clip's
99th percentile, so a smaller one beside it shows only once the large one is gone (take
60_04: 39 m/s at 2.9 s, then 16 m/s at 2.2 s)."""


def clean_clip(motion: Motion) -> tuple[Motion, Cleanup]:
    """``motion`` with its glitches repaired and its feet on the floor (module notes)."""
    bad = np.zeros(motion.n_frames, dtype=bool)
    for _ in range(CLEAN_PASSES):
        found = glitch_frames(motion)
        if not found.any():
            break
        bad |= found
        motion = repair(motion, bad)
    floor = floor_height(motion) if motion.n_frames else None
    if floor is None:
        return motion, Cleanup(int(bad.sum()), 0.0)
    root = motion.root_positions.copy()
    root[:, 1] -= floor
    return motion._with(root_positions=root), Cleanup(int(bad.sum()), floor)


LIFT_WINDOW_S: float = 0.15
""":func:`lift_above_floor` spreads each lift over this long either side [s]."""


def lift_above_floor(motion: Motion, floor_m: float = 0.0) -> Motion:
    """``motion`` raised wherever a foot would go below ``floor_m``, smoothly.

    The deficit ``d(t) = max(0, floor - lowest foot point)`` is taken as its running maximum
    over +-:data:`LIFT_WINDOW_S` and then averaged over the same window (a triangle
    kernel): the average of values that are each >= ``d(t)`` is >= ``d(t)``, so no foot
    stays below the floor, and the lift fades in and out over 0.15 s instead of popping.
    A seam between two poses whose blend bends a knee through the floor, or a clip that
    crouches lower than its floor, is lifted; everything else is untouched. A rig without
    recognisable feet is returned as it is.
    """
    from offline.dsp import maximum_filter1d
    from offline.metrics import foot_points

    if motion.n_frames == 0:
        return motion
    try:
        feet = foot_points(motion)
    except (DanceError, KeyError):
        return motion
    lowest = feet[..., 1].reshape(-1, motion.n_frames).min(axis=0)
    deficit = np.maximum(0.0, floor_m - lowest)
    if not deficit.any():
        return motion
    half = max(1, round(LIFT_WINDOW_S * motion.fps))
    peak = maximum_filter1d(deficit, size=2 * half + 1, mode="nearest")
    kernel = np.concatenate([np.arange(1, half + 2), np.arange(half, 0, -1)]).astype(float)
    kernel /= kernel.sum()
    padded = np.pad(peak, half, mode="edge")
    lift = np.convolve(padded, kernel, mode="valid")
    root = motion.root_positions.copy()
    root[:, 1] += np.maximum(lift, deficit)
    return motion._with(root_positions=root)


PLANT_HEIGHT_M: float = 0.05
"""A foot whose lowest point (ankle or toe) is within this of the floor bears weight [m]:
fully up to half of it, fading to none at it (the contact test of
:func:`offline.metrics.foot_skating`)."""
PLANT_FREE_M_S: float = 0.0
"""A foot bearing weight may slide this fast without correction [m/s]; only what is faster
is taken out (a pivot on the ball of the foot keeps its toe still and needs no allowance).
Measured on the 10 pieces with the CMU salsa library (share of frames with a foot sliding
faster than 0.75 m/s within 5 cm of the floor, the source clips 0.358): uncorrected 0.421;
0.4 m/s: 0.384; 0.2 m/s: 0.364; 0: 0.355."""
PLANT_SOFT_M: float = 0.02
"""The weight passes from one foot to the other as their heights cross, over about this
height difference [m]."""
PLANT_SMOOTH_S: float = 0.03
"""The correction's velocity is smoothed by a Gaussian of this width [s], so the root's
path stays smooth where the correction starts and stops."""


def plant_feet(motion: Motion, floor_m: float = 0.0) -> Motion:
    """``motion`` with the root moved so that a foot on the floor does not slide.

    Joining clips (the blend of two postures at a seam), turning the dance towards the
    audience and the time warp all move the feet in ways no capture did; a standing foot
    slides. Here the root's horizontal path is corrected, frame by frame: the weight-bearing
    foot is the lower one (shares by a logistic of the height difference,
    :data:`PLANT_SOFT_M`), bearing weight while its lowest point is near the floor
    (:data:`PLANT_HEIGHT_M`); whatever of that point's horizontal velocity exceeds
    :data:`PLANT_FREE_M_S` is subtracted from the root's velocity (smoothed over
    :data:`PLANT_SMOOTH_S`, then integrated), so the whole body moves with the standing
    foot held. The posture is never changed (no IK: the knee jerks of
    :data:`offline.synthesis.transitions.PIN_FEET`), nor the height; in the air, nothing
    is corrected, and a foot that slides slowly keeps its slide. The correction is a
    running sum: the dancer ends a little elsewhere on the floor than uncorrected.

    Parameters
    ----------
    motion : Motion
        y up, metres.
    floor_m : float [m]
        Height of the floor.

    Returns
    -------
    Motion
        Same skeleton, frames and rotations; a rig without recognisable feet unchanged.
    """
    from offline.dsp import gaussian_filter1d
    from offline.metrics import foot_points

    if motion.n_frames < 3:
        return motion
    try:
        feet = foot_points(motion)  # (2 feet, 2 points, T, 3)
    except (DanceError, KeyError):
        return motion
    dt = 1.0 / motion.fps
    heights = feet[..., 1]
    lowest = np.argmin(heights, axis=1)  # (2, T): the point that touches
    low_h = np.min(heights, axis=1)
    vel = np.gradient(feet[..., [0, 2]], dt, axis=2)  # (2, 2, T, 2) horizontal
    v_low = np.take_along_axis(vel, lowest[:, None, :, None], axis=1)[:, 0]  # (2, T, 2)
    near = np.clip((floor_m + PLANT_HEIGHT_M - low_h) / (0.5 * PLANT_HEIGHT_M), 0.0, 1.0)
    near = near * near * (3.0 - 2.0 * near)  # smoothstep
    z = np.clip((low_h[0] - low_h[1]) / PLANT_SOFT_M, -50.0, 50.0)
    left = 1.0 / (1.0 + np.exp(z))  # the left foot's share: 1 when it is the lower
    weight = near * np.stack([left, 1.0 - left])  # (2, T)
    speed = np.linalg.norm(v_low, axis=-1)
    excess = v_low * np.maximum(0.0, 1.0 - PLANT_FREE_M_S / np.maximum(speed, 1e-9))[..., None]
    dv = -(weight[..., None] * excess).sum(axis=0)  # (T, 2) [m/s]
    sigma = PLANT_SMOOTH_S * motion.fps
    if sigma > 0.3:
        dv = gaussian_filter1d(dv, sigma, axis=0, mode="nearest")
    offset = np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (dv[1:] + dv[:-1]) * dt, axis=0)])
    root = motion.root_positions.copy()
    root[:, [0, 2]] += offset
    return motion._with(root_positions=root)
