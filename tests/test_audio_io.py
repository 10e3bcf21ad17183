"""Live audio on a real (virtual) device: a private PulseAudio daemon with a null sink.

What is played into ``vsink`` comes back sample for sample from ``vsink.monitor`` (at
16-bit resolution: the null sink's format is s16le), so the tests can ask for exact
click intervals and exact correlation, not just "something came through".
"""

from __future__ import annotations

import builtins
import signal
import sys
import time
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import correlate

from offline.errors import AudioError, ParameterError
from realtime_dance import audio_io
from realtime_dance.audio_io import (
    CaptureStream,
    PacedFeeder,
    PlaybackStream,
    SimulatedFeeder,
    block_frames,
    format_devices,
    import_sounddevice,
    input_devices,
    resolve_input_device,
)
from realtime_dance.stream.ring import RingBuffer
from tests.pulse_helpers import (
    SINK_RATE,
    PulseServer,
    play_wav,
    start_pulse_server,
    start_recording,
    stop_recording,
)

SR = SINK_RATE
CLICK_PERIOD_S = 0.5
N_CLICKS = 6


def click_track(*, lead_s: float = 0.5, tail_s: float = 0.3) -> np.ndarray:
    """Stereo clicks (20 samples at 0.8) every 0.5 s after ``lead_s`` of silence."""
    n = round((lead_s + (N_CLICKS - 1) * CLICK_PERIOD_S + tail_s) * SR)
    y = np.zeros((n, 2), dtype=np.float32)
    for k in range(N_CLICKS):
        i = round((lead_s + k * CLICK_PERIOD_S) * SR)
        y[i : i + 20] = 0.8
    return y


def click_onsets(x: np.ndarray) -> np.ndarray:
    """Sample indices where ``x`` first rises above 0.4 (after 0.1 s below it)."""
    above = np.flatnonzero(x > 0.4)
    if above.size == 0:
        return above
    return above[np.r_[True, np.diff(above) > SR // 10]]


def tone_bursts(rng: np.random.Generator, duration_s: float = 2.0) -> np.ndarray:
    """440 Hz bursts of 0.1 s at random times, left louder than right (a unique lag)."""
    n = round(duration_s * SR)
    t = np.arange(n) / SR
    gate = np.zeros(n)
    for start in np.sort(rng.uniform(0.2, duration_s - 0.2, size=8)):
        gate[(t >= start) & (t < start + 0.1)] = 1.0
    tone = 0.5 * np.sin(2 * np.pi * 440.0 * t) * gate
    return np.stack([tone, 0.6 * tone], axis=1).astype(np.float32)


def drain(ring: RingBuffer) -> np.ndarray:
    """Everything unread in ``ring``, checking it comes out contiguous from frame 0."""
    out = np.zeros((ring.capacity, ring.channels), dtype=np.float32)
    start, n = ring.read_into(out)
    assert start == 0
    return out[:n]


def wait_for_frames(source: CaptureStream, timeout_s: float = audio_io.START_S) -> None:
    """Until ``source`` has captured something (an idle null sink takes up to 2 s)."""
    deadline = time.monotonic() + timeout_s
    while source.frames == 0:
        assert time.monotonic() < deadline, "no frames captured"
        time.sleep(0.01)


def pulse_index() -> int:
    """PortAudio's index of the ALSA 'pulse' input device."""
    return next(d["index"] for d in input_devices() if d["name"] == "pulse")


# ---- devices -------------------------------------------------------------------------


def test_devices_list_and_resolve(pulse_server: PulseServer) -> None:
    names = [d["name"] for d in input_devices()]
    assert "pulse" in names
    index = pulse_index()
    assert resolve_input_device("pulse") == index
    assert resolve_input_device("PUL") == index  # part of a name, any case
    assert resolve_input_device(index) == index
    assert resolve_input_device(str(index)) == index
    assert resolve_input_device(None) is None
    table = format_devices()
    assert "pulse" in table and "default" in table


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda ring: CaptureStream(ring, device="no-such-card"), "no input device matches"),
        (lambda ring: CaptureStream(ring, device=9999), "no input device with index 9999"),
        (lambda ring: CaptureStream(RingBuffer(100, channels=99), device="pulse"), "cannot open"),
        (lambda ring: CaptureStream(ring, device="pulse", samplerate=1), "cannot open"),
        (
            lambda ring: PlaybackStream(np.zeros((10, 2)), ring, samplerate=SR, device="nope"),
            "no output device matches",
        ),
        (
            lambda ring: PlaybackStream(np.zeros((10, 2)), ring, samplerate=SR, device=-5),
            "no output device with index -5",
        ),
    ],
    ids=["name", "index", "channels", "samplerate", "output-name", "output-index"],
)
def test_device_that_cannot_be_opened(
    pulse_server: PulseServer, make: Callable[[RingBuffer], object], match: str
) -> None:
    with pytest.raises(AudioError, match=match) as info:
        make(RingBuffer(100, channels=2))
    message = str(info.value)
    assert "\n" not in message
    assert "dance devices" in message or "choices are" in message


