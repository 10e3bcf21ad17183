"""Clips made fit to dance with (offline.motion.cleanup): glitches repaired, feet on the floor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from offline.metrics import foot_points, foot_skating_ratio
from offline.motion.bvh import read_bvh
from offline.motion.cleanup import (
    GLITCH_MIN_M_S,
    clean_clip,
    floor_height,
    frame_speeds,
    glitch_frames,
    lift_above_floor,
    plant_feet,
)
from offline.motion.database import MotionDatabase
from tests.cli_helpers import ROOT

MOTIONS = ROOT / "assets" / "motions"
SALSA = ROOT.parent / "shared" / "data" / "motion" / "cmu_salsa"


@pytest.fixture(scope="module")
def clip():  # type: ignore[no-untyped-def]
    """A shipped move: clean, its feet at height 0 (60 fps)."""
    return read_bvh(MOTIONS / "step_touch_clap_180bpm.bvh.gz")


def lowest_foot(motion) -> np.ndarray:  # type: ignore[no-untyped-def]
    return foot_points(motion)[..., 1].reshape(-1, motion.n_frames).min(axis=0)


def test_a_clean_clip_is_left_alone(clip) -> None:  # type: ignore[no-untyped-def]
    assert not glitch_frames(clip).any()
    cleaned, report = clean_clip(clip)
    assert report.repaired_frames == 0
    np.testing.assert_allclose(cleaned.rotations, clip.rotations)
    assert abs(report.floor_shift_m) < 0.01


def test_a_glitch_is_repaired_and_nothing_else_changes(clip) -> None:  # type: ignore[no-untyped-def]
    bad = clip.rotations.copy()
    k = 100
    bad[k, 1:] = [0.0, 0.0, 0.7071, 0.7071]  # every joint flips for one frame: a marker swap
    bad[:2, 1:] = [0.0, 0.0, 0.0, 1.0]  # and the take opens in a T-pose
    glitched = clip._with(rotations=bad)
    assert frame_speeds(glitched).max() > GLITCH_MIN_M_S
    cleaned, report = clean_clip(glitched)
    # back under the original's own fastest frame (a little over: interpolation), and a
    # handful of frames repaired: the glitch, its neighbours, the opening
    assert frame_speeds(cleaned).max() <= 1.2 * frame_speeds(clip).max()
    assert 3 <= report.repaired_frames <= 10
    far = np.r_[10:90, 110 : clip.n_frames]
    np.testing.assert_allclose(cleaned.rotations[far], clip.rotations[far], atol=1e-12)
    # the repaired frame lies between its neighbours, close to what was there
    err = np.abs(cleaned.positions()[k] - clip.positions()[k]).max()
    assert err < 0.05, err


def test_the_floor_is_put_at_zero(clip) -> None:  # type: ignore[no-untyped-def]
    root = clip.root_positions.copy()
    root[:, 1] += 0.05  # a take recorded 5 cm up
    raised = clip._with(root_positions=root)
    base = floor_height(clip)
    assert base is not None
    cleaned, report = clean_clip(raised)
    assert report.floor_shift_m == pytest.approx(base + 0.05, abs=1e-9)
    assert floor_height(cleaned) == pytest.approx(0.0, abs=1e-9)


def test_lift_keeps_every_foot_above_the_floor_smoothly(clip) -> None:  # type: ignore[no-untyped-def]
    cleaned, _ = clean_clip(clip)
    root = cleaned.root_positions.copy()
    dip = np.zeros(clip.n_frames)
    dip[200:230] = 0.08  # a seam that bends through the floor by 8 cm for half a second
    root[:, 1] -= dip
    sunk = cleaned._with(root_positions=root)
    assert lowest_foot(sunk).min() < -0.07
    lifted = lift_above_floor(sunk)
    assert lowest_foot(lifted).min() >= -1e-9
    lift = lifted.root_positions[:, 1] - sunk.root_positions[:, 1]
    # untouched away from the dip; in and out over several frames, not a pop
    assert np.abs(lift[:180]).max() < 1e-3 and np.abs(lift[260:]).max() < 1e-3  # (1st percentile)
    assert np.abs(np.diff(lift)).max() < 0.08 / 4


def test_the_shipped_moves_have_no_glitch() -> None:
    db = MotionDatabase.build(MOTIONS, cache_dir=None, progress=False)
    assert sum(c.cleanup.repaired_frames for c in db.clips) == 0
    assert max(abs(c.cleanup.floor_shift_m) for c in db.clips) < 0.01


@pytest.mark.skipif(not SALSA.is_dir(), reason=f"the CMU salsa takes are not at {SALSA}")
def test_the_salsa_takes_lose_their_glitches_and_share_a_floor(tmp_path: Path) -> None:
    db = MotionDatabase.build(SALSA, cache_dir=tmp_path, progress=False)
    assert len(db.clips) == 14
    worst = {c.name: float(frame_speeds(c.motion).max()) for c in db.clips}
    # 60_04 had a joint at 39 m/s at 2.9 s; every take opened at 22-28 m/s
    assert max(worst.values()) < GLITCH_MIN_M_S, worst
    floors = [floor_height(c.motion) for c in db.clips]
    assert max(abs(f) for f in floors if f is not None) < 1e-9
    # the two dancers stood 2-3 cm apart before
    shifts = {c.name[:2]: [] for c in db.clips}
    for c in db.clips:
        shifts[c.name[:2]].append(c.cleanup.floor_shift_m)
    assert np.median(shifts["61"]) - np.median(shifts["60"]) > 0.015
    # the cache keeps the cleaned clip and what was done
    again = MotionDatabase.build(SALSA, cache_dir=tmp_path, progress=False)
    assert again.cached == 14
    assert [c.cleanup for c in again.clips] == [c.cleanup for c in db.clips]
    np.testing.assert_allclose(
        again.clips[3].motion.root_positions, db.clips[3].motion.root_positions
    )


def _slid(clip, speed_m_s: float, lift_m: float = 0.0):  # type: ignore[no-untyped-def]
    """``clip`` with its whole body carried sideways at ``speed_m_s`` (feet skating)."""
    root = clip.root_positions.copy()
    root[:, 0] += speed_m_s * clip.times_s
    root[:, 1] += lift_m
    return clip._with(root_positions=root)


def test_a_sliding_standing_foot_is_held(clip) -> None:  # type: ignore[no-untyped-def]
    """The whole body carried at 1 m/s: every foot on the floor skates. Planting takes the
    slide out of the root; the posture and the height stay as they were."""
    slid = _slid(clip, 1.0)
    assert foot_skating_ratio(slid) > 0.5
    held = plant_feet(slid)
    # no more than the clip skated before it was carried (its own gliding steps)
    assert foot_skating_ratio(held) <= foot_skating_ratio(clip) + 0.01
    np.testing.assert_allclose(held.rotations, slid.rotations, atol=1e-12)
    np.testing.assert_array_equal(held.root_positions[:, 1], slid.root_positions[:, 1])
    # the root's path stays smooth: no step larger than the clip's own plus the slide
    step = np.linalg.norm(np.diff(held.root_positions, axis=0), axis=1) * clip.fps
    own = np.linalg.norm(np.diff(clip.root_positions, axis=0), axis=1) * clip.fps
    assert step.max() < own.max() + 1.0


def test_a_body_in_the_air_is_not_planted(clip) -> None:  # type: ignore[no-untyped-def]
    flying = _slid(clip, 1.0, lift_m=0.5)
    np.testing.assert_array_equal(plant_feet(flying).root_positions, flying.root_positions)
