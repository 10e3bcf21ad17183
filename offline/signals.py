"""Synthetic music with known answers: click tracks, drum patterns, phrase pieces, the demo song.

Everything here is made by this project's own code (additive synthesis and filtered noise,
numpy only), so the tests and the README's demo need no samples from elsewhere. Each
generator returns the signal together with what an analysis should find in it: the beat
grid and, for phrase pieces, the phrase boundaries and labels.

Glossary: pitches are MIDI note numbers (69 = A4 = 440 Hz; 48 = C3 and 84 = C6 bound the
CQT of :mod:`offline.cqt`), times are seconds, ``sr`` is the sample rate [Hz]. Mono outputs
are ``float32`` arrays of shape ``(n,)`` scaled to a peak of exactly :data:`PEAK`; the demo
song is stereo ``(n, 2)``. Randomness (drum noise, humanisation, velocities) comes only from
the caller's ``rng: np.random.Generator``, so one seed fixes every sample.

Example: ``click_track(120.0, 10.0)`` is 220 500 samples with 20 clicks at 0.0, 0.5, ...,
9.5 s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from offline.errors import ParameterError

PEAK: float = 0.9
"""Peak absolute sample value of every output (headroom below full scale)."""
MIDI_C3: int = 48
"""Lowest note of the paper's 37-bin CQT (130.81 Hz)."""
MIDI_C6: int = 84
"""Highest note of the paper's 37-bin CQT (1046.50 Hz)."""
BEATS_PER_BAR: int = 4
"""Every generator here is in 4/4."""
MAX_JITTER_S: float = 0.003
"""Largest humanising shift of a drum hit from its grid time [s]."""
VELOCITY_SPREAD: float = 0.1
"""Largest relative change of a drum hit's loudness by humanisation (+-10 %)."""
BPM_RANGE: tuple[float, float] = (30.0, 300.0)
"""Tempi the generators accept [beats / min]."""
MIN_SR: int = 8000
"""Lowest sample rate accepted [Hz]."""
SWING_RANGE: tuple[float, float] = (0.5, 0.75)
"""Swing ratios accepted: where the off-beat eighth falls in its beat (0.5 straight, 2/3
triplet swing, 0.75 dotted eighth + sixteenth) [fraction of a beat]."""

DRUM_STYLES: dict[str, dict[str, tuple[float, ...]]] = {
    # Onsets within one 4/4 bar, in beats from the downbeat (0.0 = beat 1, 0.5 = "and" of 1).
    "rock": {
        "kick": (0.0, 2.0),
        "snare": (1.0, 3.0),
        "hat": (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5),
    },
    "four": {
        "kick": (0.0, 1.0, 2.0, 3.0),
        "snare": (1.0, 3.0),
        "hat": (0.5, 1.5, 2.5, 3.5),
    },
    "half": {
        "kick": (0.0,),
        "snare": (2.0,),
        "hat": (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5),
    },
    # Dembow (reggaeton, dancehall): a kick on every beat under a snare on the "a" of 1 and
    # 3 and the "and" of 2 and 4, the snare the louder onset: a tracker that follows the
    # loudest onsets sits a sixteenth early.
    "dembow": {
        "kick": (0.0, 1.0, 2.0, 3.0),
        "snare": (0.75, 1.5, 2.75, 3.5),
        "hat": (),
    },
    # Swung eighths: the off-beat hat falls two thirds of the way through the beat.
    "shuffle": {
        "kick": (0.0, 2.0),
        "snare": (1.0, 3.0),
        "hat": (0.0, 2 / 3, 1.0, 5 / 3, 2.0, 8 / 3, 3.0, 11 / 3),
    },
}
"""Drum patterns by style: instrument -> onsets within a bar [beats]."""

Chord = Sequence[int]
"""MIDI notes sounding together; the first one names the root (the bass plays its pitch class)."""
Melody = Sequence[tuple[int | None, float]]
"""``(midi, length)`` pairs, ``None`` for a rest; lengths are relative, scaled to the phrase."""

# fmt: off
PHRASES: dict[str, tuple[tuple[Chord, ...], Melody]] = {
    # A: C major, I-V-vi-IV, each bar's melody climbs and the phrase climbs to C6.
    "A": (
        ((60, 55, 64), (55, 59, 62), (57, 60, 64), (53, 57, 60)),
        (
            (67, 2), (72, 2), (74, 1), (76, 3),
            (71, 2), (74, 2), (79, 2), (81, 2),
            (72, 2), (76, 2), (79, 1), (81, 3),
            (77, 2), (81, 2), (84, 4),
        ),
    ),
    # B: Ab major area, vi-IV-V-I (Fm Db Eb Ab), each bar's melody falls.
    "B": (
        ((53, 56, 60), (61, 53, 56), (63, 55, 58), (56, 60, 63)),
        (
            (80, 2), (77, 2), (72, 2), (68, 2),
            (77, 3), (73, 2), (68, 2), (65, 1),
            (82, 2), (79, 2), (75, 2), (70, 2),
            (75, 2), (72, 2), (68, 3), (None, 1),
        ),
    ),
    # C: D major, I-V-vi-IV (D A Bm G), a zigzag melody.
    "C": (
        ((50, 54, 57), (57, 61, 64), (59, 62, 66), (55, 59, 62)),
        (
            (74, 2), (69, 2), (78, 2), (69, 2),
            (73, 2), (64, 2), (76, 2), (69, 2),
            (74, 2), (66, 2), (78, 2), (71, 2),
            (74, 2), (67, 2), (71, 4),
        ),
    ),
}
# fmt: on
"""The phrases :func:`phrase_piece` can use, by label: (chords, melody), four bars each."""


@dataclass(frozen=True)
class _Timbre:
    """An additive-synthesis instrument: harmonic amplitudes and an ADSR envelope."""

    n_harmonics: int
    rolloff: float  # amplitude of harmonic h is h ** -rolloff
    even_gain: float  # extra factor on even harmonics (< 1 gives a hollow, reedy tone)
    attack_s: float
    decay_s: float  # time constant of the fall from 1 to `sustain` [s]
    sustain: float
    release_s: float  # raised-cosine fade to zero that ends exactly at the note's end [s]
    gain: float  # level in the mix


_PAD = _Timbre(6, 1.3, 1.0, attack_s=0.03, decay_s=0.5, sustain=0.55, release_s=0.12, gain=0.2)
_LEAD = _Timbre(9, 1.0, 0.4, attack_s=0.008, decay_s=0.3, sustain=0.5, release_s=0.05, gain=0.45)
_BASS = _Timbre(8, 1.6, 1.0, attack_s=0.005, decay_s=0.15, sustain=0.35, release_s=0.03, gain=0.5)
_DRUM_GAIN: dict[str, float] = {"kick": 0.9, "snare": 0.45, "hat": 0.12}


@dataclass(frozen=True)
class _Note:
    start_s: float
    dur_s: float
    midi: int
    velocity: float


# --------------------------------------------------------------------------- validation


