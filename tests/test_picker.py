"""The incremental picker (issue 5, item 2) on the shipped library."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from offline.motion.database import MotionDatabase
from offline.synthesis.graph import build_graph
from realtime_dance.picker import (
    CONT_MAX,
    CONT_MIN,
    REPEAT_S,
    RUNWAY_KEYS,
    STRETCH_MAX,
    STRETCH_MIN,
    Picker,
)

ROOT = Path(__file__).resolve().parents[1]
LEAD_S = 0.3


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> tuple[MotionDatabase, object]:
    cache = tmp_path_factory.mktemp("cache")
    db = MotionDatabase.build(ROOT / "assets" / "motions", cache_dir=cache, progress=False)
    return db, build_graph(db, cache_dir=cache)


def _picker(library: tuple[MotionDatabase, object]) -> Picker:
    db, graph = library
    return Picker(db, graph)  # type: ignore[arg-type]


def _run(picker: Picker, beats: np.ndarray, intensity: np.ndarray | None = None) -> list:
    moves = []
    for i, b in enumerate(beats):
        period = float(np.diff(beats)[min(i, len(beats) - 2)])
        value = None if intensity is None else float(intensity[i])
        m = picker.on_beat(float(b), period, value, now_s=float(b) - LEAD_S)
        if m is not None:
            moves.append(m)
    return moves


def test_every_key_pose_lands_on_a_beat(library: tuple) -> None:
    picker = _picker(library)
    beats = 1.0 + 0.5 * np.arange(60)
    moves = _run(picker, beats)
    assert len(moves) >= 30
    closed = [m for m in picker.moves if m.end_s <= beats[-1]]
    ends = np.array([m.end_s for m in closed])
    assert np.all(np.min(np.abs(ends[:, None] - beats[None, :]), axis=1) < 1e-9)
    # moves tile the timeline: each starts where the last one ended
    starts = np.array([m.start_s for m in closed[1:]])
    np.testing.assert_allclose(starts, ends[:-1], atol=1e-9)
    regular = [m for m in closed if m.kind in ("continue", "jump")]
    assert len(regular) >= 0.8 * len(closed)
    for m in regular:
        s = (m.c1_s - m.c0_s) / (m.beats * 0.5)
        # a jump keeps Eq. 22's range; playing a phrase on may stretch a little further
        lo, hi = (STRETCH_MIN, STRETCH_MAX) if m.kind == "jump" else (CONT_MIN, CONT_MAX)
        assert lo - 1e-6 <= s <= hi + 1e-6, (m.kind, s)


def test_no_immediate_repeats(library: tuple) -> None:
    picker = _picker(library)
    beats = 1.0 + 0.5 * np.arange(80)
    moves = _run(picker, beats)
    starts = [(m.start_s, m.clip, round(m.c0_s, 4)) for m in moves]
    for i, (t, clip, c0) in enumerate(starts):
        for t2, clip2, c02 in starts[i + 1 :]:
            if t2 - t >= REPEAT_S:
                break
            assert (clip, c0) != (clip2, c02), f"node repeated after {t2 - t:.1f} s"


def test_the_runway_ends_at_a_stretch_played_moments_ago(library: tuple) -> None:
    """A jump's runway counts the key-poses its clip can play on to before the repeat rule
    would end the run: a node whose third key-pose ahead was just played has two."""
    picker = _picker(library)
    left = picker._left
    node = int(np.flatnonzero(left >= 12)[0])
    nodes = np.array([node, node + left[node]])  # a long way to go; the clip's last key-pose
    np.testing.assert_array_equal(picker._fresh_left(nodes, set()), [RUNWAY_KEYS, 0])
    np.testing.assert_array_equal(picker._fresh_left(nodes, {node + 3}), [2, 0])
    np.testing.assert_array_equal(picker._fresh_left(nodes, {node}), [RUNWAY_KEYS, 0])


def _loud_minus_quiet(picker: Picker, period_s: float) -> float:
    """Mean motion intensity quantile of the moves started in loud music less that in quiet
    music: 120 beats, 30 quiet, 30 loud, 30 quiet, 30 loud."""
    n = 120
    beats = 1.0 + period_s * np.arange(n)
    music = np.where((np.arange(n) // 30) % 2 == 0, 1.0, 3.0)
    moves = _run(picker, beats, music)
    q = picker._quantile  # motion intensity quantile of each node
    level = [music[min(n - 1, round((m.start_s - 1.0) / period_s))] for m in moves]
    start = [q[picker.graph.nearest_node(m.clip, m.c0_s)] for m in moves]
    loud = [x for x, v in zip(start, level, strict=True) if v > 2]
    quiet = [x for x, v in zip(start, level, strict=True) if v < 2]
    return float(np.mean(loud) - np.mean(quiet))


def test_intensity_follows_the_music(library: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    """Loud music gets livelier moves than quiet music, over five tempi (100-150 BPM).

    One tempo alone is one trajectory of a chaotic choice: at 120 BPM the gap was 0.32
    before the moves slowed into their key-poses (DWELL) and 0.09 after, while the mean
    over 27 tempi and block lengths stayed 0.12. Measured over these five: 0.16 without
    the dwell, 0.13 with it, -0.02 with the intensity term off."""
    import realtime_dance.picker as P

    periods = (0.4, 0.45, 0.5, 0.55, 0.6)
    gaps = [_loud_minus_quiet(_picker(library), p) for p in periods]
    monkeypatch.setattr(P, "INTENSITY_WEIGHT", 0.0)
    blind = [_loud_minus_quiet(_picker(library), p) for p in periods]
    assert np.mean(gaps) >= 0.08 and np.mean(gaps) >= np.mean(blind) + 0.08, (gaps, blind)


def test_tempo_jump_and_silence_never_stall(library: tuple) -> None:
    picker = _picker(library)
    fast = 1.0 + 0.5 * np.arange(20)
    slow = fast[-1] + 0.8 * np.arange(1, 16)  # 120 -> 75 BPM
    _run(picker, np.concatenate([fast, slow]))
    ends = np.array([m.end_s for m in picker.moves])
    # the key-poses still land on the new beats after the jump
    late = ends[(ends > slow[2]) & (ends <= slow[-1])]
    assert late.size >= 5
    assert np.all(np.min(np.abs(late[:, None] - slow[None, :]), axis=1) < 1e-9)
    # then silence: no beats for 6 s, the plan keeps going on its own
    now = slow[-1]
    while now < slow[-1] + 6.0:
        picker.extend_idle(now, 0.3)
        assert picker.plan_end_s >= now + 0.3
        now += 0.05
    assert any(m.kind == "idle" for m in picker.moves)
    assert picker.fallbacks.get("idle", 0) > 0


def test_planned_motion_is_continuous(library: tuple) -> None:
    picker = _picker(library)
    beats = 0.5 + 0.5 * np.arange(40)
    moves = _run(picker, beats)
    fps = 60.0
    t = np.arange(round(2.0 * fps), round(18.0 * fps)) / fps
    motion = picker.sample_motion(t, fps)
    root = motion.root_positions
    step = np.linalg.norm(np.diff(root, axis=0), axis=1)
    assert step.max() < 0.1  # never a jump of the root
    # joint angle steps: a seam looks like any other frame (no pops)
    q = motion.rotations
    dots = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0, 1)
    ang = 2 * np.degrees(np.arccos(dots))  # (T-1, J)
    per_frame = ang.max(axis=1)
    # measured: max 9.4 deg, median 1.6 deg with the procedural moves alone; with the salsa
    # (faster hands and feet) max 17, median 6.8; without the blend a jump pops by 65 deg.
    # A salsa take's own quickest frames (an arm flung out, 25 deg in a frame) may exceed
    # that: they are no seam, so the bound is also the fastest the clips played turn alone
    db = library[0]
    own = 0.0
    for m in moves:
        if m.end_s < t[0] or m.start_s > t[-1]:
            continue
        src = db.clips[m.clip].motion
        f0, f1 = int(m.c0_s * src.fps), int(np.ceil(m.c1_s * src.fps)) + 1
        q_src = src.rotations[f0:f1]
        d = np.abs(np.sum(q_src[1:] * q_src[:-1], axis=-1)).clip(0, 1)
        step_deg = 2 * np.degrees(np.arccos(d)).max(initial=0.0)  # per source frame
        own = max(own, step_deg * src.fps / fps * m.stretch)  # per frame drawn
    assert per_frame.max() < max(4 * np.median(per_frame) + 5.0, own + 2.0)


def _longest_run(moves: list, key: Callable[[Any], object]) -> float:
    """Longest stretch [s] of consecutive moves with the same ``key(move)``."""
    longest, start = 0.0, 0
    for k in range(1, len(moves) + 1):
        if k == len(moves) or key(moves[k]) != key(moves[start]):
            longest = max(longest, moves[k - 1].end_s - moves[start].start_s)
            start = k
    return longest


def _clip_runs(moves: list) -> tuple[float, int]:
    """(longest one clip plays in a row [s], fewest clips in any minute) of a plan."""
    longest = _longest_run(moves, lambda m: m.clip)
    end = moves[-1].end_s
    fewest = min(
        len({m.clip for m in moves if m.end_s > t0 and m.start_s < t0 + 60.0})
        for t0 in np.arange(moves[0].start_s, end - 60.0, 1.0)
    )
    return longest, fewest


def test_a_steady_song_gets_variety(library: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    import realtime_dance.picker as P

    # 104 BPM for three minutes, the music slowly getting more intense: a pair of salsa
    # key-poses 0.57 s apart fits the beat, and the picker once looped the song on them
    beats = 1.0 + (60.0 / 104.0) * np.arange(300)
    ramp = np.linspace(0.0, 1.0, beats.size)
    longest, fewest = _clip_runs(_run(_picker(library), beats, ramp))
    assert longest <= 16.0 and fewest >= 6, (longest, fewest)
    for name, value in (("MAX_SPAN", 1), ("RUN_PENALTY", 0.0), ("USAGE_WEIGHT", 0.0)):
        monkeypatch.setattr(P, name, value)
    monkeypatch.setattr(P, "WIDE_MIN", P.STRETCH_MIN)
    monkeypatch.setattr(P, "WIDE_MAX", P.STRETCH_MAX)
    old = _picker(library)
    longest0, fewest0 = _clip_runs(_run(old, beats, ramp))
    assert longest0 > 16.0 or fewest0 < 6, (longest0, fewest0)


def test_seams_never_change_what_was_drawn_and_keep_the_stops(library: tuple) -> None:
    """Issue 13: the seam is planned when the jump is committed, over frames not yet shown,
    and it is the offset blend that keeps a stop on the beat a stop (joint speed)."""
    from offline.metrics import motion_beats
    from realtime_dance.record import Recorder

    picker = _picker(library)
    rec = Recorder(picker, 60.0)
    beats = 1.0 + 0.5 * np.arange(120)
    music = np.where((np.arange(beats.size) // 16) % 2 == 0, 1.0, 3.0)  # loud, quiet, ...
    seams, changed = [], 0
    for i, b in enumerate(beats):
        now = float(b) - LEAD_S
        rec.until(now)
        shown = np.arange(max(0.0, now - 0.5), now, 1.0 / 60.0)
        before = [picker.sample(float(t)) for t in shown]
        move = picker.on_beat(float(b), 0.5, float(music[i]), now)
        for old, new in zip(before, (picker.sample(float(t)) for t in shown), strict=True):
            if old is not None and new is not None:
                changed += not (np.allclose(old[0], new[0]) and np.allclose(old[1], new[1]))
        if move is not None and move.seam is not None:
            seams.append(move.start_s)
    rec.finish(float(beats[-1]))
    assert changed == 0
    assert len(seams) >= 8
    stops = motion_beats(rec.motion())
    at_seams = np.mean([np.min(np.abs(stops - s)) <= 0.05 for s in seams])
    others = [b for b in beats[4:-2] if np.min(np.abs(np.asarray(seams) - b)) > 1e-6]
    elsewhere = np.mean([np.min(np.abs(stops - b)) <= 0.05 for b in others])
    # measured: 0.89 at the seams, 0.93 at the other beats
    assert at_seams >= 0.75 and at_seams >= elsewhere - 0.15, (at_seams, elsewhere)


def _drawn(picker: Picker, beats: np.ndarray, music: np.ndarray) -> tuple[Any, list]:
    """(the motion as drawn at 60 fps, the moves committed) of a steady beat grid."""
    from realtime_dance.record import Recorder

    rec = Recorder(picker, 60.0)
    period = float(beats[1] - beats[0])
    moves = []
    for i, b in enumerate(beats):
        now = float(b) - LEAD_S
        rec.until(now)
        move = picker.on_beat(float(b), period, float(music[i]), now)
        if move is not None:
            moves.append(move)
    rec.finish(float(beats[-1]))
    return rec.motion(), moves


def _seam_jolts(picker: Picker, beats: np.ndarray, music: np.ndarray) -> tuple[float, int]:
    """(share of seams where the drawn mean joint speed over the beat after the seam is
    more than 1.5x that over the beat before, or less than 1/1.5; number of seams)."""
    from offline.metrics import pace_changes

    motion, moves = _drawn(picker, beats, music)
    seams = np.asarray([m.start_s for m in moves if m.seam is not None])
    return pace_changes(motion, seams, float(beats[1] - beats[0])), int(seams.size)


def test_seams_keep_the_pace(library: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13: a jump goes on at about the speed the body had (SPEED_WEIGHT). Measured on
    the drawn motion: a music intensity that wanders beat to beat (the running quantile of
    a steady song does) had the picker jump from jumping jacks into a sway and back, more
    than a quarter of its seams changing the body's speed by more than 1.5x."""
    import realtime_dance.picker as P

    rng = np.random.default_rng(3)
    beats = 1.0 + 0.5 * np.arange(200)
    music = 2.6 + 0.3 * rng.standard_normal(beats.size)
    share, n = _seam_jolts(_picker(library), beats, music)
    monkeypatch.setattr(P, "SPEED_WEIGHT", 0.0)
    share0, n0 = _seam_jolts(_picker(library), beats, music)
    assert n >= 15 and n0 >= 15, (n, n0)
    # measured: 0.04 of 48 seams, 0.20 of 50 without the speed term (0.29 of 49 before
    # the pace dipped into the key-poses)
    assert share <= 0.15 and share0 >= share + 0.15, (share, share0)


