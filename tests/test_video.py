"""``dance render`` and ``dance demo --headless``: MP4 files an ordinary player plays (issue 6)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.signals import drum_pattern
from realtime_dance.render.video import ffmpeg_exe
from tests.cli_helpers import ROOT, run_dance


def probe(path: Path) -> dict[str, object]:
    """Streams, codecs and the decoded video frame count, from the bundled ffmpeg."""
    info = subprocess.run(
        [ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True
    ).stderr
    count = subprocess.run(
        [ffmpeg_exe(), "-hide_banner", "-i", str(path), "-map", "0:v:0", "-f", "null", "-"],
        capture_output=True,
        text=True,
    ).stderr
    frames = [int(m) for m in re.findall(r"frame=\s*(\d+)", count)]
    return {
        "video": re.search(r"Video: (\w+).*?(yuv\w+).*?(\d+)x(\d+)", info),
        "audio": re.search(r"Audio: (\w+)", info),
        "frames": frames[-1] if frames else 0,
    }


def frame_at(path: Path, t_s: float, size: tuple[int, int]) -> np.ndarray:
    cmd = [ffmpeg_exe(), "-v", "error", "-ss", f"{t_s}", "-i", str(path), "-frames:v", "1"]
    cmd += ["-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"]
    raw = subprocess.run(
        cmd,
        capture_output=True,
        check=True,
    ).stdout
    return np.frombuffer(raw, dtype=np.uint8).reshape(size[1], size[0], 3)


@pytest.fixture(scope="module")
def ten_seconds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    y, _ = drum_pattern(
        118, 10.0, sr=44100, phase_s=0.1, style="four", rng=np.random.default_rng(2)
    )
    path = tmp_path_factory.mktemp("music") / "ten.wav"
    sf.write(path, y, 44100)
    return path


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


@pytest.mark.parametrize("mode", ["offline", "streaming"])
def test_render_writes_a_playable_mp4(
    ten_seconds: Path, tmp_path: Path, cache: str, mode: str
) -> None:
    out = tmp_path / f"{mode}.mp4"
    fps = 24
    r = run_dance(
        "render", str(ten_seconds), "-o", str(out), "--mode", mode, "--size", "320x240",
        "--fps", str(fps), "--cache", cache, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    info = probe(out)
    video, audio = info["video"], info["audio"]
    assert video is not None and video.group(1) == "h264" and video.group(2) == "yuv420p"
    assert (int(video.group(3)), int(video.group(4))) == (320, 240)
    assert audio is not None and audio.group(1) == "aac"
    assert abs(int(info["frames"]) - 10.0 * fps) <= 1  # 10 s +- 1 frame
    first = frame_at(out, 0.0, (320, 240)).astype(int)
    middle = frame_at(out, 5.0, (320, 240)).astype(int)
    assert np.abs(first - middle).mean() > 0.5  # the dancer moved
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary file left


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["render", "missing.wav", "-o", "x.mp4"], "missing.wav"),
        (["render", "{song}", "-o", "x.mp4", "--size", "huge"], "--size"),
        (["render", "{song}", "-o", "x.mp4", "--size", "321x240"], "even"),
        (["render", "{song}", "-o", "x.mp4", "--fps", "0"], "--fps"),
        (["render", "{song}", "-o", "nodir/x.mp4"], "nodir"),
    ],
)
def test_render_bad_input(
    args: list[str], message: str, ten_seconds: Path, tmp_path: Path, cache: str
) -> None:
    args = [a.replace("{song}", str(ten_seconds)) for a in args]
    r = run_dance(*args, "--cache", cache, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_demo_without_a_display_writes_the_video(tmp_path: Path, cache: str) -> None:
    """What the README's first command does on a machine with no display."""
    r = run_dance(
        "demo", "--size", "256x144", "--fps", "10", "--cache", cache, cwd=tmp_path,
        env={"DISPLAY": "", "WAYLAND_DISPLAY": ""}, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "no display" in r.stdout and "demo.mp4" in r.stdout
    info = probe(tmp_path / "demo.mp4")
    assert info["video"] is not None and info["audio"] is not None
    demo_s = sf.info(str(ROOT / "assets" / "music" / "demo.ogg")).duration
    assert abs(int(info["frames"]) - demo_s * 10) <= 1


def test_no_opengl_is_a_clear_error(ten_seconds: Path, tmp_path: Path, cache: str) -> None:
    """EGL finds no driver (glvnd pointed at nothing): exit 2, one line, no file."""
    out = tmp_path / "x.mp4"
    r = run_dance(
        "render", str(ten_seconds), "-o", str(out), "--size", "128x96", "--cache", cache,
        cwd=tmp_path, env={"__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")},
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "OpenGL" in lines[0] and "scripts/setup.sh" in lines[0]
    assert not out.exists()
