"""Transition motion generation (§6.4): join time-warped pieces into one continuous dance.

The paper interpolates the posture with "a spline function considering the first and
second order differential" and keeps the character's position "relative to the ground" so
it neither slides nor gets stuck. Here, in three steps (all in the file's y-up axes):

1. **Root placement.** Each piece after the first is turned about the vertical and moved
   horizontally so that it carries on where the previous one ended. Its first frame's
   heading (the twist of the root rotation about y, from a swing-twist decomposition) and
   horizontal root position (x, z) continue the previous piece's last frame *by one frame
   step*: ``heading_B[0] = heading_A[-1] + (w_A + w_B) / 2 * dt`` and likewise for the
   position with the two pieces' end/start velocities, so a clip cut in two and joined
   comes back as it was (with a plain "equal" the seam would hold the root still for one
   frame). The turn is about the piece's first root position; the root height is the
   piece's own (it encodes the floor contact) and is blended like the posture.
2. **C2 posture blend that keeps each piece's own motion.** The jump at a seam, channel by
   channel (rotations as rotation vectors, the log map, in a local chart around the seam's
   midpoint pose, the slerp half-way between the outgoing last and incoming first pose,
   with quaternion signs kept continuous walking away from the seam; the root position
   after placement; other position channels), is fitted in value, velocity and
   acceleration as a quadratic step ``J(t)`` on top of one cubic shared by both sides over
   +-60 ms (one-sided fits would extrapolate capture noise into the step). Then over
   ``h = round(blend_s * fps)`` frames on each side the outgoing piece gets
   ``+J(t) / 2 g`` and the incoming piece ``-J(t) / 2 g`` (shares by window length when
   the windows differ), ``g = 1 - min_jerk`` falling
   from 1 at the seam to 0 at the window's edge with zero slope and curvature at both
   ends: C2 at the seam and at both edges, and each piece's own motion shows through the
   window. This departs from a spline that replaces the window (our first version, and one
   reading of the paper's "spline function considering the first and second order
   differential"): such a curve moves fastest at the seam, and the seams are where the
   dance's key-poses are, on the slot's first beat; it wiped out 40-90 % of them
   (benchmarks/synthesis.py). With the offset, a seam between two stops is still a stop.
   Last, the +-:data:`SEAM_SMOOTH_S` around the seam are replaced by a C2 quintic fitted to
   the frames just outside: there two takes' capture noise meets, and 120 Hz capture noise
   alone has third differences above the clips' 95th-percentile jerk.
   A piece shorter than a window pair gives each of its seams at most half of its frames
   (``(n + 1) // 2``; a first or last piece at most all of them), so windows never
   overlap; a side of one frame takes none of the jump (the other side takes all of it);
   with ``blend_s = 0`` the seam is a hard cut after placement. Frames are neither added
   nor dropped: the result has ``sum(len(p))`` frames, so the music timing is kept.
3. **Foot pinning** (optional, off by default: see :data:`PIN_FEET`). Blending joint angles
   and the root independently makes a planted foot drift (a few cm when the two poses
   differ, see the tests). After the blend, a foot whose ankle is low and slow in the
   unblended pieces (within :data:`CONTACT_HEIGHT_M` of the dance's floor level and slower
   than :data:`CONTACT_SPEED_MPS`; flickers merged, blips dropped) is pinned inside the
   window by an analytic two-bone IK on hip-knee-ankle: the knee bends about its hinge axis
   (estimated in the thigh's frame from the pieces' bends; the knee stays on the side it is
   on) to set the hip-ankle distance, softly saturating at full reach, then the hip swings
   the leg onto the goal; the foot takes the unblended world orientation. The goal is where
   the unblended piece has the ankle. A contact across the seam is held where one piece
   planted the foot (the piece whose window edge it reaches, else the one with more of the
   contact) and the gap to the other piece's spot is made up when the foot lifts, as the
   correction fades out; only a foot planted through the whole window has to glide from one
   spot to the other (min-jerk over the window: the unavoidable slide when root placement
   leaves the two pieces' planted feet apart). The correction fades in and out over at
   least :data:`PIN_FADE_S` (longer for a big gap, :data:`PIN_CATCHUP_MPS`) with min-jerk
   weights, and is zero at the window's end frames, so continuity there is kept. For a clip
   cut in two, pinning changes nothing. Legs that do not map onto the body model
   (``offline.motion.body``) or whose hip, knee and ankle are not a parent chain are left
   unpinned. Only the ankle is pinned, not the toe, and the root is never moved for the
   feet.
"""

from __future__ import annotations

import numpy as np

from offline.errors import MotionError, ParameterError
from offline.motion.body import map_skeleton
from offline.motion.skeleton import Motion, quat_apply, quat_mul, quat_slerp

CONTACT_HEIGHT_M = 0.05
"""A foot is in contact when its ankle is at most this much above the dance's floor level
(the 2nd percentile of all ankle heights) [m]..."""

CONTACT_SPEED_MPS = 0.3
"""... and the ankle moves slower than this [m/s] (in the unblended piece)."""

CONTACT_MERGE_S = 0.05
"""Contacts separated by a shorter lift than this are one contact [s] ..."""

CONTACT_MIN_S = 0.03
"""... and contacts shorter than this are ignored [s]."""

