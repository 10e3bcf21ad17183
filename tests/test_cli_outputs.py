"""The command line loses nothing (issue 16): no output destroys an input, ``-`` is pure
machine output, every operating-system failure is one line, a signal leaves no debris.

Every case runs the real ``dance`` process on real files; a refused command must exit 2
with one ``dance: error:`` line, leave every input byte-identical and write no file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.motion.bvh import parse_bvh
from offline.signals import drum_pattern, phrase_piece
from tests.cli_helpers import ROOT, run_dance

MOTIONS = ROOT / "assets" / "motions"
CLIPS = ("step_touch_clap_180bpm.bvh.gz", "arm_pump_101bpm.bvh.gz", "arm_wave_120bpm.bvh.gz")


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a 12-s OGG song, a small motion library and its cache."""
    d = tmp_path_factory.mktemp("world")
    rng = np.random.default_rng(16)
    drums, _ = drum_pattern(120.0, 12.0, sr=22050, style="rock", rng=rng)
    chords, _, _, _ = phrase_piece(
        "AB", bpm=120.0, bars_per_phrase=3, sr=22050, rng=rng, drums=False
    )
    y = (0.6 * drums + 0.4 * chords[: drums.size]).astype(np.float32)
    sf.write(d / "song.ogg", y, 22050, format="OGG", subtype="VORBIS")
    (d / "lib").mkdir()
    for name in CLIPS:
        shutil.copy(MOTIONS / name, d / "lib" / name)
    # the same song under names with the extensions an output wants
    os.link(d / "song.ogg", d / "song.png")
    os.link(d / "song.ogg", d / "song.json")
    os.link(d / "lib" / CLIPS[0], d / "clip.png")
    (d / "link.ogg").symlink_to(d / "song.ogg")
    r = run_dance("db", "build", "lib", "--cache", "cache", cwd=d)
    assert r.returncode == 0, r.stderr
    return d


