"""Quality metrics (offline.metrics) on synthetic beats and motions with known answers."""

from __future__ import annotations

from contextlib import nullcontext
from typing import Any

import mir_eval
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline import metrics as M
from offline.errors import ParameterError
from offline.motion.skeleton import Motion, Skeleton
from tests.motion_helpers import (
    JOINT_CH,
    cmu_like_skeleton,
    min_jerk,
    still_motion,
    with_joint_rotation,
)

FPS = 120.0
# (duration [s], distance [m]) of min-jerk moves; a zero distance is a hold
HALTS = [(0.5, 0.3), (0.4, -0.2), (0.3, 0.0), (0.6, 0.4), (0.5, 0.3)]
HALT_BEATS = [0.5, 1.05, 1.8]  # the stops between moves; the hold 0.9..1.2 s at its middle


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20060905)


def _profile(segments: list[tuple[float, float]], fps: float) -> np.ndarray:
    """Concatenated min-jerk moves from 0: (T,) values, T = 1 + sum of the frame counts."""
    out = [np.zeros(1)]
    for duration, distance in segments:
        n = round(duration * fps)
        out.append(out[-1][-1] + distance * min_jerk(n + 1)[1:])
    return np.concatenate(out)


def _moved(motion: Motion, offset: np.ndarray) -> Motion:
    """``motion`` with ``offset`` (T, 3) or (3,) [m] added to its root."""
    root = motion.root_positions + offset
    return Motion(motion.skeleton, motion.fps, root, motion.rotations, name=motion.name)


def _halting(segments: list[tuple[float, float]], fps: float, *, arm: bool) -> Motion:
    x = _profile(segments, fps)
    still = still_motion(cmu_like_skeleton(), x.size, fps=fps)
    if arm:  # the left arm swings about z by x radians; the body stays put
        return with_joint_rotation(still, "lShldr", Rotation.from_rotvec(np.outer(x, [0, 0, 1])))
    return _moved(still, np.outer(x, [1.0, 0.0, 0.0]))


def _sliding(speed_m_per_s: float, n: int = 60, *, lift_m: float = 0.0) -> Motion:
    """Rest pose moving along x at a constant speed, ``lift_m`` above its rest height."""
    t = np.arange(n) / FPS
    still = still_motion(cmu_like_skeleton(), n, fps=FPS)
    return _moved(still, np.outer(t * speed_m_per_s, [1, 0, 0]) + np.array([0, lift_m, 0]))


def _dance(n: int, fps: float) -> Motion:
    """A smooth clip: the root sways and bobs, the arms swing, all at a few Hz."""
    t = np.arange(n) / fps
    still = still_motion(cmu_like_skeleton(), n, fps=fps)
    sway = np.stack(
        [0.2 * np.sin(2 * np.pi * 0.7 * t), 0.03 * np.sin(2 * np.pi * 1.4 * t), 0.1 * t], -1
    )
    m = _moved(still, sway)
    m = with_joint_rotation(
        m, "lShldr", Rotation.from_rotvec(np.outer(0.8 * np.sin(2 * np.pi * 1.1 * t), [0, 0, 1]))
    )
    return with_joint_rotation(
        m, "rForeArm", Rotation.from_rotvec(np.outer(0.6 * np.sin(2 * np.pi * 0.9 * t), [0, 1, 0]))
    )


# ---------------------------------------------------------------- beat alignment


def test_beat_alignment_is_one_for_identical_lists() -> None:
    beats = np.arange(0.5, 10.0, 0.5)
    assert M.beat_alignment(beats, beats) == pytest.approx(1.0)


@pytest.mark.parametrize("shift_s", [0.05, -0.05])
def test_beat_alignment_of_a_uniform_shift_of_one_sigma(shift_s: float) -> None:
    beats = np.arange(0.5, 10.0, 0.5)
    got = M.beat_alignment(beats, beats + shift_s, sigma_s=0.05)
    assert got == pytest.approx(np.exp(-0.5), rel=1e-9)