def _check_bpm(bpm: float) -> None:
    lo, hi = BPM_RANGE
    if not (math.isfinite(bpm) and lo <= bpm <= hi):
        raise ParameterError(f"bpm={bpm} must be between {lo:g} and {hi:g} beats per minute")


def _check_sr(sr: int) -> None:
    if int(sr) != sr or sr < MIN_SR:
        raise ParameterError(f"sr={sr} must be an integer sample rate of at least {MIN_SR} Hz")


def _check_duration(duration_s: float, phase_s: float) -> None:
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"duration_s={duration_s} must be a positive number of seconds")
    if not (math.isfinite(phase_s) and 0.0 <= phase_s < duration_s):
        raise ParameterError(
            f"phase_s={phase_s} must be at least 0 and less than duration_s={duration_s}"
        )


def _check_swing(swing: float) -> None:
    lo, hi = SWING_RANGE
    if not (math.isfinite(swing) and lo <= swing <= hi):
        raise ParameterError(
            f"swing={swing} must be between {lo:g} (straight) and {hi:g} (dotted) of a beat"
        )


def _check_count(value: float, name: str, minimum: int) -> None:
    if not (math.isfinite(value) and int(value) == value and value >= minimum):
        raise ParameterError(f"{name}={value} must be a whole number of beats, at least {minimum}")


# --------------------------------------------------------------------------- building blocks


def midi_to_hz(midi: float) -> float:
    """Equal-tempered pitch of a MIDI note, ``440 * 2^((midi - 69) / 12)`` [Hz] (48 -> 130.81)."""
    return 440.0 * 2.0 ** ((midi - 69) / 12.0)


def beat_grid(bpm: float, duration_s: float, *, phase_s: float = 0.0) -> np.ndarray:
    """Beat times ``phase_s + k * 60 / bpm`` that fall before ``duration_s``.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    duration_s : float > 0
        Length of the signal [s].
    phase_s : float in [0, duration_s)
        Time of the first beat [s].

    Returns
    -------
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
        ``ceil((duration_s - phase_s) * bpm / 60)`` beats, e.g. 20 for 120 BPM over 10 s.
    """
    _check_bpm(bpm)
    _check_duration(duration_s, phase_s)
    # [s] / ([60 s / min] / [beats / min]) = [beats]
    n_beats = math.ceil((duration_s - phase_s) * bpm / 60.0) + 1
    beats_s = phase_s + np.arange(n_beats) * (60.0 / bpm)
    return beats_s[beats_s < duration_s]


def _normalise(y: np.ndarray) -> np.ndarray:
    """Scale to a peak of :data:`PEAK` and cast to float32 (silence stays silence)."""
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    scaled = y * (PEAK / peak) if peak > 0 else y
    return np.asarray(scaled, dtype=np.float32)


def _raised_cosine(n: int) -> np.ndarray:
    """``n`` samples rising smoothly from 0 to 1 (a half Hann window)."""
    if n <= 1:
        return np.ones(max(n, 0))
    return 0.5 - 0.5 * np.cos(np.pi * np.arange(n) / (n - 1))


def _fade(y: np.ndarray, *, sr: int, in_s: float = 0.0, out_s: float = 0.0) -> np.ndarray:
    """Return ``y`` with raised-cosine fades at its start and end, so it has no edge clicks."""
    out = y.copy()
    n_in = min(len(out), round(in_s * sr))
    n_out = min(len(out), round(out_s * sr))
    trailing = (1,) * (out.ndim - 1)  # broadcast the ramps over channels
    if n_in:
        out[:n_in] *= _raised_cosine(n_in).reshape(-1, *trailing)
    if n_out:
        out[len(out) - n_out :] *= _raised_cosine(n_out)[::-1].reshape(-1, *trailing)
    return out


def _add(y: np.ndarray, x: np.ndarray, start: int, *, wrap: bool) -> None:
    """Add ``x`` into ``y`` from sample ``start``: cut at the end, or wrap round to the start."""
    if start >= len(y):
        return
    if wrap:
        np.add.at(y, (start + np.arange(len(x))) % len(y), x)
        return
    end = min(len(y), start + len(x))
    y[start:end] += x[: end - start]


def _envelope(n: int, sr: int, timbre: _Timbre) -> np.ndarray:
    """ADSR envelope of ``n`` samples that starts and ends at exactly zero."""
    n_attack = round(timbre.attack_s * sr)
    n_release = round(timbre.release_s * sr)
    if n_attack + n_release > n:  # a very short note: shrink both ramps to fit
        scale = n / (n_attack + n_release)
        n_attack, n_release = int(n_attack * scale), int(n_release * scale)
    t_s = np.arange(n) / sr
    decay = timbre.sustain + (1.0 - timbre.sustain) * np.exp(
        -np.maximum(t_s - n_attack / sr, 0.0) / timbre.decay_s
    )
    env = decay
    env[:n_attack] *= _raised_cosine(n_attack)
    if n_release:
        env[n - n_release :] *= _raised_cosine(n_release)[::-1]
    return env


def _tone(hz: float, n: int, sr: int, timbre: _Timbre, *, detune_cents: float = 0.0) -> np.ndarray:
    """One note of ``n`` samples: harmonics of ``hz`` below 0.45 * sr under the ADSR envelope."""
    f0 = hz * 2.0 ** (detune_cents / 1200.0)
    h = np.arange(1, timbre.n_harmonics + 1)
    h = h[h * f0 < 0.45 * sr]
    amps = h.astype(np.float64) ** -timbre.rolloff
    amps[h % 2 == 0] *= timbre.even_gain
    amps /= amps.sum()
    phase = 2.0 * np.pi * f0 * np.arange(n) / sr
    return (amps @ np.sin(np.outer(h, phase))) * _envelope(n, sr, timbre)


def _render_notes(
    notes: Sequence[_Note], n: int, sr: int, timbre: _Timbre, *, detune_cents: float = 0.0
) -> np.ndarray:
    """Sum of ``notes`` in ``timbre`` over ``n`` samples (notes past the end are cut)."""
    y = np.zeros(n)
    for note in notes:
        start = round(note.start_s * sr)
        length = round((note.start_s + note.dur_s) * sr) - start
        if length <= 0:
            continue
        x = _tone(midi_to_hz(note.midi), length, sr, timbre, detune_cents=detune_cents)
        _add(y, timbre.gain * note.velocity * x, start, wrap=False)
    return y


def _band_noise(
    n: int, sr: int, lo_hz: float, hi_hz: float, rng: np.random.Generator
) -> np.ndarray:
    """White noise band-limited to [lo_hz, hi_hz] by zeroing FFT bins, unit RMS."""
    spectrum = np.fft.rfft(rng.standard_normal(n))
    freqs = np.fft.rfftfreq(n, 1.0 / sr)
    spectrum[(freqs < lo_hz) | (freqs > hi_hz)] = 0.0
    x = np.fft.irfft(spectrum, n)
    rms = float(np.sqrt(np.mean(x**2)))
    return x / rms if rms > 0 else x


