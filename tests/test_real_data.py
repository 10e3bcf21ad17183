"""The analysis on real music from ../shared/data (skipped where that folder is absent)."""

from __future__ import annotations

from pathlib import Path

import mir_eval
import numpy as np
import pytest

from offline.audio import load_audio
from offline.music import analyze_music
from realtime_dance.stream.analysis import StreamAnalyzer
from realtime_dance.stream.beats import MIN_LEAD_S

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "music"
BEATS = sorted((DATA / "beats").glob("*.ogg"))
RECORDINGS = sorted((DATA / "recordings").glob("*.ogg"))

pytestmark = pytest.mark.slow


def _scores(ref: np.ndarray, est: np.ndarray) -> tuple[float, float]:
    r, e = mir_eval.beat.trim_beats(ref), mir_eval.beat.trim_beats(np.asarray(est, float))
    return float(mir_eval.beat.f_measure(r, e)), float(mir_eval.beat.continuity(r, e)[3])


def _reference(path: Path) -> np.ndarray:
    return np.loadtxt(path.with_suffix(".beats"), comments="#")[:, 0]


def _need_beats() -> None:
    if len(BEATS) != 10:
        pytest.skip(f"needs the 10 annotated pieces in {DATA / 'beats'} (found {len(BEATS)})")


@pytest.fixture(scope="module")
def beat_scores() -> dict[str, tuple[float, float]]:
    _need_beats()
    return {p.stem: _scores(_reference(p), analyze_music(p).beats_s) for p in BEATS}


@pytest.fixture(scope="module")
def online_beats() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per piece, the streaming tracker's beats and their leads [s], fed the whole file."""
    _need_beats()
    out = {}
    for path in BEATS:
        y, sr = load_audio(path, sr=None)
        beats = StreamAnalyzer(sr).push(y)
        out[path.stem] = (
            np.array([b.t_s for b in beats]),
            np.array([b.t_s - b.emitted_at_s for b in beats]),
        )
    return out


def test_mean_beat_f_measure_on_real_music(beat_scores: dict[str, tuple[float, float]]) -> None:
    mean_f = np.mean([f for f, _ in beat_scores.values()])
    assert mean_f >= 0.95, beat_scores


def test_swung_pieces_are_tracked_at_the_annotated_tempo() -> None:
    """The two swung pieces: 140 and 135 BPM, not half of it (the swung eighths are no
    subdivision of the half-bar)."""
    _need_beats()
    for name in ("mosey_along_redfarn", "slow_neasy_redfarn"):
        path = DATA / "beats" / f"{name}.ogg"
        ref = _reference(path)
        a = analyze_music(path)
        assert a.tempo_bpm == pytest.approx(60 / np.median(np.diff(ref)), rel=0.02), name
        assert _scores(ref, a.beats_s)[0] >= 0.95, name


def test_online_beats_are_nearly_the_offline_ones(
    online_beats: dict[str, tuple[np.ndarray, np.ndarray]],
    beat_scores: dict[str, tuple[float, float]],
) -> None:
    """The streaming tracker, which sees no future, against the whole-file one."""
    online = {
        k: _scores(_reference(DATA / "beats" / f"{k}.ogg"), t)[0]
        for k, (t, _) in online_beats.items()
    }
    assert np.mean(list(online.values())) >= 0.95, online
    for name, f in online.items():
        assert f >= beat_scores[name][0] - 0.1, (name, f, beat_scores[name][0])


def test_online_beats_are_published_ahead(
    online_beats: dict[str, tuple[np.ndarray, np.ndarray]],
) -> None:
    for name, (_, lead) in online_beats.items():
        assert lead.min() >= MIN_LEAD_S - 1e-9, name


def test_every_piece_is_tracked_at_some_metrical_level(
    beat_scores: dict[str, tuple[float, float]],
) -> None:
    worst = min(beat_scores.items(), key=lambda kv: kv[1][1])
    assert worst[1][1] >= 0.8, worst


@pytest.mark.parametrize("path", RECORDINGS, ids=[p.stem[:24] for p in RECORDINGS])
def test_recordings_analyse(path: Path) -> None:
    a = analyze_music(path)
    assert 50 <= a.tempo_bpm <= 200
    assert a.beats_s.size >= a.duration_s * a.tempo_bpm / 60 * 0.8
    assert a.segments[0].start_s == 0.0 and a.segments[-1].end_s == pytest.approx(a.duration_s)
    assert all(np.isfinite(s.intensity) for s in a.segments)


def test_recordings_are_present() -> None:
    if not DATA.is_dir():
        pytest.skip(f"{DATA} is absent")
    assert len(RECORDINGS) == 4


def test_the_online_grid_does_not_walk_on_a_steady_recording() -> None:
    """Let's Go Fishin' after 105 s, where both trackers read 177 BPM: the online beats stay
    on the offline ones. Searched at local periods with no margin for the tempo's own, the
    online grid drifted 0.1 s early there (a quarter of a beat) in 20 s."""
    path = DATA / "recordings" / "Karissa_Hobbs_-_Lets_Go_Fishin.hq.ogg"
    if not path.is_file():
        pytest.skip(f"needs {path}")
    y, sr = load_audio(path, sr=None)
    y = y.mean(axis=1) if y.ndim > 1 else y
    online = np.array([b.t_s for b in StreamAnalyzer(sr).push(np.asarray(y, np.float32))])
    offline = analyze_music(path).beats_s
    period = float(np.median(np.diff(offline)))
    late = online[(online > 105.0) & (online < offline[-1])]
    assert late.size > 40
    assert 60.0 / np.median(np.diff(late)) == pytest.approx(177, rel=0.03)
    offsets = late - offline[np.abs(late[:, None] - offline[None, :]).argmin(axis=1)]
    assert np.abs(np.median(offsets)) / period < 0.08
    assert np.percentile(np.abs(offsets), 90) < 0.035  # [s]