def test_beat_alignment_uses_the_nearest_estimate_and_is_one_sided() -> None:
    music = np.array([1.0, 2.0])
    motion = np.array([0.0, 0.98, 1.5, 2.0, 3.0])  # extra motion beats
    expected = np.mean([np.exp(-(0.02**2) / (2 * 0.05**2)), 1.0])
    assert M.beat_alignment(music, motion) == pytest.approx(expected)
    # the other direction scores every motion beat: 0.0, 1.5 and 3.0 are far from music
    assert M.beat_alignment(motion, music) < 0.5
    assert M.beat_alignment(music, motion[::-1]) == pytest.approx(expected)  # order-free


def test_beat_alignment_of_empty_lists() -> None:
    assert M.beat_alignment([1.0, 2.0], []) == 0.0
    assert np.isnan(M.beat_alignment([], [1.0]))


# ---------------------------------------------------------------- hit F-measure


def _mir_eval_prf(ref: np.ndarray, est: np.ndarray, window: float) -> tuple[float, float, float]:
    f = mir_eval.beat.f_measure(ref, est, f_measure_threshold=window)
    n = len(mir_eval.util.match_events(ref, est, window))
    return f, n / est.size, n / ref.size


@pytest.mark.parametrize("case", range(20))
def test_hit_f_measure_agrees_with_mir_eval(case: int) -> None:
    rng = np.random.default_rng(1000 + case)
    window = [0.07, 0.05, 0.1][case % 3]
    period = rng.uniform(0.1, 0.7)  # short periods put several beats in one window
    ref = np.arange(rng.uniform(0, 1), 20.0, period)
    keep = rng.random(ref.size) > rng.uniform(0, 0.4)  # missed beats
    est = ref[keep] + rng.normal(0.0, rng.uniform(0.01, 0.08), keep.sum())
    extra = rng.uniform(0, 20.0, rng.integers(0, 15))  # false alarms
    est = np.sort(np.concatenate([est, extra]))
    got = M.hit_f_measure(ref, est, window_s=window)
    np.testing.assert_allclose(got, _mir_eval_prf(ref, est, window), rtol=1e-12)
    assert 0 < got[0] < 1


def test_hit_f_measure_finds_the_largest_matching() -> None:
    # a chain ref 0 -- est 0.065 -- ref 0.07 -- est 0.135: matching the closest pair
    # (0.065, 0.07) first would leave one of each unmatched; the optimum matches both
    assert M.hit_f_measure([0.0, 0.07], [0.065, 0.135]) == pytest.approx((1.0, 1.0, 1.0))


def test_hit_f_measure_matches_as_many_as_a_general_matching() -> None:
    # crowded windows (many estimates per reference and the reverse): the one-pass greedy
    # matching against scipy's Hopcroft-Karp on the same pairs
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import maximum_bipartite_matching

    rng = np.random.default_rng(7)
    for _ in range(300):
        ref = np.sort(rng.uniform(0, 2.0, rng.integers(1, 40)))
        est = np.sort(rng.uniform(0, 2.0, rng.integers(1, 40)))
        window = float(rng.uniform(0.01, 0.3))
        pairs = np.abs(est[:, None] - ref[None, :]) <= window
        rows, cols = np.nonzero(pairs)
        graph = csr_array((np.ones(rows.size), (rows, cols)), shape=pairs.shape)
        best = int(np.count_nonzero(maximum_bipartite_matching(graph, perm_type="column") >= 0))
        _, precision, _ = M.hit_f_measure(ref, est, window_s=window)
        assert round(precision * est.size) == best


def test_hit_f_measure_precision_and_recall() -> None:
    f, p, r = M.hit_f_measure([1.0, 2.0, 3.0, 4.0], [1.01, 2.5, 3.02])
    assert (p, r) == pytest.approx((2 / 3, 1 / 2))
    assert f == pytest.approx(2 * p * r / (p + r))
    assert M.hit_f_measure([1.0], []) == (0.0, 0.0, 0.0)
    assert M.hit_f_measure([], [1.0]) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "expectation"),
    [
        ({}, nullcontext()),
        ({"window_s": 0.0}, pytest.raises(ParameterError, match="window_s")),
        ({"window_s": float("nan")}, pytest.raises(ParameterError, match="window_s")),
        ({"reference_s": [[1.0]]}, pytest.raises(ParameterError, match="reference_s")),
        ({"estimate_s": [1.0, np.nan]}, pytest.raises(ParameterError, match="estimate_s")),
    ],
)
def test_hit_f_measure_checks_its_input(kwargs: dict[str, Any], expectation: Any) -> None:
    args: dict[str, Any] = {"reference_s": [1.0, 2.0], "estimate_s": [1.0]} | kwargs
    with expectation:
        M.hit_f_measure(**args)