def _kick(sr: int, rng: np.random.Generator) -> np.ndarray:
    """Kick drum: a sine sweeping 200 -> 55 Hz (tau 30 ms), 1 ms attack, decays of 10 and 150 ms."""
    t_s = np.arange(round(0.35 * sr)) / sr
    hz = 55.0 + (200.0 - 55.0) * np.exp(-t_s / 0.03)
    punch = 1.0 + 1.5 * np.exp(-t_s / 0.01)  # the beater's hit: energy peaks at the onset
    body = np.sin(2.0 * np.pi * np.cumsum(hz) / sr) * np.exp(-t_s / 0.15) * punch / 2.5
    click = 0.15 * _band_noise(len(t_s), sr, 1000.0, 0.45 * sr, rng) * np.exp(-t_s / 0.002)
    return _fade(body + click, sr=sr, in_s=0.001, out_s=0.02)


def _snare(sr: int, rng: np.random.Generator) -> np.ndarray:
    """Snare drum: a 190 Hz + 330 Hz tone body (tau 50 ms) under band noise (tau 70 ms), 0.25 s."""
    t_s = np.arange(round(0.25 * sr)) / sr
    body = (np.sin(2.0 * np.pi * 190.0 * t_s) + 0.5 * np.sin(2.0 * np.pi * 330.0 * t_s)) * np.exp(
        -t_s / 0.05
    )
    noise = 0.35 * _band_noise(len(t_s), sr, 1500.0, min(9000.0, 0.45 * sr), rng)
    noise *= np.exp(-t_s / 0.07) * (1.0 + np.exp(-t_s / 0.01)) / 2.0
    return _fade(0.7 * body + noise, sr=sr, in_s=0.0005, out_s=0.02)


def _hat(sr: int, rng: np.random.Generator, *, decay_s: float = 0.015) -> np.ndarray:
    """Closed hi-hat: noise above 7 kHz (or 0.35 * sr), decay ``decay_s``, ~4 decays long."""
    t_s = np.arange(round(max(0.06, 5 * decay_s) * sr)) / sr
    noise = _band_noise(len(t_s), sr, min(7000.0, 0.35 * sr), 0.45 * sr, rng)
    return _fade(0.3 * noise * np.exp(-t_s / decay_s), sr=sr, in_s=0.0005, out_s=0.005)


_DRUM_SOUNDS = {"kick": _kick, "snare": _snare, "hat": _hat}


def _swung(beat: float, swing: float) -> float:
    """Beat position ``beat`` [beats] with a straight off-beat eighth (``k + 0.5``) moved to
    ``k + swing``; every other position is returned unchanged (so 0.5 changes nothing)."""
    k = math.floor(beat)
    return k + swing if beat - k == 0.5 else beat


def _render_drums(
    n: int,
    sr: int,
    bpm: float,
    *,
    phase_s: float,
    style: str,
    rng: np.random.Generator,
    wrap: bool,
    humanise: bool = True,
    swing: float = 0.5,
    stop_s: float | None = None,
) -> dict[str, np.ndarray]:
    """The drum stems of ``style`` over ``n`` samples, each hit drawn afresh from ``rng``.

    Hits at grid times before ``n / sr`` (and before ``stop_s``, when given) are played;
    with ``wrap`` the tails of the last hits wrap round to the start, so the result loops
    seamlessly. ``swing`` moves every onset at beat position ``k + 0.5`` to ``k + swing``
    (see :func:`_swung`); with the default 0.5 nothing moves.
    """
    beat_s = 60.0 / bpm  # [60 s / min] / [beats / min] = [s / beat]
    end_s = n / sr if stop_s is None else min(n / sr, stop_s)
    stems = {name: np.zeros(n) for name in _DRUM_SOUNDS}
    n_bars = math.ceil((end_s - phase_s) / (BEATS_PER_BAR * beat_s))
    pattern = DRUM_STYLES[style]
    grid = sorted({beat for onsets in pattern.values() for beat in onsets})
    for bar in range(n_bars):
        bar_s = phase_s + bar * BEATS_PER_BAR * beat_s
        for beat in grid:
            t_s = bar_s + _swung(beat, swing) * beat_s
            if t_s >= end_s:
                continue
            # One timing error per grid point, shared by the instruments hit together (no
            # flams, so a kick and a snare on the same beat start in phase).
            if humanise:
                t_s += rng.uniform(-MAX_JITTER_S, MAX_JITTER_S)
            start = max(0, round(t_s * sr))
            for name, onsets in pattern.items():
                if beat not in onsets:
                    continue
                accent = 1.0 if beat == int(beat) else 0.7  # softer off-beats
                if humanise:
                    accent *= 1.0 + rng.uniform(-VELOCITY_SPREAD, VELOCITY_SPREAD)
                hit = _DRUM_GAIN[name] * accent * _DRUM_SOUNDS[name](sr, rng)
                _add(stems[name], hit, start, wrap=wrap)
    return stems


# --------------------------------------------------------------------------- public signals


