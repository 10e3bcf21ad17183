"""The synthetic signals carry the answers they claim: beat grids, onsets, phrase boundaries."""

from __future__ import annotations

import itertools
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from offline import signals
from offline.errors import ParameterError

SR = 22050
ONSET_TOLERANCE_S = 0.015
MUSIC_DIR = Path(__file__).resolve().parents[1] / "assets" / "music"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20060904)


def energy_envelope(y: np.ndarray, *, sr: int, window_s: float = 0.005) -> np.ndarray:
    """Mean of y^2 over a centred ``window_s`` window, one value per sample."""
    k = max(1, round(window_s * sr))
    return np.convolve(y.astype(np.float64) ** 2, np.ones(k) / k, mode="same")


def peak_errors_s(env: np.ndarray, times_s: np.ndarray, *, sr: int, half_s: float) -> np.ndarray:
    """For each time, (argmax of env within +-half_s) - time [s]."""
    errors = []
    for t_s in times_s:
        lo, hi = max(0, round((t_s - half_s) * sr)), round((t_s + half_s) * sr)
        errors.append((lo + int(np.argmax(env[lo:hi]))) / sr - t_s)
    return np.asarray(errors)


def lowpass(y: np.ndarray, *, sr: int, cutoff_hz: float) -> np.ndarray:
    spectrum = np.fft.rfft(y.astype(np.float64))
    spectrum[np.fft.rfftfreq(len(y), 1.0 / sr) > cutoff_hz] = 0.0
    return np.fft.irfft(spectrum, len(y))


def chroma(y: np.ndarray, *, sr: int) -> np.ndarray:
    """Energy per pitch class of the spectrum between C3 and C6 (12 values)."""
    power = np.abs(np.fft.rfft(y.astype(np.float64))) ** 2
    freqs = np.fft.rfftfreq(len(y), 1.0 / sr)
    keep = (freqs >= signals.midi_to_hz(signals.MIDI_C3 - 0.5)) & (
        freqs <= signals.midi_to_hz(signals.MIDI_C6 + 0.5)
    )
    pitch_class = np.round(12 * np.log2(freqs[keep] / 440.0) + 69).astype(int) % 12
    return np.bincount(pitch_class, weights=power[keep], minlength=12)


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def harmonic_similarity(x: np.ndarray, y: np.ndarray, *, sr: int, n_parts: int = 4) -> float:
    """Mean chroma cosine of corresponding quarters of two phrases (one chord each)."""
    parts = zip(np.array_split(x, n_parts), np.array_split(y, n_parts), strict=True)
    return float(np.mean([cosine(chroma(a, sr=sr), chroma(b, sr=sr)) for a, b in parts]))


@pytest.mark.parametrize(
    ("bpm", "duration_s", "phase_s"),
    [(120.0, 10.0, 0.0), (97.0, 7.3, 0.21), (174.0, 5.0, 0.05), (60.0, 4.0, 0.999)],
)
def test_beat_grids_have_the_tempo_and_count(
    bpm: float, duration_s: float, phase_s: float, rng: np.random.Generator
) -> None:
    _, clicks = signals.click_track(bpm, duration_s, sr=SR, phase_s=phase_s)
    _, drums = signals.drum_pattern(bpm, duration_s, sr=SR, phase_s=phase_s, rng=rng)
    for beats_s in (clicks, drums):
        assert abs(len(beats_s) - duration_s * bpm / 60.0) <= 1
        assert beats_s[0] == pytest.approx(phase_s)
        np.testing.assert_allclose(np.diff(beats_s), 60.0 / bpm, atol=1e-9)
        assert beats_s[-1] < duration_s <= beats_s[-1] + 60.0 / bpm


def test_click_energy_peaks_on_every_beat() -> None:
    bpm = 132.0
    y, beats_s = signals.click_track(bpm, 8.0, sr=SR, phase_s=0.137)
    assert y.dtype == np.float32
    assert y.shape == (round(8.0 * SR),)
    assert np.max(np.abs(y)) == pytest.approx(signals.PEAK, abs=1e-6)
    errors = peak_errors_s(energy_envelope(y, sr=SR), beats_s, sr=SR, half_s=30.0 / bpm)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S
    # Between clicks it is silent: nothing sounds a quarter of a beat before a beat.
    between = np.round((beats_s[1:] - 15.0 / bpm) * SR).astype(int)
    assert np.max(np.abs(y[between])) == 0.0