@pytest.mark.parametrize(
    ("sigma_s", "expectation"),
    [(0.05, nullcontext()), (0.0, pytest.raises(ParameterError, match="sigma_s"))],
)
def test_beat_alignment_checks_sigma(sigma_s: float, expectation: Any) -> None:
    with expectation:
        M.beat_alignment([1.0], [1.0], sigma_s=sigma_s)


# ---------------------------------------------------------------- motion beats


@pytest.mark.parametrize("fps", [60.0, 120.0, 240.0])
@pytest.mark.parametrize("arm", [False, True])
def test_motion_beats_finds_the_stops(fps: float, arm: bool) -> None:
    beats = M.motion_beats(_halting(HALTS, fps, arm=arm))
    assert beats.shape == (len(HALT_BEATS),)
    np.testing.assert_allclose(beats, HALT_BEATS, atol=1.5 / fps)


def test_motion_beats_keeps_the_minimum_spacing() -> None:
    m = _halting([(0.5, 0.3), (0.15, 0.05), (0.5, 0.3)], FPS, arm=False)  # stops 0.15 s apart
    assert M.motion_beats(m, min_spacing_s=0.1) == pytest.approx([0.5, 0.65], abs=1.5 / FPS)
    assert M.motion_beats(m, min_spacing_s=0.2).size == 1


@pytest.mark.parametrize(
    "motion",
    [still_motion(cmu_like_skeleton(), 240), _sliding(1.0, 240)],
    ids=["still", "constant-speed"],
)
def test_motion_beats_finds_nothing_without_stops(motion: Motion) -> None:
    assert M.motion_beats(motion).size == 0


def test_motion_beats_checks_its_parameters() -> None:
    m = still_motion(cmu_like_skeleton(), 10)
    with pytest.raises(ParameterError, match="min_depth"):
        M.motion_beats(m, min_depth=1.5)
    with pytest.raises(ParameterError, match="smooth_s"):
        M.motion_beats(m, smooth_s=0.0)


# ---------------------------------------------------------------- foot skating


def test_default_skating_speed_is_2_5_cm_per_thirtieth_of_a_second() -> None:
    assert pytest.approx(0.025 * 30) == M.FOOT_SPEED_M_PER_S


def test_still_pose_does_not_skate() -> None:
    assert M.foot_skating_ratio(still_motion(cmu_like_skeleton(), 60)) == 0.0


def test_sliding_on_the_floor_skates() -> None:
    m = _sliding(1.0)
    assert M.foot_skating_ratio(m) == pytest.approx(1.0)
    details = M.foot_skating(m)
    # the toe end sites are the lowest points: 0.95 - 0.05 - 0.42 - 0.42 - 0.05 m
    assert details.floor_m == pytest.approx(0.01)
    assert details.contact.all() and details.skating.all()
    np.testing.assert_allclose(details.speed_m_per_s, 1.0)
    assert M.foot_skating_ratio(m, floor_m=0.0) == pytest.approx(1.0)


def test_sliding_slower_than_the_limit_does_not_skate() -> None:
    assert M.foot_skating_ratio(_sliding(0.5)) == 0.0
    assert M.foot_skating_ratio(_sliding(0.5), speed_m_per_s=0.4) == pytest.approx(1.0)


def test_sliding_above_the_floor_does_not_skate() -> None:
    assert M.foot_skating_ratio(_sliding(1.0, lift_m=0.2), floor_m=0.0) == 0.0
    # the floor estimated from a clip that stands on it for half the time, then slides
    # 20 cm up; the same clip sliding on the floor skates for the second half
    n = 60
    stand = still_motion(cmu_like_skeleton(), n, fps=FPS)
    slide = _sliding(1.0, n)
    lifted = _sliding(1.0, n, lift_m=0.2)
    assert M.foot_skating_ratio(stand.concatenate(lifted)) == 0.0
    ratio = M.foot_skating_ratio(stand.concatenate(slide))
    assert 0.45 <= ratio <= 0.55