PIN_FADE_S = 0.1
"""Shortest time over which the foot-pinning correction fades in and out [s]."""

PIN_CATCHUP_MPS = 1.5
"""Largest speed the fading correction may add to a foot [m/s]: a foot held where one
piece planted it catches up with the blend over ``1.875 * gap / PIN_CATCHUP_MPS``."""

SEAM_SMOOTH_S = 0.1
"""Each side of the seam that the final short quintic replaces [s] (at most the window)."""

JUMP_FIT_S = 0.06
DERIV_FADE_S = 0.1
"""The velocity and acceleration parts of a seam's jump fade out over at most this [s]
(:func:`seam_offsets`); the value part over the whole window. Over a 0.25 s window the
terms ``J1 t + J2 t^2 / 2`` grew far past the jump they cancel: a shin turning fast at one
side of the seam made the blend swing the foot at 10-11 m/s where neither clip moved it
faster than 1 m/s (CMU salsa, benchmarks/synthesis.py). Any fade with ``g(0) = 1`` and
zero slope and curvature at 0 keeps the sum C2 at the seam."""
"""Each side of the seam over which its jump is fitted (:func:`_seam_jump`) [s]."""

DERIV_HALF_WIDTH_S = 0.03
"""Half-width of the local cubic fit that estimates velocity and acceleration [s]."""

SOFT_REACH = 0.98
"""Beyond this fraction of the leg's length the IK reach saturates smoothly."""

_UP = 1  # y is up in the file axes


# ---------------------------------------------------------------- quaternion helpers


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of unit quaternions; angles in [0, 2 pi) so w < 0 stays continuous."""
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    w = q[..., 3:4]
    angle = 2.0 * np.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0 (w -> +-1)
    scale = np.where(s > 1e-9, angle / np.where(s > 1e-9, s, 1.0), 2.0 / np.where(w != 0, w, 1.0))
    return v * scale


def _exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors."""
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    scale = np.where(angle > 1e-9, np.sin(half) / np.where(angle > 1e-9, angle, 1.0), 0.5)
    return np.concatenate([r * scale, np.cos(half)], axis=-1)


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return _exp(axis * angle[..., None])


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking directions ``a`` to ``b`` (..., 3) -> (..., 4)."""
    a, b = _normalize(a), _normalize(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, np.sum(a * b, axis=-1))
    return _axis_angle(_normalize(axis), np.where(s > 1e-12, angle, 0.0))


def _yaw(q: np.ndarray) -> np.ndarray:
    """Heading: twist angle of xyzw quaternions about the vertical (y) axis [rad]."""
    return 2.0 * np.arctan2(q[..., _UP], q[..., 3])


# ---------------------------------------------------------------- curves


def _quintic(
    p0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    p1: np.ndarray,
    v1: np.ndarray,
    a1: np.ndarray,
    duration: float,
    u: np.ndarray,
) -> np.ndarray:
    """Quintic Hermite curve at ``u`` in [0, 1] (n,), ends (d...) -> (n, d...)."""
    u = u.reshape((-1,) + (1,) * p0.ndim)
    u2, u3 = u * u, u * u * u
    u4, u5 = u3 * u, u3 * u2
    h0 = 1 - 10 * u3 + 15 * u4 - 6 * u5
    h1 = u - 6 * u3 + 8 * u4 - 3 * u5
    h2 = 0.5 * u2 - 1.5 * u3 + 1.5 * u4 - 0.5 * u5
    h3 = 0.5 * u3 - u4 + 0.5 * u5
    h4 = -4 * u3 + 7 * u4 - 3 * u5
    h5 = 10 * u3 - 15 * u4 + 6 * u5
    T = duration
    return h0 * p0 + h1 * v0 * T + h2 * a0 * T**2 + h3 * a1 * T**2 + h4 * v1 * T + h5 * p1


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def _local_derivs(x: np.ndarray, i: int, dt: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of samples ``x`` (n, ...) at index ``i``.

    From a least-squares cubic over the frames ``i - m .. i + m`` that exist (one-sided at
    the ends of ``x``; lower degree when there are fewer than 4 frames)."""
    n = x.shape[0]
    lo, hi = max(0, i - m), min(n, i + m + 1)
    deg = min(3, hi - lo - 1)
    zeros = np.zeros(x.shape[1:])
    if deg <= 0:
        return zeros, zeros.copy()
    t = np.arange(lo, hi, dtype=np.float64) - i  # frames
    vander = t[:, None] ** np.arange(deg + 1)
    flat = x[lo:hi].reshape(hi - lo, -1)
    coef = np.linalg.lstsq(vander, flat, rcond=None)[0]
    v = (coef[1] / dt).reshape(x.shape[1:])
    a = (2.0 * coef[2] / dt**2).reshape(x.shape[1:]) if deg >= 2 else zeros
    return v, a


