"""Quality metrics of a dance: beat alignment, beat hits, foot skating, seam jerk, intensity.

Pure functions on plain arrays and :class:`~offline.motion.skeleton.Motion` objects; they
score a result and never feed back into the synthesis. Times are in seconds, positions in
metres in the file's axes (y up), speeds in m/s.

- :func:`motion_beats`: motion beats found *independently* of the package's key-poses
  (:mod:`offline.motion.features` works on link turn rates in the body frame; here it is
  the world speed of the joints), so a metric does not grade the synthesis with its own
  detector.
- :func:`beat_alignment`: a soft, one-sided score. Music -> motion is
  ``beat_alignment(music_beats, motion_beats)``, motion -> music the reverse.
- :func:`hit_f_measure`: the beat-tracking F-measure, scored as ``mir_eval.beat.f_measure``.
- :func:`foot_skating_ratio` (and :func:`foot_skating` for per-foot details).
- :func:`jerk` and :func:`seam_jerk_ratio`: how rough the joins between clips are.
- :func:`intensity_correlation`: music intensity against motion intensity.
- :func:`naturalness`: how alive a clip looks: joint speed at its accents against its
  peak, torso bend range, knee bend while standing, the lowest foot point.
- :func:`summarize`: all of the above in one dict.

Example: music beats every 0.5 s and motion beats 50 ms late each give
``beat_alignment(music, motion, sigma_s=0.05) = exp(-1/2) = 0.607``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from offline.dsp import gaussian_filter1d, peaks_with_bases
from offline.errors import ParameterError
from offline.motion.body import map_skeleton
from offline.motion.skeleton import Motion

SMOOTH_S: float = 0.05
"""Gaussian smoothing of the mean joint speed before looking for its minima (std) [s]."""
MIN_SPACING_S: float = 0.2
"""Shortest time between two motion beats [s] (a 150 BPM eighth note)."""
MIN_DEPTH: float = 0.3
"""A motion beat's speed must lie below the lower neighbouring maximum by this fraction."""
MIN_PEAK_SPEED_M_PER_S: float = 0.02
"""The lower neighbouring maximum must reach this mean joint speed [m/s] (no beats in
numerical noise of a still pose)."""
SIGMA_S: float = 0.05
"""Width of the Gaussian in :func:`beat_alignment` [s]."""
WINDOW_S: float = 0.07
"""Hit window of :func:`hit_f_measure`, +- [s] (mir_eval's ``f_measure_threshold``)."""
FOOT_HEIGHT_M: float = 0.05
"""A foot whose lowest point is this close to the floor is in contact [m]."""
FOOT_SPEED_M_PER_S: float = 0.75
"""A foot in contact sliding faster than this skates [m/s]: 2.5 cm per 1/30 s."""
FLOOR_PERCENTILE: float = 1.0
"""The floor is this percentile over frames of the lowest foot point [%]."""
SEAM_WINDOW: int = 5
"""Frames either side of a seam searched for the largest jerk [frames]."""
SEAM_QUANTILE: float = 95.0
"""Percentile of the source clips' jerk that :func:`seam_jerk_ratio` divides by [%]."""

FEET: tuple[str, str] = ("l", "r")
"""Order of the feet in :class:`FootSkating`'s arrays."""


# ---------------------------------------------------------------- input checks


def _times(x: np.ndarray | Sequence[float], what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ParameterError(f"{what} must be a 1-D array of seconds, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{what} contains NaN or infinite times")
    return np.sort(a)


def _positive(value: float, what: str) -> float:
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"{what}={value} must be a positive number")
    return float(value)


# ---------------------------------------------------------------- beats


def joint_speed(motion: Motion) -> np.ndarray:
    """Mean over joints of the speed ``|dp/dt|`` of each joint, per frame [m/s].

    Central differences (``np.gradient``; one-sided at the first and last frame) of the
    world joint positions at the clip's fps.

    Parameters
    ----------
    motion : Motion

    Returns
    -------
    np.ndarray [shape=(T,)] [m / s]; zeros for a one-frame clip
    """
    p = motion.positions()
    if p.shape[0] < 2:
        return np.zeros(p.shape[0])
    v = np.gradient(p, 1.0 / motion.fps, axis=0)  # [m] / [s / frame] per frame = [m / s]
    return np.linalg.norm(v, axis=-1).mean(axis=1)


