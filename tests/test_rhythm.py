"""Rhythm (§5.3, Eq. 17-19) on synthetic signals with known answers."""

from __future__ import annotations

from contextlib import nullcontext

import mir_eval
import numpy as np
import pytest

from offline import rhythm as R
from offline.cqt import cqt, hop_length_for
from offline.errors import ParameterError
from offline.signals import click_track, drum_pattern, swung_band

SR = 22050
HOP = hop_length_for(SR)
FPS = SR / HOP
TEMPI = [60, 75, 90, 105, 120, 140, 160, 180]


def _track(y: np.ndarray) -> tuple[float, np.ndarray]:
    X = cqt(y, sr=SR, hop_length=HOP)
    D = R.onset_envelope(X, R.percussive_flux(y, sr=SR, hop_length=HOP))
    return R.track_beats(D, fps=FPS)


def _f_measure(ref_s: np.ndarray, est_s: np.ndarray) -> float:
    return float(
        mir_eval.beat.f_measure(mir_eval.beat.trim_beats(ref_s), mir_eval.beat.trim_beats(est_s))
    )


def test_onset_component_is_eq_17_18_by_hand() -> None:
    X = np.zeros((5, 3), dtype=np.float32)
    X[1] = [1.0, 0.0, 0.0]  # PrevPow for frame 2 is the max over k-1, k, k+1 of frame 1
    X[2] = [2.0, 3.0, 0.5]
    X[3] = [4.0, 2.5, 0.5]
    d = R.onset_components(X)
    # frame 2, bin 0: min(2, 4) >= PrevPow = max(1, 0) -> max(2, 4) - 1 = 3
    assert d[2, 0] == pytest.approx(3.0)
    # frame 2, bin 1: min(3, 2.5) >= max(0, 1, 0) = 1 -> 3 - 1 = 2
    assert d[2, 1] == pytest.approx(2.0)
    # frame 2, bin 2: min(0.5, 0.5) < PrevPow = max(0, 0) = 0? no: 0.5 >= 0 -> 0.5
    assert d[2, 2] == pytest.approx(0.5)
    # frame 3, bin 0: PrevPow = max(2, 3) = 3; min(4, 0) < 3 -> 0
    assert d[3, 0] == 0.0
    # the first and last frames have no neighbour in time
    assert not d[0].any() and not d[-1].any()