def test_one_foot_skating_counts_the_frame_once() -> None:
    # the right foot stands, the left leg swings forward fast, its toe scraping the floor
    t = np.arange(60) / FPS
    angle = -0.3 * np.sin(2 * np.pi * 2 * t)  # about x: the foot swings along z
    m = with_joint_rotation(
        still_motion(cmu_like_skeleton(), 60, fps=FPS),
        "lThigh",
        Rotation.from_rotvec(np.outer(angle, [1, 0, 0])),
    )
    details = M.foot_skating(m, height_m=0.2)
    assert not details.skating[1].any()  # right foot still
    assert details.skating[0].any()
    assert M.foot_skating_ratio(m, height_m=0.2) == pytest.approx(details.skating[0].mean())


# ---------------------------------------------------------------- jerk


@pytest.mark.parametrize("fps", [30.0, 120.0])
def test_jerk_of_a_cubic_root_path(fps: float) -> None:
    # root at c t^3 along a unit direction: every joint has |d^3p/dt^3| = 6 c
    n, c = 50, 0.7
    t = np.arange(n) / fps
    still = still_motion(cmu_like_skeleton(), n, fps=fps)
    m = _moved(still, np.outer(c * t**3, [1 / 3, 2 / 3, 2 / 3]))
    np.testing.assert_allclose(M.jerk(m), 6 * c, rtol=1e-6)


def test_jerk_of_one_moving_joint_is_divided_by_the_joint_count() -> None:
    # only the left hand (a leaf joint) moves, by t^3 m along x, through position channels
    base = cmu_like_skeleton()
    hand = base.index("lHand")
    channels = list(base.channels)
    channels[hand] = ("Xposition", "Yposition", "Zposition", *JOINT_CH)
    sk = Skeleton(base.names, base.parents, base.offsets, tuple(channels), base.end_sites)
    n = 40
    t = np.arange(n) / FPS
    still = still_motion(sk, n, fps=FPS)
    trans = np.tile(sk.offsets, (n, 1, 1))
    trans[:, hand, 0] += t**3
    m = Motion(sk, FPS, still.root_positions, still.rotations, trans)
    np.testing.assert_allclose(M.jerk(m), 6.0 / sk.n_joints, rtol=1e-6)
    assert M.jerk(still).max() == pytest.approx(0.0, abs=1e-6)


def test_jerk_needs_four_frames() -> None:
    with pytest.raises(ParameterError, match="4"):
        M.jerk(still_motion(cmu_like_skeleton(), 3))


def test_seam_jerk_ratio_of_smooth_and_jumping_splices() -> None:
    whole = _dance(360, FPS)
    k = 170
    a, b = whole.cut(0, k), whole.cut(k, whole.n_frames)
    smooth = a.concatenate(b)
    assert M.seam_jerk_ratio(smooth, [k], [a, b]) <= 1.5
    jumped = a.concatenate(_moved(b, [0.1, 0.0, 0.0]))  # a 10 cm pop at the seam
    assert M.seam_jerk_ratio(jumped, [k], [a, b]) > 3.0


def test_seam_jerk_ratio_resamples_sources_to_the_output_rate() -> None:
    # 240 fps sources resampled to 120 fps land exactly on the 120 fps frames
    whole, whole_fast = _dance(360, FPS), _dance(719, 2 * FPS)
    k = 170
    jumped = whole.cut(0, k).concatenate(_moved(whole.cut(k, 360), [0.1, 0.0, 0.0]))
    same = M.seam_jerk_ratio(jumped, [k], [whole])
    assert M.seam_jerk_ratio(jumped, [k], [whole_fast]) == pytest.approx(same, rel=1e-6)
    assert same > 3.0


@pytest.mark.parametrize(
    ("seams", "expectation"),
    [
        ([10, 50], nullcontext()),
        ([-1], pytest.raises(ParameterError, match="seam_frames")),
        ([100], pytest.raises(ParameterError, match="seam_frames")),
        ([1.5], pytest.raises(ParameterError, match="seam_frames")),
    ],
)
def test_seam_jerk_ratio_checks_seams(seams: list[float], expectation: Any) -> None:
    m = _dance(100, FPS)
    with expectation:
        M.seam_jerk_ratio(m, np.array(seams), [m])


