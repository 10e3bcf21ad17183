"""The streamed dance in phrases, its silences and endings, and its recording (issue 13).

Every check reads the dance as drawn: the ``--bvh`` recording of ``dance play`` (or the
frames ``dance render`` draws), scored with joint speed, not the picker's own plan.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.audio import load_audio
from offline.metrics import joint_speed
from offline.motion.bvh import read_bvh
from tests.cli_helpers import ROOT, run_dance

DEMO = ROOT / "assets" / "music" / "demo.ogg"  # 120 BPM, 32 s, exact beats beside it
DEMO_BPM = 120.0


def _events(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


def _play(
    song: Path, out: Path, cache: str, *extra: str, fps: float = 60.0
) -> tuple[list[dict], Path]:
    ev, bvh = out / "ev.jsonl", out / "dance.bvh"
    r = run_dance(
        "play", str(song), "--fast", "--events", str(ev), "--bvh", str(bvh),
        "--bvh-fps", f"{fps:g}", "--cache", cache, *extra, cwd=out, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return _events(ev), bvh


def _sped_up(tmp: Path, bpm: float) -> Path:
    """The demo song played faster (pitch and all, as a turntable would) to ``bpm``."""
    y, sr = load_audio(DEMO, sr=None)
    path = tmp / f"demo_{bpm:g}.ogg"
    sf.write(path, y, round(sr * bpm / DEMO_BPM), format="OGG", subtype="VORBIS")
    return path


def _played(events: list[dict]) -> list[dict]:
    return [e for e in events if e["type"] == "keypose"]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory, cache: str) -> tuple[list[dict], Path]:
    return _play(DEMO, tmp_path_factory.mktemp("demo"), cache)


def test_the_dance_plays_phrases(demo_run: tuple[list[dict], Path]) -> None:
    """Few jumps, long runs: read from the played moves (final), not from what was planned."""
    played = _played(demo_run[0])
    beats = [e for e in demo_run[0] if e["type"] == "beat"]
    jumps = [
        k
        for k in range(1, len(played))
        if played[k]["clip"] != played[k - 1]["clip"]
        or abs(played[k]["clip_start_s"] - played[k - 1]["clip_end_s"]) > 1e-3
    ]
    assert len(jumps) <= 0.25 * len(beats), (len(jumps), len(beats))
    starts = [played[0]["start_s"]] + [played[k]["start_s"] for k in jumps]
    runs_s = np.diff([*starts, played[-1]["t_s"]])
    period_s = float(np.median(np.diff([e["t_s"] for e in beats])))
    assert np.median(np.round(runs_s / period_s)) >= 4, runs_s / period_s


def test_events_rebuild_the_dance(demo_run: tuple[list[dict], Path]) -> None:
    """Segments name clips by file; played moves carry their final spans and tile time."""
    events, _ = demo_run
    library = {p.relative_to(ROOT / "assets" / "motions").as_posix()
               for p in (ROOT / "assets" / "motions").rglob("*") if p.is_file()}  # fmt: skip
    segs = [e for e in events if e["type"] == "segment"]
    assert segs and all(e["clip"] in library for e in segs)
    played = _played(events)
    assert all(e["clip"] in library for e in played)
    starts = np.array([e["start_s"] for e in played[1:]])
    ends = np.array([e["t_s"] for e in played[:-1]])
    np.testing.assert_allclose(starts, ends, atol=1e-3)
    by_index = {e["index"]: e for e in segs}
    assert all(by_index[e["index"]]["t_s"] == e["start_s"] for e in played)


def test_the_recording_rereads_and_lasts_as_the_audio(demo_run: tuple[list[dict], Path]) -> None:
    _, bvh = demo_run
    motion = read_bvh(bvh)
    assert motion.fps == pytest.approx(60.0)
    audio_s = sf.info(str(DEMO)).duration
    assert abs(motion.n_frames - audio_s * 60.0) <= 1.0
    speed = joint_speed(motion)
    assert np.median(speed[motion.n_frames // 4 :]) > 0.2  # it dances (m/s)
    assert np.percentile(motion.positions()[..., 1].min(axis=1), 5) > -0.05  # on the floor


def _longest_replay(played: list[dict]) -> int:
    """Most times in a row one snippet (clip and span) is played."""
    longest = run = 1
    for a, b in itertools.pairwise(played):
        same = a["clip"] == b["clip"] and abs(a["clip_start_s"] - b["clip_start_s"]) < 1e-3
        run = run + 1 if same else 1
        longest = max(longest, run)
    return longest


@pytest.mark.parametrize("bpm", [150.0, 157.0])
def test_fast_music_never_loops_a_snippet(bpm: float, tmp_path: Path, cache: str) -> None:
    """Near 150-160 BPM the picker once replayed one 0.47 s snippet for most of a song."""
    events, _ = _play(_sped_up(tmp_path, bpm), tmp_path, cache)
    played = [e for e in _played(events) if e["kind"] != "rest"]
    assert len(played) >= 20
    assert _longest_replay(played) <= 2
    spans = [(e["clip"], round(e["clip_start_s"], 3)) for e in played]
    most = max(spans.count(s) for s in set(spans))
    assert most <= 0.1 * len(played), most


def test_silence_after_the_music_is_stillness(tmp_path: Path, cache: str) -> None:
    """The music stops: within two beats the dancer stands still; sound again: it dances."""
    y, sr = load_audio(DEMO, sr=None)
    stop_s, quiet_s = 16.0, 6.0
    x = np.concatenate([y[: round(stop_s * sr)], np.zeros(round(quiet_s * sr), np.float32),
                        y[round(stop_s * sr) :]])  # fmt: skip
    song = tmp_path / "pause.ogg"
    sf.write(song, x, sr, format="OGG", subtype="VORBIS")
    events, bvh = _play(song, tmp_path, cache)
    motion = read_bvh(bvh)
    speed = joint_speed(motion)
    t = np.arange(motion.n_frames) / motion.fps
    beat = 60.0 / DEMO_BPM
    dancing = speed[(t > stop_s - 4.0) & (t < stop_s)]
    still = speed[(t > stop_s + 2 * beat) & (t < stop_s + quiet_s)]
    assert np.median(dancing) > 0.15  # measured 0.29
    assert still.max() < 0.03, still.max()  # breathing only (m/s, mean over joints)
    again = speed[t > stop_s + quiet_s + 5.0]
    assert np.median(again) > 0.15
    assert any(e["type"] == "segment" and e["kind"] == "rest" for e in events)


def test_render_draws_what_the_bvh_records(tmp_path: Path, cache: str) -> None:
    """``dance render --mode streaming --bvh``: the BVH frames are the frames drawn."""
    from offline.motion.database import MotionDatabase
    from realtime_dance.render.pose import motion_points
    from realtime_dance.render.video import render_video

    y, sr = load_audio(DEMO, sr=None)
    song = tmp_path / "short.ogg"
    sf.write(song, y[: 8 * sr], sr, format="OGG", subtype="VORBIS")
    drawn: dict[int, np.ndarray] = {}

    def keep(k: int, points: np.ndarray | None) -> None:
        if points is not None:
            drawn[k] = points.copy()

    out, bvh = tmp_path / "d.mp4", tmp_path / "d.bvh"
    fps = 20.0
    render_video(
        song, out, motions=ROOT / "assets" / "motions", mode="streaming", size=(160, 120),
        fps=fps, cache=cache, progress=False, bvh=bvh, on_points=keep,
    )  # fmt: skip
    motion = read_bvh(bvh)
    assert motion.n_frames == round(8 * fps) and motion.fps == pytest.approx(fps)
    points = motion_points(motion)
    frames = sorted(drawn)
    assert len(frames) >= motion.n_frames - 10
    # write_bvh puts the feet on the floor (a vertical shift), nothing else changes
    shift = points[frames[0], 0] - drawn[frames[0]][0]
    assert abs(shift[0]) < 1e-4 and abs(shift[2]) < 1e-4
    for k in frames:
        np.testing.assert_allclose(points[k], drawn[k] + shift, atol=2e-4)
    db = MotionDatabase.build(ROOT / "assets" / "motions", cache_dir=cache, progress=False)
    assert points.shape[1] == len(db.clips[0].motion.skeleton.names) + sum(
        e is not None for e in db.clips[0].motion.skeleton.end_sites
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.bvh", "d.mp4", "short.ogg"]


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "realtime_dance", *args],
        cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_for(pred: object, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():  # type: ignore[operator]
            return True
        time.sleep(0.05)
    return False


def test_sigterm_during_render_leaves_no_file(tmp_path: Path, cache: str) -> None:
    out = tmp_path / "out"
    out.mkdir()
    proc = _start(
        ["render", str(DEMO), "-o", str(out / "d.mp4"), "--bvh", str(out / "d.bvh"),
         "--mode", "streaming", "--size", "320x240", "--cache", cache], tmp_path,
    )  # fmt: skip
    # the video's temporary file appears once frames are being encoded
    assert _wait_for(lambda: any(out.iterdir()), 120), proc.communicate()
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == ["dance: terminated"]
    assert list(out.iterdir()) == []


def test_sigterm_during_play_saves_the_dance_so_far(tmp_path: Path, cache: str) -> None:
    """A performance stopped from outside keeps its recording, whole and readable."""
    bvh = tmp_path / "take.bvh"
    proc = _start(
        ["play", str(DEMO), "--no-audio-out", "--headless", "--bvh", str(bvh), "--cache", cache],
        tmp_path,
    )
    assert proc.stdout is not None
    time.sleep(7.0)  # the library loads (cached), then it dances in wall-clock time
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "wrote" in err and "dance: terminated" in err
    motion = read_bvh(bvh)
    assert 1.0 <= motion.n_frames / motion.fps <= 7.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.bvh"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["play", "{song}", "--fast", "--bvh", "-"], "--bvh"),
        (["play", "{song}", "--fast", "--bvh", "nodir/x.bvh"], "nodir"),
        (["play", "{song}", "--fast", "--bvh", "x.bvh", "--bvh-fps", "0"], "--bvh-fps"),
        (["play", "{song}", "--fast", "--bvh", "{song}"], "input audio"),
        (["render", "{song}", "-o", "x.mp4", "--bvh", "x.mp4"], "both name"),
        (["render", "{song}", "-o", "x.mp4", "--bvh", "{song}"], "input audio"),
    ],
)
def test_bad_recording_options(args: list[str], message: str, tmp_path: Path, cache: str) -> None:
    """One line, exit 2, nothing written, the input untouched."""
    song = tmp_path / "song.ogg"
    song.write_bytes(DEMO.read_bytes())
    r = run_dance(*(a.replace("{song}", str(song)) for a in args), "--cache", cache, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["song.ogg"]
    assert song.read_bytes() == DEMO.read_bytes()
