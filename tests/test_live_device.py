"""The streaming dancer on a real (virtual) sound device: a private PulseAudio null sink.

``dance live`` captures the sink's monitor through sounddevice while paplay plays a groove
into the sink; ``dance play`` plays through the sink while parecord records the monitor.
The ``pulse_server`` fixture starts the daemon (PLATFORM.md's recipe); it skips only
where pulseaudio or PortAudio is not installed.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.metrics import hit_f_measure, joint_speed
from offline.motion.bvh import read_bvh
from offline.signals import drum_pattern
from tests.cli_helpers import ROOT
from tests.pulse_helpers import (
    PulseServer,
    play_wav,
    start_pulse_server,
    start_recording,
    stop_recording,
)

SR = 44100


def _dance(*args: str, env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "realtime_dance", *args],
        cwd=ROOT,
        env=dict(env, PYTHONPATH=str(ROOT)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_listening(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> str:
    """Block until ``dance live`` says it is listening (it has opened the device)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("listening"):
            return line
        if proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"dance live did not start: {proc.stderr.read() if proc.stderr else ''}")


def _events(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def groove(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, float]:
    """16 s of a four-on-the-floor groove at 124 BPM (stereo WAV), its beats, first sound."""
    y, truth = drum_pattern(
        124, 16.0, sr=SR, phase_s=0.5, style="four", rng=np.random.default_rng(8)
    )
    path = tmp_path_factory.mktemp("groove") / "groove.wav"
    sf.write(path, np.stack([y, y], axis=1), SR)
    first = float(np.flatnonzero(np.abs(y) > 1e-3)[0] / SR)
    return path, truth, first


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


def test_live_capture_tracks_the_beats(
    pulse_server: PulseServer, groove: tuple[Path, np.ndarray, float], tmp_path: Path, cache: str
) -> None:
    path, truth, first = groove
    out, bvh = tmp_path / "live.jsonl", tmp_path / "live.bvh"
    proc = _dance(
        "live", "--device", "pulse", "--headless", "--duration", "21", "--events", str(out),
        "--bvh", str(bvh), "--cache", cache, env=pulse_server.env,
    )  # fmt: skip
    _wait_listening(proc)
    time.sleep(0.5)
    player = play_wav(pulse_server, path)
    player.wait(timeout=40)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    events = _events(out)
    sound = [e["t_s"] for e in events if e["type"] == "sound"]
    assert sound, "the capture never heard the groove"
    offset = sound[0] - first  # stream time at which the file's t = 0 was captured
    beats = np.array([e["t_s"] for e in events if e["type"] == "beat"]) - offset
    lead = np.array([e["t_s"] - e["emitted_at_s"] for e in events if e["type"] == "beat"])
    assert np.all(lead > 0.1)
    lock = 6.0  # lock-in happens within a few seconds of the first sound
    f, _, _ = hit_f_measure(
        truth[truth > lock], beats[(beats > lock) & (beats < truth[-1] + 0.1)], window_s=0.06
    )
    assert f >= 0.8, f"F {f:.2f} at 60 ms; offset {offset:.3f} s"
    keys = np.array([e["t_s"] for e in events if e["type"] == "keypose"]) - offset
    keys = keys[(keys > lock) & (keys < truth[-1])]
    assert np.median(np.min(np.abs(keys[:, None] - truth[None, :]), axis=1)) <= 0.06
    # the dance as drawn, recorded: 21 s of it; it danced to the groove, and once the groove
    # ended (16 s after its start) it stood still within two beats
    motion = read_bvh(bvh)
    assert abs(motion.n_frames / motion.fps - 21.0) <= 0.3
    speed = joint_speed(motion)
    t = np.arange(motion.n_frames) / motion.fps - offset
    assert np.median(speed[(t > lock) & (t < 15.0)]) > 0.15
    end = 16.0 + 2 * 60.0 / 124.0
    assert speed[(t > end) & (t < t[-1] - 0.1)].max() < 0.03


def test_play_through_the_sink_is_heard(
    pulse_server: PulseServer, groove: tuple[Path, np.ndarray, float], tmp_path: Path, cache: str
) -> None:
    path, truth, _ = groove
    rec = tmp_path / "heard.wav"
    out = tmp_path / "play.jsonl"
    recorder = start_recording(pulse_server, rec)
    time.sleep(0.5)
    proc = _dance(
        "play",
        str(path),
        "--headless",
        "--events",
        str(out),
        "--cache",
        cache,
        env=pulse_server.env,
    )
    _, err = proc.communicate(timeout=60)
    time.sleep(0.3)
    stop_recording(recorder)
    assert proc.returncode == 0, err
    heard, sr = sf.read(rec, dtype="float32")
    played, _ = sf.read(path, dtype="float32")
    assert sr == SR and heard.shape[0] > played.shape[0]
    a = heard[:, 0] - heard[:, 0].mean()
    b = played[:, 0]
    n = 1 << int(np.ceil(np.log2(a.size + b.size)))
    xc = np.fft.irfft(np.fft.rfft(a, n) * np.conj(np.fft.rfft(b, n)), n)[: a.size]
    lag = int(np.argmax(xc))
    seg = a[lag : lag + b.size]
    corr = float(np.dot(seg, b[: seg.size]) / (np.linalg.norm(seg) * np.linalg.norm(b[: seg.size])))
    assert corr > 0.9, f"the recording does not hold the file (correlation {corr:.2f})"
    # and the dance followed exactly what was played (stream time = file time)
    beats = np.array([e["t_s"] for e in _events(out) if e["type"] == "beat"])
    f, _, _ = hit_f_measure(truth[truth > 5.0], beats[beats > 5.0])
    assert f >= 0.9


def test_unknown_capture_device_is_a_clear_error(pulse_server: PulseServer, cache: str) -> None:
    proc = _dance(
        "live", "--device", "no-such-device", "--headless", "--cache", cache, env=pulse_server.env
    )
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert len(err.strip().splitlines()) == 1 and "no-such-device" in err and "Traceback" not in err


def test_devices_lists_the_sink_monitor(pulse_server: PulseServer) -> None:
    proc = _dance("devices", env=pulse_server.env)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "pulse" in out


def test_capture_device_that_disappears(
    tmp_path: Path, cache: str, pulse_server: PulseServer
) -> None:
    """The sound server dies mid-capture: exit code 2 and one line, not a hang."""
    own = start_pulse_server()  # a second daemon, so the shared one survives
    try:
        out = tmp_path / "ev.jsonl"
        proc = _dance(
            "live",
            "--device",
            "pulse",
            "--headless",
            "--events",
            str(out),
            "--cache",
            cache,
            env=own.env,
        )
        _wait_listening(proc)
        time.sleep(1.5)
        own.process.send_signal(signal.SIGKILL)
        own.process.wait(timeout=5)
        _, err = proc.communicate(timeout=30)
    finally:
        own.stop()
    assert proc.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "device" in lines[0]