def test_a_wandering_tempo_moves_every_click_with_its_beat() -> None:
    """+-5 % over 10 s: the clicks sound where the warped beats say, the intervals swing
    by the depth, and the bad arguments are refused."""
    y, beats_s = signals.click_track(120.0, 30.0, sr=SR, phase_s=0.1)
    out, warped_s = signals.wander_tempo(y, beats_s, sr=SR, depth=0.05, cycle_s=10.0)
    assert out.dtype == np.float32 and warped_s.size >= beats_s.size - 2
    errors = peak_errors_s(energy_envelope(out, sr=SR), warped_s, sr=SR, half_s=0.2)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S
    intervals = np.diff(warped_s)
    assert intervals.max() / 0.5 == pytest.approx(1 / 0.95, abs=0.01)
    assert intervals.min() / 0.5 == pytest.approx(1 / 1.05, abs=0.01)
    flat, same_s = signals.wander_tempo(y, beats_s, sr=SR, depth=0.0, cycle_s=10.0)
    np.testing.assert_allclose(same_s, beats_s[: same_s.size])
    np.testing.assert_allclose(flat, y[: flat.size], atol=1e-6)
    with pytest.raises(ParameterError):
        signals.wander_tempo(y, beats_s, sr=SR, depth=0.6, cycle_s=10.0)
    with pytest.raises(ParameterError):
        signals.wander_tempo(y[:, None], beats_s, sr=SR, depth=0.1, cycle_s=10.0)


@pytest.mark.parametrize("style", sorted(signals.DRUM_STYLES))
def test_drum_energy_peaks_on_the_kicks(style: str, rng: np.random.Generator) -> None:
    bpm = 110.0
    y, beats_s = signals.drum_pattern(bpm, 9.0, sr=SR, phase_s=0.1, style=style, rng=rng)
    assert y.dtype == np.float32
    assert np.max(np.abs(y)) <= signals.PEAK + 1e-6
    kick_beats = {int(b) for b in signals.DRUM_STYLES[style]["kick"]}
    is_kick = np.isin(np.arange(len(beats_s)) % signals.BEATS_PER_BAR, list(kick_beats))
    kicks_s = beats_s[is_kick]
    errors = peak_errors_s(energy_envelope(y, sr=SR), kicks_s, sr=SR, half_s=15.0 / bpm)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S
    # Below 120 Hz only the kick sounds: beats without one are far quieter there.
    low = energy_envelope(lowpass(y, sr=SR, cutoff_hz=120.0), sr=SR, window_s=0.1)
    after = np.round((beats_s + 0.05) * SR).astype(int)  # centre of the 100 ms after each beat
    if not is_kick.all():
        assert np.max(low[after[~is_kick]]) < 0.1 * np.min(low[after[is_kick]])


def test_drums_are_seeded_and_humanised() -> None:
    def make(seed: int) -> np.ndarray:
        return signals.drum_pattern(120.0, 4.0, sr=SR, rng=np.random.default_rng(seed))[0]

    np.testing.assert_array_equal(make(1), make(1))
    assert not np.array_equal(make(1), make(2))
    # Humanisation moves hits by at most MAX_JITTER_S: kick peaks of two seeds stay close.
    beats_s = np.arange(0.0, 4.0, 1.0)  # beats 1 and 3 of each bar at 120 BPM
    e1 = peak_errors_s(energy_envelope(make(1), sr=SR), beats_s, sr=SR, half_s=0.1)
    e2 = peak_errors_s(energy_envelope(make(2), sr=SR), beats_s, sr=SR, half_s=0.1)
    assert np.max(np.abs(e1 - e2)) <= 2 * signals.MAX_JITTER_S + 0.002


