"""Motion features of the paper's §4.2-4.4 (Eq. 3-6): weight effort, key-poses, intensity.

All per-frame quantities are arrays over the ``T`` frames of a clip. Angular quantities are
expressed per second (radians turned between consecutive frames times ``fps``), so clips at
24, 60, 120 or 240 fps give comparable numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from offline.dsp import gaussian_filter1d, peaks_with_bases
from offline.errors import ParameterError
from offline.motion.body import LINK_NAMES, BodyFrames

HEAVY_LINKS = ("l_hand", "r_hand", "l_foot", "r_foot")
"""Links that weigh more in the weight effort by default: the hands and feet (§4.2)."""
HEAVY_WEIGHT: float = 2.0
"""alpha of :data:`HEAVY_LINKS`; every other link has alpha = 1."""
SMOOTH_S: float = 0.03
"""Gaussian smoothing of W(f) before looking for minima (standard deviation) [s]."""
MIN_SPACING_S: float = 0.2
"""Shortest time between two key-poses [s] (a 150 BPM eighth note is 0.2 s)."""
MIN_DEPTH: float = 0.1
"""A key-pose's W must lie below the lower of its neighbouring maxima by this fraction."""
FORWARD_GAIN: float = 0.5
"""k of Eq. 5 [s / m]: how much walking forward at 1 m/s adds to the instant intensity."""


def default_alphas(heavy: float = HEAVY_WEIGHT) -> np.ndarray:
    """alpha_i of Eq. 3 per link, in the order of :data:`offline.motion.body.LINKS`."""
    return np.array([heavy if n in HEAVY_LINKS else 1.0 for n in LINK_NAMES])


def _turn_rate(u: np.ndarray, fps: float) -> np.ndarray:
    """Angle between consecutive unit vectors, per second: (T, ...) -> (T, ...).

    ``arccos(u(f) . u(f + 1)) * fps``, written with ``arctan2(|u x u'|, u . u')``, which is
    exact for tiny angles where ``arccos`` of a rounded dot product is not. The last frame
    repeats the one before so the result has one value per frame.
    """
    a, b = u[:-1], u[1:]
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    ang = np.arctan2(cross, dot) * fps
    if ang.shape[0] == 0:
        return np.zeros(u.shape[:-1])
    return np.concatenate([ang, ang[-1:]], axis=0)


def weight_effort(
    body: BodyFrames, *, alphas: np.ndarray | None = None, per_link: bool = False
) -> np.ndarray:
    """Laban's weight effort ``W(f)`` (Eq. 3) [rad / s].

    ``W(f) = sum_i alpha_i angle(v_i(f), v_i(f + 1)) + sum_{j in x,y,z} angle(r_j(f), r_j(f + 1))``,
    times ``fps``. The equation as printed puts a time derivative on ``v`` and ``r``
    (the angle between consecutive *velocity* directions); the text around it defines W
    as "the linear sum of rotation velocity of each body joint", whose minima are stops.
    We follow the text (DESIGN.md §3): the angle each unit link direction, and each body
    axis, turns between frame f and f + 1. The link directions ``v_i`` live in the body
    frame, so turning the whole body shows in the ``r_j`` terms only.

    Parameters
    ----------
    body : BodyFrames
        From :func:`offline.motion.body.body_frames`.
    alphas : np.ndarray [shape=(17,)], optional
        alpha_i; :func:`default_alphas` if not given.
    per_link : bool
        Return the (T, 20) terms (17 links then x, y, z axes) instead of their sum.

    Returns
    -------
    W : np.ndarray [shape=(T,)] [rad / s] (or (T, 20) with ``per_link``)
    """
    alphas = default_alphas() if alphas is None else np.asarray(alphas, dtype=np.float64)
    if alphas.shape != (len(LINK_NAMES),) or np.any(alphas < 0):
        raise ParameterError(f"alphas must be 17 non-negative weights, got shape {alphas.shape}")
    links = _turn_rate(body.links, body.fps) * alphas  # (T, 17)
    axes = _turn_rate(np.moveaxis(body.axes, -1, 1), body.fps)  # (T, 3): r_x, r_y, r_z
    terms = np.concatenate([links, axes], axis=1)
    return terms if per_link else terms.sum(axis=1)