def _sign_continuous(rel: np.ndarray, start: int) -> np.ndarray:
    """Flip quaternion signs (n, J, 4) so neighbours agree, walking out from ``start``.

    The quaternion at ``start`` is put in the w >= 0 hemisphere first."""
    out = rel.copy()
    out[start] *= np.where(out[start, :, 3:4] < 0, -1.0, 1.0)
    for k in range(start + 1, out.shape[0]):
        out[k] *= np.where(np.sum(out[k] * out[k - 1], -1, keepdims=True) < 0, -1.0, 1.0)
    for k in range(start - 1, -1, -1):
        out[k] *= np.where(np.sum(out[k] * out[k + 1], -1, keepdims=True) < 0, -1.0, 1.0)
    return out


# ---------------------------------------------------------------- placement


def _place(prev_root: np.ndarray, prev_rot0: np.ndarray, piece: Motion) -> Motion:
    """``piece`` turned about the vertical and moved so it carries on from ``prev``'s end.

    ``prev_root`` (n, 3) and ``prev_rot0`` (n, 4) are the previous (placed) piece's root
    positions and root rotations."""
    root, q0 = piece.root_positions, piece.rotations[:, 0]
    yaw_prev = np.unwrap(_yaw(prev_rot0[-2:]))
    yaw_next = np.unwrap(_yaw(q0[:2]))
    w_prev = (yaw_prev[-1] - yaw_prev[0]) if len(yaw_prev) > 1 else 0.0
    w_next = (yaw_next[-1] - yaw_next[0]) if len(yaw_next) > 1 else 0.0
    heading = yaw_prev[-1] + 0.5 * (w_prev + w_next)
    turn = heading - yaw_next[0]
    d = np.array([0.0, np.sin(0.5 * turn), 0.0, np.cos(0.5 * turn)])

    v_prev = prev_root[-1] - prev_root[-2] if len(prev_root) > 1 else np.zeros(3)
    v_next = quat_apply(d, root[1] - root[0]) if len(root) > 1 else np.zeros(3)
    start = prev_root[-1] + 0.5 * (v_prev + v_next)
    new_root = start + quat_apply(d, root - root[0])
    new_root[:, _UP] = root[:, _UP]  # the piece's own height (its floor contact)

    rot = piece.rotations.copy()
    rot[:, 0] = quat_mul(np.broadcast_to(d, q0.shape), q0)
    return Motion(piece.skeleton, piece.fps, new_root, rot, piece.translations, piece.name)


# ---------------------------------------------------------------- seam blending