@pytest.mark.parametrize(
    ("form", "bpm", "bars"), [("ABAB", 120.0, 4), ("AABA", 97.0, 2), ("ABAC", 140.0, 4)]
)
def test_phrase_piece_repeats_exactly_at_known_boundaries(
    form: str, bpm: float, bars: int, rng: np.random.Generator
) -> None:
    y, beats_s, boundaries_s, labels = signals.phrase_piece(
        form, bpm=bpm, bars_per_phrase=bars, sr=SR, rng=rng
    )
    phrase_s = bars * 4 * 60.0 / bpm
    assert labels == list(form)
    # Phrases are a whole number of samples, so boundary k may drift k/2 samples off the ideal.
    drift_s = 0.5 * len(form) / SR
    np.testing.assert_allclose(boundaries_s, np.arange(len(form) + 1) * phrase_s, atol=drift_s)
    assert len(y) == round(boundaries_s[-1] * SR)
    assert len(beats_s) == len(form) * bars * 4
    np.testing.assert_allclose(np.diff(beats_s), 60.0 / bpm, atol=1.0 / SR)
    assert np.max(np.abs(y)) == pytest.approx(signals.PEAK, abs=1e-6)

    starts = np.round(boundaries_s * SR).astype(int)
    pieces = [y[a:b] for a, b in itertools.pairwise(starts)]
    by_label: dict[str, list[np.ndarray]] = {}
    for label, piece in zip(labels, pieces, strict=True):
        by_label.setdefault(label, []).append(piece)
    for same in by_label.values():
        for other in same[1:]:
            np.testing.assert_array_equal(same[0], other)
    firsts = [same[0] for same in by_label.values()]
    for i in range(len(firsts)):
        for j in range(i + 1, len(firsts)):
            assert harmonic_similarity(firsts[i], firsts[j], sr=SR) < 0.5


def test_phrase_piece_is_seeded(rng: np.random.Generator) -> None:
    def make(seed: int) -> np.ndarray:
        return signals.phrase_piece(
            "AB", bars_per_phrase=1, sr=SR, rng=np.random.default_rng(seed)
        )[0]

    np.testing.assert_array_equal(make(5), make(5))
    assert not np.array_equal(make(5), make(6))


def test_render_phrase_fills_the_bars_without_edge_clicks(rng: np.random.Generator) -> None:
    chords, melody = signals.PHRASES["B"]
    y = signals.render_phrase(chords, melody, bpm=100.0, sr=SR, bars=2, rng=rng)
    assert y.shape == (round(2 * 4 * 0.6 * SR),)
    assert y.dtype == np.float32
    assert y[0] == 0.0
    assert np.max(np.abs(y[-8:])) < 1e-3


def test_demo_song_is_stereo_music_on_a_120_bpm_grid() -> None:
    sr = 8000  # the song's content does not depend on the rate; low keeps the test fast
    y, beats_s = signals.demo_song(sr=sr, seed=3)
    assert y.dtype == np.float32
    assert y.ndim == 2 and y.shape[1] == 2
    assert 32.0 <= len(y) / sr <= 40.0
    assert np.max(np.abs(y)) == pytest.approx(signals.PEAK, abs=1e-6)
    np.testing.assert_allclose(np.diff(beats_s), 0.5)
    assert beats_s[0] == 0.0 and beats_s[-1] < len(y) / sr
    left, right = y[:, 0].astype(np.float64), y[:, 1].astype(np.float64)
    assert 0.5 < np.corrcoef(left, right)[0, 1] < 0.999  # spread, not two mono copies
    assert np.max(np.abs(y[-10:])) < 1e-3


def test_committed_demo_matches_its_beat_file() -> None:
    beats_path, ogg_path = MUSIC_DIR / "demo.beats", MUSIC_DIR / "demo.ogg"
    if not ogg_path.exists():
        pytest.skip(f"{ogg_path} not generated (python scripts/make_demo_music.py)")
    table = np.loadtxt(beats_path, comments="#", ndmin=2)
    info = sf.info(str(ogg_path))
    assert info.channels == 2
    np.testing.assert_allclose(np.diff(table[:, 0]), 0.5, atol=1e-4)
    np.testing.assert_array_equal(table[:, 1], (np.arange(len(table)) % 4 == 0).astype(float))
    assert table[-1, 0] < info.duration <= table[-1, 0] + 4.0
    assert ogg_path.stat().st_size < 600 * 1024


def _click(**kw: float) -> None:
    signals.click_track(**{"bpm": 120.0, "duration_s": 2.0, **kw})  # type: ignore[arg-type]


