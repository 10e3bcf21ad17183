"""Facing the audience (issue 14, item 1): offline.synthesis.facing and the picker's use of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from motion_helpers import cmu_like_skeleton, still_motion
from scipy.spatial.transform import Rotation

from offline.motion.body import map_skeleton
from offline.motion.skeleton import Motion
from offline.synthesis import facing

ROOT = Path(__file__).resolve().parents[1]
FPS = 60.0


def _body_headings_deg(motion: Motion) -> np.ndarray:
    """Heading of the body's forward axis from the hips (independent of the root rotation)."""
    pts = map_skeleton(motion.skeleton).points(motion)
    across = pts["r_hip"] - pts["l_hip"]
    forward = np.cross([0.0, 1.0, 0.0], across)
    return np.degrees(np.arctan2(forward[:, 0], forward[:, 2]))


def _dancing(yaw_deg: np.ndarray, *, lift_right: bool = False) -> Motion:
    """The test skeleton with this root heading per frame [deg], waving both arms (so the
    body moves and the correction may act), optionally standing on the left foot."""
    sk = cmu_like_skeleton()
    n = yaw_deg.size
    base = still_motion(sk, n, fps=FPS)
    rot = base.rotations.copy()
    rot[:, 0] = Rotation.from_euler("y", yaw_deg[:, None], degrees=True).as_quat()
    t = np.arange(n) / FPS
    wave = 60.0 * np.sin(2 * np.pi * 1.5 * t)
    for joint, sign in (("lShldr", 1.0), ("rShldr", -1.0)):
        turn = Rotation.from_euler("z", (sign * wave)[:, None], degrees=True)
        rot[:, sk.index(joint)] = turn.as_quat()
    if lift_right:
        rot[:, sk.index("rThigh")] = Rotation.from_euler("x", -40.0, degrees=True).as_quat()
    return Motion(sk, FPS, base.root_positions, rot)


def test_the_heading_is_the_body_forward_axis() -> None:
    sk = cmu_like_skeleton()
    assert facing.rest_heading_rad(sk) == pytest.approx(0.0, abs=1e-9)
    m = _dancing(np.linspace(-170.0, 170.0, 50))
    h = np.degrees(facing.headings_rad(m.rotations[:, 0], facing.rest_heading_rad(sk)))
    np.testing.assert_allclose(h, _body_headings_deg(m), atol=1e-6)


def test_a_turn_that_stays_is_brought_back_to_the_front() -> None:
    """Turned 120 degrees in a second and left there: facing the camera three seconds later;
    a sway of 20 degrees about the front is the dance's own and is left alone."""
    yaw = np.concatenate([np.linspace(0.0, 120.0, 60), np.full(6 * 60, 120.0)])
    out = _body_headings_deg(facing.face_front(_dancing(yaw)))
    late = out[4 * 60 :]
    assert np.all(np.abs(late) <= facing.DEAD_DEG + 3.0)
    sway = 20.0 * np.sin(2 * np.pi * 0.5 * np.arange(8 * 60) / FPS)
    kept = _body_headings_deg(facing.face_front(_dancing(sway)))
    np.testing.assert_allclose(kept, sway, atol=1e-6)


def test_a_spin_still_spins() -> None:
    """A 360 degree turn in one second turns at least 200 degrees once corrected."""
    yaw = np.concatenate([np.zeros(60), np.linspace(0.0, 360.0, 60), np.full(120, 360.0)])
    out = np.unwrap(np.radians(_body_headings_deg(facing.face_front(_dancing(yaw)))))
    turned = np.degrees(out[60:121].max() - out[60:121].min())
    assert turned >= 200.0


def test_a_slow_spin_turns_all_the_way_and_ends_facing_front() -> None:
    """The default library's jump turn spins 360 degrees at about 135 deg/s, slower than the
    correction's own rate: it is a spin all the same, drawn whole, and it ends where it began
    (before, the correction took 190 degrees of it and left the dancer facing away)."""
    spin = np.linspace(0.0, -360.0, round(360 / 135 * FPS))
    yaw = np.concatenate([np.zeros(60), spin, np.full(120, -360.0)])
    out = np.unwrap(np.radians(_body_headings_deg(facing.face_front(_dancing(yaw)))))
    turned = np.degrees(out.max() - out.min())
    assert turned >= 350.0, turned
    end = np.degrees(np.angle(np.exp(1j * out[-1])))
    assert abs(end) <= 5.0, end