def _seam_chart(qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotations either side of a seam as rotation vectors in one local chart.

    ``qa`` (na, J, 4) ends with the outgoing piece's last frame, ``qb`` (nb, J, 4) starts
    with the incoming piece's first. The chart is centred on the seam's midpoint pose (the
    slerp half-way between those two frames), and quaternion signs are kept continuous
    walking away from the seam, so no joint goes the long way round. Returns the centre
    (J, 4) and the two sides' rotation vectors (na, J, 3) and (nb, J, 3)."""
    qa_end, qb_start = qa[-1], qb[0]
    flip = np.where(np.sum(qa_end * qb_start, -1, keepdims=True) < 0, -1.0, 1.0)
    ref = _normalize(qa_end + flip * qb_start)
    ref_inv = _conj(ref)[None]
    rel_a = _sign_continuous(quat_mul(ref_inv, qa), qa.shape[0] - 1)
    rel_b = _sign_continuous(quat_mul(ref_inv, qb), 0)
    return ref, _log(rel_a), _log(rel_b)


def _windows(lengths: list[int], h: int) -> list[tuple[int, int]]:
    """(frames taken from the outgoing piece, from the incoming piece) per seam.

    A first or last piece has one seam and may give it all its frames; a middle piece
    gives each of its two seams at most ``(n + 1) // 2``, so the windows never overlap
    (their end frames may coincide, which keeps C2 as both curves match the piece there).
    """
    n = len(lengths)

    def limit(k: int) -> int:
        return lengths[k] if k in (0, n - 1) else (lengths[k] + 1) // 2

    return [(max(1, min(h, limit(k))), max(1, min(h, limit(k + 1)))) for k in range(n - 1)]


def _blend_seam(
    out_root: np.ndarray,
    out_rot: np.ndarray,
    out_trans: np.ndarray | None,
    a: Motion,
    b: Motion,
    seam: int,
    h_a: int,
    h_b: int,
) -> tuple[int, int]:
    """Replace frames strictly inside the window by a C2 quintic; returns its end frames.

    The quintic matches the outgoing piece's pose, velocity and acceleration at the window
    start (its frame ``-h_a``) and the incoming piece's at the window end (its frame
    ``h_b - 1``); velocity and acceleration from a local cubic least-squares fit over
    +-:data:`DERIV_HALF_WIDTH_S`."""
    fps = a.fps
    dt = 1.0 / fps
    m = max(1, round(DERIV_HALF_WIDTH_S * fps))
    na = a.n_frames
    i0, i1 = seam - h_a, seam + h_b - 1  # window end frames (kept), global indices
    n_inner = i1 - i0 - 1
    if n_inner <= 0:
        return i0, i1
    duration = (i1 - i0) * dt
    u = np.arange(1, i1 - i0) / (i1 - i0)

    # outgoing side: frames lo_a .. na-1 of a, anchor at na - h_a
    lo_a = max(0, na - h_a - m)
    anc_a = na - h_a - lo_a
    hi_b = min(b.n_frames, h_b + m)
    anc_b = h_b - 1

    ref, xa, xb = _seam_chart(a.rotations[lo_a:], b.rotations[:hi_b])

    def curve(xa_: np.ndarray, xb_: np.ndarray) -> np.ndarray:
        va, aa = _local_derivs(xa_, anc_a, dt, m)
        vb, ab = _local_derivs(xb_, anc_b, dt, m)
        return _quintic(xa_[anc_a], va, aa, xb_[anc_b], vb, ab, duration, u)

    out_rot[i0 + 1 : i1] = quat_mul(ref[None], _exp(curve(xa, xb)))
    out_root[i0 + 1 : i1] = curve(a.root_positions[lo_a:], b.root_positions[:hi_b])
    if out_trans is not None:
        ta, tb = a.local_translations(), b.local_translations()
        out_trans[i0 + 1 : i1] = curve(ta[lo_a:], tb[:hi_b])
    return i0, i1


def _seam_jump(
    xa: np.ndarray, xb: np.ndarray, dt: float, fit_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The jump at a seam in value, velocity and acceleration of samples (n, ...).

    ``xa`` ends with the outgoing piece's last frame, ``xb`` starts with the incoming
    piece's first; the seam is half a frame after ``xa[-1]``. Over ``fit_s`` on each side
    one least-squares cubic plus a quadratic step at the seam is fitted, so both sides share
    the smooth part and the step is what is left: one-sided fits would extrapolate the
    capture noise into the step. With fewer than 3 frames on a side only the value jumps.
    """
    k = max(1, round(fit_s / dt))
    ka, kb = min(k, xa.shape[0]), min(k, xb.shape[0])
    zeros = np.zeros(xa.shape[1:])
    if ka < 3 or kb < 3:
        return xb[0] - xa[-1], zeros, zeros.copy()
    t = np.concatenate([np.arange(-ka, 0) + 0.5, np.arange(kb) + 0.5]) * dt
    step = (t > 0).astype(np.float64)
    design = np.column_stack([t**0, t, t**2, t**3, step, step * t, 0.5 * step * t**2])
    rows = np.concatenate([xa[xa.shape[0] - ka :], xb[:kb]]).reshape(ka + kb, -1)
    coef = np.linalg.lstsq(design, rows, rcond=None)[0]
    j = coef[4:7].reshape((3, *xa.shape[1:]))
    return j[0], j[1], j[2]


def seam_offsets(
    jump: tuple[np.ndarray, np.ndarray, np.ndarray],
    t_s: np.ndarray,
    before_s: float,
    after_s: float,
    share_before: float,
) -> np.ndarray:
    """The offsets that cancel a seam's jump, at times ``t_s`` (n,) from the seam [s].

    ``jump`` is (value, velocity, acceleration) of the jump (incoming minus outgoing) of
    some channels (...), as :func:`seam_jump` gives it: ``J(t) = J0 + J1 t + J2 t^2 / 2``.
    Before the seam (``t < 0``) the outgoing side gets ``+w J(t) g(-t / before_s)``, after
    it the incoming side ``-(1 - w) J(t) g(t / after_s)``, with ``g = 1 - min_jerk`` and
    ``w = share_before``; zero outside the windows. The sum is C2 at the seam and at both
    window edges, and each side's own motion (its stops) shows through. This is the one
    transition of both paths: :func:`join_pieces` (offline) and the streaming picker
    (``realtime_dance.picker``), which plans it when it commits a jump.

    Returns
    -------
    np.ndarray [shape=(n, ...)]
    """
    j0, j1, j2 = jump
    t = np.asarray(t_s, dtype=np.float64)
    shape = (-1,) + (1,) * j0.ndim
    tt = t.reshape(shape)

    def fade(before: float, after: float) -> np.ndarray:
        g = np.zeros(t.shape)
        b, a = t < 0, t >= 0
        if before > 0:
            g[b] = share_before * (1.0 - _min_jerk(-t[b] / before))
        if after > 0:
            g[a] = (share_before - 1.0) * (1.0 - _min_jerk(t[a] / after))
        return g.reshape(shape)

    g0 = fade(before_s, after_s)
    short_before, short_after = min(before_s, DERIV_FADE_S), min(after_s, DERIV_FADE_S)
    g1 = (
        g0
        if (short_before, short_after) == (before_s, after_s)
        else fade(short_before, short_after)
    )
    return g0 * j0 + g1 * (j1 * tt + 0.5 * j2 * tt * tt)


def seam_jump(
    xa: np.ndarray, xb: np.ndarray, dt: float, fit_s: float = JUMP_FIT_S
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The jump at a seam in value, velocity and acceleration (see :func:`_seam_jump`)."""
    return _seam_jump(xa, xb, dt, fit_s)


def seam_chart(qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotations either side of a seam in one local chart (see :func:`_seam_chart`)."""
    return _seam_chart(qa, qb)


def to_chart(ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., J, 3) of rotations ``q`` (..., J, 4) in the chart around
    ``ref`` (J, 4), on the hemisphere of the chart's centre (the pose near a seam)."""
    rel = quat_mul(_conj(ref), q)
    rel = rel * np.where(rel[..., 3:4] < 0, -1.0, 1.0)
    return _log(rel)


def from_chart(ref: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Rotations (..., J, 4) of rotation vectors ``x`` in the chart around ``ref`` (J, 4)."""
    return quat_mul(ref, _exp(x))


def _offset_seam(
    out_root: np.ndarray,
    out_rot: np.ndarray,
    out_trans: np.ndarray | None,
    a: Motion,
    b: Motion,
    seam: int,
    h_a: int,
    h_b: int,
) -> tuple[int, int]:
    """Cancel the seam's jump by smooth offsets added to both pieces; returns the window ends.

    The jump of each channel at the seam (half a frame after ``a``'s last frame) is fitted
    by :func:`_seam_jump` and cancelled by :func:`seam_offsets` over ``h_a`` frames before
    and ``h_b`` frames after, each side taking its share by window length (1/2 for equal
    windows; all of it if the other side has a single frame)."""
    fps = a.fps
    dt = 1.0 / fps
    na = a.n_frames
    i0, i1 = seam - h_a, seam + h_b - 1
    if h_a <= 1 and h_b <= 1:
        return i0, i1
    # each side's window, or the frames the jump is fitted over if that is longer
    k_fit = round(JUMP_FIT_S * fps)
    lo_a = na - max(h_a, min(k_fit, na))
    hi_b = max(h_b, min(k_fit, b.n_frames))
    # times of the window frames from the seam [s]; the seam is half a frame before b[0]
    ta = (np.arange(na - h_a, na) - na + 0.5) * dt
    tb = (np.arange(h_b) + 0.5) * dt
    before_s = (h_a - 0.5) * dt if h_a > 1 else 0.0
    after_s = (h_b - 0.5) * dt if h_b > 1 else 0.0
    share_a = (h_a - 1) / (h_a + h_b - 2)

    def offsets(xa_: np.ndarray, xb_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jump = _seam_jump(xa_, xb_, dt, JUMP_FIT_S)
        off_a = seam_offsets(jump, ta, before_s, after_s, share_a)
        off_b = seam_offsets(jump, tb, before_s, after_s, share_a)
        return xa_[xa_.shape[0] - h_a :] + off_a, xb_[:h_b] + off_b

    ref, xa, xb = _seam_chart(a.rotations[lo_a:], b.rotations[:hi_b])
    ra, rb = offsets(xa, xb)
    out_rot[i0:seam] = quat_mul(ref[None], _exp(ra))
    out_rot[seam : i1 + 1] = quat_mul(ref[None], _exp(rb))
    pa_, pb_ = offsets(a.root_positions[lo_a:], b.root_positions[:hi_b])
    out_root[i0:seam], out_root[seam : i1 + 1] = pa_, pb_
    if out_trans is not None:
        la, lb = a.local_translations(), b.local_translations()
        ta_, tb_ = offsets(la[lo_a:], lb[:hi_b])
        out_trans[i0:seam], out_trans[seam : i1 + 1] = ta_, tb_
    return i0, i1


def _smooth_seam(
    out_root: np.ndarray,
    out_rot: np.ndarray,
    out_trans: np.ndarray | None,
    like: Motion,
    seam: int,
    k_a: int,
    k_b: int,
) -> None:
    """Replace ``k_a`` frames before and ``k_b`` from the seam by a quintic, in place.

    The same C2 quintic as :func:`_blend_seam`, fitted to the offset-blended frames
    around it: it evens out where two takes' capture noise meets."""
    fps = like.fps
    m = max(1, round(DERIV_HALF_WIDTH_S * fps))
    lo, hi = max(0, seam - k_a - m - 1), min(out_root.shape[0], seam + k_b + m + 1)

    def part(a: int, b: int) -> Motion:
        trans = None if out_trans is None else out_trans[a:b].copy()
        return Motion(like.skeleton, fps, out_root[a:b].copy(), out_rot[a:b].copy(), trans)

    pa, pb = part(lo, seam), part(seam, hi)
    _blend_seam(out_root, out_rot, out_trans, pa, pb, seam, k_a, k_b)


# ---------------------------------------------------------------- feet


def _runs(mask: np.ndarray, *, max_gap: int = 0, min_len: int = 1) -> list[tuple[int, int]]:
    """Inclusive (start, end) index pairs of the True runs of a 1-D mask.

    Runs separated by at most ``max_gap`` False frames are merged (contact detection
    flickers); runs shorter than ``min_len`` frames are then dropped."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    runs = [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2], strict=True)]
    merged: list[tuple[int, int]] = []
    for r0, r1 in runs:
        if merged and r0 - merged[-1][1] - 1 <= max_gap:
            merged[-1] = (merged[-1][0], r1)
        else:
            merged.append((r0, r1))
    return [(r0, r1) for r0, r1 in merged if r1 - r0 + 1 >= min_len]


def _two_bone_ik(
    q_parent: np.ndarray,
    q_hip: np.ndarray,
    q_knee: np.ndarray,
    p_hip: np.ndarray,
    p_knee: np.ndarray,
    p_ankle: np.ndarray,
    goal: np.ndarray,
    hinge_local: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Analytic two-bone IK, vectorised over frames (F, ...).

    ``q_parent``, ``q_hip``, ``q_knee`` are world rotations of the hip's parent, the hip
    (thigh) and the knee (shin) joints. The knee bends about the hinge axis
    ``hinge_local`` (fixed in the thigh's frame) to get the hip-ankle distance right, then
    the hip swings the leg so the ankle lands on ``goal``. Returns the new local hip and
    knee rotations and the new world knee rotation and ankle position."""
    n = _normalize(quat_apply(q_hip, np.broadcast_to(hinge_local, p_hip.shape)))
    thigh, shin = p_knee - p_hip, p_ankle - p_knee
    o1, o2 = np.sum(thigh * n, -1), np.sum(shin * n, -1)
    tp = thigh - o1[:, None] * n
    sp = shin - o2[:, None] * n
    l1, l2 = np.linalg.norm(tp, axis=-1), np.linalg.norm(sp, axis=-1)
    bend0 = np.arctan2(np.sum(np.cross(tp, sp) * n, -1), np.sum(tp * sp, -1))
    # in-plane hip-goal distance, softly limited to the leg's reach so that a goal out of
    # reach bends the knee smoothly instead of snapping it straight
    dp = np.sqrt(np.maximum(np.sum((goal - p_hip) ** 2, -1) - (o1 + o2) ** 2, 0.0))
    reach = l1 + l2
    # (the soft zone starts no nearer than the current ankle: a goal at the ankle is exact)
    dp_now = np.linalg.norm(tp + sp, axis=-1)
    soft = np.minimum(np.maximum(SOFT_REACH * reach, dp_now), reach)
    over = np.maximum(dp - soft, 0.0)
    tail = np.maximum(reach - soft, 1e-12)
    dp = np.where(dp > soft, soft + tail * (1.0 - np.exp(-over / tail)), dp)
    cos_bend = (dp**2 - l1**2 - l2**2) / np.maximum(2.0 * l1 * l2, 1e-12)
    # the smallest change: keep the side the knee is on (a hyperextended knee stays so)
    bend1 = np.arccos(np.clip(cos_bend, -1.0, 1.0)) * np.where(bend0 < 0, -1.0, 1.0)
    r_knee = _axis_angle(n, bend1 - bend0)
    shin_new = quat_apply(r_knee, shin)
    ankle_mid = p_knee + shin_new
    r_swing = _rotation_between(ankle_mid - p_hip, goal - p_hip)
    q_hip_w = quat_mul(r_swing, q_hip)
    q_knee_w = quat_mul(r_swing, quat_mul(r_knee, q_knee))
    ankle = p_hip + quat_apply(r_swing, ankle_mid - p_hip)
    hip_local = quat_mul(_conj(q_parent), q_hip_w)
    knee_local = quat_mul(_conj(q_hip_w), q_knee_w)
    return hip_local, knee_local, q_knee_w, ankle


def _legs(motion: Motion) -> list[tuple[int, int, int]]:
    """(hip, knee, ankle) joint indices of the legs that can be pinned."""
    try:
        bm = map_skeleton(motion.skeleton, name=motion.name)
    except MotionError:
        return []
    parents = motion.skeleton.parents
    legs = []
    for side in ("l", "r"):
        roles = [bm.joints.get(f"{side}_{r}") for r in ("hip", "knee", "ankle")]
        hip, knee, ankle = roles
        if hip is None or knee is None or ankle is None:
            continue
        if parents[knee] == hip and parents[ankle] == knee and hip != 0:
            legs.append((hip, knee, ankle))
    return legs


def _hinge_axis(
    transforms: list[tuple[np.ndarray, np.ndarray]], hip: int, knee: int, ankle: int
) -> np.ndarray:
    """The knee's bending axis in the thigh's frame, from the bends seen in the pieces."""
    total = np.zeros(3)
    for q, pos in transforms:
        c = np.cross(pos[:, knee] - pos[:, hip], pos[:, ankle] - pos[:, knee])
        total += quat_apply(_conj(q[:, hip]), c).sum(axis=0)
    norm = float(np.linalg.norm(total))
    if norm < 1e-9:
        # straight legs throughout: guess the thigh's own x axis (the test skeletons')
        return np.array([1.0, 0.0, 0.0])
    return total / norm


def _extended(
    p_raw: np.ndarray, q_raw: np.ndarray, frames: np.ndarray, seam: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each side's unblended ankle path, carried on across the seam by the other side's.

    ``p_raw`` (T, 3) and ``q_raw`` (T, 4) are the ankle's unblended world position and
    orientation. Returns (positions, orientations) of the outgoing side, then of the
    incoming side, on ``frames``: on its own side each is the piece as it is; across the
    seam it moves as the other piece does, from where it left off (continuous). For a clip
    cut in two both are the clip itself."""
    last, first = seam - 1, seam
    step = np.zeros(3)
    if last - 1 >= frames[0] and first + 1 <= frames[-1]:  # both inside the pieces
        step = 0.5 * (p_raw[last] - p_raw[last - 1] + p_raw[first + 1] - p_raw[first])
    before = (frames < seam)[:, None]
    pa = np.where(before, p_raw[frames], p_raw[last] + step + p_raw[frames] - p_raw[first])
    pb = np.where(before, p_raw[first] - step + p_raw[frames] - p_raw[last], p_raw[frames])
    qf = q_raw[frames]
    qa = np.where(before, qf, quat_mul(quat_mul(qf, _conj(q_raw[first])), q_raw[last]))
    qb = np.where(before, quat_mul(quat_mul(qf, _conj(q_raw[last])), q_raw[first]), qf)
    return pa, qa, pb, qb


def _run_targets(
    runs: list[tuple[int, int]],
    frames: np.ndarray,
    seam: int,
    p_raw: np.ndarray,
    q_raw: np.ndarray,
    p_blend: np.ndarray,
    n_fade: int,
    fps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per contact run: weights (R, F), ankle goals (R, F, 3), foot orientations (R, F, 4).

    The goal is the unblended ankle of the run's side (:func:`_extended`). A run across the
    seam is held where one side planted the foot: the side whose window edge it reaches
    (within ``n_fade`` frames; the foot must be there when the window ends), else the side
    with more of the run; the gap to the other side is then made up while the foot is in
    the air, as the weight fades. Only a foot planted through the whole window has to
    glide (min-jerk, window-long). The weight is 1 in the run and fades over ``n_fade``
    frames around it (ending where a neighbouring run begins), longer when the
    goal is far from the blended ankle ``p_blend`` (F, 3) at that end of the run, so the
    correction adds at most :data:`PIN_CATCHUP_MPS` to the foot's speed."""
    n = frames.size
    idx = np.arange(n)
    pa, qa, pb, qb = _extended(p_raw, q_raw, frames, seam)
    weights = np.zeros((len(runs), n))
    goals = np.zeros((len(runs), n, 3))
    orients = np.zeros((len(runs), n, 4))
    for r, (r0, r1) in enumerate(runs):
        f0, f1 = frames[r0], frames[r1]
        # near a window edge (inside its taper) counts as reaching it
        at_start, at_end = r0 <= n_fade, r1 >= n - 1 - n_fade
        if f0 < seam <= f1 and at_start and at_end:
            # planted through the whole window: glide from A's spot to B's, min-jerk
            mu = _min_jerk(idx / (n - 1))
            goals[r] = pa + mu[:, None] * (pb - pa)
            orients[r] = quat_slerp(qa, qb, mu)
        elif f1 < seam or (f0 < seam and not at_end and (at_start or seam - f0 > f1 - seam)):
            # held where the outgoing piece planted it; any gap is made up in the swing
            goals[r], orients[r] = pa, qa
        else:
            goals[r], orients[r] = pb, qb
        gaps = np.linalg.norm(goals[r, [r0, r1]] - p_blend[[r0, r1]], axis=-1)
        fade_in, fade_out = np.maximum(n_fade, 1.875 * gaps / PIN_CATCHUP_MPS * fps)
        # a run owns its frames: its fades end where the neighbouring runs begin
        if r > 0:
            fade_in = min(fade_in, r0 - runs[r - 1][1])
        if r + 1 < len(runs):
            fade_out = min(fade_out, runs[r + 1][0] - r1)
        weights[r] = np.where(
            idx < r0,
            1.0 - _min_jerk((r0 - idx) / fade_in),
            np.where(idx > r1, 1.0 - _min_jerk((idx - r1) / fade_out), 1.0),
        )
    return weights, goals, orients


def _pin_feet(out: Motion, placed: list[Motion], windows: list[tuple[int, int, int]]) -> np.ndarray:
    """Rotations of ``out`` with the planted feet held inside each blend window."""
    legs = _legs(out)
    rot = out.rotations.copy()
    if not legs:
        return rot
    fps = out.fps
    n_fade = max(1, round(PIN_FADE_S * fps))
    max_gap, min_len = round(CONTACT_MERGE_S * fps), max(1, round(CONTACT_MIN_S * fps))
    parents = out.skeleton.parents
    q_out, p_out = out.global_transforms()

    # the unblended placed pieces, concatenated: orientations, positions, ankle speeds
    transforms = [p.global_transforms() for p in placed]
    q_raw = np.concatenate([t[0] for t in transforms])
    p_raw = np.concatenate([t[1] for t in transforms])
    ankles = [leg[2] for leg in legs]
    speeds = []
    for _, pos in transforms:
        a = pos[:, ankles]
        v = np.gradient(a, axis=0) * fps if len(a) > 1 else np.zeros_like(a)
        speeds.append(np.linalg.norm(v, axis=-1))
    speed = np.concatenate(speeds)
    heights = p_raw[:, ankles, _UP]
    floor = np.percentile(heights, 2)
    contact = (heights <= floor + CONTACT_HEIGHT_M) & (speed < CONTACT_SPEED_MPS)

    for li, (hip, knee, ankle) in enumerate(legs):
        hinge = _hinge_axis(transforms, hip, knee, ankle)
        for i0, seam, i1 in windows:
            frames = np.arange(i0, i1 + 1)
            runs = _runs(contact[frames, li], max_gap=max_gap, min_len=min_len)
            if i1 - i0 < 2 or not runs:
                continue
            weights, goals, orients = _run_targets(
                runs,
                frames,
                seam,
                p_raw[:, ankle],
                q_raw[:, ankle],
                p_out[frames, ankle],
                n_fade,
                fps,
            )
            # no correction at the window's end frames, faded in from them
            to_edge = np.minimum(frames - i0, i1 - frames)
            w = weights.max(axis=0) * _min_jerk(to_edge / n_fade)
            inner = np.flatnonzero(w > 0)
            if inner.size == 0:
                continue
            share = weights[:, inner] / np.maximum(weights[:, inner].sum(0), 1e-12)
            goal = np.einsum("rf,rfk->fk", share, goals[:, inner])
            o = orients[:, inner]
            o = o * np.where(np.sum(o * o[:1], -1, keepdims=True) < 0, -1.0, 1.0)
            orient = _normalize(np.einsum("rf,rfk->fk", share, o))
            f, wf = frames[inner], w[inner]
            cur = p_out[f, ankle]
            goal = cur + wf[:, None] * (goal - cur)
            foot = quat_slerp(q_out[f, ankle], orient, wf)
            hip_l, knee_l, knee_w, _ = _two_bone_ik(
                q_out[f, parents[hip]],
                q_out[f, hip],
                q_out[f, knee],
                p_out[f, hip],
                p_out[f, knee],
                cur,
                goal,
                hinge,
            )
            rot[f, hip], rot[f, knee] = hip_l, knee_l
            rot[f, ankle] = quat_mul(_conj(knee_w), foot)
    return rot


# ---------------------------------------------------------------- the API


PIN_FEET: bool = False
"""Default of :func:`join_pieces`' ``pin_feet``. Off: on the 10 reference pieces with the
salsa library the pinning's catch-up, when a foot lifts after being held, put knee jerks of
up to 2.4x the clips' 95th percentile at some seams, while the plain C2 blend kept every
seam under 0.3x and skated less (benchmarks/synthesis.py, measured with the first,
window-replacing blend; the offset blend skates less still)."""


def join_pieces(
    pieces: list[Motion], *, blend_s: float = 0.25, pin_feet: bool | None = None
) -> tuple[Motion, np.ndarray]:
    """Concatenate already time-warped pieces (same skeleton and fps) into one dance.

    See the module docstring for the method (root placement, C2 quintic blend in a local
    rotation-vector chart, foot pinning by two-bone IK). Inputs are not modified.

    Parameters
    ----------
    pieces : list of Motion
        In dance order; same skeleton and frame rate.
    blend_s : float >= 0 [s]
        Length of the blend window on *each* side of a seam (shrunk for short pieces).
    pin_feet : bool, optional
        Hold planted feet inside the blend windows by two-bone IK; default
        :data:`PIN_FEET` (off, see there).

    Returns
    -------
    motion : Motion
        ``sum(p.n_frames)`` frames at the pieces' fps.
    seam_frames : np.ndarray [shape=(len(pieces) - 1,)], int
        ``seam_frames[i]`` is the index of the first frame of piece ``i + 1``.

    Raises
    ------
    MotionError
        No pieces, or pieces with different skeletons or frame rates.
    ParameterError
        ``blend_s`` negative or not finite.
    """
    if not pieces:
        raise MotionError("join_pieces needs at least one motion piece")
    if not (np.isfinite(blend_s) and blend_s >= 0):
        raise ParameterError(f"blend_s={blend_s} must be a finite number of seconds >= 0")
    first = pieces[0]
    for k, p in enumerate(pieces[1:], start=1):
        if not p.skeleton.same_as(first.skeleton):
            raise MotionError(
                f"piece {k} ({p.name or 'unnamed'}) has a different skeleton from piece 0"
            )
        if abs(p.fps - first.fps) > 1e-9:
            raise MotionError(
                f"piece {k} ({p.name or 'unnamed'}) is at {p.fps:g} fps, piece 0 at {first.fps:g}"
            )

    placed = [first]
    for p in pieces[1:]:
        prev = placed[-1]
        placed.append(_place(prev.root_positions, prev.rotations[:, 0], p))

    lengths = [p.n_frames for p in placed]
    starts = [0, *np.cumsum(lengths)[:-1].tolist()]
    seams = np.asarray(starts[1:], dtype=np.int64)
    out_root = np.concatenate([p.root_positions for p in placed])
    out_rot = np.concatenate([p.rotations for p in placed])
    has_trans = any(p.translations is not None for p in placed)
    out_trans = np.concatenate([p.local_translations() for p in placed]) if has_trans else None

    h = round(blend_s * first.fps)
    ks = round(SEAM_SMOOTH_S * first.fps)
    windows = []
    for k, (h_a, h_b) in enumerate(_windows(lengths, h)):
        seam = int(seams[k])
        i0, i1 = _offset_seam(
            out_root, out_rot, out_trans, placed[k], placed[k + 1], seam, h_a, h_b
        )
        k_a, k_b = min(ks, h_a), min(ks, h_b)
        _smooth_seam(out_root, out_rot, out_trans, first, seam, k_a, k_b)
        windows.append((i0, seam, i1))

    name = first.name if len(pieces) == 1 else f"{len(pieces)} joined pieces"
    blended = Motion(first.skeleton, first.fps, out_root, out_rot, out_trans, name)
    if len(pieces) == 1 or not (PIN_FEET if pin_feet is None else pin_feet):
        return blended, seams
    rot = _pin_feet(blended, placed, windows)
    return Motion(first.skeleton, first.fps, out_root, rot, out_trans, name), seams
