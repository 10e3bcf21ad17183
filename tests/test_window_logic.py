"""The window's pieces that need no display: its clock, the beat flash, the framing, pausing."""

from __future__ import annotations

import time

import numpy as np

from realtime_dance.audio_io import PacedFeeder
from realtime_dance.render.window import FLASH_S, SmoothClock, beat_flash, framing_target
from realtime_dance.stream.ring import RingBuffer


def test_smooth_clock_fills_in_between_bursts_and_holds_on_pause() -> None:
    audio = [1.0]
    clock = SmoothClock(lambda: audio[0])
    a = clock()
    time.sleep(0.02)
    b = clock()  # the audio clock has not moved: runs on by wall time
    assert 0.015 < b - a <= SmoothClock.MAX_AHEAD_S
    time.sleep(0.06)
    c = clock()  # ... but never more than MAX_AHEAD_S past the audio
    assert c == audio[0] + SmoothClock.MAX_AHEAD_S
    audio[0] = 1.02  # a burst lands behind what was shown: never backwards
    assert clock() >= c


def test_beat_flash_decays_after_each_beat() -> None:
    beats = (1.0, 1.5)
    assert beat_flash(0.9, beats) == 0.0
    assert beat_flash(1.0, beats) == 1.0
    assert np.isclose(beat_flash(1.0 + FLASH_S, beats), np.exp(-1.0))
    assert beat_flash(1.5, beats) == 1.0


def test_framing_target_is_above_the_root_half_way_up() -> None:
    pts = np.array([[2.0, 1.0, -1.0], [2.0, 0.0, -1.0], [2.1, 1.8, -1.0]])
    np.testing.assert_allclose(framing_target(pts), [2.0, 0.9, -1.0])


def test_paced_feeder_pause_holds_the_clock() -> None:
    sr = 1000
    ring = RingBuffer(sr * 4)
    feeder = PacedFeeder(np.zeros(sr * 3, dtype=np.float32), ring, samplerate=sr)
    feeder.start()
    try:
        time.sleep(0.3)
        feeder.paused = True
        time.sleep(0.05)
        held = feeder.clock_s()
        time.sleep(0.4)
        assert feeder.clock_s() == held
        feeder.paused = False
        time.sleep(0.3)
        assert 0.25 < feeder.clock_s() - held < 0.4  # carries on from where it stopped
    finally:
        feeder.stop()