def test_a_steady_tone_has_no_onsets_after_it_starts() -> None:
    t = np.arange(2 * SR) / SR
    tone = (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
    y = np.concatenate([np.zeros(SR, np.float32), tone, np.zeros(SR, np.float32)])
    D = R.tonal_onset(cqt(y, sr=SR))
    attack = D[int(0.8 * FPS) : int(1.2 * FPS)].max()
    steady = D[int(1.3 * FPS) : int(2.7 * FPS)].max()
    # what is left is window leakage far below the note, lifted by the log compression
    assert steady < 0.1 * attack


@pytest.mark.parametrize("bpm", TEMPI)
def test_click_track_tempo_and_beats(bpm: float) -> None:
    phase_s = float(np.random.default_rng(bpm).uniform(0, 60 / bpm))
    y, beats_s = click_track(bpm, 30.0, sr=SR, phase_s=phase_s)
    tempo, est = _track(y)
    assert tempo == pytest.approx(bpm, rel=0.02)
    assert _f_measure(beats_s, est) >= 0.95


@pytest.mark.parametrize("style", ["rock", "four", "shuffle"])
@pytest.mark.parametrize("bpm", TEMPI)
def test_drum_pattern_tempo_and_beats(style: str, bpm: float) -> None:
    rng = np.random.default_rng(bpm)
    phase_s = float(rng.uniform(0, 60 / bpm))
    y, beats_s = drum_pattern(bpm, 30.0, sr=SR, phase_s=phase_s, style=style, rng=rng)
    tempo, est = _track(y)
    assert tempo == pytest.approx(bpm, rel=0.02)
    assert _f_measure(beats_s, est) >= 0.95


@pytest.mark.parametrize("bpm", [90, 120, 160])
def test_half_time_feel_is_tracked_at_some_metrical_level(bpm: float) -> None:
    """Kick on 1, snare on 3: listeners tap either level; the beats must still be on it."""
    rng = np.random.default_rng(bpm)
    y, beats_s = drum_pattern(bpm, 30.0, sr=SR, style="half", rng=rng)
    tempo, est = _track(y)
    ratio = tempo / bpm
    assert min(abs(ratio - r) for r in (0.5, 1.0, 2.0)) < 0.02
    amlt = mir_eval.beat.continuity(
        mir_eval.beat.trim_beats(beats_s), mir_eval.beat.trim_beats(est)
    )[3]
    assert amlt >= 0.9


def test_tempo_guard_prefers_the_beat_over_its_subdivision() -> None:
    """Eighth-note hats at 60 BPM must not read as 120, nor a 180 BPM metronome as 90."""
    rng = np.random.default_rng(1)
    y, _ = drum_pattern(60, 30.0, sr=SR, style="rock", rng=rng)
    assert _track(y)[0] == pytest.approx(60, rel=0.02)
    y, _ = click_track(180, 30.0, sr=SR)
    assert _track(y)[0] == pytest.approx(180, rel=0.02)


def test_without_the_guard_the_prior_alone_gets_these_wrong() -> None:
    """The test above can fail: the 120 BPM prior by itself picks the other level."""
    rng = np.random.default_rng(1)
    y, _ = drum_pattern(60, 30.0, sr=SR, style="rock", rng=rng)
    X = cqt(y, sr=SR)
    D = R.onset_envelope(X, R.percussive_flux(y, sr=SR, hop_length=HOP))
    x = R._normalised_envelope(D, FPS)
    alternation, _ = R.pulse_contrast(x, 60 * FPS / 120)
    assert alternation < R.ALTERNATION_SLOWER  # at 120 every other pulse is a hat alone


SWUNG = [(90, 0.67), (120, 0.58), (135, 0.64), (160, 0.62), (160, 0.70)]


@pytest.mark.parametrize(("bpm", "swing"), SWUNG)
def test_swung_eighths_are_tracked_on_the_beat_at_the_notated_tempo(
    bpm: float, swing: float
) -> None:
    """Swung eighths louder than the beat: not half or double time, not a third early."""
    y, beats_s = swung_band(bpm, 30.0, sr=SR, swing=swing, rng=np.random.default_rng(bpm))
    tempo, est = _track(y)
    assert tempo == pytest.approx(bpm, rel=0.02)
    assert _f_measure(beats_s, est) >= 0.9


def test_swing_is_found_where_it_is_and_only_there() -> None:
    """:func:`swing_of` on the beat grid of swung and straight pieces of one tempo."""
    fps, period = FPS, 60 * FPS / 120
    y, _ = swung_band(120, 30.0, sr=SR, swing=0.65, rng=np.random.default_rng(2))
    X = cqt(y, sr=SR, hop_length=HOP)
    x = R._normalised_envelope(
        R.onset_envelope(X, R.percussive_flux(y, sr=SR, hop_length=HOP)), fps
    )
    est = R.estimate_tempo(
        R.onset_envelope(X, R.percussive_flux(y, sr=SR, hop_length=HOP)), fps=fps
    )
    assert est.swing == pytest.approx(0.65, abs=0.04)
    _, phase = R._comb_score(x, period)
    assert R.swing_of(x, period, phase) is not None
    # its half bar is no swung beat (the next beat sits at 0.5), nor is its eighth grid
    _, phase2 = R._comb_score(x, 2 * period)
    assert R.swing_of(x, 2 * period, phase2) is None
    for style in ("rock", "four", "half"):
        y, _ = drum_pattern(120, 30.0, sr=SR, style=style, rng=np.random.default_rng(3))
        X = cqt(y, sr=SR, hop_length=HOP)
        D = R.onset_envelope(X, R.percussive_flux(y, sr=SR, hop_length=HOP))
        assert R.estimate_tempo(D, fps=fps).swing is None, style


def test_swing_support_moves_the_beat_off_a_louder_eighth() -> None:
    """An envelope whose swung eighths are the louder onsets: without the eighth's support
    in the beat's salience the DP follows the eighths, a third of a beat early."""
    period, swing = 60 * FPS / 120, 0.66
    n = round(30 * FPS)
    D = np.zeros(n)
    beats = np.arange(0.0, n - period, period)
    D[np.round(beats).astype(int)] = 1.0
    D[np.round(beats + swing * period).astype(int)] = 1.6
    est = R.estimate_tempo(D, fps=FPS)
    assert est.bpm == pytest.approx(120, rel=0.01)
    assert est.swing == pytest.approx(swing, abs=0.03)
    with_support = R.track_beats_frames(D, est, fps=FPS) / FPS
    straight = R.TempoEstimate(est.period_frames, est.phase_frames, est.bpm, None)
    without = R.track_beats_frames(D, straight, fps=FPS) / FPS
    assert _f_measure(beats / FPS, with_support) >= 0.95
    assert _f_measure(beats / FPS, without) < 0.1


def test_beats_stop_where_the_music_stops() -> None:
    y, beats_s = click_track(120, 20.0, sr=SR)
    y = np.concatenate([np.zeros(3 * SR, np.float32), y, np.zeros(6 * SR, np.float32)])
    _, est = _track(y)
    assert est[0] > 3.0 - 0.5 and est[-1] < 23.0 + 0.5
    assert _f_measure(beats_s + 3.0, est) >= 0.95


def test_tracker_follows_slow_tempo_drift() -> None:
    """A click track that speeds up from 110 to 122 BPM over 40 s: no grid fits it."""
    beats = [0.5]
    while beats[-1] < 40:
        bpm = 110 + 12 * beats[-1] / 40
        beats.append(beats[-1] + 60 / bpm)
    beats_s = np.array(beats[:-1])
    y = np.zeros(int(41 * SR), dtype=np.float32)
    ref, _ = click_track(120, 0.05, sr=SR)
    for b in beats_s:
        i = round(b * SR)
        y[i : i + ref.size] += ref[: y.size - i]
    _, est = _track(y)
    assert _f_measure(beats_s, est) >= 0.95


def test_rhythm_feature_is_an_impulse_train() -> None:
    f = R.rhythm_feature(np.array([0.0, 0.5, 1.0, 99.0]), 120, fps=100.0)
    assert f.sum() == 3 and f[0] == f[50] == f[100] == 1


@pytest.mark.parametrize(
    ("n_frames", "fps", "expectation"),
    [
        (3000, FPS, nullcontext()),
        (50, FPS, pytest.raises(ParameterError, match="frames")),
        (3000, 0.0, pytest.raises(ParameterError, match="fps=0")),
    ],
)
def test_estimate_tempo_input_checks(n_frames: int, fps: float, expectation) -> None:  # type: ignore[no-untyped-def]
    D = np.zeros(n_frames)
    D[::50] = 1.0
    with expectation:
        R.estimate_tempo(D, fps=fps)


def test_no_onsets_is_an_error_not_a_tempo() -> None:
    with pytest.raises(ParameterError, match="no clear onsets"):
        R.estimate_tempo(np.zeros(3000), fps=FPS)
