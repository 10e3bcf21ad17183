"""``dance play`` on a simulated clock and paced by the wall clock; bad input (issue 5)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.metrics import hit_f_measure
from offline.signals import drum_pattern
from tests.cli_helpers import ROOT, run_dance

DEMO = ROOT / "assets" / "music" / "demo.ogg"


def _events(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _truth() -> np.ndarray:
    return np.loadtxt(DEMO.with_suffix(".beats"), comments="#", usecols=0)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory: pytest.TempPathFactory, cache: str) -> tuple[list[dict], str]:
    out = tmp_path_factory.mktemp("fast") / "ev.jsonl"
    r = run_dance(
        "play", str(DEMO), "--headless", "--fast", "--events", str(out), "--cache", cache, cwd=ROOT
    )
    assert r.returncode == 0, r.stderr
    return _events(out), r.stdout


def test_fast_play_events_follow_the_contract(fast_run: tuple[list[dict], str]) -> None:
    events, stdout = fast_run
    kinds = {e["type"] for e in events}
    assert kinds == {"beat", "segment", "keypose", "sound"}
    beats = [e for e in events if e["type"] == "beat"]
    for e in beats:
        assert set(e) >= {"t_s", "emitted_at_s"}
        assert e["t_s"] - e["emitted_at_s"] >= 0.2
    segs = [e for e in events if e["type"] == "segment"]
    assert all({"t_s", "end_s", "clip", "stretch", "emitted_at_s"} <= set(e) for e in segs)
    assert "beats" in stdout and "key-poses" in stdout


def test_fast_play_beats_and_key_poses_land_on_the_music(fast_run: tuple[list[dict], str]) -> None:
    events, _ = fast_run
    truth = _truth()
    beats = np.array([e["t_s"] for e in events if e["type"] == "beat"])
    keys = np.array([e["t_s"] for e in events if e["type"] == "keypose"])
    f, _, _ = hit_f_measure(truth[truth > 5.0], beats[beats > 5.0])
    assert f >= 0.9
    late = keys[(keys > 5.0) & (keys < truth[-1])]
    err = np.min(np.abs(late[:, None] - truth[None, :]), axis=1)
    assert np.median(err) <= 0.04


def test_fast_play_is_deterministic(tmp_path: Path, cache: str, fast_run: tuple) -> None:
    out = tmp_path / "again.jsonl"
    r = run_dance(
        "play", str(DEMO), "--headless", "--fast", "--events", str(out), "--cache", cache, cwd=ROOT
    )
    assert r.returncode == 0, r.stderr
    assert _events(out) == fast_run[0]


@pytest.fixture(scope="module")
def groove(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    y, truth = drum_pattern(
        125, 14.0, sr=44100, phase_s=0.2, style="four", rng=np.random.default_rng(4)
    )
    path = tmp_path_factory.mktemp("groove") / "groove.wav"
    sf.write(path, y, 44100)
    return path, truth


def test_a_stall_is_caught_up_on_the_same_grid(
    groove: tuple[Path, np.ndarray], tmp_path: Path, cache: str
) -> None:
    """200 ms of analysis stall at 7 s, paced by the wall clock: the grid carries on."""
    path, truth = groove
    ref, stalled = tmp_path / "ref.jsonl", tmp_path / "stall.jsonl"
    common = ["--headless", "--cache", cache]
    r = run_dance("play", str(path), "--fast", "--events", str(ref), *common, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    r = run_dance(
        "play", str(path), "--no-audio-out", "--inject-stall", "7:200",
        "--events", str(stalled), *common, cwd=ROOT, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    a = [e for e in _events(ref) if e["type"] == "beat"]
    b = [e for e in _events(stalled) if e["type"] == "beat"]
    # the tracker runs on stream time: the same beats, stall or not
    assert [e["t_s"] for e in a] == [e["t_s"] for e in b]
    t = np.array([e["t_s"] for e in b])
    lead = t - np.array([e["emitted_at_s"] for e in b])
    lead_ref = t - np.array([e["emitted_at_s"] for e in a])
    around = (t > 7.0) & (t < 7.8)
    # the stall really delayed a publication (by more than 0.1 s) ...
    assert np.any(lead[around] < lead_ref[around] - 0.1)
    after = (t > 8.5) & (t < 12.5)
    # ... and within a second the loop had caught up: leads as without the stall (up to
    # the 5 ms polling of the loop and the scheduling of a busy machine)
    assert np.all(lead[after] >= 0.2)
    assert np.median(np.abs(lead[after] - lead_ref[after])) < 0.02
    f, _, _ = hit_f_measure(truth[(truth > 8.5) & (truth < 12.5)], t[after])
    assert f >= 0.95


def test_long_run_memory_is_flat(cache: str) -> None:
    """Ten minutes of streaming (the benchmark runs the hour): RSS does not grow."""
    r = run_dance(
        "play", str(DEMO), "--headless", "--fast", "--loop", "18", "--cache", cache, cwd=ROOT,
        timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = re.search(r"RSS ([\d.]+) MB at the start, ([\d.]+) MB at the end", r.stdout)
    assert m, r.stdout
    start, end = float(m.group(1)), float(m.group(2))
    assert end - start < 15.0, r.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["play", "missing.ogg", "--headless", "--fast"], "missing.ogg"),
        (["play", str(DEMO)], "--headless"),
        (["play", str(DEMO), "--headless", "--loop", "3"], "--fast"),
        (["play", str(DEMO), "--headless", "--fast", "--loop", "0"], "--loop"),
        (["play", str(DEMO), "--headless", "--inject-stall", "soon"], "AT_S:MS"),
        (["play", str(DEMO), "--headless", "--fast", "--events", "nodir/ev.jsonl"], "nodir"),
        (["play", str(DEMO), "--headless", "--fast", "--motions", "nowhere"], "nowhere"),
        (["live", "--headless", "--duration", "-1"], "--duration"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str], message: str, tmp_path: Path, cache: str
) -> None:
    r = run_dance(*args, "--cache", cache, cwd=tmp_path, env={"DISPLAY": ""})
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert message in lines[0]
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_silent_file_is_refused(tmp_path: Path, cache: str) -> None:
    path = tmp_path / "silence.wav"
    sf.write(path, np.zeros(44100 * 5, dtype=np.float32), 44100)
    out = tmp_path / "ev.jsonl"
    r = run_dance(
        "play", str(path), "--headless", "--fast", "--events", str(out), "--cache", cache,
        cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2
    assert "silent" in r.stderr.lower()
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "advice"),
    [
        (["play", str(DEMO), "--headless"], "--no-audio-out"),
        (["live", "--headless", "--duration", "2"], "dance devices"),
    ],
)
def test_no_sound_device_is_a_clear_error(
    args: list[str], advice: str, tmp_path: Path, cache: str
) -> None:
    """No sound card and no sound server (PULSE_SERVER points at nothing): exit 2, one line."""
    out = tmp_path / "ev.jsonl"
    r = run_dance(
        *args, "--events", str(out), "--cache", cache, cwd=tmp_path,
        env={"PULSE_SERVER": f"unix:{tmp_path}/no-server", "DISPLAY": ""},
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "device" in lines[0] and advice in lines[0]
    assert not out.exists()