def _drums(**kw: float) -> None:
    signals.drum_pattern(120.0, 2.0, rng=np.random.default_rng(), **kw)  # type: ignore[arg-type]


def _swung(**kw: float) -> None:
    args = {"bpm": 120.0, "duration_s": 2.0, "sr": 8000, **kw}
    signals.swung_band(**args, rng=np.random.default_rng())  # type: ignore[arg-type]


def _intro(**kw: float) -> None:
    args = {"bpm": 120.0, "intro_beats": 4, "band_beats": 4, "sr": 8000, **kw}
    signals.offbeat_intro(**args, rng=np.random.default_rng())  # type: ignore[arg-type]


def _break(**kw: float) -> None:
    args = {"bpm": 120.0, "before_beats": 4, "break_beats": 2, "after_beats": 4, "sr": 8000}
    signals.break_with_pickup(**{**args, **kw}, rng=np.random.default_rng())  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("call", "expectation"),
    [
        (lambda: _click(), nullcontext()),
        (lambda: _click(bpm=0.0), pytest.raises(ParameterError, match=r"bpm=0\.0")),
        (lambda: _click(bpm=float("nan")), pytest.raises(ParameterError, match="bpm")),
        (lambda: _click(duration_s=0.0), pytest.raises(ParameterError, match="duration_s")),
        (lambda: _click(phase_s=2.0), pytest.raises(ParameterError, match="phase_s")),
        (lambda: _click(phase_s=-0.1), pytest.raises(ParameterError, match="phase_s")),
        (lambda: _click(click_hz=11025.0), pytest.raises(ParameterError, match="click_hz")),
        (lambda: _click(sr=4000), pytest.raises(ParameterError, match="sr=4000")),
        (
            lambda: signals.drum_pattern(120.0, 2.0, style="waltz", rng=np.random.default_rng()),
            pytest.raises(ParameterError, match="style='waltz'"),
        ),
        (
            lambda: signals.phrase_piece("AXA", rng=np.random.default_rng()),
            pytest.raises(ParameterError, match="form='AXA'"),
        ),
        (
            lambda: signals.phrase_piece("", rng=np.random.default_rng()),
            pytest.raises(ParameterError, match="form"),
        ),
        (
            lambda: signals.phrase_piece(bars_per_phrase=0, rng=np.random.default_rng()),
            pytest.raises(ParameterError, match="bars_per_phrase=0"),
        ),
        (
            lambda: signals.render_phrase(
                [[60]], [(60, 0.0)], bpm=120.0, sr=SR, bars=1, rng=np.random.default_rng()
            ),
            pytest.raises(ParameterError, match="melody"),
        ),
        (lambda: _drums(swing=0.75), nullcontext()),
        (lambda: _drums(swing=0.45), pytest.raises(ParameterError, match=r"swing=0\.45")),
        (lambda: _drums(swing=0.8), pytest.raises(ParameterError, match=r"swing=0\.8")),
        (lambda: _drums(swing=float("nan")), pytest.raises(ParameterError, match="swing")),
        (lambda: _swung(), nullcontext()),
        (lambda: _swung(swing=0.4), pytest.raises(ParameterError, match=r"swing=0\.4")),
        (lambda: _swung(offbeat_accent=0.0), pytest.raises(ParameterError, match="offbeat_acc")),
        (lambda: _swung(duration_s=0.0), pytest.raises(ParameterError, match="duration_s")),
        (lambda: _swung(bpm=400.0), pytest.raises(ParameterError, match=r"bpm=400\.0")),
        (lambda: _swung(sr=4000), pytest.raises(ParameterError, match="sr=4000")),
        (lambda: _intro(), nullcontext()),
        (lambda: _intro(intro_beats=0), pytest.raises(ParameterError, match="intro_beats=0")),
        (lambda: _intro(band_beats=2.5), pytest.raises(ParameterError, match=r"band_beats=2\.5")),
        (lambda: _intro(bpm=20.0), pytest.raises(ParameterError, match="bpm")),
        (lambda: _break(), nullcontext()),
        (lambda: _break(break_beats=0), pytest.raises(ParameterError, match="break_beats=0")),
        (lambda: _break(before_beats=-1), pytest.raises(ParameterError, match="before_beats")),
        (lambda: _break(after_beats=1.5), pytest.raises(ParameterError, match="after_beats")),
        (lambda: _break(sr=100), pytest.raises(ParameterError, match="sr=100")),
    ],
)
def test_bad_input_is_refused(call, expectation: AbstractContextManager[object]) -> None:
    with expectation:
        call()