def click_track(
    bpm: float,
    duration_s: float,
    *,
    sr: int = 22050,
    phase_s: float = 0.0,
    click_hz: float = 880.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A metronome: a short decaying tone burst on every beat.

    Each click is a sine at ``click_hz`` with a 1 ms raised-cosine attack and an 8 ms
    exponential decay, 30 ms long, so its energy peaks about 1 ms after the beat. The
    default 880 Hz (A5) lies inside the CQT's C3..C6 range.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    duration_s : float > 0
        Length of the signal [s].
    sr : int >= 8000
        Sample rate [Hz].
    phase_s : float in [0, duration_s)
        Time of the first click [s].
    click_hz : float in (0, sr / 2)
        Pitch of the clicks [Hz].

    Returns
    -------
    y : np.ndarray [shape=(round(duration_s * sr),)], float32, peak 0.9
        The click track, mono.
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
        Onset time of each click, see :func:`beat_grid`.
    """
    _check_sr(sr)
    beats_s = beat_grid(bpm, duration_s, phase_s=phase_s)
    if not (math.isfinite(click_hz) and 0.0 < click_hz < sr / 2):
        raise ParameterError(f"click_hz={click_hz} must lie between 0 and sr/2={sr / 2:g} Hz")
    t_s = np.arange(round(0.030 * sr)) / sr
    click = np.sin(2.0 * np.pi * click_hz * t_s) * np.exp(-t_s / 0.008)
    click = _fade(click, sr=sr, in_s=0.001, out_s=0.003)
    y = np.zeros(round(duration_s * sr))
    for beat_s in beats_s:
        _add(y, click, round(beat_s * sr), wrap=False)
    return _normalise(y), beats_s


def drum_pattern(
    bpm: float,
    duration_s: float,
    *,
    sr: int = 22050,
    phase_s: float = 0.0,
    style: str = "rock",
    swing: float = 0.5,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """A drum kit playing one of :data:`DRUM_STYLES` from ``phase_s`` on.

    Kick: a sine sweeping 200 -> 55 Hz with a 150 ms decay; snare: a 190/330 Hz tone body
    under band noise; closed hi-hat: noise above 7 kHz. Styles: ``'rock'`` (kick on 1 and 3,
    snare on 2 and 4, hats on eighths), ``'four'`` (kick on every beat, snare on 2 and 4,
    off-beat hats), ``'half'`` (kick on 1, snare on 3, hats on eighths: a half-time feel),
    ``'shuffle'`` (rock with swung hats). Each hit is humanised by ``rng``: shifted by at
    most :data:`MAX_JITTER_S` (3 ms; instruments on the same grid point move together)
    and made up to 10 % louder or softer; ``beats_s`` stays the exact grid. ``swing``
    swings the eighths of any style: every onset at beat position ``k + 0.5`` (the "and")
    is played at ``k + swing`` instead, e.g. at 2/3 of the beat for a triplet swing, 0.3 s
    after the beat at 120 BPM and ``swing=0.6``. ``'shuffle'`` has no onset at ``k + 0.5``
    (its hats are already at 2/3), so ``swing`` leaves it unchanged.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    duration_s : float > 0
        Length of the signal [s].
    sr : int >= 8000
        Sample rate [Hz].
    phase_s : float in [0, duration_s)
        Time of the first downbeat [s]; bars start every ``4 * 60 / bpm`` s after it.
    style : {'rock', 'four', 'half', 'dembow', 'shuffle'}
        The pattern, see :data:`DRUM_STYLES` for each instrument's onsets in beats.
    swing : float in [0.5, 0.75] [fraction of a beat]
        Where the off-beat eighth falls within its beat; 0.5 (the default) is straight
        and gives exactly the unswung signal.
    rng : np.random.Generator
        Source of the drum noise and the humanisation.

    Returns
    -------
    y : np.ndarray [shape=(round(duration_s * sr),)], float32, peak 0.9
        The drums, mono; the last 10 ms fade out so a cut hit does not click.
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
        The quarter-note grid, see :func:`beat_grid`; beat ``k`` is a downbeat when
        ``k % 4 == 0``.
    """
    _check_sr(sr)
    beats_s = beat_grid(bpm, duration_s, phase_s=phase_s)
    if style not in DRUM_STYLES:
        raise ParameterError(f"style={style!r} must be one of {sorted(DRUM_STYLES)}")
    _check_swing(swing)
    n = round(duration_s * sr)
    stems = _render_drums(
        n, sr, bpm, phase_s=phase_s, style=style, rng=rng, wrap=False, swing=swing
    )
    y = _fade(sum(stems.values(), np.zeros(n)), sr=sr, out_s=0.01)
    return _normalise(y), beats_s


def _phrase_notes(
    chords: Sequence[Chord],
    melody: Melody,
    *,
    phrase_s: float,
    bpm: float,
    rng: np.random.Generator,
    velocity_jitter: float,
) -> dict[str, list[_Note]]:
    """The notes of one phrase by part (``'chords'``, ``'lead'``, ``'bass'``), from time 0."""

    def velocity(base: float) -> float:
        return base * (1.0 + rng.uniform(-velocity_jitter, velocity_jitter))

    chord_s = phrase_s / len(chords)
    pad = [
        _Note(i * chord_s, chord_s, midi, velocity(1.0))
        for i, chord in enumerate(chords)
        for midi in chord
    ]
    total = sum(length for _, length in melody)
    lead: list[_Note] = []
    t_s = 0.0
    for midi, length in melody:
        dur_s = phrase_s * length / total
        if midi is not None:
            lead.append(_Note(t_s, dur_s, midi, velocity(1.0)))
        t_s += dur_s
    # Bass: eighth notes alternating the chord root in octave 2 (C2..B2) and an octave up.
    eighth_s = 30.0 / bpm  # [60 s / min] / [beats / min] / 2 = [s / eighth]
    n_eighths = round(phrase_s / eighth_s)
    bass = []
    for j in range(n_eighths):
        root = 36 + chords[j * len(chords) // n_eighths][0] % 12
        bass.append(
            _Note(j * eighth_s, eighth_s, root + 12 * (j % 2), velocity(1.0 - 0.2 * (j % 2)))
        )
    return {"chords": pad, "lead": lead, "bass": bass}


def _check_phrase(chords: Sequence[Chord], melody: Melody, bars: int) -> None:
    if int(bars) != bars or bars < 1:
        raise ParameterError(f"bars={bars} must be a whole number of bars, at least 1")
    if not chords or any(len(chord) == 0 for chord in chords):
        raise ParameterError(f"chords={chords!r} must be a non-empty list of non-empty chords")
    if not melody or any(length <= 0 for _, length in melody):
        raise ParameterError(f"melody={melody!r} must be a non-empty list of (midi, length > 0)")


def render_phrase(
    chords: Sequence[Chord],
    melody: Melody,
    *,
    bpm: float,
    sr: int,
    bars: int,
    rng: np.random.Generator,
    velocity_jitter: float = 0.03,
) -> np.ndarray:
    """One phrase of pad chords, a lead melody and an eighth-note bass, no drums.

    The chords share the phrase equally; the melody's relative lengths are scaled to fill
    it; the bass plays eighths on each chord's root (``chord[0]``) in octave 2, alternating
    with the octave above. Pad: 6 harmonics falling as ``h^-1.3``; lead: 9 harmonics, even
    ones softer (reedy); bass: 8 harmonics. Every note's envelope ends at zero before the
    note does, so phrases can be joined without clicks and repeat exactly.

    Parameters
    ----------
    chords : sequence of sequences of int
        MIDI notes of each chord, root first.
    melody : sequence of (int or None, float)
        ``(midi, relative length)``; ``None`` is a rest.
    bpm : float in [30, 300]
        Tempo [beats / min].
    sr : int >= 8000
        Sample rate [Hz].
    bars : int >= 1
        Length of the phrase in 4/4 bars.
    rng : np.random.Generator
        Source of the velocity variation.
    velocity_jitter : float in [0, 1)
        Largest relative change of a note's loudness.

    Returns
    -------
    y : np.ndarray [shape=(round(bars * 4 * 60 / bpm * sr),)], float32, peak 0.9
        The phrase, mono.
    """
    _check_bpm(bpm)
    _check_sr(sr)
    _check_phrase(chords, melody, bars)
    if not 0.0 <= velocity_jitter < 1.0:
        raise ParameterError(f"velocity_jitter={velocity_jitter} must be in [0, 1)")
    stems = _phrase_stems(
        chords, melody, bpm=bpm, sr=sr, bars=bars, rng=rng, velocity_jitter=velocity_jitter
    )
    return _normalise(sum(stems.values(), np.zeros(_phrase_samples(bpm, sr, bars))))


def _phrase_samples(bpm: float, sr: int, bars: int) -> int:
    # [bars] * [beats / bar] * [s / beat] * [samples / s] = [samples]
    return round(bars * BEATS_PER_BAR * 60.0 / bpm * sr)


def _phrase_stems(
    chords: Sequence[Chord],
    melody: Melody,
    *,
    bpm: float,
    sr: int,
    bars: int,
    rng: np.random.Generator,
    velocity_jitter: float,
) -> dict[str, np.ndarray]:
    n = _phrase_samples(bpm, sr, bars)
    notes = _phrase_notes(
        chords, melody, phrase_s=n / sr, bpm=bpm, rng=rng, velocity_jitter=velocity_jitter
    )
    return {
        "chords": _render_notes(notes["chords"], n, sr, _PAD),
        "lead": _render_notes(notes["lead"], n, sr, _LEAD),
        "bass": _render_notes(notes["bass"], n, sr, _BASS),
    }


def phrase_piece(
    form: str = "ABAB",
    *,
    bpm: float = 120.0,
    bars_per_phrase: int = 4,
    sr: int = 22050,
    rng: np.random.Generator,
    drums: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """A piece of repeated phrases with known boundaries, for structure analysis.

    The phrases are :data:`PHRASES`: A is C major I-V-vi-IV with a climbing melody, B the
    Ab major area (Fm Db Eb Ab) with a falling one, C D major with a zigzag; all harmonic
    tones (several overtones) with melody and chords inside C3..C6 and a bass below. Each
    distinct phrase is rendered once and reused, and the drums are one seamless loop of
    one phrase's length ('rock' style, humanised once), so every repetition of a label is
    sample-identical and A and B share the same drums.

    Parameters
    ----------
    form : str of 'A', 'B', 'C'
        The order of the phrases, e.g. ``'ABAB'`` or ``'AABA'``.
    bpm : float in [30, 300]
        Tempo [beats / min].
    bars_per_phrase : int >= 1
        Length of each phrase in 4/4 bars; the four chords and the melody stretch to fit.
    sr : int >= 8000
        Sample rate [Hz].
    rng : np.random.Generator
        Source of the drum noise, drum humanisation and note velocities.
    drums : bool
        Whether to add the drum loop.

    Returns
    -------
    y : np.ndarray [shape=(len(form) * n_phrase,)], float32, peak 0.9
        The piece, mono; ``n_phrase = round(bars_per_phrase * 4 * 60 / bpm * sr)`` samples.
    beats_s : np.ndarray [shape=(len(form) * bars_per_phrase * 4,)], float64 [s]
        Every quarter-note beat, the first on 0.0 s (8 s phrases of 16 beats with defaults).
    boundaries_s : np.ndarray [shape=(len(form) + 1,)], float64 [s]
        Start of each phrase and the end of the piece, ``k * n_phrase / sr``: the ideal
        ``k * bars_per_phrase * 4 * 60 / bpm`` to within ``k / 2`` samples.
    labels : list of str [length=len(form)]
        ``list(form)``: the label of each phrase.
    """
    _check_bpm(bpm)
    _check_sr(sr)
    if not form or any(label not in PHRASES for label in form):
        raise ParameterError(f"form={form!r} must be a non-empty string of {sorted(PHRASES)}")
    if int(bars_per_phrase) != bars_per_phrase or bars_per_phrase < 1:
        raise ParameterError(f"bars_per_phrase={bars_per_phrase} must be a whole number >= 1")
    n_phrase = _phrase_samples(bpm, sr, bars_per_phrase)
    loop = np.zeros(n_phrase)
    if drums:
        stems = _render_drums(n_phrase, sr, bpm, phase_s=0.0, style="rock", rng=rng, wrap=True)
        loop = sum(stems.values(), loop)
    rendered: dict[str, np.ndarray] = {}
    for label in dict.fromkeys(form):  # distinct labels in order of appearance
        chords, melody = PHRASES[label]
        parts = _phrase_stems(
            chords, melody, bpm=bpm, sr=sr, bars=bars_per_phrase, rng=rng, velocity_jitter=0.03
        )
        rendered[label] = sum(parts.values(), loop)
    y = np.concatenate([rendered[label] for label in form])
    boundaries_s = np.arange(len(form) + 1) * n_phrase / sr
    in_phrase_s = np.arange(bars_per_phrase * BEATS_PER_BAR) * (60.0 / bpm)
    beats_s = (boundaries_s[:-1, None] + in_phrase_s[None, :]).ravel()
    return _normalise(y), beats_s, boundaries_s, list(form)


# ------------------------------------------------------------------ hard cases for trackers

# Levels of the hard-case generators' parts in the mix, before the final normalisation.
_RIDE_GAIN: float = 0.2
_RIDE_DECAY_S: float = 0.05
_COMP = _Timbre(7, 1.2, 0.8, attack_s=0.003, decay_s=0.06, sustain=0.3, release_s=0.03, gain=0.3)
_WALK = replace(_BASS, attack_s=0.015, decay_s=0.25, sustain=0.4, release_s=0.04, gain=0.45)
_SKANK = _Timbre(8, 1.0, 0.7, attack_s=0.003, decay_s=0.05, sustain=0.25, release_s=0.03, gain=0.4)
_SWELL = replace(_PAD, decay_s=2.0, sustain=0.8, release_s=0.25, gain=0.35)
_STAB_MAX_S: float = 0.2
"""Longest chord stab of the hard cases [s]; shorter at fast tempi, so it ends before the beat."""
SWUNG_KICK_GAIN: float = 0.25
"""Kick level of :func:`swung_band` relative to :func:`drum_pattern`'s (a quiet jazz kick)."""
SWUNG_SNARE_GAIN: float = 0.35
"""Snare level of :func:`swung_band` relative to :func:`drum_pattern`'s (brushes, not sticks)."""
INTRO_UNDER_BAND: float = 0.3
"""Level of :func:`offbeat_intro`'s off-beat part once the band plays, relative to the intro."""

# fmt: off
# A ii-V-I-VI in F (Gm7 C7 Fmaj7 D7), one bar each: the walking bass (MIDI, one note a beat:
# root, chord tones, then a half step into the next bar's root) and the comping chords (MIDI,
# inside C3..C6).
_WALKING_BASS: tuple[tuple[int, int, int, int], ...] = (
    (43, 46, 50, 47), (48, 52, 43, 42), (41, 45, 48, 49), (50, 54, 45, 44),
)
_COMP_CHORDS: tuple[tuple[int, ...], ...] = (
    (58, 62, 65, 69), (58, 62, 64, 69), (57, 60, 64, 69), (57, 60, 62, 66),
)
# I-vi-IV-V in C for the off-beat intro and the break's groove: the stab chords (MIDI, inside
# C3..C6) and the bass root of each (MIDI 41..48).
_POP_CHORDS: tuple[tuple[int, ...], ...] = ((60, 64, 67), (60, 64, 69), (60, 65, 69), (59, 62, 67))
_POP_ROOTS: tuple[int, ...] = (48, 45, 41, 43)
_BREAK_CHORD: tuple[int, ...] = (57, 60, 64, 67)  # Am7, the break's pad
# fmt: on


def _hit(y: np.ndarray, x: np.ndarray, t_s: float, sr: int) -> None:
    """Add the sound ``x`` into ``y`` starting at ``t_s`` [s] (cut at the end)."""
    _add(y, x, max(0, round(t_s * sr)), wrap=False)


def _jittered(t_s: float, rng: np.random.Generator) -> float:
    """Grid time ``t_s`` [s] humanised by at most :data:`MAX_JITTER_S` (never before 0)."""
    return max(0.0, t_s + float(rng.uniform(-MAX_JITTER_S, MAX_JITTER_S)))


def _velocity(rng: np.random.Generator) -> float:
    """One humanising loudness factor, within 1 +- :data:`VELOCITY_SPREAD`."""
    return 1.0 + float(rng.uniform(-VELOCITY_SPREAD, VELOCITY_SPREAD))


def _stab_s(beat_s: float, room_beats: float) -> float:
    """Length of a chord stab that must end within ``room_beats`` of a beat [s]."""
    return min(_STAB_MAX_S, 0.9 * room_beats * beat_s)


def swung_band(
    bpm: float,
    duration_s: float,
    *,
    sr: int = 22050,
    swing: float = 2 / 3,
    offbeat_accent: float = 1.3,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """A swung jazz/shuffle band whose loudest onsets are the swung off-beat eighths.

    Per beat ``k`` (``60 / bpm`` s long) the ride cymbal (noise above 7 kHz, 50 ms decay)
    plays on the beat and on the swung eighth ``k + swing``; the swung eighths are
    ``offbeat_accent`` times louder. A quiet kick (:data:`SWUNG_KICK_GAIN`) plays on 1 and
    3, a soft snare (:data:`SWUNG_SNARE_GAIN`) on 2 and 4, a walking bass one pitched note
    a beat (MIDI 41-54, a ii-V-I-VI in F: Gm7 C7 Fmaj7 D7, one chord a bar), and chord
    stabs (MIDI 57-69) on the swung eighths of beats 2 and 4, short enough to end before
    the next beat. So the off-beat carries the ride accent and the comping: a tracker that
    follows the loudest onsets sits ``1 - swing`` of a beat early (a third at 2/3).
    Grid points are humanised by ``rng`` as in :func:`drum_pattern` (at most
    :data:`MAX_JITTER_S`, loudness +-10 %); ``beats_s`` stays the exact grid.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    duration_s : float > 0
        Length of the signal [s].
    sr : int >= 8000
        Sample rate [Hz].
    swing : float in [0.5, 0.75] [fraction of a beat]
        Where the off-beat eighth falls: 2/3 is a triplet swing (0.333 s after the beat at
        120 BPM), 0.5 straight.
    offbeat_accent : float in (0, 4]
        Loudness of the swung-eighth ride hits relative to the on-beat ones; above 1 the
        off-beat is the louder.
    rng : np.random.Generator
        Source of the cymbal and drum noise and the humanisation.

    Returns
    -------
    y : np.ndarray [shape=(round(duration_s * sr),)], float32, peak 0.9
        The band, mono; the last 10 ms fade out.
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
        The quarter-note grid from 0.0 s, see :func:`beat_grid`; beat ``k`` is a downbeat
        when ``k % 4 == 0``.
    """
    _check_sr(sr)
    beats_s = beat_grid(bpm, duration_s)
    _check_swing(swing)
    if not (math.isfinite(offbeat_accent) and 0.0 < offbeat_accent <= 4.0):
        raise ParameterError(f"offbeat_accent={offbeat_accent} must be in (0, 4]")
    beat_s = 60.0 / bpm  # [60 s / min] / [beats / min] = [s / beat]
    n = round(duration_s * sr)
    y = np.zeros(n)
    bass: list[_Note] = []
    comp: list[_Note] = []
    stab_s = _stab_s(beat_s, 1.0 - swing)
    for k, t_s in enumerate(beats_s):
        bar, beat = divmod(k, BEATS_PER_BAR)
        chord = bar % len(_WALKING_BASS)
        t_on = _jittered(t_s, rng)
        _hit(y, _RIDE_GAIN * _velocity(rng) * _hat(sr, rng, decay_s=_RIDE_DECAY_S), t_on, sr)
        if beat % 2 == 0:
            kick = _DRUM_GAIN["kick"] * SWUNG_KICK_GAIN * _velocity(rng) * _kick(sr, rng)
            _hit(y, kick, t_on, sr)
        else:
            snare = _DRUM_GAIN["snare"] * SWUNG_SNARE_GAIN * _velocity(rng) * _snare(sr, rng)
            _hit(y, snare, t_on, sr)
        bass.append(_Note(t_on, beat_s, _WALKING_BASS[chord][beat], _velocity(rng)))
        t_off = _jittered(t_s + swing * beat_s, rng)
        if t_off >= duration_s:
            continue
        ride = offbeat_accent * _RIDE_GAIN * _velocity(rng)
        _hit(y, ride * _hat(sr, rng, decay_s=_RIDE_DECAY_S), t_off, sr)
        if beat % 2 == 1:  # the swung "and" of 2 and of 4
            velocity = _velocity(rng)
            comp += [_Note(t_off, stab_s, midi, velocity) for midi in _COMP_CHORDS[chord]]
    y += _render_notes(bass, n, sr, _WALK) + _render_notes(comp, n, sr, _COMP)
    return _normalise(_fade(y, sr=sr, out_s=0.01)), beats_s


def _offbeat_part(
    n: int, sr: int, beat_s: float, gains: np.ndarray, *, rng: np.random.Generator
) -> np.ndarray:
    """Chord stabs and a hi-hat "chick" on the off-beat eighth ``k + 0.5`` of every beat
    ``k < len(gains)``, at level ``gains[k]``; nothing on the beats (each stab ends within
    0.45 beat of its onset)."""
    y = np.zeros(n)
    stabs: list[_Note] = []
    stab_s = _stab_s(beat_s, 0.5)
    for k, gain in enumerate(gains):
        t_s = _jittered((k + 0.5) * beat_s, rng)
        velocity = float(gain) * _velocity(rng)
        _hit(y, velocity * _DRUM_GAIN["hat"] * 2.0 * _hat(sr, rng, decay_s=0.03), t_s, sr)
        chord = _POP_CHORDS[(k // BEATS_PER_BAR) % len(_POP_CHORDS)]
        stabs += [_Note(t_s, stab_s, midi, velocity) for midi in chord]
    return y + _render_notes(stabs, n, sr, _SKANK)


def _bass_on_beats(
    start_beat: int, stop_beat: int, beat_s: float, rng: np.random.Generator
) -> list[_Note]:
    """Quarter notes on the root of :data:`_POP_ROOTS` (one chord a bar, bars counted from
    ``start_beat``) on beats ``start_beat .. stop_beat - 1``; each ends before the next beat."""
    notes = []
    for k in range(start_beat, stop_beat):
        root = _POP_ROOTS[((k - start_beat) // BEATS_PER_BAR) % len(_POP_ROOTS)]
        notes.append(_Note(_jittered(k * beat_s, rng), 0.9 * beat_s, root, _velocity(rng)))
    return notes


def offbeat_intro(
    bpm: float,
    *,
    intro_beats: int = 16,
    band_beats: int = 48,
    sr: int = 22050,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, float]:
    """An intro that plays only on the off-beats, then a band that comes in on the beat.

    Intro (``intro_beats`` beats): loud chord stabs (C Am F G, one chord a bar, MIDI
    59-69) and a hi-hat "chick" on every off-beat eighth ``k + 0.5``, a reggae-style skank
    with nothing on the beats: each stab ends within 0.45 beat and a chick has decayed by
    30 dB or more when the next beat comes.
    Band (from ``band_start_s = intro_beats * 60 / bpm``, a downbeat, for ``band_beats``
    beats): :func:`drum_pattern`'s 'rock' kit (kick on 1 and 3, snare on 2 and 4, hats on
    the eighths; bars counted from the band's entry) and a bass note on every beat (the
    chord roots, MIDI 41-48), with the off-beat part going on under it at
    :data:`INTRO_UNDER_BAND` of its level. A tracker that locks on during the intro holds
    the off-beat; the question is how soon the band pulls it onto the beat.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    intro_beats : int >= 1
        Length of the off-beat intro [beats].
    band_beats : int >= 1
        Length of the band part [beats].
    sr : int >= 8000
        Sample rate [Hz].
    rng : np.random.Generator
        Source of the drum noise and the humanisation.

    Returns
    -------
    y : np.ndarray [shape=(round((intro_beats + band_beats) * 60 / bpm * sr),)], float32, peak 0.9
        The piece, mono; the last 10 ms fade out.
    beats_s : np.ndarray [shape=(intro_beats + band_beats,)], float64 [s]
        The quarter-note grid ``k * 60 / bpm`` over the whole piece, intro included.
    band_start_s : float [s]
        Time of the band's first downbeat, ``beats_s[intro_beats]``.
    """
    _check_bpm(bpm)
    _check_sr(sr)
    _check_count(intro_beats, "intro_beats", 1)
    _check_count(band_beats, "band_beats", 1)
    intro_beats, band_beats = int(intro_beats), int(band_beats)
    beat_s = 60.0 / bpm  # [60 s / min] / [beats / min] = [s / beat]
    n_beats = intro_beats + band_beats
    n = round(n_beats * beat_s * sr)
    beats_s = np.arange(n_beats) * beat_s
    band_start_s = float(beats_s[intro_beats])

    gains = np.where(np.arange(n_beats) < intro_beats, 1.0, INTRO_UNDER_BAND)
    offbeat = _offbeat_part(n, sr, beat_s, gains, rng=rng)
    drums = _render_drums(n, sr, bpm, phase_s=band_start_s, style="rock", rng=rng, wrap=False)
    bass = _render_notes(_bass_on_beats(intro_beats, n_beats, beat_s, rng), n, sr, _BASS)
    y = offbeat + sum(drums.values(), np.zeros(n)) + bass
    return _normalise(_fade(y, sr=sr, out_s=0.01)), beats_s, band_start_s


def break_with_pickup(
    bpm: float,
    *,
    before_beats: int = 48,
    break_beats: int = 8,
    after_beats: int = 48,
    sr: int = 22050,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A groove, a break where only a pad rings, a drum fill, and the groove again.

    Groove: :func:`drum_pattern`'s 'rock' kit (kick on 1 and 3, snare on 2 and 4, hats on
    the eighths) and a bass note on every beat (C Am F G roots, MIDI 41-48, one chord a
    bar). Break (``break_beats`` beats from ``break_start_s``): the drums and bass stop
    (their last hits ring out) and an Am7 pad (MIDI 57-67) swells in over a beat and
    sustains, so nothing strikes on the grid; in its last beat a snare fill of four
    sixteenths, louder each time, leads into the downbeat ``break_end_s`` where the groove
    comes back on the same grid (its bars counted from there) and the pad fades.

    Parameters
    ----------
    bpm : float in [30, 300]
        Tempo [beats / min].
    before_beats : int >= 1
        Length of the groove before the break [beats].
    break_beats : int >= 1
        Length of the break, its pickup beat included [beats].
    after_beats : int >= 1
        Length of the groove after the break [beats].
    sr : int >= 8000
        Sample rate [Hz].
    rng : np.random.Generator
        Source of the drum noise and the humanisation.

    Returns
    -------
    y : np.ndarray [shape=(round(n_beats * 60 / bpm * sr),)], float32, peak 0.9
        The piece, mono (``n_beats = before_beats + break_beats + after_beats``); the last
        10 ms fade out.
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
        The quarter-note grid ``k * 60 / bpm`` throughout, the break included.
    break_start_s : float [s]
        First beat of the break, ``beats_s[before_beats]``.
    break_end_s : float [s]
        The downbeat where the groove comes back, ``beats_s[before_beats + break_beats]``;
        the fill's sixteenths are at ``break_end_s - 60 / bpm * (1, 3/4, 1/2, 1/4)``.
    """
    _check_bpm(bpm)
    _check_sr(sr)
    _check_count(before_beats, "before_beats", 1)
    _check_count(break_beats, "break_beats", 1)
    _check_count(after_beats, "after_beats", 1)
    before, brk, after = int(before_beats), int(break_beats), int(after_beats)
    beat_s = 60.0 / bpm  # [60 s / min] / [beats / min] = [s / beat]
    n_beats = before + brk + after
    n = round(n_beats * beat_s * sr)
    beats_s = np.arange(n_beats) * beat_s
    break_start_s = float(beats_s[before])
    break_end_s = float(beats_s[before + brk])

    y = np.zeros(n)
    for phase_s, stop_s in ((0.0, break_start_s), (break_end_s, None)):
        drums = _render_drums(
            n, sr, bpm, phase_s=phase_s, style="rock", rng=rng, wrap=False, stop_s=stop_s
        )
        y += sum(drums.values(), np.zeros(n))
    bass = _bass_on_beats(0, before, beat_s, rng)
    bass += _bass_on_beats(before + brk, n_beats, beat_s, rng)
    y += _render_notes(bass, n, sr, _BASS)
    # the pad: a swell over one beat (no attack transient), ringing until the groove is back
    swell = replace(_SWELL, attack_s=beat_s)
    pad_s = break_end_s - break_start_s + swell.release_s
    y += _render_notes([_Note(break_start_s, pad_s, m, 1.0) for m in _BREAK_CHORD], n, sr, swell)
    for j in range(4):  # the fill: sixteenths in the break's last beat, a crescendo
        t_s = _jittered(break_end_s - beat_s + j * beat_s / 4, rng)
        _hit(y, _DRUM_GAIN["snare"] * (0.55 + 0.15 * j) * _snare(sr, rng), t_s, sr)
    return _normalise(_fade(y, sr=sr, out_s=0.01)), beats_s, break_start_s, break_end_s


# --------------------------------------------------------------------------- the demo song

DEMO_BPM: float = 120.0
"""Tempo of :func:`demo_song` [beats / min]."""
DEMO_FORM: str = "ABAB"
"""Phrase order of :func:`demo_song`: four 4-bar phrases, then a final chord."""
DEMO_TAIL_S: float = 2.0
"""Length of the final chord after the last phrase [s]."""


def _pan(x: np.ndarray, position: float) -> np.ndarray:
    """Constant-power pan of mono ``x`` to ``(n, 2)``; position -1 is left, 0 centre, +1 right."""
    angle = (position + 1.0) * np.pi / 4.0
    return np.stack([x * np.cos(angle), x * np.sin(angle)], axis=1)


def demo_song(*, sr: int = 44100, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """The README's demo: 34 s at 120 BPM in 4/4, form A B A B and a final chord.

    Four 8 s phrases (:data:`PHRASES` A and B, 4 bars each) with a humanised rock beat,
    an eighth-note octave bass, pad chords and a lead, then a ringing C major chord with a
    kick and a cymbal on the downbeat at 32 s. A soft cymbal marks each phrase start.
    Stereo: kick, snare and bass centred, hats and cymbals right of centre, the lead left,
    the pad detuned by +-5 cents between the channels for width. Every note and drum hit
    has an attack and decays to zero, so nothing clicks.

    Parameters
    ----------
    sr : int >= 8000
        Sample rate [Hz].
    seed : int
        Seed of the drum noise, humanisation and velocities; one seed, one song.

    Returns
    -------
    y : np.ndarray [shape=(round(34 * sr), 2)], float32, peak 0.9
        Left and right channels.
    beats_s : np.ndarray [shape=(65,)], float64 [s]
        0.0, 0.5, ..., 32.0: every beat of the four phrases and the final downbeat;
        beat ``k`` is a downbeat when ``k % 4 == 0``.
    """
    _check_sr(sr)
    rng = np.random.default_rng(seed)
    bars = 4
    n_phrase = _phrase_samples(DEMO_BPM, sr, bars)
    phrase_s = n_phrase / sr
    end_s = len(DEMO_FORM) * phrase_s
    n = round((end_s + DEMO_TAIL_S) * sr)

    drums = _render_drums(
        round(end_s * sr), sr, DEMO_BPM, phase_s=0.0, style="rock", rng=rng, wrap=False
    )
    drums = {name: np.pad(x, (0, n - len(x))) for name, x in drums.items()}
    _add(drums["kick"], _DRUM_GAIN["kick"] * _kick(sr, rng), round(end_s * sr), wrap=False)
    cymbals = np.zeros(n)
    for k in range(len(DEMO_FORM) + 1):
        decay_s = 0.35 if k < len(DEMO_FORM) else 0.6
        _add(cymbals, 0.35 * _hat(sr, rng, decay_s=decay_s), round(k * n_phrase), wrap=False)

    parts: dict[str, list[_Note]] = {"chords": [], "lead": [], "bass": []}
    for k, label in enumerate(DEMO_FORM):
        chords, melody = PHRASES[label]
        notes = _phrase_notes(
            chords, melody, phrase_s=phrase_s, bpm=DEMO_BPM, rng=rng, velocity_jitter=0.05
        )
        for part, part_notes in notes.items():
            parts[part] += [
                replace(note, start_s=note.start_s + k * phrase_s) for note in part_notes
            ]
    tail = {  # the final C major chord rings out over DEMO_TAIL_S
        "chords": [_Note(end_s, DEMO_TAIL_S, midi, 1.0) for midi in (48, 55, 60, 64, 67)],
        "lead": [_Note(end_s, DEMO_TAIL_S, 72, 0.8)],
        "bass": [_Note(end_s, DEMO_TAIL_S, 36, 1.0)],
    }
    pad_tail, lead_tail, bass_tail = (
        replace(t, decay_s=0.6, sustain=0.0, release_s=0.5) for t in (_PAD, _LEAD, _BASS)
    )

    pad_l = _render_notes(parts["chords"], n, sr, _PAD, detune_cents=-5.0)
    pad_r = _render_notes(parts["chords"], n, sr, _PAD, detune_cents=5.0)
    pad_l += _render_notes(tail["chords"], n, sr, pad_tail, detune_cents=-5.0)
    pad_r += _render_notes(tail["chords"], n, sr, pad_tail, detune_cents=5.0)
    lead = _render_notes(parts["lead"], n, sr, _LEAD)
    lead += _render_notes(tail["lead"], n, sr, lead_tail)
    bass = _render_notes(parts["bass"], n, sr, _BASS)
    bass += _render_notes(tail["bass"], n, sr, bass_tail)

    y = (
        _pan(drums["kick"] + bass, 0.0)
        + _pan(drums["snare"], -0.1)
        + _pan(drums["hat"], 0.35)
        + _pan(cymbals, 0.3)
        + _pan(lead, -0.25)
        + np.stack([pad_l, pad_r], axis=1) * 0.8
    )
    y = _fade(y, sr=sr, out_s=0.05)
    beats_s = np.arange(round(end_s / (60.0 / DEMO_BPM)) + 1) * (60.0 / DEMO_BPM)
    return _normalise(y), beats_s


def wander_tempo(
    y: np.ndarray,
    beats_s: np.ndarray,
    *,
    sr: int,
    depth: float,
    cycle_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A piece played with a tempo that wanders like a band's: ``+-depth`` over ``cycle_s``.

    The signal is read at a varying rate, ``1 + depth * sin(2 pi u / cycle_s)`` seconds of
    ``y`` per second of the output ``u`` (linear interpolation between samples, so pitch
    follows the rate as on a varispeed tape; a drum kit stays a drum kit), and every beat
    moves with its sample. The output is as long as the part of ``y`` it reaches.

    Parameters
    ----------
    y : np.ndarray [shape=(n,)]
        Mono signal at ``sr``.
    beats_s : np.ndarray [shape=(B,)] [s]
        Its beat times.
    sr : int >= 8000 [Hz]
    depth : float in [0, 0.5)
        Largest relative change of the tempo.
    cycle_s : float > 0 [s]
        Period of the change.

    Returns
    -------
    (y_out, beats_out) : np.ndarray [shape=(m,)] float32 and [shape=(B',)] [s]
        The beats that fall inside ``y_out``.
    """
    _check_sr(sr)
    if not 0.0 <= depth < 0.5 or cycle_s <= 0:
        raise ParameterError(f"depth={depth} must be in [0, 0.5) and cycle_s={cycle_s} > 0")
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 1:
        raise ParameterError(f"y must be mono with shape (n,), got shape {y.shape}")
    n = y.shape[0]
    # source position [samples] of each output sample: the integral of the rate
    u = np.arange(int(n / (1.0 - depth)) + 1, dtype=np.float64) / sr
    rate = 1.0 + depth * np.sin(2.0 * np.pi * u / cycle_s)
    src = np.concatenate([[0.0], np.cumsum(rate[:-1])])
    m = int(np.searchsorted(src, n - 1, side="right"))
    src, u = src[:m], u[:m]
    out = np.interp(src, np.arange(n, dtype=np.float64), y).astype(np.float32)
    beats = np.asarray(beats_s, dtype=np.float64)
    beats = beats[beats * sr <= src[-1]]
    return out, np.interp(beats * sr, src, u)