def test_missing_portaudio_is_an_audio_error(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def fake_import(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "sounddevice", raising=False)
    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(AudioError, match="install libportaudio2"):
        import_sounddevice()


# ---- capture -------------------------------------------------------------------------


def test_capture_click_track(pulse_server: PulseServer, tmp_path: Path) -> None:
    """paplay a click track into the sink; CaptureStream on 'pulse' hears every click."""
    path = tmp_path / "clicks.wav"
    y = click_track()
    sf.write(path, y, SR, subtype="FLOAT")
    ring = RingBuffer(6 * SR, channels=2)
    with CaptureStream(ring, device="pulse", samplerate=SR) as cap:
        player = play_wav(pulse_server, path)
        assert player.wait(timeout=10) == 0, player.stderr.read() if player.stderr else ""
        time.sleep(0.2)
        cap.check()
    assert cap.finished.is_set()
    x = drain(ring)
    assert x.shape[0] == cap.frames == ring.written
    assert cap.clock_s() == pytest.approx(cap.frames / SR)
    assert ring.dropped_frames == 0
    for channel in range(2):
        onsets = click_onsets(x[:, channel])
        assert onsets.size == N_CLICKS, onsets
        errors_s = np.diff(onsets) / SR - CLICK_PERIOD_S
        assert np.all(np.abs(errors_s) <= 0.002), errors_s
    print(
        f"\ncaptured {cap.frames} frames; click interval errors {errors_s * 1e3} ms; "
        f"status flags {cap.status_flags}, overflows {cap.overflows}"
    )


@pytest.fixture
def second_pulse(monkeypatch: pytest.MonkeyPatch) -> Iterator[PulseServer]:
    """Another private daemon that a test may stop or kill; streams opened meanwhile use it."""
    pulse = start_pulse_server()
    monkeypatch.setenv("PULSE_SERVER", pulse.server)
    try:
        yield pulse
    finally:
        if pulse.process.poll() is None:
            pulse.process.send_signal(signal.SIGCONT)
        pulse.stop()


def test_check_notices_a_server_that_hangs(
    pulse_server: PulseServer, second_pulse: PulseServer
) -> None:
    ring = RingBuffer(4 * SR, channels=2)
    cap = CaptureStream(ring, device="pulse")
    cap.start()
    try:
        wait_for_frames(cap)
        cap.check()
        second_pulse.process.send_signal(signal.SIGSTOP)  # the device stops answering
        deadline = time.monotonic() + 3 * audio_io.STALL_S
        with pytest.raises(AudioError, match="no audio from input device") as info:
            while time.monotonic() < deadline:
                time.sleep(0.05)
                cap.check()
        assert "\n" not in str(info.value)
    finally:
        second_pulse.process.send_signal(signal.SIGCONT)  # or stopping the stream may hang
        cap.stop()


def test_check_notices_a_server_that_dies(
    pulse_server: PulseServer, second_pulse: PulseServer
) -> None:
    ring = RingBuffer(4 * SR, channels=2)
    with CaptureStream(ring, device="pulse") as cap:
        wait_for_frames(cap)
        cap.check()
        second_pulse.process.kill()
        second_pulse.process.wait(timeout=5)
        deadline = time.monotonic() + 3 * audio_io.STALL_S
        with pytest.raises(AudioError, match=r"input device .*pulse") as info:
            while time.monotonic() < deadline:
                time.sleep(0.05)
                cap.check()
        assert "dance devices" in str(info.value)


# ---- playback ------------------------------------------------------------------------


def test_playback_reaches_the_sink_and_the_ring(
    pulse_server: PulseServer, tmp_path: Path, rng: np.random.Generator
) -> None:
    """PlaybackStream plays tone bursts; parecord of the monitor hears exactly them."""
    y = tone_bursts(rng)
    sf.write(tmp_path / "bursts.wav", y, SR, subtype="FLOAT")
    y, sr = sf.read(tmp_path / "bursts.wav", dtype="float32", always_2d=True)
    ring = RingBuffer(y.shape[0] + SR, channels=2)
    recorder = start_recording(pulse_server, tmp_path / "rec.wav")
    try:
        time.sleep(0.3)  # parecord connected before the first sample is played
        player = PlaybackStream(y, ring, samplerate=sr, device="pulse")
        assert player.clock_s() == -player.latency_s  # nothing heard yet
        with player:
            assert player.finished.wait(timeout=y.shape[0] / sr + 5)
            time.sleep(0.3)
    finally:
        stop_recording(recorder)

    # the ring received exactly the file's samples, nothing more
    assert np.array_equal(drain(ring), y)
    assert player.latency_s > 0
    assert player.clock_s() == pytest.approx(player.frames_played / sr - player.latency_s)
    assert y.shape[0] / sr <= player.clock_s() <= y.shape[0] / sr + 2 * BLOCK / sr
    assert player.underflows == 0

    rec, rec_sr = sf.read(tmp_path / "rec.wav", dtype="float32", always_2d=True)
    assert rec_sr == sr and rec.shape[1] == 2
    assert rec.shape[0] > y.shape[0], "the recording is shorter than what was played"
    xc = correlate(rec[:, 0], y[:, 0], mode="valid", method="fft")
    lag = int(np.argmax(xc))
    heard = rec[lag : lag + y.shape[0]]
    corr = [np.corrcoef(heard[:, c], y[:, c])[0, 1] for c in range(2)]
    assert min(corr) > 0.9, corr
    max_error = float(np.max(np.abs(heard - y)))
    assert max_error < 2 / 2**15, "not sample for sample (the null sink is 16-bit)"
    print(f"\nplayback: lag {lag} frames, correlation {corr}, max |error| {max_error:.2e}")


# ---- the callbacks do not allocate -----------------------------------------------------


def traced_bytes(call: Callable[[], None], repeat: int = 2000) -> tuple[int, int]:
    """Traced memory while ``call`` runs ``repeat`` times: (growth, peak above start) [bytes]."""
    call()  # warm up (first-call caches)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        for _ in range(repeat):
            call()
        after, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return after - before, peak - before


BLOCK = block_frames(SR)
ONE_BLOCK_BYTES = BLOCK * 2 * 4  # what a copy of one stereo float32 block would take


def test_measure_sees_a_block_copy() -> None:
    """The measurement is sensitive enough: a callback that copies its block shows up."""
    indata = np.ones((BLOCK, 2), dtype=np.float32)
    sink: list[np.ndarray] = [indata]

    def copying() -> None:
        sink[0] = indata.copy()

    assert traced_bytes(copying)[1] >= ONE_BLOCK_BYTES


def test_capture_callback_does_not_allocate(pulse_server: PulseServer) -> None:
    sd = import_sounddevice()
    ring = RingBuffer(1000, channels=2)  # not a multiple of the block: wraps in two copies
    cap = CaptureStream(ring, device="pulse")
    try:
        indata = np.full((BLOCK, 2), 0.25, dtype=np.float32)
        ok, overflow = sd.CallbackFlags(), sd.CallbackFlags(2)  # 2: paInputOverflow
        assert overflow.input_overflow and not ok

        def call() -> None:
            cap._callback(indata, BLOCK, None, ok)

        growth, peak = traced_bytes(call)
        assert growth < 512 and peak < ONE_BLOCK_BYTES // 4, (growth, peak)
        cap._callback(indata, BLOCK, None, overflow)
        assert cap.overflows == 1 and cap.status_flags == 1
        assert cap.frames == ring.written == 2002 * BLOCK
    finally:
        cap.stop()


def test_playback_callback_does_not_allocate(pulse_server: PulseServer) -> None:
    sd = import_sounddevice()
    n_blocks = 2001
    y = np.random.default_rng(1).uniform(-1, 1, size=(n_blocks * BLOCK + 100, 2))
    ring = RingBuffer(y.shape[0], channels=2)
    player = PlaybackStream(y.astype(np.float32), ring, samplerate=SR, device="pulse")
    try:
        outdata = np.zeros((BLOCK, 2), dtype=np.float32)
        flags = sd.CallbackFlags()

        def call() -> None:
            player._callback(outdata, BLOCK, None, flags)

        growth, peak = traced_bytes(call, repeat=n_blocks - 1)
        assert growth < 512 and peak < ONE_BLOCK_BYTES // 4, (growth, peak)
        assert np.array_equal(outdata, player.y[(n_blocks - 1) * BLOCK : n_blocks * BLOCK])
        call()  # the last 100 frames, then zeros
        assert np.array_equal(outdata[:100], player.y[-100:]) and not outdata[100:].any()
        assert np.array_equal(drain(ring), player.y)
        silent = 0  # then silence for the latency, and the stream stops
        with pytest.raises(sd.CallbackStop):
            while True:
                outdata[:] = 1.0
                call()
                assert not outdata.any()
                silent += 1
        assert (silent + 1) * BLOCK >= player.latency_s * SR + BLOCK
        assert ring.written == player.y.shape[0]
    finally:
        player.stop()


# ---- feeders without a device --------------------------------------------------------


def test_paced_feeder_runs_in_real_time(rng: np.random.Generator) -> None:
    y = rng.uniform(-1, 1, size=(3 * SR, 1)).astype(np.float32)
    ring = RingBuffer(y.shape[0], channels=1)
    feeder = PacedFeeder(y, ring, samplerate=SR)
    t0 = time.monotonic()
    with feeder:
        time.sleep(1.0)
        lag_s = (time.monotonic() - t0) - feeder.clock_s()
        assert feeder.finished.wait(timeout=5)
        elapsed = time.monotonic() - t0
    assert elapsed == pytest.approx(3.0, abs=0.2)
    assert 0 <= lag_s < 0.1  # the clock follows wall time, one block behind at most
    assert feeder.clock_s() == pytest.approx(3.0)
    assert np.array_equal(drain(ring), y)
    print(f"\npaced feeder: 3 s of audio in {elapsed:.3f} s; clock behind wall by {lag_s:.4f} s")


def test_paced_feeder_stops_early() -> None:
    ring = RingBuffer(SR, channels=1)
    feeder = PacedFeeder(np.zeros(10 * SR, np.float32), ring, samplerate=SR)
    with feeder:
        time.sleep(0.2)
    assert feeder.finished.is_set()  # stopped: no more frames will come
    frames = feeder.frames
    assert 0 < frames < SR and frames % block_frames(SR) == 0
    time.sleep(0.05)
    assert feeder.frames == frames


def test_simulated_feeder_delivers_exactly_the_samples(rng: np.random.Generator) -> None:
    y = rng.uniform(-1, 1, size=(SR + 123, 2)).astype(np.float32)
    ring = RingBuffer(2 * SR, channels=2)
    feeder = SimulatedFeeder(y, ring, samplerate=SR)
    got = 0
    while not feeder.finished.is_set():
        got += feeder.feed(int(rng.integers(1, 3000)))
        assert feeder.clock_s() == got / SR
    assert got == y.shape[0] and feeder.feed(100) == 0
    assert np.array_equal(drain(ring), y)


def test_feeders_check_the_signal_shape() -> None:
    with pytest.raises(ParameterError, match="must be"):
        SimulatedFeeder(np.zeros((10, 2)), RingBuffer(10, channels=1), samplerate=SR)
    feeder = SimulatedFeeder(np.zeros(0), RingBuffer(10, channels=1), samplerate=SR)
    assert feeder.finished.is_set()  # nothing to deliver
