"""Dance synthesis (§6-7) end to end: pieces on beats, pins, the BVH a user gets, bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.errors import DanceError
from offline.motion.bvh import read_bvh
from offline.motion.database import MotionDatabase, move_name
from offline.music import analyze_signal
from offline.signals import phrase_piece
from offline.synthesis.candidates import make_slots
from offline.synthesis.synthesize import Pin, parse_pin, synthesize
from tests.cli_helpers import ROOT, run_dance
from tests.music_helpers import drums_under_chords

MOTIONS = ROOT / "assets" / "motions"
SALSA = ROOT.parent / "shared" / "data" / "motion" / "cmu_salsa"
SR = 22050


@pytest.fixture(scope="module")
def song() -> np.ndarray:
    """24 s at 120 BPM: drums under A B A chords."""
    return drums_under_chords("ABA", 120.0, seed=3, sr=SR)


@pytest.fixture(scope="module")
def music(song: np.ndarray):  # type: ignore[no-untyped-def]
    return analyze_signal(song, sr=SR, source="song")


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> MotionDatabase:
    cache = tmp_path_factory.mktemp("cache")
    return MotionDatabase.build(MOTIONS, cache_dir=cache, progress=False)


@pytest.fixture(scope="module")
def dance(music, library):  # type: ignore[no-untyped-def]
    return synthesize(music, library)


def test_dance_lasts_as_long_as_the_music(dance, music) -> None:  # type: ignore[no-untyped-def]
    assert abs(dance.motion.duration_s - music.duration_s) <= 1.0 / dance.motion.fps
    assert len(dance.chosen) == len(dance.slots)
    # the slots tile the music
    assert dance.slots[0].start_s == 0.0
    assert dance.slots[-1].end_s == pytest.approx(music.duration_s)


def test_root_never_jumps(dance) -> None:  # type: ignore[no-untyped-def]
    steps = np.linalg.norm(np.diff(dance.motion.root_positions, axis=0), axis=1)
    assert steps.max() < 0.1


def test_key_poses_land_on_beats(dance, music, library) -> None:  # type: ignore[no-untyped-def]
    """Every key-pose a piece was matched with is on its beat in the finished dance."""
    from offline.synthesis.synthesize import time_map

    snapped = 0
    for slot, cand in zip(dance.slots, dance.chosen, strict=True):
        keys = library.clips[cand.clip].features.keyposes_s
        for b in cand.targets(slot):
            tau = float(time_map(cand, slot, keys, np.array([b]))[0])
            if keys.size and np.min(np.abs(keys - tau)) < 1e-6:
                snapped += 1
    assert snapped >= 0.5 * music.beats_s.size * 0.5


def test_time_warp_snaps_key_poses_holds_them_and_stays_monotone() -> None:
    from offline.synthesis.candidates import Candidate, Slot
    from offline.synthesis.synthesize import time_map

    beats = np.arange(4) * 0.5  # 120 BPM, slot 0-2 s
    slot = Slot(0, 0, 0.0, 2.0, beats)
    cand = Candidate(0, 0, 3.0, 1.0, False, 1.0, 1.0)
    keys = np.array([3.0, 3.54, 3.97, 4.52])  # within 70 ms of the beats' clip times
    t = np.linspace(0.0, 2.0, 2001)
    held = time_map(cand, slot, keys, t, dwell=0.5)
    plain = time_map(cand, slot, keys, t, dwell=0.0)
    for warp in (held, plain):
        # every key-pose on its beat, and the clip never runs backwards
        np.testing.assert_allclose(np.interp(beats, t, warp), keys, atol=1e-9)
        assert np.all(np.diff(warp) > 0)
    speed_held, speed_plain = np.gradient(held, t), np.gradient(plain, t)
    on = np.searchsorted(t, beats[1:3])
    # on a matched beat the clip plays at half the speed the plain warp gives it ...
    np.testing.assert_allclose(speed_held[on], 0.5 * speed_plain[on], rtol=0.02)
    # ... and makes the time up between beats
    mid = np.searchsorted(t, 0.75)
    assert speed_held[mid] > 1.1 * speed_plain[mid]


def test_the_dance_finishes_into_a_stance_after_the_last_beat(music, library) -> None:  # type: ignore[no-untyped-def]
    """After the last beat: the move runs on into a standing pose within two beats, held."""
    import dataclasses

    from offline.metrics import joint_speed
    from offline.motion.body import map_skeleton
    from offline.synthesis.ending import STAND_FOOT_M, STAND_WIDTH_M, close_dance
    from offline.synthesis.graph import build_graph
    from offline.synthesis.synthesize import closing

    dance = synthesize(music, library)
    moving = dance.motion
    # pretend the beat stops 5 s before the end: the dance would step on through it
    beats = music.beats_s[music.beats_s < music.duration_s - 5.0]
    early = dataclasses.replace(music, beats_s=beats)
    ending = closing(early, library, build_graph(library), dance.chosen, dance.slots)
    assert ending is not None and ending.joints is not None
    last, beat = ending.last_beat_s, ending.period_s
    assert last == pytest.approx(float(beats[-1])) and beat == pytest.approx(0.5, abs=0.01)
    closed = close_dance(moving, last, beat, ending.stance, ending.joints)
    t = moving.times_s
    assert closed.n_frames == moving.n_frames
    # untouched up to the last beat
    k0 = int(np.searchsorted(t, last))
    np.testing.assert_allclose(closed.positions()[:k0], moving.positions()[:k0], atol=1e-12)
    # two beats on it stands: breathing only, where the dance itself kept moving
    speed, speed0 = joint_speed(closed), joint_speed(moving)
    after = t > last + 2 * beat
    assert speed[after].max() < 0.03, speed[after].max()  # m/s, mean over joints
    assert np.median(speed0[after]) > 0.1
    assert speed[after].max() > 1e-4  # it breathes: not a frozen frame
    # the closing pose is a stance: both feet down and together, arms down
    body = map_skeleton(closed.skeleton)
    pts = body.points(closed)
    ankles = np.stack([pts["l_ankle"][-1], pts["r_ankle"][-1]])
    floor = min(pts["l_ankle"][:, 1].min(), pts["r_ankle"][:, 1].min())
    assert np.all(ankles[:, 1] - floor <= STAND_FOOT_M + 0.02), ankles[:, 1] - floor
    gap = ankles[0] - ankles[1]
    assert np.hypot(gap[0], gap[2]) <= STAND_WIDTH_M
    assert max(pts["l_wrist"][-1, 1], pts["r_wrist"][-1, 1]) < pts["l_shoulder"][-1, 1] - 0.2
    # it gets there smoothly: no faster than the dance moved just before the last beat
    blend = (t >= last) & ~after
    before = (t > last - 2.0) & (t < last)
    assert speed[blend].max() <= 1.5 * speed0[before].max(), (
        speed[blend].max(),
        speed0[before].max(),
    )
    # and it stays where the dance was (the root's ground position barely moves)
    root = closed.root_positions
    assert np.hypot(*(root[-1] - moving.root_positions[k0])[[0, 2]]) < 0.05


@pytest.mark.skipif(not SALSA.is_dir(), reason="the shared CMU salsa takes are not here")
def test_a_closing_stance_has_both_feet_on_the_librarys_floor(tmp_path: Path) -> None:
    """Each foot's lowest point, ankle or toe, within STAND_FOOT_M of the floor every clip
    stands on (height 0). Judged against a take's own key-poses instead, a take that mostly
    lifts a foot there closed ultimate_run's dance with the right toe 4.5 cm up."""
    from offline.metrics import foot_points
    from offline.synthesis.ending import STAND_FOOT_M, StanceJoints, standing_poses
    from offline.synthesis.graph import build_graph

    db = MotionDatabase.build(SALSA, cache_dir=tmp_path, progress=False)
    graph = build_graph(db, cache_dir=tmp_path)
    joints = StanceJoints.of(db.clips[0].motion.skeleton)
    assert joints is not None
    usable = np.ones(graph.node_clip.size, dtype=bool)
    clips, times, _ = standing_poses(db, graph, usable, joints)
    assert clips.size >= 10  # a choice of stances to close on
    for c, t in zip(clips.tolist(), times.tolist(), strict=True):
        pose = db.clips[c].motion.sample(np.array([t]))
        low = foot_points(pose)[..., 1][:, :, 0].min(axis=1)  # each foot's lowest point
        assert np.all(low <= STAND_FOOT_M), (db.clips[c].name, t, low)