# --------------------------------------------------------------------------- swing and hard cases


def highpass(y: np.ndarray, *, sr: int, cutoff_hz: float) -> np.ndarray:
    spectrum = np.fft.rfft(y.astype(np.float64))
    spectrum[np.fft.rfftfreq(len(y), 1.0 / sr) < cutoff_hz] = 0.0
    return np.fft.irfft(spectrum, len(y))


def rise(y: np.ndarray, *, sr: int, window_s: float = 0.005) -> np.ndarray:
    """Onset strength: the half-wave rectified slope of the energy envelope, per sample."""
    return np.maximum(np.diff(energy_envelope(y, sr=sr, window_s=window_s), prepend=0.0), 0.0)


def argmax_s(x: np.ndarray, lo_s: float, hi_s: float, *, sr: int) -> float:
    """Time of the largest value of ``x`` within [lo_s, hi_s) [s]."""
    lo, hi = max(0, round(lo_s * sr)), min(len(x), round(hi_s * sr))
    return (lo + int(np.argmax(x[lo:hi]))) / sr


def peak_in(x: np.ndarray, lo_s: float, hi_s: float, *, sr: int) -> float:
    lo, hi = max(0, round(lo_s * sr)), min(len(x), round(hi_s * sr))
    return float(np.max(x[lo:hi]))


@pytest.mark.parametrize(("bpm", "swing"), [(60.0, 0.62), (120.0, 2 / 3), (200.0, 0.75)])
def test_drum_swing_moves_the_offbeat_eighths(
    bpm: float, swing: float, rng: np.random.Generator
) -> None:
    y, beats_s = signals.drum_pattern(bpm, 8.0, sr=SR, style="rock", swing=swing, rng=rng)
    beat_s = 60.0 / bpm
    hats = rise(highpass(y, sr=SR, cutoff_hz=6000.0), sr=SR)
    # Between two beats the only hat is the swung eighth; straight it would be at 0.5 beat,
    # which is 36-120 ms away from k + swing at these tempi (3x the tolerance or more).
    found = np.array(
        [argmax_s(hats, t + 0.3 * beat_s, t + 0.9 * beat_s, sr=SR) for t in beats_s[:-1]]
    )
    errors = found - (beats_s[:-1] + swing * beat_s)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S


def test_straight_swing_is_the_unswung_signal() -> None:
    def make(**kw: object) -> np.ndarray:
        return signals.drum_pattern(100.0, 5.0, sr=SR, rng=np.random.default_rng(11), **kw)[0]  # type: ignore[arg-type]

    np.testing.assert_array_equal(make(), make(swing=0.5))
    assert not np.array_equal(make(), make(swing=0.6))
    # 'shuffle' has no onset on the straight "and": swing leaves it alone
    np.testing.assert_array_equal(make(style="shuffle"), make(style="shuffle", swing=0.7))