def _snapshot(d: Path) -> dict[str, str]:
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(d))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _refused(r: subprocess.CompletedProcess[str], words: str, *, after_work: bool = False) -> None:
    """Exit 2 and one error line (the last, ``after_work``: the human summary of the work
    done before the failure comes first), no traceback."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    errors = [line for line in lines if line.startswith("dance: error: ")]
    assert len(errors) == 1 and (after_work or len(lines) == 1), r.stderr
    assert lines[-1] == errors[0] and "Traceback" not in r.stderr
    assert words in errors[0], errors[0]


LIB = ("--motions", "lib", "--cache", "cache")
AIMED = [
    (("analyze", "song.ogg", "--json", "song.ogg"), "is the input audio"),
    (("analyze", "song.ogg", "--json", "song.json"), "is the input audio"),  # a hard link
    (("analyze", "link.ogg", "--json", "song.ogg"), "is the input audio"),  # through a symlink
    (("analyze", "song.ogg", "--plot", "song.png"), "is the input audio"),
    (("synth", "song.ogg", "-o", "song.ogg", *LIB), "is the input audio"),
    (("synth", "song.ogg", "-o", "x.bvh", "--report", "song.json", *LIB), "is the input audio"),
    (("synth", "song.ogg", "-o", "x.bvh", "--plot", "song.png", *LIB), "is the input audio"),
    (("synth", "song.ogg", "-o", f"lib/{CLIPS[0]}", *LIB), "inside the motion folder"),
    (("synth", "song.ogg", "-o", "lib", *LIB), "is a folder"),
    (("synth", "song.ogg", "-o", "cache/x.bvh", *LIB), "inside the motion cache"),
    (("synth", "song.ogg", "-o", "x.bvh", "--report", "x.bvh", *LIB), "both name"),
    (("render", "song.ogg", "-o", "song.ogg", *LIB), "is the input audio"),
    (("render", "song.ogg", "-o", "x.mp4", "--bvh", "song.ogg", *LIB), "is the input audio"),
    (("play", "song.ogg", "--fast", "--events", "song.ogg", *LIB), "is the input audio"),
    (("play", "song.ogg", "--fast", "--bvh", "song.ogg", *LIB), "is the input audio"),
    (("db", "info", "lib", "--cache", "cache", "--json", f"lib/{CLIPS[1]}"), "inside the motion"),
    (("motion-plot", f"lib/{CLIPS[0]}", "--plot", "clip.png"), "is the motion clip"),
    (("render", "song.ogg", "-o", "-", *LIB), "not to standard output"),
    (("analyze", "song.ogg", "--plot", "-"), "not to standard output"),
    (("synth", "song.ogg", "-o", "-", "--report", "-", *LIB), "both go to standard output"),
    (("analyze", "song.ogg", "--plot", "x.jpg"), "the format follows the name"),
]


@pytest.mark.parametrize(("args", "words"), AIMED, ids=[" ".join(a[:4]) for a, _ in AIMED])
def test_an_output_aimed_at_an_input_is_refused(
    world: Path, args: tuple[str, ...], words: str
) -> None:
    before = _snapshot(world)
    r = run_dance(*args, cwd=world)
    _refused(r, words)
    assert _snapshot(world) == before  # the inputs byte-identical, nothing new written


# ------------------------------------------------------------------ '-': standard output


def test_json_on_standard_output_is_pure_json(world: Path) -> None:
    r = run_dance("analyze", "song.ogg", "--json", "-", cwd=world)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["beats_s"]
    assert "segments" in r.stderr  # the human summary went to standard error
    r = run_dance("db", "info", "lib", "--cache", "cache", "--json", "-", cwd=world)
    assert r.returncode == 0, r.stderr
    assert len(json.loads(r.stdout)["clips"]) == len(CLIPS)


def test_synth_writes_its_bvh_or_report_to_standard_output(world: Path, tmp_path: Path) -> None:
    r = run_dance(
        "synth", "song.ogg", "-o", str(tmp_path / "d.bvh"), "--report", "-", *LIB, cwd=world
    )
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["pieces"] and "wrote" in r.stderr
    r = run_dance("synth", "song.ogg", "-o", "-", *LIB, cwd=world)
    assert r.returncode == 0, r.stderr
    assert r.stdout == (tmp_path / "d.bvh").read_text()  # the same dance, nothing else
    assert parse_bvh(r.stdout).n_frames > 0


def test_events_on_standard_output_are_json_lines_only(world: Path) -> None:
    r = run_dance("play", "song.ogg", "--fast", "--events", "-", *LIB, cwd=world)
    assert r.returncode == 0, r.stderr
    kinds = {json.loads(line)["type"] for line in r.stdout.splitlines()}
    assert "beat" in kinds
    assert r.stderr.strip()  # the summary, on standard error


def test_a_reader_that_goes_away_is_not_an_error(world: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen(
        [sys.executable, "-m", "realtime_dance", "synth", "song.ogg", "-o", "-", *LIB],
        cwd=world, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert p.stdout is not None and p.stderr is not None
    assert p.stdout.read(9) == b"HIERARCHY"
    p.stdout.close()  # as `| head` does
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "error" not in err


# ----------------------------------------------------------- operating-system failures


@contextlib.contextmanager
def _tmpfs(where: Path, size: str, *, read_only: bool = False) -> Iterator[Path]:
    where.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                       capture_output=True, text=True)  # fmt: skip
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {r.stderr.strip()}")
    try:
        if read_only:
            subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)


@pytest.mark.parametrize(
    "args",
    [
        ("synth", "song.ogg", "-o", "{d}/x.bvh", *LIB),
        ("render", "song.ogg", "-o", "{d}/x.mp4", "--size", "320x180", *LIB),
        ("play", "song.ogg", "--fast", "--loop", "8", "--events", "{d}/x.jsonl", *LIB),
    ],
    ids=["synth", "render", "play"],
)
def test_a_full_disk_is_one_line(world: Path, tmp_path: Path, args: tuple[str, ...]) -> None:
    with _tmpfs(tmp_path / "full", "16k") as full:
        r = run_dance(*(a.format(d=full) for a in args), cwd=world)
        _refused(r, "No space left on device", after_work=True)
        assert list(full.iterdir()) == []  # no temporary file left behind


def test_a_read_only_folder_is_one_line(world: Path, tmp_path: Path) -> None:
    with _tmpfs(tmp_path / "ro", "1m", read_only=True) as ro:
        r = run_dance("synth", "song.ogg", "-o", str(ro / "x.bvh"), *LIB, cwd=world)
        _refused(r, "is not writable")


def test_a_folder_in_the_way_is_one_line(world: Path, tmp_path: Path) -> None:
    (tmp_path / "d.json").mkdir()
    r = run_dance("analyze", "song.ogg", "--json", str(tmp_path / "d.json"), cwd=world)
    _refused(r, "is a folder")


def test_a_full_standard_output_is_one_line(world: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [sys.executable, "-m", "realtime_dance", "analyze", "song.ogg", "--json", "-"],
            cwd=world, env=env, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120,
        )  # fmt: skip
    _refused(r, "to standard output: No space left on device", after_work=True)


# -------------------------------------------------------------------- signals mid-render


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_render_keeps_the_old_video(
    world: Path, tmp_path: Path, sig: signal.Signals, code: int
) -> None:
    out = tmp_path / "old.mp4"
    out.write_bytes(b"the video from yesterday")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen(
        [sys.executable, "-m", "realtime_dance", "render", "song.ogg", "-o", str(out),
         "--size", "320x180", *LIB],
        cwd=world, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        # a shell's background job starts with SIGINT ignored, and so would the child
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not [f for f in tmp_path.iterdir() if f.name.startswith(".old.mp4.")]:
        assert p.poll() is None and time.monotonic() < deadline, "the render never started"
        time.sleep(0.05)
    time.sleep(0.5)  # frames are being encoded into the temporary file
    p.send_signal(sig)
    assert p.wait(timeout=60) == code
    assert p.stderr is not None and "Traceback" not in p.stderr.read()
    assert out.read_bytes() == b"the video from yesterday"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["old.mp4"]