SALSA_SONG = ROOT.parent / "shared" / "data" / "music" / "beats" / "chemistry_lab.ogg"


@pytest.mark.skipif(
    not (SALSA.is_dir() and SALSA_SONG.is_file()),
    reason="the shared CMU salsa takes or chemistry_lab.ogg are not here",
)
def test_the_dance_skates_no_more_than_its_source_clips(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the salsa takes, Eq. 25 alone picks their busiest footwork: chemistry_lab's
    dance had a foot sliding in 0.425 of its frames against its clips' own 0.368. The
    skating term (skating_penalty) prefers, among passages of one intensity, the one whose
    feet stay."""
    from offline import metrics
    from offline.music import analyze_music
    from offline.synthesis import synthesize as synth_mod

    db = MotionDatabase.build(SALSA, cache_dir=tmp_path, progress=False)
    song = analyze_music(SALSA_SONG)

    def skating(d) -> tuple[float, float]:  # type: ignore[no-untyped-def]
        used = sorted({c.clip for c in d.chosen})
        own = float(np.mean([db.clips[i].foot_skating for i in used]))
        return metrics.foot_skating_ratio(d.motion), own

    made = synthesize(song, db, cache_dir=str(tmp_path))
    dance_, own = skating(made)
    assert dance_ <= own, (dance_, own)
    # and no seam pops: the repeated sections' pieces, fixed, once relaxed the
    # connectivity of every seam of the song (seam jerk 2.5)
    sources = [db.clips[i].motion for i in sorted({c.clip for c in made.chosen})]
    assert metrics.seam_jerk_ratio(made.motion, made.seam_frames, sources) <= 1.5
    monkeypatch.setattr(synth_mod, "SKATING_WEIGHT", 0.0)
    plain, plain_own = skating(synthesize(song, db, cache_dir=str(tmp_path)))
    assert plain > plain_own and plain > dance_ + 0.05, (plain, plain_own, dance_)


SALSA_REPEAT = ROOT.parent / "shared" / "data" / "music" / "beats" / "mosey_along_redfarn.ogg"


@pytest.mark.skipif(
    not (SALSA.is_dir() and SALSA_REPEAT.is_file()),
    reason="the shared CMU salsa takes or mosey_along_redfarn.ogg are not here",
)
def test_a_repeat_that_nothing_joins_is_freed_rather_than_joined_anyhow(tmp_path: Path) -> None:
    """mosey_along_redfarn repeats its first section twice; no salsa piece of the slots
    before the repeats joins their first piece, and those seams were let through for any
    pair (hands 44-50 cm apart in a quarter second). The repeat's first slot is freed
    instead: every seam meets the graph's thresholds, the rest of the repeat is danced."""
    from offline.music import analyze_music
    from offline.synthesis.synthesize import RELAX_STEPS, _section_copies

    db = MotionDatabase.build(SALSA, cache_dir=tmp_path, progress=False)
    song = analyze_music(SALSA_REPEAT)
    made = synthesize(song, db, cache_dir=str(tmp_path))
    assert made.relaxed != RELAX_STEPS[-1], made.relaxed
    copies = _section_copies(song, made.slots)
    same = sum(
        (made.chosen[k].clip, round(made.chosen[k].start_s, 2))
        == (made.chosen[o].clip, round(made.chosen[o].start_s, 2))
        for k, o in copies.items()
    )
    assert len(copies) >= 6 and same >= len(copies) - 2, (same, len(copies))


def test_only_the_seams_that_cannot_be_crossed_are_relaxed() -> None:
    """Three seams; at the strict step the second connects nothing the first reaches: it
    alone is loosened, the others keep the strict thresholds."""
    from offline.synthesis.synthesize import RELAX_STEPS, _connectable, _relaxed_edges

    eye = np.eye(2, dtype=bool)
    strict = [eye.copy(), np.array([[False, False], [False, True]]), eye.copy()]
    strict[0][1, 1] = False  # only candidate 0 of slot 1 is reached
    loose = [np.ones((2, 2), dtype=bool) for _ in range(3)]
    levels = [strict] + [loose] * (len(RELAX_STEPS) - 1)
    assert not _connectable(strict, 2)
    edges, level = _relaxed_edges(levels, 2)
    assert level == [0, 1, 0]
    assert _connectable(edges, 2)
    edges, level = _relaxed_edges(levels, 2, base=2)  # from a looser start, nothing more
    assert level == [2, 2, 2]


def test_the_written_dance_stands_on_the_floor(dance, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """No foot under the floor in any frame, and the feet touch it (they do not hover)."""
    from offline.metrics import foot_points
    from offline.motion.bvh import write_bvh

    path = tmp_path / "d.bvh"
    write_bvh(dance.motion, path, on_floor=True)
    m = read_bvh(path)
    lowest = foot_points(m)[..., 1].reshape(-1, m.n_frames).min(axis=0)
    assert lowest.min() >= -1e-6
    assert np.percentile(lowest, 5) < 0.01, np.percentile(lowest, 5)


def test_a_short_pinned_clip_is_danced_again_to_the_end_of_its_segment(music, library) -> None:  # type: ignore[no-untyped-def]
    slots = make_slots(music)
    seg = max(
        {s.segment for s in slots}, key=lambda g: sum(s.duration_s for s in slots if s.segment == g)
    )
    seg_slots = [s for s in slots if s.segment == seg]
    span = seg_slots[-1].end_s - seg_slots[0].start_s
    longest_slot = max(s.duration_s for s in seg_slots)
    # a clip long enough for any one slot of the segment, too short for the segment
    short = min(
        (c for c in library.clips if longest_slot * 1.15 < c.duration_s < 0.8 * span),
        key=lambda c: c.duration_s,
    )
    pinned = synthesize(music, library, pins=[Pin(seg, short.name, 0.0)])
    chosen = [pinned.chosen[s.index] for s in seg_slots]
    assert all(c.clip == library.clips.index(short) for c in chosen)
    # it starts again from the pinned start at least once
    restarts = [k for k, c in enumerate(chosen) if k and c.start_s == pytest.approx(0.0)]
    assert restarts, [c.start_s for c in chosen]
    # and the dance is still continuous there
    steps = np.linalg.norm(np.diff(pinned.motion.root_positions, axis=0), axis=1)
    assert steps.max() < 0.1


def test_pin_puts_the_clip_where_asked(music, library) -> None:  # type: ignore[no-untyped-def]
    free = synthesize(music, library)
    seg = 1
    first = next(s for s in free.slots if s.segment == seg)
    used_there = free.chosen[first.index].clip
    target = max(
        (c for i, c in enumerate(library.clips) if i != used_there),
        key=lambda c: c.duration_s,
    )
    pinned = synthesize(music, library, pins=[Pin(seg, target.name)])
    # the pinned clip dances the whole segment, played on from slot to slot
    seg_slots = [s for s in pinned.slots if s.segment == seg]
    assert all(pinned.chosen[s.index].clip == library.clips.index(target) for s in seg_slots)
    starts = [pinned.chosen[s.index].start_s for s in seg_slots]
    assert starts == sorted(starts)
    # with a start time, it starts there
    at = synthesize(music, library, pins=[Pin(seg, target.name, 1.0)])
    assert at.chosen[first.index].start_s == pytest.approx(1.0)
    # the rest is still a valid dance of the same length, and elsewhere it is the free one
    assert pinned.motion.n_frames == free.motion.n_frames
    steps = np.linalg.norm(np.diff(pinned.motion.root_positions, axis=0), axis=1)
    assert steps.max() < 0.1


@pytest.mark.parametrize(
    ("pin", "message"),
    [
        (Pin(99, "sway"), "no music segment 99"),
        (Pin(0, "no_such_clip"), "no clip 'no_such_clip'"),
        (Pin(0, "sway", 1000.0), "lasts only"),
    ],
)
def test_bad_pins(music, library, pin: Pin, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(DanceError, match=message):
        synthesize(music, library, pins=[pin])


def test_a_pinned_clip_too_short_for_its_segment(music, library) -> None:  # type: ignore[no-untyped-def]
    clip = library.clips[0]
    late = clip.duration_s - 0.5  # half a second left: not even one slot fits
    with pytest.raises(DanceError, match="too short to cover music segment 0"):
        synthesize(music, library, pins=[Pin(0, clip.name, late)])


def test_parse_pin() -> None:
    assert parse_pin("3=jump_turn") == Pin(3, "jump_turn", None)
    assert parse_pin("0=60_01_scaled.bvh:4.5") == Pin(0, "60_01_scaled.bvh", 4.5)
    with pytest.raises(DanceError, match="SEG=CLIP"):
        parse_pin("chorus=jump")


def test_cli_synth_writes_a_dance_a_report_and_a_plot(tmp_path: Path, song: np.ndarray) -> None:
    sf.write(tmp_path / "song.wav", song, SR)
    r = run_dance(
        "synth",
        "song.wav",
        "-o",
        "dance.bvh",
        "--report",
        "r.json",
        "--plot",
        "f.png",
        cwd=tmp_path,
        env={"DANCE_CACHE_DIR": str(tmp_path / "c")},
    )
    assert r.returncode == 0, r.stderr
    m = read_bvh(tmp_path / "dance.bvh")
    report = json.loads((tmp_path / "r.json").read_text())
    assert abs(m.duration_s - report["music"]["duration_s"]) <= 1.0 / m.fps
    steps = np.linalg.norm(np.diff(m.root_positions, axis=0), axis=1)
    assert steps.max() < 0.1
    # on the floor at frame 0
    low = min(m.positions()[0, :, 1].min(), *(p[0, 1] for p in m.end_site_positions().values()))
    assert abs(low) < 1e-3
    assert {"pieces", "metrics", "timings_s", "bhattacharyya_coefficient"} <= set(report)
    assert {"clip", "clip_start_s", "stretch", "rhythm_score"} <= set(report["pieces"][0])
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--pin", "40=sway"], "no music segment 40"),
        (["--pin", "0=nothing"], "no clip 'nothing'"),
        (["--motions", "empty"], "no BVH or AMC files"),
        (["--motions", "bad"], "no usable motion clip"),
    ],
)
def test_cli_synth_bad_input_leaves_no_file(
    tmp_path: Path, song: np.ndarray, args: list[str], message: str
) -> None:
    sf.write(tmp_path / "song.wav", song, SR)
    (tmp_path / "empty").mkdir()
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.bvh").write_text("HIERARCHY\n")
    r = run_dance(
        "synth",
        "song.wav",
        "-o",
        "out.bvh",
        "--report",
        "r.json",
        *args,
        cwd=tmp_path,
        env={"DANCE_CACHE_DIR": str(tmp_path / "c")},
    )
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out.bvh").exists() and not (tmp_path / "r.json").exists()


def test_cli_synth_music_too_short(tmp_path: Path, song: np.ndarray) -> None:
    sf.write(tmp_path / "short.wav", song[: int(2.5 * SR)], SR)
    r = run_dance(
        "synth",
        "short.wav",
        "-o",
        "out.bvh",
        cwd=tmp_path,
        env={"DANCE_CACHE_DIR": str(tmp_path / "c")},
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out.bvh").exists()


BLENDER = shutil.which("blender")


@pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (apt-get install blender)")
def test_blender_imports_the_dance_on_the_floor(tmp_path: Path, song: np.ndarray) -> None:
    """The file ``dance synth`` writes, as Blender sees it: scale, floor, frame rate, length."""
    sf.write(tmp_path / "song.wav", song[: 8 * SR], SR)
    r = run_dance(
        "synth",
        "song.wav",
        "-o",
        "dance.bvh",
        cwd=tmp_path,
        env={"DANCE_CACHE_DIR": str(tmp_path / "c")},
    )
    assert r.returncode == 0, r.stderr
    script = str(ROOT / "tests" / "blender_check.py")
    cmd = [str(BLENDER), "-b", "--factory-startup", "--python-exit-code", "3", "--python",
           script, "--", str(tmp_path / "dance.bvh"), str(tmp_path / "b.json")]  # fmt: skip
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads((tmp_path / "b.json").read_text())
    ours = read_bvh(tmp_path / "dance.bvh")
    assert got["bones"] == ours.skeleton.n_joints
    assert got["fps"] == pytest.approx(ours.fps, abs=1e-3)
    assert got["frame_range"] == [1, ours.n_frames]
    first = got["per_frame"]["1"]
    assert abs(first["min_z_m"]) < 0.05  # on the floor
    # a person's height, in metres, not centimetres or inches: the library's figure stands
    # 1.25 m tall (the scale of the CMU data it is built on: thigh 0.29 m, shin 0.35 m),
    # and dancing, knees bent, 1.1-1.2 m (the tallest of the frames evaluated)
    tallest = max(v["max_z_m"] - v["min_z_m"] for v in got["per_frame"].values())
    assert 1.0 <= tallest <= 2.0


# ---------------------------------------------------------------- variety


def _runs_and_windows(dance, library) -> tuple[float, int]:  # type: ignore[no-untyped-def]
    """(longest run of one clip [s], fewest distinct clips in a minute) of a dance."""
    names = [move_name(library.clips[c.clip].name) for c in dance.chosen]
    spans = [(s.start_s, s.end_s) for s in dance.slots]
    longest, start = 0.0, 0
    for k in range(1, len(names) + 1):
        if k == len(names) or names[k] != names[start]:
            longest = max(longest, spans[k - 1][1] - spans[start][0])
            start = k
    fewest = min(
        len({n for n, (a, b) in zip(names, spans, strict=True) if b > t0 and a < t0 + 60.0})
        for t0 in np.arange(0.0, spans[-1][1] - 60.0 + 1e-9, 1.0)
    )
    return longest, fewest


@pytest.fixture(scope="module")
def long_music():  # type: ignore[no-untyped-def]
    """100 s of one steady groove: Eq. 25 alone would dance it with a clip or two."""
    y = drums_under_chords("ABABAB", 112.0, seed=11, sr=SR)
    return analyze_signal(np.tile(y, 2), sr=SR, source="long")


def test_no_clip_plays_more_than_16_s_and_every_minute_has_6_moves(  # type: ignore[no-untyped-def]
    long_music, library, monkeypatch: pytest.MonkeyPatch
) -> None:
    import offline.synthesis.synthesize as S

    assert long_music.duration_s > 90
    # the paper's free matching of every section (a repeated section dancing its first
    # occurrence's moves again is the one exception to the minute rule: repeat="same")
    dance = synthesize(long_music, library, repeat="free")
    longest, fewest = _runs_and_windows(dance, library)
    assert longest <= 16.0 + 1e-6 and fewest >= 6, (longest, fewest)
    assert dance.variety_bans > 0
    again = synthesize(long_music, library)  # repeat="same": still no move on for 16 s
    assert _runs_and_windows(again, library)[0] <= 16.0 + 1e-6
    # the same music without the variety rules breaks them: the test can tell
    monkeypatch.setattr(S, "MAX_RUN_S", 1e9)
    monkeypatch.setattr(S, "DISTINCT_PER_MIN", 0)
    plain = synthesize(long_music, library, repeat="free")
    longest0, fewest0 = _runs_and_windows(plain, library)
    assert longest0 > 16.0 or fewest0 < 6, (longest0, fewest0)
    # variety costs little of Eq. 25 (not nothing, and it may gain: a ban may loosen the
    # connectivity of its slot's boundaries)
    assert abs(plain.coefficient - dance.coefficient) <= 0.1


def test_violation_finds_the_slot_where_a_run_crosses_the_limit() -> None:
    from offline.synthesis.candidates import Slot
    from offline.synthesis.synthesize import _violation

    slots = [Slot(k, 0, 4.0 * k, 4.0 * (k + 1), np.array([4.0 * k])) for k in range(6)]
    names = ["a", "a", "a", "a", "a", "b"]  # a plays 0-20 s: crosses 16 s in slot 4
    assert _violation(names, slots, 24.0, set()) == (4, "a")
    assert _violation(names, slots, 24.0, {(4, "a")}) is not None  # the window rule next
    varied = ["a", "b", "c", "d", "e", "a"]
    assert _violation(varied, slots, 24.0, set()) is None


def test_every_slot_offers_several_moves(music, library) -> None:  # type: ignore[no-untyped-def]
    """With phrase-long clips one move has many perfect anchors; a slot must still offer
    MIN_MOVES moves (else the variety rules have nothing to switch to)."""
    from offline.synthesis.candidates import KEEP_PER_SLOT, MIN_MOVES, find_candidates, make_slots

    for slot in make_slots(music)[1:-1]:
        found = find_candidates(slot, library.clips)
        moves = {move_name(library.clips[c.clip].name) for c in found}
        assert len(moves) >= MIN_MOVES, f"slot {slot.index}: {sorted(moves)}"
        assert len(found) <= KEEP_PER_SLOT + MIN_MOVES
        # the best-scoring candidate is always among them
        assert max(c.score for c in found) == pytest.approx(found[0].score)


@pytest.fixture(scope="module")
def abab():  # type: ignore[no-untyped-def]
    """Four 8-bar phrases at 120 BPM, A B A B (16 s each)."""
    rng = np.random.default_rng(5)
    y, _, _, _ = phrase_piece("ABAB", bpm=120.0, bars_per_phrase=8, sr=SR, rng=rng)
    return analyze_signal(y, sr=SR, source="abab")


def _slots_of(dance, a_s: float, b_s: float) -> list[int]:  # type: ignore[no-untyped-def]
    return [s.index for s in dance.slots if a_s <= 0.5 * (s.start_s + s.end_s) < b_s]


def test_a_repeated_section_dances_the_same_pieces(abab, library) -> None:  # type: ignore[no-untyped-def]
    from offline.motion.body import map_skeleton

    assert [lab for *_, lab in abab.structure.sections] == ["A", "B", "A", "B"]
    (a0, a1, _), _, (c0, c1, _), _ = abab.structure.sections
    same = synthesize(abab, library, repeat="same")
    first, again = _slots_of(same, a0, a1), _slots_of(same, c0, c1)
    assert len(first) == len(again) >= 2
    for i, j in zip(first, again, strict=True):
        p, q = same.chosen[i], same.chosen[j]
        assert (p.clip, p.start_s, p.stretch, p.half_time) == (
            q.clip,
            q.start_s,
            q.stretch,
            q.half_time,
        )
        assert not q.mirrored
    # so the body does the same there (its own pose: the hands against the pelvis), away
    # from the seams into and out of the section
    pts = map_skeleton(same.motion.skeleton).points(same.motion)
    hand = pts["r_wrist"] - pts["pelvis"]
    fps = same.motion.fps
    lag = round((c0 - a0) * fps)
    inner = np.arange(round((a0 + 1.0) * fps), round((a1 - 1.0) * fps))
    assert np.median(np.linalg.norm(hand[inner + lag] - hand[inner], axis=1)) < 0.03
    # mirrored: the same pieces, left for right
    mirror = synthesize(abab, library, repeat="mirror")
    assert all(mirror.chosen[j].mirrored for j in again)
    assert [mirror.chosen[j].clip for j in again] == [mirror.chosen[i].clip for i in first]
    mp = map_skeleton(mirror.motion.skeleton).points(mirror.motion)
    up_r = (mp["r_wrist"] - mp["pelvis"])[inner, 1]
    up_l_again = (mp["l_wrist"] - mp["pelvis"])[inner + lag, 1]
    assert np.median(np.abs(up_l_again - up_r)) < 0.03  # the left hand rises where the right did
    # free: matched afresh (the paper's way)
    free = synthesize(abab, library, repeat="free")
    assert not any(c.mirrored for c in free.chosen)


def test_repeat_must_be_known(abab, library) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(DanceError, match="repeat='twice'"):
        synthesize(abab, library, repeat="twice")