@pytest.mark.parametrize(
    ("bpm", "swing"), [(60.0, 0.58), (90.0, 0.62), (120.0, 2 / 3), (160.0, 0.7), (200.0, 0.75)]
)
def test_swung_band_plays_its_eighths_at_the_swing_fraction(
    bpm: float, swing: float, rng: np.random.Generator
) -> None:
    y, beats_s = signals.swung_band(bpm, 12.0, sr=SR, swing=swing, rng=rng)
    beat_s = 60.0 / bpm
    assert y.dtype == np.float32 and y.shape == (round(12.0 * SR),)
    assert np.max(np.abs(y)) == pytest.approx(signals.PEAK, abs=1e-6)
    np.testing.assert_allclose(np.diff(beats_s), beat_s, atol=1e-9)
    assert beats_s[0] == 0.0
    # The ride (above 6 kHz) between two beats peaks on the swung eighth, not on the
    # straight one (40-80 ms away at these tempi and ratios: more than the largest error)
    ride = energy_envelope(highpass(y, sr=SR, cutoff_hz=6000.0), sr=SR, window_s=0.01)
    found = np.array(
        [argmax_s(ride, t + 0.3 * beat_s, t + 0.9 * beat_s, sr=SR) for t in beats_s[:-1]]
    )
    errors = np.abs(found - (beats_s[:-1] + swing * beat_s))
    # a noise burst's energy peaks a few ms after its onset, up to ~20 ms when the noise
    # happens to swell: the median is tight, the worst case looser
    assert np.median(errors) <= 0.010 and np.max(errors) <= 0.025
    # ... and on every beat (the window stops short of the louder swung eighth before it)
    on_beat = np.array(
        [argmax_s(ride, t - 0.1 * beat_s, t + 0.15 * beat_s, sr=SR) for t in beats_s[1:]]
    )
    errors = np.abs(on_beat - beats_s[1:])
    assert np.median(errors) <= 0.010 and np.max(errors) <= 0.025
    # The comping chords (500-3000 Hz) start on the swung eighths of beats 2 and 4
    mid = energy_envelope(
        highpass(lowpass(y, sr=SR, cutoff_hz=3000.0), sr=SR, cutoff_hz=500.0), sr=SR
    )
    stabs_s = beats_s[1::2] + swing * beat_s
    stabs_s = stabs_s[stabs_s < 12.0 - 0.05]
    after = np.array([peak_in(mid, t, t + 0.04, sr=SR) for t in stabs_s])
    before = np.array([peak_in(mid, t - 0.1 * beat_s - 0.01, t - 0.01, sr=SR) for t in stabs_s])
    assert np.min(after / before) > 5.0


@pytest.mark.parametrize(("accent", "louder"), [(1.3, True), (1.6, True), (0.7, False)])
def test_swung_band_accents_the_offbeat_ride(
    accent: float, louder: bool, rng: np.random.Generator
) -> None:
    bpm, swing = 120.0, 2 / 3
    y, beats_s = signals.swung_band(bpm, 16.0, sr=SR, swing=swing, offbeat_accent=accent, rng=rng)
    ride = energy_envelope(highpass(y, sr=SR, cutoff_hz=7000.0), sr=SR)
    # beats 1 and 3 (kick, whose click is 2 ms long) against the swung eighths after them
    # (ride only): the snare of 2 and 4 would add its noise to the beat
    odd = beats_s[(np.arange(len(beats_s)) % 2 == 0)][:-1]
    on = np.median([peak_in(ride, t - 0.01, t + 0.02, sr=SR) for t in odd])
    off_s = odd + swing * 60.0 / bpm
    off = np.median([peak_in(ride, t - 0.01, t + 0.02, sr=SR) for t in off_s])
    ratio = off / on  # an energy ratio: about accent ** 2
    assert (ratio > 1.3) if louder else (ratio < 0.8)


@pytest.mark.parametrize("bpm", [60.0, 128.0, 200.0])
def test_offbeat_intro_moves_from_the_offbeat_to_the_beat(
    bpm: float, rng: np.random.Generator
) -> None:
    intro, band = 8, 16
    y, beats_s, band_start_s = signals.offbeat_intro(
        bpm, intro_beats=intro, band_beats=band, sr=SR, rng=rng
    )
    beat_s = 60.0 / bpm
    assert y.dtype == np.float32 and len(y) == round((intro + band) * beat_s * SR)
    np.testing.assert_allclose(beats_s, np.arange(intro + band) * beat_s)
    assert band_start_s == pytest.approx(intro * beat_s)
    env = energy_envelope(y, sr=SR)

    def around(times: np.ndarray) -> np.ndarray:
        return np.array([peak_in(env, t - 0.01, t + 0.03, sr=SR) for t in times])

    in_intro, in_band = beats_s[:intro], beats_s[intro:]
    # The intro sounds on the off-beats only: the beats are silent
    assert np.max(around(in_intro)) < 1e-3 * np.median(around(in_intro + beat_s / 2))
    # The band is on the beat: its beats are louder than its off-beats
    assert np.median(around(in_band)) > 3.0 * np.median(around(in_band[:-1] + beat_s / 2))
    # Below 120 Hz only the band's kick and bass sound: nothing before band_start_s
    low = energy_envelope(lowpass(y, sr=SR, cutoff_hz=120.0), sr=SR, window_s=0.05)
    before = low[: round((band_start_s - 0.05) * SR)]
    # (the stabs' 3 ms attacks splash a little energy below 120 Hz: under 1 % of the kick's)
    assert np.max(before) < 0.03 * peak_in(low, band_start_s, band_start_s + 0.2, sr=SR)
    # Above 4 kHz the band's hats, kick clicks and snares strike on every one of its beats
    high = energy_envelope(highpass(y, sr=SR, cutoff_hz=4000.0), sr=SR)
    errors = peak_errors_s(high, in_band, sr=SR, half_s=0.25 * beat_s)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S