def key_poses(
    W: np.ndarray,
    *,
    fps: float,
    smooth_s: float = SMOOTH_S,
    min_spacing_s: float = MIN_SPACING_S,
    min_depth: float = MIN_DEPTH,
) -> np.ndarray:
    """Key-pose frames: the local minima of the weight effort (Eq. 4).

    ``F_R^Motion(f) = 1`` "if W(f) is around the local minimum". Capture noise puts tiny
    minima everywhere, so: ``W`` is smoothed with a Gaussian of ``smooth_s`` seconds; a
    minimum counts only if it is deep, i.e. lies below the lower of the maxima on either
    side by at least ``min_depth`` of that maximum (a real stop, not a wobble in mid-move;
    scipy's prominence); of minima closer than ``min_spacing_s``, the deeper is kept. A
    still stretch (a plateau at zero) gives one key-pose at its middle.

    Parameters
    ----------
    W : np.ndarray [shape=(T,)] [rad / s]
    fps : float > 0 [frames / s]

    Returns
    -------
    np.ndarray [shape=(n_keyposes,)], int [frames], increasing
    """
    W = np.asarray(W, dtype=np.float64)
    if W.ndim != 1:
        raise ParameterError(f"W must be 1-D, got shape {W.shape}")
    if W.size < 3:
        return np.zeros(0, dtype=int)
    smooth = gaussian_filter1d(W, max(0.5, smooth_s * fps), mode="nearest")
    distance = max(1, round(min_spacing_s * fps))
    # depth relative to the neighbouring maxima: scipy's prominence on -W, compared with
    # the lower neighbouring maximum, which peaks_with_bases reports as the higher base of -W
    peaks, left, right = peaks_with_bases(-smooth, distance=distance)
    if peaks.size == 0:
        return peaks
    lower_max = np.minimum(smooth[left], smooth[right])
    depth = lower_max - smooth[peaks]
    keep = (depth >= min_depth * np.maximum(lower_max, 1e-12)) & (lower_max > 0)
    # Smoothing moves a minimum towards the slower side of an uneven stop; place each
    # key-pose on the minimum of a four times lighter smoothing within one sigma of it.
    sigma = max(0.5, smooth_s * fps)
    light = gaussian_filter1d(W, max(0.5, sigma / 4), mode="nearest")
    reach = max(1, round(sigma))
    out = []
    for p in peaks[keep]:
        lo, hi = max(0, p - reach), min(W.size, p + reach + 1)
        out.append(lo + int(np.argmin(light[lo:hi])))
    return np.unique(np.asarray(out, dtype=int))


def instant_intensity(
    body: BodyFrames, W: np.ndarray, *, forward_gain: float = FORWARD_GAIN
) -> np.ndarray:
    """Instant motion intensity ``I(f) = W(f) (1 + k r_y(f) . t_dot(f))`` (Eq. 5).

    ``t_dot`` is the waist velocity [m/s] by central differences; ``r_y . t_dot`` the speed
    forward (negative walking backwards). The factor is kept at least 0, so walking
    backwards fast lowers the intensity to no less than zero.

    Returns
    -------
    np.ndarray [shape=(T,)] [rad / s]
    """
    t = body.origin
    if t.shape[0] >= 2:
        t_dot = np.gradient(t, 1.0 / body.fps, axis=0)
    else:
        t_dot = np.zeros_like(t)
    forward = np.sum(body.axes[:, :, 1] * t_dot, axis=1)
    return W * np.maximum(0.0, 1.0 + forward_gain * forward)


def interval_intensity(I: np.ndarray, keyposes: np.ndarray) -> np.ndarray:
    """Motion intensity of each key-pose interval (Eq. 6).

    ``F_I^Motion = sum_{i = f_k}^{f_{k+1}} I(i) / (f_{k+1} - f_k + 1)``: the mean of ``I``
    from one key-pose to the next, both ends included.

    Returns
    -------
    np.ndarray [shape=(n_keyposes - 1,)] [rad / s]
    """
    k = np.asarray(keyposes, dtype=int)
    if k.size < 2:
        return np.zeros(0)
    csum = np.concatenate([[0.0], np.cumsum(I)])
    return (csum[k[1:] + 1] - csum[k[:-1]]) / (k[1:] - k[:-1] + 1)


@dataclass(frozen=True)
class MotionFeatures:
    """The motion feature vector of Eq. 1 for one clip.

    Attributes
    ----------
    weight_effort : np.ndarray [shape=(T,)] [rad / s]
    keyposes : np.ndarray [shape=(K,)], int [frames]
        Where F_R^Motion = 1 (Eq. 4).
    instant_intensity : np.ndarray [shape=(T,)] [rad / s]
        I(f), Eq. 5.
    interval_intensity : np.ndarray [shape=(K - 1,)] [rad / s]
        F_I^Motion between consecutive key-poses, Eq. 6.
    fps : float
    params : dict
        The parameters used (for cache keys and reports).
    """

    weight_effort: np.ndarray
    keyposes: np.ndarray
    instant_intensity: np.ndarray
    interval_intensity: np.ndarray
    fps: float
    params: dict[str, float] = field(default_factory=dict)

    @property
    def keyposes_s(self) -> np.ndarray:
        """Key-pose times [s]."""
        return self.keyposes / self.fps

    def keypose_rate(self) -> float:
        """Key-poses per second over the clip."""
        duration = (self.weight_effort.size - 1) / self.fps
        return float(self.keyposes.size / duration) if duration > 0 else 0.0


@dataclass(frozen=True)
class FeatureParams:
    """Analysis parameters of :func:`motion_features` (part of the library's cache key)."""

    heavy_weight: float = HEAVY_WEIGHT
    smooth_s: float = SMOOTH_S
    min_spacing_s: float = MIN_SPACING_S
    min_depth: float = MIN_DEPTH
    forward_gain: float = FORWARD_GAIN

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain dict."""
        return dict(self.__dict__)


def motion_features(body: BodyFrames, params: FeatureParams | None = None) -> MotionFeatures:
    """Weight effort, key-poses and intensities of a clip (Eq. 3-6)."""
    p = params or FeatureParams()
    W = weight_effort(body, alphas=default_alphas(p.heavy_weight))
    k = key_poses(
        W,
        fps=body.fps,
        smooth_s=p.smooth_s,
        min_spacing_s=p.min_spacing_s,
        min_depth=p.min_depth,
    )
    I = instant_intensity(body, W, forward_gain=p.forward_gain)
    return MotionFeatures(W, k, I, interval_intensity(I, k), body.fps, p.as_dict())
