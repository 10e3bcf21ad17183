"""Transitions (§6.4): root placement, C2 posture blend, planted feet, frame bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline.errors import MotionError, ParameterError
from offline.motion.skeleton import Motion
from offline.synthesis import transitions
from offline.synthesis.transitions import join_pieces
from tests.motion_helpers import cmu_like_skeleton, still_motion, with_joint_rotation

FPS = 120.0


def yaw_deg(m: Motion) -> np.ndarray:
    """Heading of the root about the vertical (y), unwrapped [degrees]."""
    q = m.rotations[:, 0]
    return np.degrees(np.unwrap(2.0 * np.arctan2(q[:, 1], q[:, 3])))


def posed(n: int, **joints: tuple[str, float]) -> Motion:
    """Rest pose with some joints turned about one axis, e.g. lForeArm=("y", 60), held."""
    m = still_motion(cmu_like_skeleton(), n, fps=FPS)
    for joint, (axis, deg) in joints.items():
        m = with_joint_rotation(
            m, joint, Rotation.from_euler(axis, np.full((n, 1), deg), degrees=True)
        )
    return m


def moved(m: Motion, shift: tuple[float, float, float], turn_deg: float) -> Motion:
    """``m`` turned about the vertical through its first root position and shifted."""
    turn = Rotation.from_euler("y", turn_deg, degrees=True)
    root = m.root_positions[0] + turn.apply(m.root_positions - m.root_positions[0]) + shift
    rot = m.rotations.copy()
    rot[:, 0] = (turn * Rotation.from_quat(m.rotations[:, 0])).as_quat()
    return Motion(m.skeleton, m.fps, root, rot, name=m.name)


def dancing(n: int = 240) -> Motion:
    """A smooth clip: every joint swaying at 0.5 Hz, the root walking and turning."""
    m = still_motion(cmu_like_skeleton(), n, fps=FPS)
    t = m.times_s
    rot = m.rotations.copy()
    for j in range(1, m.skeleton.n_joints):
        vec = 0.3 * np.sin(np.pi * t[:, None] + j) * np.array([1.0, 0.5, 0.2])
        rot[:, j] = Rotation.from_rotvec(vec).as_quat()
    rot[:, 0] = Rotation.from_euler("y", 40.0 * t[:, None], degrees=True).as_quat()
    root = m.root_positions + np.stack([0.5 * t, 0.02 * np.sin(3 * t), 0.3 * t**2], -1)
    return Motion(m.skeleton, FPS, root, rot, name="dancing")


def squat(n: int, bend_deg: float) -> Motion:
    """Standing with both knees bent by ``bend_deg`` and the root lowered so the ankles
    stay where a straight-legged stance has them (thigh and shin are equally long)."""
    m = posed(
        n,
        lThigh=("x", -bend_deg / 2),
        rThigh=("x", -bend_deg / 2),
        lShin=("x", bend_deg),
        rShin=("x", bend_deg),
        lFoot=("x", -bend_deg / 2),
        rFoot=("x", -bend_deg / 2),
    )
    drop = 2 * 0.42 * (1 - np.cos(np.radians(bend_deg / 2)))
    return Motion(m.skeleton, FPS, m.root_positions - [0.0, drop, 0.0], m.rotations)


def ankles(m: Motion) -> np.ndarray:
    sk = m.skeleton
    return m.positions()[:, [sk.index("lFoot"), sk.index("rFoot")]]


# ---------------------------------------------------------------- bookkeeping


def test_frame_count_and_seam_indices() -> None:
    pieces = [posed(50), posed(7), posed(80, lShldr=("z", 40)), posed(1), posed(33)]
    out, seams = join_pieces(pieces, blend_s=0.25)
    assert out.n_frames == sum(p.n_frames for p in pieces)
    np.testing.assert_array_equal(seams, [50, 57, 137, 138])
    assert seams.dtype.kind == "i"
    single, none = join_pieces([pieces[0]])
    assert single.n_frames == 50 and none.size == 0


def test_validation() -> None:
    with pytest.raises(MotionError, match="at least one"):
        join_pieces([])
    with pytest.raises(MotionError, match="fps"):
        join_pieces([posed(10), posed(10).resample(60.0)])
    other = cmu_like_skeleton({"head": "Head"})
    with pytest.raises(MotionError, match="skeleton"):
        join_pieces([posed(10), still_motion(other, 10, fps=FPS)])
    with pytest.raises(ParameterError, match="blend_s"):
        join_pieces([posed(10), posed(10)], blend_s=-0.1)


def test_inputs_are_not_mutated() -> None:
    a, b = dancing(100), moved(posed(100, lShldr=("z", 50)), (1.0, 0.0, 0.5), 90.0)
    before = [(p.root_positions.copy(), p.rotations.copy()) for p in (a, b)]
    join_pieces([a, b])
    for p, (root, rot) in zip((a, b), before, strict=True):
        np.testing.assert_array_equal(p.root_positions, root)
        np.testing.assert_array_equal(p.rotations, rot)


# ---------------------------------------------------------------- root


def test_root_continues_across_a_far_and_turned_piece() -> None:
    a = dancing(120)
    b = moved(dancing(120), (1.0, 0.0, 0.0), 90.0)  # starts 1 m away, turned 90 degrees
    naive = a.concatenate(b)
    out, seams = join_pieces([a, b])
    s = int(seams[0])
    step = np.linalg.norm(np.diff(out.root_positions, axis=0), axis=1)
    naive_step = np.linalg.norm(np.diff(naive.root_positions, axis=0), axis=1)
    assert naive_step.max() > 0.5  # the test can fail: without placement the root jumps
    assert step.max() < 0.02  # ~1 cm a frame is the clip's own speed
    # the heading carries on: no jump at the seam beyond the clip's own turning rate
    yaw = yaw_deg(out)
    assert abs(np.diff(yaw)[s - 1]) < 1.0
    assert abs(np.diff(yaw_deg(naive))[s - 1]) > 45
    # after the seam, the piece keeps its own shape: it is a rigid copy of b, moved
    tail = out.cut(s + 60, out.n_frames).positions()
    ref = b.cut(60, 120).positions()
    d_out = tail - tail[:, :1]
    d_ref = ref - ref[:, :1]
    np.testing.assert_allclose(
        np.linalg.norm(d_out, axis=-1), np.linalg.norm(d_ref, axis=-1), atol=1e-9
    )
    # root height is the piece's own
    np.testing.assert_allclose(out.root_positions[s + 60 :, 1], b.root_positions[60:, 1])


def test_horizontal_placement_keeps_a_static_piece_on_the_spot() -> None:
    a = posed(60)
    b = moved(posed(60), (0.7, 0.05, -0.3), 30.0)
    out, seams = join_pieces([a, b])
    s = int(seams[0])
    # a static piece starts exactly where the previous one ended, height kept
    np.testing.assert_allclose(out.root_positions[s, [0, 2]], a.root_positions[-1, [0, 2]])
    np.testing.assert_allclose(out.root_positions[-1, 1], b.root_positions[-1, 1])
    np.testing.assert_allclose(yaw_deg(out)[-1], 0.0, atol=1e-9)


# ---------------------------------------------------------------- posture


def elbow_angle_deg(m: Motion) -> np.ndarray:
    return np.degrees(Rotation.from_quat(m.rotations[:, m.skeleton.index("lForeArm")]).magnitude())


def test_posture_is_c2_across_a_seam_between_two_static_poses() -> None:
    a, b = posed(120, lForeArm=("y", 10)), posed(120, lForeArm=("y", 90))
    out, seams = join_pieces([a, b], blend_s=0.25)
    s = int(seams[0])
    ang = elbow_angle_deg(out)
    hard = elbow_angle_deg(a.concatenate(b))
    d1, d2 = np.diff(ang), np.diff(ang, 2)
    # a hard cut jumps by 80 degrees in one frame and so does its second difference
    assert np.abs(np.diff(hard)).max() > 79 and np.abs(np.diff(hard, 2)).max() > 79
    # each side takes half the jump, 40 degrees over 29.5 frames by a min-jerk offset:
    # speed peaks at 1.875x its mean, the second difference at 5.77x (0.265 degrees; the
    # short quintic over the seam's +-12 frames adds a little)
    assert np.abs(d1).max() < 1.875 * 40 / 29.5 + 0.01
    assert np.abs(d2).max() < 0.28
    # it passes the midpoint pose at the seam
    assert ang[s - 1] == pytest.approx(50, abs=0.1) and ang[s] == pytest.approx(50, abs=0.1)
    # untouched outside the window, exact at the window's end frames
    np.testing.assert_allclose(ang[: s - 30], 10, atol=1e-9)
    np.testing.assert_allclose(ang[s + 30 :], 90, atol=1e-9)
    # C2 at the window's edges: the second difference grows from ~0 (a C1-only cubic
    # smoothstep would start with 40 * 6 / 29.5**2 = 0.28 degrees)
    assert abs(d2[s - 31]) < 0.03 and abs(d2[s + 28]) < 0.03


def test_a_seam_between_two_stops_stays_a_stop() -> None:
    # the outgoing piece slows into a stop at its last frame, the incoming one starts from
    # a stop in another pose: the dance's key-poses sit exactly there, on a slot's first
    # beat, so the blend must not move fastest at the seam (a window-replacing spline did)
    n = 90
    u = np.arange(n) / (n - 1)
    into_stop = 10 + 50 * (1 - (1 - u) ** 2)  # 10 -> 60 degrees, speed falling to 0
    out_of_stop = 80 + 50 * u**2  # 80 -> 130 degrees, speed rising from 0
    base = still_motion(cmu_like_skeleton(), n, fps=FPS)
    a = with_joint_rotation(
        base, "lForeArm", Rotation.from_euler("y", into_stop[:, None], degrees=True)
    )
    b = with_joint_rotation(
        base, "lForeArm", Rotation.from_euler("y", out_of_stop[:, None], degrees=True)
    )
    out, seams = join_pieces([a, b], blend_s=0.25)
    s = int(seams[0])
    speed = np.abs(np.diff(elbow_angle_deg(out)))  # degrees per frame
    window = speed[s - 30 : s + 30]
    # the stop is kept: the slowest frames of the window are at the seam ...
    assert abs(int(np.argmin(window)) - 30) <= 2
    assert speed[s - 2 : s + 2].max() < 0.25 * window.max()
    # ... and the pose there is the midpoint of the two stops
    assert elbow_angle_deg(out)[s] == pytest.approx(70, abs=1.0)


def test_a_fast_side_does_not_swing_the_blend() -> None:
    """One side turns fast up to the seam, the other is held: the blend takes out the
    velocity jump near the seam only. Carried over the whole window, the jump's velocity
    and acceleration terms swung the limb far past both pieces (a salsa seam moved a foot
    at 10 m/s where neither clip moved it faster than 1 m/s)."""
    n = 90
    t = np.arange(n) / FPS
    spin = 20 + 600 * (t - t[-1])  # degrees: 600 deg/s into the seam
    base = still_motion(cmu_like_skeleton(), n, fps=FPS)
    a = with_joint_rotation(base, "lForeArm", Rotation.from_euler("y", spin[:, None], degrees=True))
    b = posed(n, lForeArm=("y", 30))
    out, seams = join_pieces([a, b], blend_s=0.25)
    s = int(seams[0])
    speed = np.abs(np.diff(elbow_angle_deg(out))) * FPS  # degrees / s
    # the fast side is slowed into the seam, not sped up much past its own 600 deg/s
    assert speed[s - 30 : s + 30].max() < 750  # 855 with the terms over the window
    # after the seam the incoming, held side comes to rest within the fade
    late = round((transitions.DERIV_FADE_S + 0.02) * FPS)
    assert speed[s + late : s + 30].max() < 60
    ang = elbow_angle_deg(out)
    assert ang[s:].max() < 35  # no swing past the held 30 degrees (47.6 before)


def test_long_way_round_is_avoided() -> None:
    # 170 -> -170 degrees is a 20 degree turn, not 340
    a, b = posed(60, lShldr=("z", 170)), posed(60, lShldr=("z", -170))
    out, _ = join_pieces([a, b])
    q = Rotation.from_quat(out.rotations[:, out.skeleton.index("lShldr")])
    steps = (q[1:] * q[:-1].inv()).magnitude()
    assert np.degrees(steps).sum() < 21


def test_a_clip_cut_in_two_comes_back_unchanged() -> None:
    full = dancing(240)
    out, seams = join_pieces([full.cut(0, 100), full.cut(100, 170), full.cut(170, 240)])
    np.testing.assert_array_equal(seams, [100, 170])
    err = np.linalg.norm(out.positions() - full.positions(), axis=-1)
    assert err.max() < 1e-3


def test_short_pieces_shrink_the_window() -> None:
    a, b, c = posed(60, lForeArm=("y", 0)), posed(9, lForeArm=("y", 40)), posed(60)
    out, seams = join_pieces([a, b, c], blend_s=0.25)
    ang = elbow_angle_deg(out)
    # the 9-frame middle piece gives each seam 5 frames, its frame 4 is kept as it is
    assert ang[int(seams[0]) + 4] == pytest.approx(40, abs=1e-9)
    # the first seam's sides are 30 and 5 frames: the long side takes 29/33 of the jump
    assert np.abs(np.diff(ang)).max() < 1.875 * 40 * 29 / 33 / 29.5 + 0.01
    # a hard cut when blending is off
    out0, _ = join_pieces([a, b, c], blend_s=0.0)
    assert np.abs(np.diff(elbow_angle_deg(out0))).max() == pytest.approx(40, abs=1e-6)


# ---------------------------------------------------------------- feet


def test_planted_feet_stay_during_a_squat_blend(monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = posed(120), squat(120, 60.0)
    np.testing.assert_allclose(ankles(a)[0], ankles(b)[0], atol=1e-9)  # same footing
    out, seams = join_pieces([a, b], pin_feet=True)
    s = int(seams[0])
    window = slice(s - 30, s + 30)
    drift = np.linalg.norm(ankles(out)[window] - ankles(a)[0], axis=-1)
    assert drift.max() < 0.005
    # without pinning (no frame counts as a contact) the ankles dip: this test can fail
    monkeypatch.setattr(transitions, "CONTACT_SPEED_MPS", -1.0)
    unpinned, _ = join_pieces([a, b], pin_feet=True)
    dip = np.linalg.norm(ankles(unpinned)[window] - ankles(a)[0], axis=-1)
    assert dip.max() > 0.02
    # pinning only touches the legs
    legs = [out.skeleton.index(j) for j in ("lThigh", "rThigh", "lShin", "rShin", "lFoot", "rFoot")]
    others = np.setdiff1d(np.arange(out.skeleton.n_joints), legs)
    np.testing.assert_allclose(out.rotations[:, others], unpinned.rotations[:, others])


def test_a_foot_planted_in_different_places_glides_smoothly() -> None:
    # piece 2 stands with its legs spread: the ankles must move, but smoothly
    a = posed(120)
    b = posed(120, lThigh=("z", 6), rThigh=("z", -6), lFoot=("z", -6), rFoot=("z", 6))
    out, seams = join_pieces([a, b], pin_feet=True)
    s = int(seams[0])
    ank = ankles(out)
    step = np.linalg.norm(np.diff(ank, axis=0), axis=-1)
    gap = np.linalg.norm(ankles(b)[0] - ankles(a)[0], axis=-1).max()
    assert gap > 0.08
    # the move is spread over the window: no frame carries more than ~2x the mean step
    assert step.max() < 2.0 * gap / 59
    # the ankle keeps its height (the feet do not lift or sink)
    assert np.abs(ank[s - 30 : s + 30, :, 1] - ank[0, :, 1]).max() < 0.005