@pytest.mark.parametrize("bpm", [60.0, 120.0, 200.0])
def test_break_is_quiet_but_for_the_pad_and_the_pickup(
    bpm: float, rng: np.random.Generator
) -> None:
    before, brk, after = 8, 4, 8
    y, beats_s, start_s, end_s = signals.break_with_pickup(
        bpm, before_beats=before, break_beats=brk, after_beats=after, sr=SR, rng=rng
    )
    beat_s = 60.0 / bpm
    assert y.dtype == np.float32 and len(y) == round((before + brk + after) * beat_s * SR)
    np.testing.assert_allclose(beats_s, np.arange(before + brk + after) * beat_s)
    assert start_s == pytest.approx(before * beat_s)
    assert end_s == pytest.approx((before + brk) * beat_s)
    pickup_s = end_s - beat_s
    # After the groove's last hits have rung out (0.4 s) and until the pickup, nothing
    # above 3 kHz sounds (the pad's harmonics stop below 2.4 kHz) ...
    drums = energy_envelope(highpass(y, sr=SR, cutoff_hz=3000.0), sr=SR)
    quiet_from = start_s + 0.4
    groove = peak_in(drums, 0.0, start_s, sr=SR)
    if quiet_from < pickup_s - 0.01:
        assert peak_in(drums, quiet_from, pickup_s - 0.01, sr=SR) < 1e-4 * groove
    # ... and the pad that rings there has no onset once it has swelled in (one beat)
    slope = rise(y, sr=SR, window_s=0.02)
    ring_from = max(quiet_from, start_s + beat_s)
    if ring_from < pickup_s - 0.01:
        assert peak_in(slope, ring_from, pickup_s - 0.01, sr=SR) < 0.01 * peak_in(
            slope, 0.0, start_s, sr=SR
        )
        assert peak_in(energy_envelope(y, sr=SR), ring_from, pickup_s - 0.01, sr=SR) > 0.0
    # The pickup: four sixteenths in the break's last beat, the last the loudest
    sixteenths = pickup_s + np.arange(4) * beat_s / 4
    errors = peak_errors_s(drums, sixteenths, sr=SR, half_s=beat_s / 8)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S
    peaks = [peak_in(drums, t - 0.01, t + 0.03, sr=SR) for t in sixteenths]
    assert peaks[-1] > peaks[0]
    # The groove comes back on the same grid: kicks on 1 and 3 from break_end_s
    kicks = beats_s[before + brk :: 2]
    env = energy_envelope(y, sr=SR)
    errors = peak_errors_s(env, kicks, sr=SR, half_s=0.25 * beat_s)
    assert np.max(np.abs(errors)) <= ONSET_TOLERANCE_S


@pytest.mark.parametrize(
    "make",
    [
        lambda seed: signals.swung_band(100.0, 4.0, sr=SR, rng=np.random.default_rng(seed))[0],
        lambda seed: signals.offbeat_intro(
            100.0, intro_beats=4, band_beats=4, sr=SR, rng=np.random.default_rng(seed)
        )[0],
        lambda seed: signals.break_with_pickup(
            100.0,
            before_beats=4,
            break_beats=2,
            after_beats=4,
            sr=SR,
            rng=np.random.default_rng(seed),
        )[0],
    ],
    ids=["swung_band", "offbeat_intro", "break_with_pickup"],
)
def test_hard_cases_are_seeded(make) -> None:
    np.testing.assert_array_equal(make(5), make(5))
    assert not np.array_equal(make(5), make(6))
