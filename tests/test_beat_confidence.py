"""How beat-like the audio is (issue 16): ``beat_confidence`` below the threshold for noise,
a tone and speech, above it for music; below it, ``dance synth`` stands the dancer still."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline.audio import load_audio
from offline.motion.bvh import read_bvh
from offline.music import analyze_signal
from offline.rhythm import BEAT_CONFIDENCE_MIN
from tests.cli_helpers import ROOT, run_dance

SR = 22050
MUSIC = ROOT.parent / "shared" / "data" / "music"


def _noises() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(16)
    n = SR * 20
    white = 0.1 * rng.standard_normal(n)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / SR)
    spec[1:] /= np.sqrt(f[1:])
    spec[0] = 0
    pink = np.fft.irfft(spec, n)
    pink *= 0.1 / pink.std()
    sine = 0.3 * np.sin(2 * np.pi * 440.0 * np.arange(n) / SR)
    return {"white": white, "pink": pink, "sine": sine}


@pytest.mark.parametrize(
    "name",
    [
        "white",
        "pink",
        "sine",
    ],
)
def test_noise_and_a_tone_have_no_beat(name: str) -> None:
    y = _noises()[name].astype(np.float32)
    a = analyze_signal(y, sr=SR)
    assert a.beat_confidence < BEAT_CONFIDENCE_MIN and not a.has_beat, a.beat_confidence


@pytest.mark.parametrize(("hz", "seconds"), [(440.0, 5.0), (220.3, 12.0), (1000.0, 30.0)])
def test_steady_tones_have_no_onsets(hz: float, seconds: float) -> None:
    """A steady tone of any pitch and length: no onsets (offline.rhythm.has_onsets), so no
    beat, where the pulse clarity of its normalised envelope alone reads 0.31-0.94 here."""
    t = np.arange(round(SR * seconds)) / SR
    y = (0.3 * np.sin(2 * np.pi * hz * t + 0.7)).astype(np.float32)
    a = analyze_signal(y, sr=SR)
    assert a.beat_confidence == 0.0 and not a.has_beat


@pytest.mark.parametrize("kind", ["white", "pink"])
def test_noise_through_a_vorbis_encoder_has_no_beat(kind: str, tmp_path: Path) -> None:
    """Noise of several seeds, written as OGG Vorbis and decoded: the period's
    autocorrelation alone read up to 0.21 on such noise (above the 0.18 it was judged by),
    where the period's and its double's read at most 0.15."""
    rng = np.random.default_rng(2006)
    n = SR * 20
    values = []
    for _ in range(4):
        y = rng.standard_normal(n)
        if kind == "pink":
            spec = np.fft.rfft(y)
            spec[1:] /= np.sqrt(np.fft.rfftfreq(n, 1 / SR)[1:])
            spec[0] = 0
            y = np.fft.irfft(spec, n)
        sf.write(tmp_path / "n.ogg", (0.1 * y / y.std()).astype(np.float32), SR)
        y, sr = load_audio(tmp_path / "n.ogg", sr=SR)
        values.append(analyze_signal(y, sr=sr).beat_confidence)
    assert max(values) < BEAT_CONFIDENCE_MIN, values


def _speech(tmp_path: Path) -> tuple[np.ndarray, int]:
    """A spoken paragraph (espeak-ng), decoded as the analysis decodes files."""
    text = (
        "A dancer listens to the music and moves with every beat she hears. This is speech, "
        "which has a rhythm of its own but no steady beat. Syllables come and go at their "
        "own pace, words run together, and pauses fall where the sentence ends. Nobody would "
        "dance to this, would they? Let us hope the program agrees, and stands still."
    )
    subprocess.run(["espeak-ng", "-w", str(tmp_path / "s.wav"), "-s", "160", text], check=True)
    return load_audio(tmp_path / "s.wav")


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_speech_has_no_beat(tmp_path: Path) -> None:
    y, sr = _speech(tmp_path)
    a = analyze_signal(y, sr=sr)
    assert a.beat_confidence < BEAT_CONFIDENCE_MIN, a.beat_confidence


def _pieces() -> list[Path]:
    return sorted((MUSIC / "beats").glob("*.ogg")) + sorted((MUSIC / "recordings").glob("*.ogg"))


@pytest.mark.skipif(not (MUSIC / "beats").is_dir(), reason="../shared/data/music is absent")
def test_music_has_a_beat() -> None:
    pieces = _pieces()
    assert len(pieces) >= 14
    low = {}
    for p in pieces:
        y, sr = load_audio(p)
        a = analyze_signal(y, sr=sr)
        if not a.has_beat:
            low[p.name] = a.beat_confidence
    assert not low, low


def test_synth_of_noise_warns_and_stands(tmp_path: Path) -> None:
    sf.write(tmp_path / "noise.wav", _noises()["white"].astype(np.float32), SR)
    r = run_dance("synth", "noise.wav", "-o", "d.bvh", "--report", "r.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "no steady beat found" in r.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["idle"] and report["beat_confidence"] < BEAT_CONFIDENCE_MIN
    m = read_bvh(tmp_path / "d.bvh")
    assert m.duration_s == pytest.approx(20.0, abs=0.05)
    speed = np.linalg.norm(np.diff(m.positions(), axis=0), axis=-1).mean(axis=1) * m.fps
    assert speed.max() < 0.05  # standing, breathing: no dance to noise
    r = run_dance("analyze", "noise.wav", "--json", "-", cwd=tmp_path)
    assert json.loads(r.stdout)["beat_confidence"] < BEAT_CONFIDENCE_MIN
    assert "no steady beat found" in r.stderr


# ---------------------------------------------------------------- the streaming path


def _judgements(y: np.ndarray, sr: int) -> list[bool]:
    """What the streaming analysis says about the beat, each half second once it can tell."""
    from realtime_dance.stream.analysis import StreamAnalyzer

    an = StreamAnalyzer(sr)
    y = np.asarray(y, dtype=np.float32)
    out = []
    for a in range(0, y.size, sr // 2):
        an.push(y[a : a + sr // 2])
        if an.steady is not None:
            out.append(bool(an.steady))
    return out


@pytest.mark.parametrize("name", ["white", "pink", "sine"])
def test_streaming_finds_no_steady_beat_in_noise(name: str) -> None:
    """Issue 16 (live too): once it can tell (about 10 s of sound), the running analysis
    says "no steady beat" for noise and a steady tone (no onsets: running tonal and
    percussive means 10x below any music measured), and keeps saying it."""
    said = _judgements(_noises()[name], SR)
    assert len(said) >= 15 and not any(said), said


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_streaming_finds_no_steady_beat_in_speech(tmp_path: Path) -> None:
    y, sr = _speech(tmp_path)
    said = _judgements(y, sr)
    assert said and not any(said), said


@pytest.mark.skipif(not (MUSIC / "beats").is_dir(), reason="../shared/data/music is absent")
def test_streaming_finds_a_steady_beat_in_music() -> None:
    """The pieces whose running pulse clarity comes nearest the threshold (quiet bars,
    an opening, rubato) are never judged unsteady."""
    pieces = [MUSIC / "beats" / f"{n}.ogg" for n in ("keep_on_rolling", "tttheme2")]
    pieces += sorted((MUSIC / "recordings").glob("*.ogg"))
    assert len(pieces) >= 6
    for p in pieces:
        y, sr = load_audio(p)
        said = _judgements(y, sr)
        assert len(said) >= 40 and all(said), (p.name, said.count(False))


def test_play_of_noise_settles_and_says_so(tmp_path: Path) -> None:
    """``dance play`` of noise: the dancer stands and breathes once the analysis can tell,
    the summary says why, and the events record the judgement."""
    rng = np.random.default_rng(16)
    sf.write(tmp_path / "noise.wav", (0.1 * rng.standard_normal(SR * 24)).astype(np.float32), SR)
    r = run_dance(
        "play", "noise.wav", "--fast", "--events", "ev.jsonl", "--bvh", "d.bvh", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    assert "no steady beat" in r.stdout + r.stderr
    events = [json.loads(line) for line in (tmp_path / "ev.jsonl").read_text().splitlines()]
    judged = [e for e in events if e["type"] == "steady"]
    assert [e["steady"] for e in judged] == [False], judged
    m = read_bvh(tmp_path / "d.bvh")
    speed = np.linalg.norm(np.diff(m.positions(), axis=0), axis=-1).mean(axis=1) * m.fps
    t = (np.arange(speed.size) + 0.5) / m.fps
    settled = judged[0]["t_s"] + 2.0  # two beats of the tracker's tempo, at most
    assert speed[t < judged[0]["t_s"]].max() > 0.1  # it danced before it could tell
    assert speed[t > settled].max() < 0.05  # then stood and breathed