def test_seam_jerk_ratio_without_seams_or_sources() -> None:
    m = _dance(100, FPS)
    assert np.isnan(M.seam_jerk_ratio(m, np.array([], dtype=int), [m]))
    with pytest.raises(ParameterError, match="source_motions"):
        M.seam_jerk_ratio(m, [10], [])


# ---------------------------------------------------------------- intensity


def test_intensity_correlation_of_linear_relations(rng: np.random.Generator) -> None:
    music = rng.uniform(0, 1, 12)
    assert M.intensity_correlation(music, 3.0 * music + 2.0) == pytest.approx(1.0)
    assert M.intensity_correlation(music, -music) == pytest.approx(-1.0)
    other = rng.uniform(0, 1, 12)
    expected = np.corrcoef(music, other)[0, 1]
    assert M.intensity_correlation(music, other) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("music", "motion"),
    [([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]), ([0.1] * 5, [1, 2, 3, 4, 5]), ([1.0], [2.0]), ([], [])],
    ids=["constant", "constant-0.1", "one-value", "empty"],
)
def test_intensity_correlation_is_nan_when_undefined(
    music: list[float], motion: list[float]
) -> None:
    with np.errstate(all="raise"):  # and without a warning
        assert np.isnan(M.intensity_correlation(music, motion))


def test_intensity_correlation_skips_nan_pairs_and_checks_lengths() -> None:
    got = M.intensity_correlation([1.0, 2.0, np.nan, 3.0], [2.0, 4.0, 0.0, 6.0])
    assert got == pytest.approx(1.0)
    with pytest.raises(ParameterError, match="equal length"):
        M.intensity_correlation([1.0, 2.0], [1.0, 2.0, 3.0])


# ---------------------------------------------------------------- summary


def test_summarize_a_dance_on_its_stops() -> None:
    m = _halting(HALTS, FPS, arm=False)
    got = M.summarize(m, np.array(HALT_BEATS), music_intensity=[1, 2], motion_intensity=[2, 4])
    assert set(got) == {
        "music_to_motion",
        "motion_to_music",
        "hit_f",
        "hit_precision",
        "hit_recall",
        "foot_skating",
        "seam_jerk_ratio",
        "intensity_correlation",
    }
    assert got["hit_f"] == pytest.approx(1.0)
    assert got["music_to_motion"] > 0.95 and got["motion_to_music"] > 0.95
    assert got["intensity_correlation"] == pytest.approx(1.0)
    assert np.isnan(got["seam_jerk_ratio"])
    assert 0.0 <= got["foot_skating"] <= 1.0


# ---------------------------------------------------------------- naturalness


def test_naturalness_reads_a_lean_a_knee_bend_and_a_dead_stop() -> None:
    from tests.motion_helpers import cmu_like_skeleton, still_motion, with_joint_rotation

    n = 241
    still = still_motion(cmu_like_skeleton(), n, fps=120.0)
    base = M.naturalness(still, [0.5, 1.0])
    # the whole body pitching forward 0 -> 20 degrees: the trunk leans 20 degrees
    lean = with_joint_rotation(
        still, "hip", Rotation.from_euler("x", np.linspace(0, 20, n)[:, None], degrees=True)
    )
    got = M.naturalness(lean, [0.5, 1.0])
    assert got["torso_range_deg"] == pytest.approx(0.96 * 20.0, abs=0.3)
    assert base["torso_range_deg"] == pytest.approx(0.0, abs=1e-6)
    # both knees bent by 30 degrees while standing still
    bent = still
    for knee in ("lShin", "rShin"):
        bent = with_joint_rotation(
            bent, knee, Rotation.from_euler("x", np.full((n, 1), 30.0), degrees=True)
        )
    assert M.naturalness(bent, [0.5])["stance_knee_deg"] == pytest.approx(
        base["stance_knee_deg"] + 30.0, abs=3.0
    )
    # an arm swinging on a sine, its accents at the stops (speed 0) or mid-swing (the peak)
    swing = Rotation.from_euler(
        "z", 40 * np.sin(2 * np.pi * np.arange(n) / 120.0)[:, None], degrees=True
    )
    arm = with_joint_rotation(still, "lShldr", swing)
    stops = M.naturalness(arm, [0.25, 0.75, 1.25])["accent_speed"]
    middles = M.naturalness(arm, [0.5, 1.0, 1.5])["accent_speed"]
    assert stops < 0.05 and middles > 0.9