def test_a_spin_is_a_long_turn_one_way() -> None:
    """spin_mask: 360 degrees one way is a spin, a half turn is not, nor is a half turn there
    and back (the net change across a run is what counts, runs split where the turn reverses)."""
    dt = 1.0 / FPS
    still = np.zeros(30)
    spin = np.radians(np.concatenate([still, np.linspace(0.0, 360.0, 150), 360.0 + still]))
    mask = facing.spin_mask(spin, dt)
    assert mask[40:170].all() and not mask[:20].any() and not mask[-20:].any()
    half = np.radians(np.concatenate([still, np.linspace(0.0, 180.0, 90), 180.0 + still]))
    assert not facing.spin_mask(half, dt).any()
    back = np.radians(
        np.concatenate([still, np.linspace(0, 200, 90), np.linspace(200, 0, 90), still])
    )
    assert not facing.spin_mask(back, dt).any()
    # the same turns both ways round
    assert facing.spin_mask(-spin, dt)[40:170].all()


def test_the_standing_foot_stays_planted() -> None:
    """Standing on the left foot, facing away: the correction turns the body about that
    foot, which stays within 1 cm, while the heading comes back by more than 40 degrees."""
    yaw = np.full(4 * 60, 150.0)
    m = _dancing(yaw, lift_right=True)
    out = facing.face_front(m)
    assert out.n_frames == m.n_frames
    h_in, h_out = _body_headings_deg(m), _body_headings_deg(out)
    # the first pose faces front; feed a clip that starts at the front to see it come back
    start = np.concatenate([np.zeros(30), np.linspace(0.0, 150.0, 30), yaw])
    out = facing.face_front(_dancing(start, lift_right=True))
    h_out = _body_headings_deg(out)
    hold = slice(60, None)
    assert abs(h_out[-1]) <= facing.DEAD_DEG + 3.0 < abs(h_out[60]) - 40.0, (h_out[60], h_out[-1])
    left = map_skeleton(out.skeleton).points(out)["l_ankle"][hold]
    drift = np.linalg.norm(left[:, [0, 2]] - left[0, [0, 2]], axis=1).max()
    assert drift <= 0.01, drift
    assert np.allclose(h_in, 150.0)


def test_the_first_pose_faces_front_and_the_rest_stays_put() -> None:
    m = _dancing(np.full(120, -90.0))
    out = facing.face_front(m)
    assert abs(_body_headings_deg(out)[0]) < 1e-6
    feet = map_skeleton(m.skeleton).points
    before, after = feet(m), feet(out)
    mid = 0.5 * (before["l_ankle"][0] + before["r_ankle"][0])
    mid_after = 0.5 * (after["l_ankle"][0] + after["r_ankle"][0])
    np.testing.assert_allclose(mid_after[[0, 2]], mid[[0, 2]], atol=1e-6)


def test_the_streamed_dance_faces_the_audience(tmp_path: Path) -> None:
    """The picker's dance as recorded faces the camera (within 60 degrees) at least 80 % of
    the time on the shipped library, where the uncorrected plan does far less."""
    from offline.motion.database import MotionDatabase
    from offline.synthesis.graph import build_graph
    from realtime_dance.picker import Picker
    from realtime_dance.record import Recorder

    db = MotionDatabase.build(ROOT / "assets" / "motions", cache_dir=tmp_path, progress=False)
    graph = build_graph(db, cache_dir=tmp_path)
    shares = []
    for steer in (True, False):
        picker = Picker(db, graph)
        if not steer:
            picker._rest_heading = None
        rec = Recorder(picker, 30.0)
        beats = 1.0 + 60.0 / 96.0 * np.arange(200)
        for b in beats:
            rec.until(float(b) - 0.3)
            picker.on_beat(float(b), 60.0 / 96.0, None, now_s=float(b) - 0.3)
        rec.finish(float(beats[-1]))
        h = _body_headings_deg(rec.motion())
        shares.append(float(np.mean(np.abs(h) <= 60.0)))
    assert shares[0] >= 0.8, shares
    assert shares[0] > shares[1], shares