def motion_beats(
    motion: Motion,
    *,
    smooth_s: float = SMOOTH_S,
    min_spacing_s: float = MIN_SPACING_S,
    min_depth: float = MIN_DEPTH,
    min_peak_speed_m_per_s: float = MIN_PEAK_SPEED_M_PER_S,
) -> np.ndarray:
    """Motion beats: the moments the body (nearly) stops, as local minima of its speed.

    ``s(f)`` is :func:`joint_speed` (mean over joints of ``|dp/dt|``), smoothed with a
    Gaussian of ``smooth_s`` seconds (standard deviation). A local minimum of the smoothed
    speed is a beat if

    - it is deep: with ``m`` the lower of the highest speeds on either side before the
      speed drops below the minimum's again (scipy's prominence bases),
      ``s_min <= (1 - min_depth) m``, and ``m >= min_peak_speed_m_per_s``;
    - it is the deepest of the beats within ``min_spacing_s`` of it.

    Each beat is then placed on the lowest speed, smoothed four times less, within one
    sigma of that minimum, which undoes the shift smoothing gives close or uneven stops.
    A still stretch (a plateau) gives one beat at its middle. The first and last frames
    are never beats (there is no speed on their outer side to compare with).

    Parameters
    ----------
    motion : Motion
    smooth_s : float > 0 [s]
    min_spacing_s : float > 0 [s]
    min_depth : float in [0, 1]
    min_peak_speed_m_per_s : float >= 0 [m / s]

    Returns
    -------
    np.ndarray [shape=(n_beats,)] [s], increasing, frame times (``frame / fps``)
    """
    _positive(smooth_s, "smooth_s")
    _positive(min_spacing_s, "min_spacing_s")
    if not 0.0 <= min_depth <= 1.0:
        raise ParameterError(f"min_depth={min_depth} must lie in [0, 1]")
    if not (np.isfinite(min_peak_speed_m_per_s) and min_peak_speed_m_per_s >= 0):
        raise ParameterError(f"min_peak_speed_m_per_s={min_peak_speed_m_per_s} must be >= 0")
    speed = joint_speed(motion)
    if speed.size < 3:
        return np.zeros(0)
    sigma = max(0.5, smooth_s * motion.fps)  # [s] * [frames / s] = [frames]
    smooth = gaussian_filter1d(speed, sigma, mode="nearest")
    distance = max(1, round(min_spacing_s * motion.fps))  # [s] * [frames / s] = [frames]
    peaks, left, right = peaks_with_bases(-smooth, distance=distance)
    if peaks.size == 0:
        return np.zeros(0)
    lower_max = np.minimum(smooth[left], smooth[right])
    deep = smooth[peaks] <= (1.0 - min_depth) * lower_max
    keep = deep & (lower_max >= min_peak_speed_m_per_s) & (lower_max > 0)
    # Smoothing pushes the minima of two close stops apart and moves a minimum towards the
    # slower side of an uneven stop: place each beat on the lowest speed, smoothed four
    # times less, within one sigma of the minimum found (the middle of a tie, a plateau).
    light = gaussian_filter1d(speed, max(0.5, sigma / 4), mode="nearest")
    reach = max(1, round(sigma))
    frames = []
    for p in peaks[keep].tolist():
        lo, hi = max(0, p - reach), min(speed.size, p + reach + 1)
        ties = np.flatnonzero(light[lo:hi] <= light[lo:hi].min())
        frames.append(lo + int(ties[ties.size // 2]))
    return np.unique(np.asarray(frames, dtype=np.int64)) / motion.fps


def beat_alignment(
    reference_s: np.ndarray | Sequence[float],
    estimate_s: np.ndarray | Sequence[float],
    *,
    sigma_s: float = SIGMA_S,
) -> float:
    """Soft alignment of reference times to estimated times, in [0, 1].

    ``mean_i exp(-d_i^2 / (2 sigma^2))``, ``d_i`` the distance from reference time ``i``
    to the nearest estimate. One-sided: every reference time is scored, extra estimates
    cost nothing (swap the arguments for the other direction).

    Parameters
    ----------
    reference_s : np.ndarray [shape=(n,)] [s]
    estimate_s : np.ndarray [shape=(m,)] [s]
    sigma_s : float > 0 [s]

    Returns
    -------
    float in [0, 1]; 0 when ``estimate_s`` is empty, NaN when ``reference_s`` is empty
    (nothing to score)
    """
    ref = _times(reference_s, "reference_s")
    est = _times(estimate_s, "estimate_s")
    sigma = _positive(sigma_s, "sigma_s")
    if ref.size == 0:
        return float("nan")
    if est.size == 0:
        return 0.0
    # nearest estimate: the one just before or just after each reference time
    right = np.clip(np.searchsorted(est, ref), 0, est.size - 1)
    left = np.clip(right - 1, 0, est.size - 1)
    d = np.minimum(np.abs(ref - est[left]), np.abs(ref - est[right]))
    return float(np.mean(np.exp(-(d**2) / (2.0 * sigma**2))))


def hit_f_measure(
    reference_s: np.ndarray | Sequence[float],
    estimate_s: np.ndarray | Sequence[float],
    *,
    window_s: float = WINDOW_S,
) -> tuple[float, float, float]:
    """Beat F-measure with one-to-one matching within ``+- window_s``.

    The matching is a maximum-cardinality bipartite matching of the pairs with
    ``|reference - estimate| <= window_s``, as ``mir_eval.util.match_events`` finds it
    (Hopcroft-Karp) and :func:`_greedy_matches` does in one pass, so F equals
    ``mir_eval.beat.f_measure`` on untrimmed lists (this function trims nothing).
    ``precision = matches / m``, ``recall = matches / n``, ``F = 2 P R / (P + R)`` (0 when
    P + R = 0).

    Parameters
    ----------
    reference_s : np.ndarray [shape=(n,)] [s]
    estimate_s : np.ndarray [shape=(m,)] [s]
    window_s : float > 0 [s]

    Returns
    -------
    (F, precision, recall) : tuple of float in [0, 1]; all 0 when either list is empty
    """
    ref = _times(reference_s, "reference_s")
    est = _times(estimate_s, "estimate_s")
    window = _positive(window_s, "window_s")
    if ref.size == 0 or est.size == 0:
        return 0.0, 0.0, 0.0
    n_hits = _greedy_matches(ref.tolist(), est.tolist(), window)
    precision = n_hits / est.size
    recall = n_hits / ref.size
    f = 0.0 if n_hits == 0 else 2.0 * precision * recall / (precision + recall)
    return f, precision, recall


def _greedy_matches(ref: list[float], est: list[float], window: float) -> int:
    """Size of the largest one-to-one matching of sorted ``est`` to sorted ``ref`` within
    ``+- window`` (both ends included, as ``mir_eval``'s hit windows).

    Every estimate's window has the same width, so the windows' starts and ends come in
    the same order; taking the estimates in order, each matched to the earliest reference
    still free in its window, is then optimal (a reference skipped now lies before every
    later window too), and costs one pass instead of scipy's general matching (whose
    import, ``scipy.sparse``, took 0.16 s of a ``dance synth``).
    """
    hits = 0
    i = 0
    for e in est:
        while i < len(ref) and ref[i] < e - window:
            i += 1
        if i < len(ref) and ref[i] <= e + window:
            hits += 1
            i += 1
    return hits


# ---------------------------------------------------------------- foot skating


@dataclass(frozen=True)
class FootSkating:
    """Per-foot contact and sliding of a clip, feet in the order of :data:`FEET`.

    Attributes
    ----------
    floor_m : float [m]
        Height of the floor (y).
    height_m : np.ndarray [shape=(2, T)] [m]
        Height of each foot's lowest point (ankle or toe) above the floor.
    speed_m_per_s : np.ndarray [shape=(2, T)] [m / s]
        Horizontal (x-z) speed of that lowest point.
    contact : np.ndarray [shape=(2, T)], bool
        ``height_m <= height limit``.
    skating : np.ndarray [shape=(2, T)], bool
        In contact and faster than the speed limit.
    """

    floor_m: float
    height_m: np.ndarray
    speed_m_per_s: np.ndarray
    contact: np.ndarray
    skating: np.ndarray

    @property
    def ratio(self) -> float:
        """Share of frames in which either foot skates, in [0, 1]."""
        if self.skating.shape[1] == 0:
            return 0.0
        return float(np.mean(np.any(self.skating, axis=0)))


def foot_points(motion: Motion) -> np.ndarray:
    """World positions of the ankle and toe of each foot: (2 feet, 2 points, T, 3) [m]."""
    pts = map_skeleton(motion.skeleton, name=motion.name).points(motion)
    return np.stack([np.stack([pts[f"{s}_ankle"], pts[f"{s}_toe"]]) for s in FEET])


def foot_skating(
    motion: Motion,
    *,
    height_m: float = FOOT_HEIGHT_M,
    speed_m_per_s: float = FOOT_SPEED_M_PER_S,
    floor_m: float | None = None,
) -> FootSkating:
    """Which foot is on the floor and sliding, frame by frame.

    Each foot is two points, its ankle and its toe (joint or End Site, from
    :func:`offline.motion.body.map_skeleton`). Per frame, the foot's *lowest* point is
    the one touching the floor: the foot is in contact if that point is within
    ``height_m`` of the floor, and skates if, in contact, that point moves faster than
    ``speed_m_per_s`` horizontally (x-z; velocities by central differences at the clip's
    fps, so the limit means the same at any frame rate). A foot rolling onto its toe,
    heel rising, keeps its toe still and does not skate.

    The floor, unless given, is the :data:`FLOOR_PERCENTILE`-th percentile over frames of
    the lowest point of both feet: the lowest the feet go, robust to a few frames of
    capture noise below the floor. A clip that never touches the floor (the whole dance
    lifted) therefore needs ``floor_m``.

    Parameters
    ----------
    motion : Motion
        y up, metres; a skeleton :func:`~offline.motion.body.map_skeleton` can map.
    height_m : float > 0 [m]
    speed_m_per_s : float > 0 [m / s]
    floor_m : float or None [m]
        Floor height (y); estimated from the clip when None.

    Returns
    -------
    FootSkating
    """
    _positive(height_m, "height_m")
    _positive(speed_m_per_s, "speed_m_per_s")
    if floor_m is not None and not np.isfinite(floor_m):
        raise ParameterError(f"floor_m={floor_m} must be a finite height or None")
    pts = foot_points(motion)  # (2, 2, T, 3)
    n = pts.shape[2]
    heights = pts[..., 1]  # (2 feet, 2 points, T)
    lowest = np.argmin(heights, axis=1)  # (2, T): which point touches
    low_h = np.min(heights, axis=1)
    if floor_m is None:
        floor = float(np.percentile(np.min(low_h, axis=0), FLOOR_PERCENTILE))
    else:
        floor = float(floor_m)
    if n >= 2:
        vel = np.gradient(pts[..., [0, 2]], 1.0 / motion.fps, axis=2)  # [m/s], x-z
        speed_pts = np.linalg.norm(vel, axis=-1)  # (2, 2, T)
    else:
        speed_pts = np.zeros(heights.shape)
    speed = np.take_along_axis(speed_pts, lowest[:, None, :], axis=1)[:, 0]
    above = low_h - floor
    contact = above <= height_m
    skating = contact & (speed > speed_m_per_s)
    return FootSkating(floor, above, speed, contact, skating)


def pace_changes(
    motion: Motion, times_s: np.ndarray | Sequence[float], window_s: float, *, ratio: float = 1.5
) -> float:
    """Share of ``times_s`` (seams) where the body's pace jumps, in [0, 1].

    At each time the mean :func:`joint_speed` over the ``window_s`` after it is compared
    with that over the ``window_s`` before; a change is a ratio above ``ratio`` or below
    ``1 / ratio``. Times without a whole window on both sides are left out.

    Parameters
    ----------
    motion : Motion
    times_s : np.ndarray [shape=(n,)] [s]
    window_s : float > 0 [s]
        E.g. one beat period.
    ratio : float > 1

    Returns
    -------
    float in [0, 1]; NaN when no time has both windows
    """
    _positive(window_s, "window_s")
    if not ratio > 1.0:
        raise ParameterError(f"ratio={ratio} must be > 1")
    v = joint_speed(motion)
    n = max(1, round(window_s * motion.fps))  # [s] * [frames / s] = [frames]
    frames = [round(float(t) * motion.fps) for t in np.asarray(times_s, dtype=np.float64)]
    r = [
        v[f : f + n].mean() / max(float(v[f - n : f].mean()), 1e-9)
        for f in frames
        if n <= f <= v.size - n
    ]
    if not r:
        return float("nan")
    return float(np.mean(np.abs(np.log(np.maximum(r, 1e-9))) > np.log(ratio)))


def foot_skating_ratio(
    motion: Motion,
    *,
    height_m: float = FOOT_HEIGHT_M,
    speed_m_per_s: float = FOOT_SPEED_M_PER_S,
    floor_m: float | None = None,
) -> float:
    """Share of frames in which a foot on the floor slides, in [0, 1].

    A frame counts if either foot's lowest point is within ``height_m`` of the floor and
    moves faster than ``speed_m_per_s`` horizontally; see :func:`foot_skating` for the
    definitions and the floor estimate. The defaults are "within 5 cm of the floor,
    faster than 2.5 cm per 1/30 s": ``0.025 m * 30 / s = 0.75 m/s``.

    Returns
    -------
    float in [0, 1]
    """
    return foot_skating(
        motion, height_m=height_m, speed_m_per_s=speed_m_per_s, floor_m=floor_m
    ).ratio


# ---------------------------------------------------------------- jerk


def jerk(motion: Motion) -> np.ndarray:
    """Mean over joints of the magnitude of the third derivative of position [m/s^3].

    ``|d^3 p / dt^3|`` by the third forward difference ``(p[f+2] - 3 p[f+1] + 3 p[f] -
    p[f-1]) fps^3``, which is exact for cubics, placed on frame ``f`` (it is centred half
    a frame later); frame 0 and the last two frames repeat their neighbours' value.

    Jerk depends on the frame rate: capture noise of amplitude ``e`` gives jerk of order
    ``e fps^3``, and resampling (which interpolates) changes it too. Compare clips only
    at the same fps.

    Parameters
    ----------
    motion : Motion
        At least 4 frames.

    Returns
    -------
    np.ndarray [shape=(T,)] [m / s^3]
    """
    if motion.n_frames < 4:
        raise ParameterError(
            f"{motion.name or 'the clip'} has {motion.n_frames} frames; jerk needs at least 4"
        )
    p = motion.positions()
    d3 = np.diff(p, n=3, axis=0) * motion.fps**3  # [m] * [frames / s]^3 = [m / s^3]
    mag = np.linalg.norm(d3, axis=-1).mean(axis=1)  # (T - 3,) for frames 1 .. T - 3
    return np.concatenate([mag[:1], mag, mag[-1:], mag[-1:]])


def seam_jerk_ratio(
    motion: Motion,
    seam_frames: np.ndarray | Sequence[int],
    source_motions: Sequence[Motion],
    *,
    window: int = SEAM_WINDOW,
    quantile: float = SEAM_QUANTILE,
) -> float:
    """How much rougher the seams of a synthesized dance are than its source clips.

    ``max(jerk(motion)[s - window : s + window + 1] for s in seams) /
    percentile(jerk of the sources, quantile)``, the sources' frames pooled. About 1 or
    below: the seams are no rougher than the clips' own rough moments; well above 1: a
    visible pop.

    Jerk depends on the frame rate (:func:`jerk`), so each source whose fps differs from
    ``motion.fps`` is resampled to it first (:meth:`Motion.resample`), and its jerk is
    computed at that rate.

    Parameters
    ----------
    motion : Motion
        The synthesized dance, at least 4 frames.
    seam_frames : np.ndarray [shape=(k,)], int [frames]
        Frames of ``motion`` where one clip ends and the next begins, in ``[0, T)``.
    source_motions : sequence of Motion
        The clips the dance was made from, each at least 4 frames (after resampling).
    window : int >= 0 [frames]
    quantile : float in (0, 100] [%]

    Returns
    -------
    float >= 0; NaN when there are no seams; ``inf`` when the sources have zero jerk at
    that percentile and the seams do not
    """
    seams = np.asarray(seam_frames)
    if seams.ndim != 1 or (seams.size and not np.issubdtype(seams.dtype, np.integer)):
        raise ParameterError(f"seam_frames must be a 1-D array of frame indices, got {seams!r}")
    if seams.size and (seams.min() < 0 or seams.max() >= motion.n_frames):
        raise ParameterError(
            f"seam_frames must lie in [0, {motion.n_frames}), got {seams.min()}..{seams.max()}"
        )
    if int(window) != window or window < 0:
        raise ParameterError(f"window={window} must be a whole number of frames >= 0")
    if not 0 < quantile <= 100:
        raise ParameterError(f"quantile={quantile} must lie in (0, 100]")
    if len(source_motions) == 0:
        raise ParameterError("source_motions is empty; seam jerk needs the clips it came from")
    j_out = jerk(motion)
    if seams.size == 0:
        return float("nan")
    seam_max = max(
        float(np.max(j_out[max(0, s - window) : s + window + 1])) for s in seams.tolist()
    )
    pooled = []
    for src in source_motions:
        same = abs(src.fps - motion.fps) <= 1e-9
        pooled.append(jerk(src if same else src.resample(motion.fps)))
    ref = float(np.percentile(np.concatenate(pooled), quantile))
    if ref == 0:
        return float("inf") if seam_max > 0 else float("nan")
    return seam_max / ref


# ---------------------------------------------------------------- intensity


def intensity_correlation(
    music: np.ndarray | Sequence[float], motion: np.ndarray | Sequence[float]
) -> float:
    """Pearson correlation of music intensity and motion intensity, in [-1, 1].

    Typically one value per music segment each (music intensity from
    :mod:`offline.intensity`, motion intensity from :mod:`offline.motion.features`).
    Pairs where either value is NaN or infinite are left out.

    Parameters
    ----------
    music : np.ndarray [shape=(n,)]
    motion : np.ndarray [shape=(n,)]

    Returns
    -------
    float in [-1, 1]; NaN (never a warning) when fewer than 2 finite pairs remain or
    either sequence is constant over them
    """
    a = np.asarray(music, dtype=np.float64)
    b = np.asarray(motion, dtype=np.float64)
    if a.ndim != 1 or b.ndim != 1 or a.shape != b.shape:
        raise ParameterError(
            f"music and motion must be 1-D of equal length, got {a.shape} and {b.shape}"
        )
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if a.size < 2:
        return float("nan")
    da, db = a - a.mean(), b - b.mean()
    na, nb = float(np.linalg.norm(da)), float(np.linalg.norm(db))
    if _is_constant(na, a) or _is_constant(nb, b):
        return float("nan")
    return float(np.clip(np.sum(da * db) / (na * nb), -1.0, 1.0))


def _is_constant(spread: float, x: np.ndarray) -> bool:
    """Whether ``x`` is constant up to rounding: its spread ``|x - mean|`` is below what
    float64 resolves at the size of its values."""
    return spread <= 1e-12 * np.sqrt(x.size) * max(1.0, float(np.max(np.abs(x))))


# ---------------------------------------------------------------- naturalness

STANCE_SPEED_M_PER_S: float = 0.15
"""A foot whose toe moves slower than this (and is in contact) is standing [m/s]."""


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    cos = np.sum(u * v, -1) / np.maximum(
        np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1), 1e-12
    )
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def naturalness(motion: Motion, accents_s: np.ndarray | Sequence[float]) -> dict[str, float]:
    """How alive a clip looks, in four numbers that motion capture of dancing sets the
    scale for (``benchmarks/library.py`` prints them beside the CMU salsa's).

    Parameters
    ----------
    motion : Motion
        y up, metres; a skeleton :func:`~offline.motion.body.map_skeleton` can map.
    accents_s : array of float [s]
        The clip's accents: its key-poses (minima of weight effort, Eq. 3-4).

    Returns
    -------
    dict of str -> float
        ``accent_speed``: median :func:`joint_speed` at the accents over its 95th
        percentile (0 is a dead stop on every accent; the salsa is about 0.5);
        ``torso_range_deg``: the larger range (2nd to 98th percentile) of the trunk's
        (pelvis to neck) forward and sideways lean in the body's frame [degrees];
        ``stance_knee_deg``: median knee bend (0 = straight) over the frames a foot
        stands [degrees]; ``lowest_foot_m``: the lowest foot point over the clip [m]
        (below 0 is through the floor).
    """
    accents = _times(accents_s, "accents_s")
    bm = map_skeleton(motion.skeleton, name=motion.name)
    pts = bm.points(motion)
    speed = joint_speed(motion)
    peak = float(np.percentile(speed, 95)) if speed.size else 0.0
    frames = np.clip(np.round(accents * motion.fps).astype(int), 0, max(0, speed.size - 1))
    accent = float(np.median(speed[frames]) / peak) if frames.size and peak > 0 else float("nan")
    # the trunk (pelvis -> neck) in the body's own frame: across = left to right hip,
    # level; forward = up x across (the body model's axes of §4.1, here y up)
    trunk = pts["neck"] - pts["pelvis"]
    across = pts["r_hip"] - pts["l_hip"]
    across[:, 1] = 0.0
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-12)
    forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
    flex = np.degrees(np.arctan2(np.sum(trunk * forward, 1), trunk[:, 1]))
    side = np.degrees(np.arctan2(np.sum(trunk * across, 1), trunk[:, 1]))

    def spread(a: np.ndarray) -> float:
        return float(np.percentile(a, 98) - np.percentile(a, 2))

    torso = max(spread(flex), spread(side))
    feet = foot_points(motion)  # (2 feet, 2 points, T, 3)
    low = feet[..., 1].min(axis=1)  # (2, T)
    toe_speed = np.linalg.norm(np.gradient(feet[:, 1], 1.0 / motion.fps, axis=1), axis=-1)
    floor = float(np.percentile(low, FLOOR_PERCENTILE))
    standing = (toe_speed < STANCE_SPEED_M_PER_S) & (low - floor < FOOT_HEIGHT_M)
    bends = []
    for k, side in enumerate(FEET):
        knee = _angle_deg(
            pts[f"{side}_knee"] - pts[f"{side}_hip"], pts[f"{side}_ankle"] - pts[f"{side}_knee"]
        )
        bends.append(knee[standing[k]])
    stance = np.concatenate(bends)
    return {
        "accent_speed": accent,
        "torso_range_deg": torso,
        "stance_knee_deg": float(np.median(stance)) if stance.size else float("nan"),
        "lowest_foot_m": float(low.min()),
    }


# ---------------------------------------------------------------- all together


def summarize(
    motion: Motion,
    music_beats_s: np.ndarray | Sequence[float],
    *,
    seam_frames: np.ndarray | Sequence[int] = (),
    source_motions: Sequence[Motion] = (),
    music_intensity: np.ndarray | Sequence[float] | None = None,
    motion_intensity: np.ndarray | Sequence[float] | None = None,
    sigma_s: float = SIGMA_S,
    window_s: float = WINDOW_S,
) -> dict[str, float]:
    """Every metric of this module for one dance, with default settings otherwise.

    Motion beats come from :func:`motion_beats`; the music beats are the reference of the
    F-measure. The keys are always the same; a metric without its inputs (no seams or
    sources, no intensities) is NaN.

    Returns
    -------
    dict of str -> float
        ``music_to_motion``, ``motion_to_music`` (:func:`beat_alignment`), ``hit_f``,
        ``hit_precision``, ``hit_recall`` (:func:`hit_f_measure`), ``foot_skating``
        (:func:`foot_skating_ratio`), ``seam_jerk_ratio``, ``intensity_correlation``.
    """
    music = _times(music_beats_s, "music_beats_s")
    beats = motion_beats(motion)
    f, p, r = hit_f_measure(music, beats, window_s=window_s)
    seams = np.asarray(seam_frames)
    seam = (
        seam_jerk_ratio(motion, seams, source_motions)
        if seams.size and len(source_motions)
        else float("nan")
    )
    corr = (
        intensity_correlation(music_intensity, motion_intensity)
        if music_intensity is not None and motion_intensity is not None
        else float("nan")
    )
    return {
        "music_to_motion": beat_alignment(music, beats, sigma_s=sigma_s),
        "motion_to_music": beat_alignment(beats, music, sigma_s=sigma_s),
        "hit_f": f,
        "hit_precision": p,
        "hit_recall": r,
        "foot_skating": foot_skating_ratio(motion),
        "seam_jerk_ratio": seam,
        "intensity_correlation": corr,
    }