def _longest_move_run(library: tuple, moves: list) -> float:
    """Longest stretch [s] one move (any of its tempo variants, any place) plays in a row."""
    from offline.motion.database import move_name

    db = library[0]
    return _longest_run(moves, lambda m: move_name(db.clips[m.clip].name))


@pytest.mark.parametrize("bpm", [130.0, 150.0])
def test_no_move_plays_longer_than_max_run(
    library: tuple, bpm: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 13 / the variety rule: MAX_RUN_S bounds a move, not only a phrase. With only
    the run cost, jumps between one move's tempo variants kept it on for 19-21 s."""
    from realtime_dance.picker import MAX_RUN_S

    beats = 1.0 + (60.0 / bpm) * np.arange(400)
    music = np.full(beats.size, 2.0)
    assert _longest_move_run(library, _run(_picker(library), beats, music)) <= MAX_RUN_S + 0.01
    monkeypatch.setattr(Picker, "_move_ran_out", lambda self, until_s: False)
    assert _longest_move_run(library, _run(_picker(library), beats, music)) > MAX_RUN_S + 1.0


def _drawn_misses(
    picker: Picker, beats: np.ndarray, music: np.ndarray, hidden: np.ndarray | None = None
) -> tuple[float, float, float]:
    """(share of the beats after the first 4 s with no stop of the drawn body within 100 ms,
    by the independent joint-speed detector; share of moves that jump; share of moves that
    close on a key-pose ``hidden`` marks as no visible stop, the picker's own by default)."""
    from offline.metrics import motion_beats

    hidden = picker._hidden_at.copy() if hidden is None else hidden
    motion, moves = _drawn(picker, beats, music)
    stops = motion_beats(motion)
    inner = beats[(beats >= beats[0] + 4.0) & (beats <= beats[-1] - 1.0)]
    miss = float(np.mean(np.min(np.abs(inner[:, None] - stops[None, :]), axis=1) > 0.1))
    jumps = float(np.mean([m.kind != "continue" for m in moves]))
    on_hidden = float(np.mean([hidden[m.node] for m in moves]))
    return miss, jumps, on_hidden


def test_beats_land_on_key_poses_that_show_a_stop(library: tuple) -> None:
    """Issue 13: a beat lands on a key-pose the eye sees as a stop (HIDDEN_COST). The
    default library's phrase turns (shoulder_shimmy leaning back, step_touch's touches)
    have key-poses the body moves through in their own clip; the rule closes fewer moves
    on them. Measured at 110, 120 and 150 BPM: 1.7-2.1 % of the moves close on such a
    key-pose with the rule, 2.0-5.2 % without. Since the moves slow into their key-poses
    (DWELL) the drawn body stops on nearly every beat either way (1.4-3.5 % of the beats
    with no stop; 2.8-6.9 % before); the rule still counts with the salsa takes (their streamed
    alignment 0.53 without it, 0.55 with it, measured as the dwell was built)."""
    misses, landed, landed0, jumps = [], [], [], []
    for bpm in (110.0, 120.0, 150.0):
        beats = 1.0 + (60.0 / bpm) * np.arange(300)
        music = np.full(beats.size, 2.6)
        picker = _picker(library)
        hidden = picker._hidden_at.copy()
        miss, share, on_hidden = _drawn_misses(picker, beats, music)
        blind = _picker(library)
        blind._hidden_at[:] = False  # the rule off: every key-pose taken for a stop
        _, _, on_hidden0 = _drawn_misses(blind, beats, music, hidden)
        misses.append(miss)
        landed.append(on_hidden)
        landed0.append(on_hidden0)
        jumps.append(share)
    assert all(a <= b for a, b in zip(landed, landed0, strict=True)), (landed, landed0)
    assert np.mean(landed0) >= np.mean(landed) + 0.01, (landed, landed0)
    assert max(misses) <= 0.04, misses
    assert max(jumps) <= 0.25, jumps


def test_the_body_holds_its_stop_on_the_beat(
    library: tuple, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 13: a move slows into the key-poses at its ends (DWELL, DWELL_MOVING, DIP: as
    the offline warp's dwell), so the drawn body's joint-speed minimum sits on the beat, not a
    frame or two off it. Measured (beat alignment of the drawn stops, sigma 50 ms):
    0.97-0.98 with it, 0.89-0.95 without, at 110, 120 and 150 BPM."""
    import realtime_dance.picker as P
    from offline.metrics import beat_alignment, motion_beats

    def alignment(bpm: float) -> float:
        beats = 1.0 + (60.0 / bpm) * np.arange(200)
        motion, _ = _drawn(_picker(library), beats, np.full(beats.size, 2.6))
        inner = beats[(beats >= 5.0) & (beats <= beats[-1] - 1.0)]
        return beat_alignment(inner, motion_beats(motion))

    tempi = (110.0, 120.0, 150.0)
    held = [alignment(bpm) for bpm in tempi]
    monkeypatch.setattr(P, "DWELL", 0.0)
    monkeypatch.setattr(P, "DWELL_MOVING", 0.0)
    plain = [alignment(bpm) for bpm in tempi]
    assert all(a >= b + 0.02 for a, b in zip(held, plain, strict=True)), (held, plain)
    assert min(held) >= 0.93, held


def test_salsa_plays_on_through_its_key_poses(tmp_path: Path) -> None:
    """Salsa keeps moving through most of its key-poses: there no jump is cheaper than
    playing on, so the hidden-stop rule must not turn the dance into a collage."""
    folder = ROOT / "assets" / "motions" / "cmu_salsa"
    db = MotionDatabase.build(folder, cache_dir=tmp_path, progress=False)
    picker = Picker(db, build_graph(db, cache_dir=tmp_path))
    assert picker._hidden_at.mean() > 0.5  # most salsa key-poses show no stop
    beats = 1.0 + 0.5 * np.arange(160)
    _, jumps, _ = _drawn_misses(picker, beats, np.full(beats.size, 2.6))
    assert jumps <= 0.3, jumps


def test_a_dead_end_jumps_to_a_pose_that_fits_the_beat(
    library: tuple, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A key-pose with no edge and no next key-pose ("nearest"): the most similar posture
    whose next key-pose fits one or two beats at a stretch within the wide range. At the
    raw gap a salsa take with a long stretch between key-poses played 3x as fast in the
    streamed dance of ultimate_run: a joint moved 30 cm in a frame (the takes: 14 cm)."""
    from realtime_dance.picker import WIDE_MAX, WIDE_MIN

    picker = _picker(library)
    picker._edges[:] = False
    monkeypatch.setattr(Picker, "_continuation", lambda self, node, period_s: None)
    nodes = np.flatnonzero(picker._usable)[::25]
    for period_s in (0.3, 0.5, 0.8):
        for node in nodes:
            _, beats, s, kind, _ = picker._choose(int(node), period_s, 0.5, 10.0)
            assert kind == "nearest"
            assert WIDE_MIN - 1e-9 <= s <= WIDE_MAX + 1e-9, (node, period_s, beats, s)
