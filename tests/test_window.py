"""The glfw window under Xvfb (issue 6): ``dance play`` shows the dancer, then exits by itself."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.signals import drum_pattern
from tests.cli_helpers import ROOT
from tests.pulse_helpers import PulseServer


def screenshot(display: str) -> tuple[np.ndarray, dict[str, tuple[int, int, int, int]]]:
    """The root window as RGB, and the geometry (x, y, w, h) of each named top-level window."""
    from Xlib import X
    from Xlib import display as xdisplay

    d = xdisplay.Display(display)
    try:
        root = d.screen().root
        g = root.get_geometry()
        raw = root.get_image(0, 0, g.width, g.height, X.ZPixmap, 0xFFFFFFFF)
        img = np.frombuffer(raw.data, dtype=np.uint8).reshape(g.height, g.width, 4)
        rgb = img[..., 2::-1].copy()  # BGRX -> RGB
        windows = {}
        for child in root.query_tree().children:
            name = child.get_wm_name()
            if not name:
                continue
            geo = child.get_geometry()
            pos = root.translate_coords(child, 0, 0)
            windows[str(name)] = (pos.x, pos.y, geo.width, geo.height)
        return rgb, windows
    finally:
        d.close()


@pytest.fixture(scope="module")
def groove(tmp_path_factory: pytest.TempPathFactory) -> Path:
    y, _ = drum_pattern(120, 7.0, sr=44100, phase_s=0.1, style="rock", rng=np.random.default_rng(6))
    path = tmp_path_factory.mktemp("groove") / "groove.wav"
    sf.write(path, y, 44100)
    return path


def _play_in_window(
    song: Path, xvfb: str, pulse: PulseServer, cache: Path
) -> subprocess.Popen[str]:
    """``dance play SONG`` (a window, sound into the null sink) as a user starts it."""
    return subprocess.Popen(
        [sys.executable, "-m", "realtime_dance", "play", str(song), "--cache", str(cache)],
        cwd=ROOT,
        env=dict(pulse.env, DISPLAY=xvfb, PYTHONPATH=str(ROOT)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_play_opens_a_window_showing_the_dancer(
    xvfb: str, pulse_server: PulseServer, groove: Path, tmp_path: Path
) -> None:
    proc = _play_in_window(groove, xvfb, pulse_server, tmp_path)
    shot, windows = None, {}
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        img, wins = screenshot(xvfb)
        dance = {k: v for k, v in wins.items() if k.startswith("dance")}
        if dance and "BPM" in next(iter(dance)):  # beats are coming: the dancer dances
            shot, windows = img, dance
            break
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert shot is not None, f"no window titled 'dance - ... BPM' appeared; {out} {err}"
    x, y, w, h = next(iter(windows.values()))
    view = shot[y : y + h, x : x + w].astype(int)
    # the dancer: warm bones and pale joints; the floor grid is thin, grey-blue lines
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    distinct = (r - b > 50) | (np.minimum(np.minimum(r, g), b) > 170)
    rows = slice(int(0.1 * h), int(0.8 * h))
    centre = distinct[rows, int(0.35 * w) : int(0.65 * w)].sum()
    sides = distinct[rows, : int(0.15 * w)].sum() + distinct[rows, int(0.85 * w) :].sum()
    assert centre > 300, "nothing drawn in the middle of the window"
    assert centre > 3 * sides, (
        f"the dancer is not framed: {centre} px in the middle, {sides} at the sides"
    )
    assert "beats" in out  # the session summary: it ended by itself at the end of the file


def _press(display: str, keysym_name: str, at: tuple[int, int]) -> None:
    """Move the pointer to ``at`` (focus follows it without a window manager), press a key."""
    from Xlib import XK, X
    from Xlib import display as xdisplay
    from Xlib.ext import xtest

    d = xdisplay.Display(display)
    try:
        xtest.fake_input(d, X.MotionNotify, x=at[0], y=at[1])
        code = d.keysym_to_keycode(XK.string_to_keysym(keysym_name))
        xtest.fake_input(d, X.KeyPress, code)
        xtest.fake_input(d, X.KeyRelease, code)
        d.sync()
    finally:
        d.close()


def _title(display: str) -> str:
    _, wins = screenshot(display)
    names = [k for k in wins if k.startswith("dance")]
    return names[0] if names else ""


def test_space_pauses_and_q_quits(xvfb: str, pulse_server: PulseServer, tmp_path: Path) -> None:
    y, _ = drum_pattern(100, 30.0, sr=44100, phase_s=0.1, rng=np.random.default_rng(1))
    song = tmp_path / "long.wav"
    sf.write(song, y, 44100)
    proc = _play_in_window(song, xvfb, pulse_server, tmp_path)
    try:
        deadline = time.monotonic() + 30
        while "BPM" not in _title(xvfb) and time.monotonic() < deadline:
            time.sleep(0.3)
        assert "BPM" in _title(xvfb)
        _press(xvfb, "space", (200, 200))
        time.sleep(0.6)
        assert _title(xvfb).endswith("paused")
        _press(xvfb, "space", (200, 200))
        time.sleep(0.6)
        assert not _title(xvfb).endswith("paused")
        t0 = time.monotonic()
        _press(xvfb, "q", (200, 200))
        _, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert time.monotonic() - t0 < 5  # long before the 30 s file ends


def _text_pixels(shot: np.ndarray, box: tuple[int, int, int, int]) -> int:
    """Bright, near-white pixels (the overlay's text) inside ``box`` (x, y, w, h)."""
    x, y, w, h = box
    view = shot[y : y + h, x : x + w].astype(int)
    return int((view.min(axis=-1) > 170).sum())


def test_the_window_says_it_is_loading_at_once_and_h_toggles_the_overlay(
    xvfb: str, pulse_server: PulseServer, tmp_path: Path
) -> None:
    """The first frame (the loading line) within 2 s of the command; once dancing, the
    overlay's text in the top-left corner, gone after ``h``, back after ``h`` again."""
    y, _ = drum_pattern(100, 30.0, sr=44100, phase_s=0.1, rng=np.random.default_rng(2))
    song = tmp_path / "long.wav"
    sf.write(song, y, 44100)
    t0 = time.monotonic()
    proc = _play_in_window(song, xvfb, pulse_server, tmp_path)
    first = None
    try:
        while time.monotonic() - t0 < 30 and proc.poll() is None:
            shot, wins = screenshot(xvfb)
            loading = {k: v for k, v in wins.items() if k.startswith("dance - loading")}
            if loading:
                box = next(iter(loading.values()))
                if _text_pixels(shot, box) > 50:
                    first = time.monotonic() - t0
                    break
            time.sleep(0.05)
        assert first is not None, "no window with the loading line appeared"
        assert first <= 2.0, f"the first frame took {first:.2f} s"
        print(f"first frame after {first:.2f} s")
        deadline = time.monotonic() + 30
        while "BPM" not in _title(xvfb) and time.monotonic() < deadline:
            time.sleep(0.3)
        shot, wins = screenshot(xvfb)
        x, y0, w, h = next(v for k, v in wins.items() if k.startswith("dance"))
        corner = (x, y0, w // 4, h // 6)
        shown = _text_pixels(shot, corner)
        _press(xvfb, "h", (x + w // 2, y0 + h // 2))
        time.sleep(0.5)
        hidden = _text_pixels(screenshot(xvfb)[0], corner)
        _press(xvfb, "h", (x + w // 2, y0 + h // 2))
        time.sleep(0.5)
        again = _text_pixels(screenshot(xvfb)[0], corner)
        _press(xvfb, "q", (x + w // 2, y0 + h // 2))
        proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert shown > 40 and again > 40 and hidden < 5, (shown, hidden, again)
