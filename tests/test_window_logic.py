"""The window's pieces that need no display: its clock, the beat flash, the framing, pausing."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from realtime_dance.audio_io import PacedFeeder
from realtime_dance.render.scene import ORBIT_RETURN_S, Camera, Framer
from realtime_dance.render.window import FLASH_S, SmoothClock, beat_flash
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


def _figure(arms_up: float, x_m: float = 0.0) -> np.ndarray:
    """A 1.7 m stick figure (feet, hips, head, hands) at ``x_m``; hands raised by ``arms_up``."""
    hand_y = 1.0 + 1.1 * arms_up  # at the hips, or 0.4 m above the head
    pts = np.array(
        [
            [0.0, 0.95, 0.0],  # root (hips)
            [-0.1, 0.0, 0.05],
            [0.1, 0.0, 0.05],  # feet
            [0.0, 1.70, 0.0],  # head top
            [-0.35, hand_y, 0.1],
            [0.35, hand_y, 0.1],  # hands
        ]
    )
    pts[:, 0] += x_m
    return pts


def _share(cam: Camera, pts: np.ndarray) -> tuple[float, bool]:
    px = cam.project(pts, 1280, 720)
    inside = bool(np.all((px >= 0) & (px < [1280, 720])))
    return float(np.ptp(px[:, 1]) / 720), inside


def test_framer_keeps_the_figure_at_60_to_75_percent_and_in_frame() -> None:
    """Arms down, up (0.4 m above the head) and down again, each over a third of a second:
    once settled the figure fills 60-75 % of the frame's height; at no frame does any point
    leave the frame."""
    cam = Camera()
    framer = Framer(cam)
    shares = []
    ramp = list(np.linspace(0.0, 1.0, 9))  # a third of a second
    for arms in [0.0] * 36 + ramp + [1.0] * 36 + ramp[::-1] + [0.0] * 36:
        pts = _figure(arms)
        framer.update(pts, 1 / 30, 1280 / 720)
        share, inside = _share(cam, pts)
        assert inside
        shares.append(share)
    for settled in (shares[35], shares[80], shares[-1]):  # down, up, down
        assert 0.6 <= settled <= 0.75, shares
    assert cam.distance_m > 1.0


def test_framer_follows_the_root_and_keeps_the_floor_under_the_feet() -> None:
    cam = Camera()
    framer = Framer(cam)
    for k in range(180):  # walks 2 m to the right over 4 s, then stands
        framer.update(_figure(0.0, x_m=min(k, 120) / 60), 1 / 30, 16 / 9)
    assert cam.target[0] == pytest.approx(2.0, abs=0.05)
    assert framer.floor_y == pytest.approx(0.0, abs=1e-9)
    lifted = _figure(0.0, x_m=2.0)
    lifted[:, 1] += 0.3  # a jump: the floor stays where the feet were
    for _ in range(15):
        framer.update(lifted, 1 / 30, 16 / 9)
    assert framer.floor_y <= 0.01


def test_framer_returns_the_orbit_to_the_front() -> None:
    cam = Camera()
    framer = Framer(cam)
    cam.orbit(1.0, 0.5)
    framer.user_orbit()
    pts = _figure(0.0)
    for _ in range(round(ORBIT_RETURN_S * 30) - 10):
        framer.update(pts, 1 / 30, 16 / 9)
    assert cam.yaw_rad == pytest.approx(1.0)  # held while the user looks
    for _ in range(300):
        framer.update(pts, 1 / 30, 16 / 9)
    assert abs(math.remainder(cam.yaw_rad, 2 * math.pi)) < 0.02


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
