"""The README's commands work when pasted (issue 16): each block that needs no display and
no sound card is run as it is written, with its placeholders (``SONG.ogg``, ``~/mocap``,
``clip.bvh``) made real files, line by line in one bash shell that stops at the first
failure. The PulseAudio block makes its own sound device and is run too, with ``pulseaudio``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.signals import drum_pattern, phrase_piece
from tests.cli_helpers import ROOT

README = ROOT / "README.md"
VENV_BIN = Path(sys.executable).parent  # where `dance` is installed


def blocks() -> list[str]:
    """The fenced code blocks of the README, in order."""
    return re.findall(r"^```[a-z]*\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def block_with(word: str) -> str:
    found = [b for b in blocks() if word in b]
    assert found, f"no README block contains {word!r}"
    return found[0]


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with the README's placeholders as real files: a 12-s song in four formats
    (and a 48-s one, A B C A B C, for the block that pins segment 2), ``mocap/`` (three
    shipped clips, one of them jump_turn) and ``clip.bvh``."""
    d = tmp_path_factory.mktemp("readme")
    rng = np.random.default_rng(6)
    for name, seconds, form in (("SONG", 12.0, "AB"), ("LONG", 48.0, "ABCABC")):
        drums, _ = drum_pattern(120.0, seconds, sr=22050, style="rock", rng=rng)
        chords, _, _, _ = phrase_piece(
            form, bpm=120.0, bars_per_phrase=round(seconds / 2 / len(form)),  # 2 s bars
            sr=22050, rng=rng, drums=False,
        )  # fmt: skip
        y = (0.6 * drums + 0.4 * chords[: drums.size]).astype(np.float32)
        sf.write(d / f"{name}.ogg", y, 22050, format="OGG", subtype="VORBIS")
    y, _ = sf.read(d / "SONG.ogg", dtype="float32")
    sf.write(d / "SONG.wav", y, 22050)
    sf.write(d / "SONG.flac", y, 22050)
    sf.write(d / "SONG.mp3", y, 22050, format="MP3")
    (d / "mocap").mkdir()
    for name in ("jump_turn.bvh.gz", "step_touch_clap_180bpm.bvh.gz", "arm_wave_120bpm.bvh.gz"):
        shutil.copy(ROOT / "assets" / "motions" / name, d / "mocap" / name)
    import gzip

    (d / "clip.bvh").write_bytes(gzip.decompress((d / "mocap" / "jump_turn.bvh.gz").read_bytes()))
    return d


def run_block(text: str, cwd: Path, *, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    script = "set -euo pipefail\n" + text.replace("~/mocap", "mocap")
    env = dict(
        os.environ,
        PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        PYTHONPATH=str(ROOT),
        DANCE_CACHE_DIR=str(cwd / "cache"),
    )
    env.pop("DISPLAY", None)
    return subprocess.run(
        ["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def test_the_analyze_block(home: Path) -> None:
    r = run_block(block_with("dance analyze SONG.ogg"), home)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (home / "out.json").stat().st_size > 0 and (home / "fig.png").stat().st_size > 0


def test_the_synth_block(home: Path) -> None:
    text = block_with("dance synth SONG.ogg -o dance.bvh")
    # ``dance db build assets/motions`` analyses the shipped library: kept as written
    text = text.replace("assets/motions", str(ROOT / "assets" / "motions"))
    r = run_block(text.replace("SONG.ogg", "LONG.ogg"), home)
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("dance.bvh", "d.bvh", "d.json", "d.png", "fig.png"):
        assert (home / name).stat().st_size > 0, name


def test_the_lines_of_the_streaming_block_that_need_no_device(home: Path) -> None:
    lines = [
        line
        for line in block_with("dance play SONG.ogg").splitlines()
        if "--fast" in line or line.startswith("dance render")
    ]
    assert len(lines) >= 3
    r = run_block("\n".join(lines).replace("dance render", "dance render --size 320x180"), home)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (home / "dance.mp4").stat().st_size > 0 and (home / "d.bvh").stat().st_size > 0


@pytest.mark.skipif(shutil.which("pulseaudio") is None, reason="pulseaudio is not installed")
def test_the_pulseaudio_block_as_pasted(home: Path) -> None:
    """It starts its daemon and waits for it, before ``pactl`` (it used to run first and
    get 'Connection refused'); the dancer listens to what ``paplay`` plays."""
    text = block_with("pulseaudio --daemonize=no")
    # the block leaves its daemon and dancer running, as a user's shell would: stop them
    text += "\nsleep 1; kill %3; wait %3 || true; kill %2 %1; wait || true\n"
    text = text.replace(
        "dance live --device pulse --headless --events -",
        "dance live --device pulse --headless --events ev.jsonl",
    )
    r = run_block(text, home, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Connection refused" not in r.stderr
    events = (home / "ev.jsonl").read_text().splitlines() if (home / "ev.jsonl").exists() else []
    assert any('"beat"' in e for e in events), r.stderr[-2000:]
