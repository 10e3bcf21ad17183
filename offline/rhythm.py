"""Music rhythm of the paper's §5.3 (Eq. 17-19): onset component, tempo, phase, beats.

The chain is ``X(t, k)`` (the CQT of :mod:`offline.cqt`) -> ``d(t, k)`` (Eq. 17-18) ->
``D(t) = sum_k d(t, k)``, plus a percussive flux above C6 (not in the paper, see
:func:`percussive_flux`) -> the beat period from the autocorrelation of ``D``, its
metrical level settled (:func:`estimate_tempo`) -> the phase from the cross-correlation
of ``D`` with a pulse train -> beats as local maxima of ``D`` near the expected times,
chosen jointly (:func:`track_beats_frames`). Eq. 19 is the impulse train of those beats
(:func:`rhythm_feature`).

All times inside are in frames (``fps = sr / hop_length`` frames per second); the public
:func:`track_beats` returns seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offline.dsp import gaussian_filter1d, maximum_filter1d, uniform_filter1d
from offline.errors import ParameterError

BPM_MIN: float = 50.0
"""Slowest tempo considered [beats / min]."""
BPM_MAX: float = 200.0
"""Fastest tempo considered [beats / min]."""
PRIOR_BPM: float = 120.0
"""Centre of the tempo prior that settles the metrical level [beats / min]."""
PRIOR_OCTAVES: float = 0.9
"""Width (standard deviation) of the log2-Gaussian tempo prior [octaves]."""
COMPRESSION: float = 100.0
"""Gain inside ``log1p(gain * X / max X)`` before Eq. 17: onsets of quiet notes count too."""
PERCUSSIVE_WEIGHT: float = 3.0
"""Weight of the percussive flux against the tonal onset component in ``D(t)``."""
PERCUSSIVE_FMIN_HZ: float = 1046.5
"""Lower edge of the percussive band: C6, the top of the paper's CQT [Hz]."""
PERCUSSIVE_N_FFT: int = 512
"""Window of the percussive STFT [samples] at the analysis rate (23 ms at 22 050 Hz)."""
FLUX_CHUNK: int = 4096
"""Frames of :func:`percussive_flux`'s spectrum computed at a time (about 40 s of audio)."""
TIGHTNESS: float = 400.0
"""Cost of a beat interval that departs from the period: ``TIGHTNESS * log(d / P)^2``."""
ALTERNATION_SLOWER: float = 0.3
"""Pulses alternating weaker than this (weak / strong) are a subdivision: halve the tempo."""
EVEN_FASTER: float = 0.65
"""Midpoints and alternate pulses both at least this strong: the beat is twice as fast."""
SWING_RANGE: tuple[float, float] = (0.55, 0.75)
"""Where a swung eighth may fall inside its beat [fraction of the beat]: 0.5 is straight,
2/3 a triplet swing, 0.75 a dotted one."""
SWING_MIN: float = 0.3
"""A swung eighth at least this strong against the beat's own onset makes a swung beat."""
STRAIGHT_MAX: float = 0.35
"""...provided the straight eighth (half a beat) is weaker than this share of the swung one."""
SWING_APART: float = 0.06
"""How far from the swung eighth the rest of the beat starts [fraction of the beat]."""
SWING_SUPPORT: float = 1.0
"""Weight of a beat's swung eighth in that beat's salience (:func:`swing_support`)."""


def compress(X: np.ndarray, *, gain: float = COMPRESSION, peak: float | None = None) -> np.ndarray:
    """Log-compressed, level-independent CQT magnitudes ``log1p(gain * X / max(X))``.

    Eq. 17 compares raw powers, which lets the loudest instrument decide every onset; a
    logarithm of the magnitude (as loudness is perceived) lets softer notes count, and
    dividing by the file's maximum makes the result independent of the recording level.

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)], non-negative
    gain : float > 0
    peak : float, optional
        The file's maximum, when ``X`` is only a part of it.

    Returns
    -------
    np.ndarray [shape=(T, K)], float32, in ``[0, log1p(gain)]``
    """
    if peak is None:
        peak = float(np.max(X)) if X.size else 0.0
    if peak <= 0.0:
        return np.zeros_like(X, dtype=np.float32)
    return np.log1p(gain * (X / peak)).astype(np.float32)


def onset_components(X: np.ndarray) -> np.ndarray:
    """The onset component ``d(t, k)`` of Eq. 17-18 (after Goto 2001).

    ``PrevPow = max(X(t-1, k), X(t-1, k-1), X(t-1, k+1))`` (Eq. 18); where both
    ``X(t, k)`` and ``X(t+1, k)`` reach at least ``PrevPow``, ``d(t, k)`` is
    ``max(X(t, k), X(t+1, k)) - PrevPow``, elsewhere 0 (Eq. 17). The first frame has no
    previous frame and the last no next one; both get ``d = 0``. Frame ``t`` thus needs
    frame ``t + 1``: a causal version lags by one hop.

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)], non-negative
        CQT magnitudes (raw or :func:`compress`-ed).

    Returns
    -------
    d : np.ndarray [shape=(T, K)], float32, non-negative
    """
    X = np.asarray(X, dtype=np.float32)
    if X.ndim != 2:
        raise ParameterError(f"X must have shape (T, K), got {X.shape}")
    d = np.zeros_like(X)
    if X.shape[0] < 3:
        return d
    prev = X[:-2]
    prev_pow = prev.copy()
    prev_pow[:, 1:] = np.maximum(prev_pow[:, 1:], prev[:, :-1])
    prev_pow[:, :-1] = np.maximum(prev_pow[:, :-1], prev[:, 1:])
    cur, nxt = X[1:-1], X[2:]
    rise = np.maximum(cur, nxt) - prev_pow
    d[1:-1] = np.where(np.minimum(cur, nxt) >= prev_pow, rise, 0.0)
    return d


def tonal_onset(X: np.ndarray, *, gain: float = COMPRESSION) -> np.ndarray:
    """Total onset component ``D(t) = sum_k d(t, k)`` of §5.3, on compressed magnitudes.

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)]
        CQT magnitudes from :func:`offline.cqt.cqt`.
    gain : float > 0
        See :func:`compress`.

    Returns
    -------
    np.ndarray [shape=(T,)], float32, non-negative
    """
    return onset_components(compress(X, gain=gain)).sum(axis=1)


def percussive_flux(
    y: np.ndarray,
    *,
    sr: int,
    hop_length: int,
    n_fft: int = PERCUSSIVE_N_FFT,
    fmin_hz: float = PERCUSSIVE_FMIN_HZ,
    gain: float = COMPRESSION,
) -> np.ndarray:
    """Spectral flux above C6: the onsets of drums, which the paper's CQT does not see.

    Not in the paper. The CQT of Eq. 7 spans C3..C6 (131-1047 Hz), where pitched notes
    live; the snare, hi-hat and cymbal strokes that mark the beat in most dance music put
    their energy above it, and a kick's below. Here the magnitude STFT (Hann window of
    ``n_fft`` samples, frames centred on ``t * hop_length`` like the CQT's) is compressed
    as in :func:`compress`, and the positive frame-to-frame increase is summed over the
    bins above ``fmin_hz``. Linear-frequency bins weight the wide noise band of a
    cymbal as a listener does, where a constant-Q band would give it a few semitones.

    Measured on the 10 pieces of ``shared/data/music/beats`` (``benchmarks/beats.py``):
    with the tonal component alone three pieces are tracked on the off-beat; with this
    term they are not.

    The kick's band (below C3) is not in the envelope. Tried: its flux (30-130 Hz, a
    2048-point STFT) added with weight 1 fixed dembow grooves read at 4/3 of their tempo
    (synthetic, 90 and 110 BPM: F 0.28 -> 1.00) and left the ten pieces as they were, but
    with weight 1.25 a swung 135 BPM piece with its bass on 1 and 3 (slow_neasy_redfarn)
    fell to half tempo: not kept (``benchmarks/README.md``, session 20).

    Parameters
    ----------
    y : np.ndarray [shape=(n_samples,)]
        Mono audio at ``sr``.
    sr : int > 0 [Hz]
    hop_length : int > 0 [samples]
        The CQT's hop, so both envelopes have one value per CQT frame.
    n_fft : int > 0 [samples]
    fmin_hz : float [Hz]
    gain : float > 0

    Returns
    -------
    np.ndarray [shape=(T,)], float32, non-negative, ``T = 1 + (n_samples - 1) // hop_length``
    """
    y = np.asarray(y, dtype=np.float32)
    if y.ndim != 1:
        raise ParameterError(f"y must be mono with shape (n_samples,), got shape {y.shape}")
    n_frames = 1 + max(0, y.shape[0] - 1) // hop_length
    padded = np.zeros(y.shape[0] + n_fft, dtype=np.float32)
    padded[n_fft // 2 : n_fft // 2 + y.shape[0]] = y
    windows = np.lib.stride_tricks.sliding_window_view(padded, n_fft)[::hop_length][:n_frames]
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
    band = freqs >= fmin_hz
    window = np.hanning(n_fft).astype(np.float32)
    flux = np.zeros(n_frames, dtype=np.float32)

    def spectra(a: int, b: int) -> np.ndarray:
        return np.abs(np.fft.rfft(windows[a:b] * window, axis=1))[:, band]

    # bounded memory: a chunk's spectra at a time, twice (the file's peak first, as
    # compress needs it); the whole file's spectra were 1.1 GB for 30 minutes
    chunks = [(a, min(n_frames, a + FLUX_CHUNK)) for a in range(0, n_frames, FLUX_CHUNK)]
    peak = max((float(np.max(spectra(a, b))) for a, b in chunks if b > a), default=0.0)
    prev: np.ndarray | None = None
    for a, b in chunks:
        comp = compress(spectra(a, b), gain=gain, peak=peak)
        if prev is not None:
            comp = np.concatenate([prev, comp])
        rise = np.maximum(comp[1:] - comp[:-1], 0.0).sum(axis=1)
        flux[b - rise.shape[0] : b] = rise
        prev = comp[-1:]
    return flux


def onset_envelope(
    X: np.ndarray,
    percussive: np.ndarray | None = None,
    *,
    weight: float = PERCUSSIVE_WEIGHT,
    gain: float = COMPRESSION,
    tonal: np.ndarray | None = None,
) -> np.ndarray:
    """The onset envelope ``D(t)`` the tracker uses: tonal (Eq. 17-18) plus percussive.

    ``D = D_tonal / mean(D_tonal) + weight * D_perc / mean(D_perc)``: each part is
    divided by its own mean so that neither the loudness of the file nor the number of
    bins decides their balance. Without ``percussive`` this is the paper's ``D(t)``
    (divided by its mean).

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)]
        CQT magnitudes.
    percussive : np.ndarray [shape=(T,)] or None
        :func:`percussive_flux` of the same audio and hop.
    weight : float >= 0
        :data:`PERCUSSIVE_WEIGHT`; the benchmark found 2 to 6 equally good, 1 too little.
    tonal : np.ndarray [shape=(T,)] or None
        :func:`tonal_onset` of ``X`` at ``gain``, when the caller has it already.

    Returns
    -------
    D : np.ndarray [shape=(T,)], float32, non-negative, mean ``1 + weight``
    """
    tonal = tonal_onset(X, gain=gain) if tonal is None else tonal
    out = _unit_mean(tonal)
    if percussive is not None:
        if percussive.shape != tonal.shape:
            raise ParameterError(
                f"percussive has shape {percussive.shape}, the CQT has {tonal.shape[0]} frames"
            )
        out = out + weight * _unit_mean(percussive)
    return out.astype(np.float32)


def _unit_mean(x: np.ndarray) -> np.ndarray:
    m = float(np.mean(x)) if x.size else 0.0
    return x / m if m > 0 else np.zeros_like(x)


def _normalised_envelope(D: np.ndarray, fps: float) -> np.ndarray:
    """``D`` less its local mean over about one second, negative part cut off."""
    local = uniform_filter1d(D.astype(np.float64), size=max(3, round(fps)), mode="nearest")
    return np.maximum(D - local, 0.0)


def beat_salience(D: np.ndarray, *, fps: float) -> np.ndarray:
    """The envelope the beat trackers pick beats from: ``D`` less its local mean (about one
    second, negative part cut off), smoothed by a Gaussian of one frame, in units of its
    standard deviation. Used by :func:`track_beats_frames` and by the streaming tracker.

    Parameters
    ----------
    D : np.ndarray [shape=(T,)]
    fps : float > 0 [frames / s]

    Returns
    -------
    np.ndarray [shape=(T,)], float64, non-negative
    """
    x = gaussian_filter1d(_normalised_envelope(np.asarray(D, dtype=np.float64), fps), 1.0)
    return x / (x.std() + 1e-12)


def tempo_autocorrelation(D: np.ndarray, *, fps: float) -> np.ndarray:
    """Autocorrelation of the onset envelope, ``r(tau) = sum_t D'(t) D'(t + tau)``.

    ``D'`` is ``D`` less its local mean; ``r`` is normalised so that ``r(0) = 1``.

    Returns
    -------
    r : np.ndarray [shape=(T,)], float64 [lag in frames]
    """
    x = _normalised_envelope(D, fps)
    x = x - x.mean()
    n = x.shape[0]
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(x, size)
    r = np.fft.irfft(spec * np.conj(spec), size)[:n]
    return r / r[0] if r[0] > 0 else r


def tempo_prior(
    bpm: np.ndarray, *, prior_bpm: float = PRIOR_BPM, octaves: float = PRIOR_OCTAVES
) -> np.ndarray:
    """Log2-Gaussian weight over tempi, 1 at ``prior_bpm``."""
    return np.exp(-0.5 * (np.log2(bpm / prior_bpm) / octaves) ** 2)


def pulse_train_means(x: np.ndarray, periods: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Mean of ``x`` sampled on pulse trains: the cross-correlation of §5.3 at given phases.

    For each period ``P_i`` and each phase ``phi_ij`` (frames), the mean of ``x`` at
    ``phi_ij + k P_i`` for every ``k >= 0`` inside the envelope, linearly interpolated
    between frames. The offline estimator scans every phase of a period with it; the
    streaming tracker's phase judge reads it at the grids it weighs.

    Parameters
    ----------
    x : np.ndarray [shape=(T,)]
    periods : np.ndarray [shape=(n,)] [frames], > 0
    phases : np.ndarray [shape=(n, m)] [frames], in ``[0, T)``; NaN where unused

    Returns
    -------
    np.ndarray [shape=(n, m)], float64; -inf where the phase is NaN
    """
    n = x.shape[0]
    periods = np.asarray(periods, dtype=np.float64)
    phases = np.asarray(phases, dtype=np.float64)
    used = np.isfinite(phases)
    ph = np.where(used, phases, 0.0)
    m = int(np.floor((n - 1) / periods.min())) + 1
    pos = ph[:, :, None] + periods[:, None, None] * np.arange(m, dtype=np.float64)
    valid = (pos >= 0.0) & (pos <= n - 1)
    lo = pos.astype(np.intp)  # floor, pos >= 0 where valid
    frac = pos - lo
    # pulses past the end read frame n: value 0, slope 0 (one gather each, no masks)
    lo[~valid] = n
    x0 = np.zeros(n + 1, dtype=np.float64)
    x0[:n] = x
    slope = np.zeros(n + 1, dtype=np.float64)
    slope[: n - 1] = np.diff(x0[:n])
    vals = x0.take(lo)
    vals += frac * slope.take(lo)
    sums = vals.sum(axis=2) / np.maximum(np.count_nonzero(valid, axis=2), 1)
    return np.where(used, sums, -np.inf)


def _comb_scores(x: np.ndarray, periods: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best mean of ``x`` sampled on a pulse train of each period, over phases.

    :func:`pulse_train_means` for each period ``P`` (frames) at every phase
    ``0 <= phi < P`` in ``ceil(P)`` steps. All periods at once (one array operation).

    Returns
    -------
    (scores, phases) : np.ndarray [shape=(n_periods,)] each; the mean value on the
        pulses at the best phase, and that phase [frames].
    """
    periods = np.asarray(periods, dtype=np.float64)
    n_phases = np.maximum(1, np.ceil(periods)).astype(int)
    j = np.arange(int(n_phases.max()))
    phases = j[None, :] * (periods / n_phases)[:, None]  # (n_periods, n_phase)
    phases = np.where(j[None, :] < n_phases[:, None], phases, np.nan)
    sums = pulse_train_means(x, periods, phases)
    best = np.argmax(sums, axis=1)
    rows = np.arange(periods.size)
    return sums[rows, best], phases[rows, best]


def _comb_score(x: np.ndarray, period: float) -> tuple[float, float]:
    """:func:`_comb_scores` of one period: (mean value on the pulses, best phase [frames])."""
    scores, phases = _comb_scores(x, np.array([period]))
    return float(scores[0]), float(phases[0])


@dataclass(frozen=True)
class TempoEstimate:
    """Beat period and phase of a whole piece.

    Attributes
    ----------
    period_frames : float
        Average beat interval [frames]; ``60 * fps / period_frames`` is the tempo [BPM].
    phase_frames : float
        Frame of the first beat of the best-fitting pulse train, in ``[0, period_frames)``.
    bpm : float
        Tempo [beats / min].
    swing : float or None
        Where the swung eighth falls in the beat (:data:`SWING_RANGE`), None in straight
        time (:func:`swing_of`).
    """

    period_frames: float
    phase_frames: float
    bpm: float
    swing: float | None = None


def estimate_tempo(
    D: np.ndarray,
    *,
    fps: float,
    bpm_min: float = BPM_MIN,
    bpm_max: float = BPM_MAX,
    prior_bpm: float = PRIOR_BPM,
) -> TempoEstimate:
    """Average beat interval (autocorrelation of D) and phase (pulse-train cross-correlation).

    §5.3: "we calculate the auto-correlation function of D(t) to estimate the average
    rhythm interval. Then, the starting time is estimated by calculating the
    cross-correlation function between D(t) and pulse sequence".

    The half/double-tempo guard, which the paper does not discuss: the autocorrelation
    peaks at every multiple of the beat period (and, in syncopated pieces, at 1.5
    periods), and the first few are often equally high. Each lag ``tau`` that is a local
    maximum is scored by its *metrical* autocorrelation
    ``r(tau) + (r(tau / 2) + r(2 tau)) / 2`` (a beat is subdivided and grouped; a dotted
    1.5-beat lag has nothing at 0.75 beats) times a log2-Gaussian prior centred on
    ``prior_bpm``, 0.9 octave wide, which settles between levels that are otherwise
    equally supported. Tempi far from 120 BPM can still lose to their half or double:
    a 180 BPM piece may come out at 90, which is a danceable beat (its AMLt stays high).
    The period is then refined to a fraction of a frame by maximising the pulse-train
    score over nearby periods, so the grid does not drift over a long constant-tempo piece.

    Parameters
    ----------
    D : np.ndarray [shape=(T,)]
        Onset envelope (:func:`onset_envelope`).
    fps : float > 0 [frames / s]
    bpm_min, bpm_max : float [beats / min]
        Range of tempi searched.
    prior_bpm : float [beats / min]
        Centre of the prior.

    Returns
    -------
    TempoEstimate
    """
    if fps <= 0:
        raise ParameterError(f"fps={fps} must be positive")
    if not 0 < bpm_min < bpm_max:
        raise ParameterError(f"need 0 < bpm_min={bpm_min} < bpm_max={bpm_max}")
    D = np.asarray(D, dtype=np.float64)
    x = _normalised_envelope(D, fps)
    # [frames / sec] * [60 sec / min] / [beats / min] = [frames / beat]
    lag_min = max(2, int(np.floor(60.0 * fps / bpm_max)))
    lag_max = int(np.ceil(60.0 * fps / bpm_min))
    if D.shape[0] < 2 * lag_max or not np.any(x > 0):
        raise ParameterError(
            f"the onset envelope has {D.shape[0]} frames and no clear onsets; "
            f"at least {2 * lag_max} frames with onsets are needed to estimate a tempo"
        )
    r = tempo_autocorrelation(D, fps=fps)
    lags = np.arange(lag_min, lag_max + 1)
    bpm = 60.0 * fps / lags
    # Keep only local maxima of the autocorrelation: a peak's shoulder is not a tempo.
    nxt = r[np.minimum(lags + 1, r.shape[0] - 1)]
    is_peak = (r[lags] >= r[lags - 1]) & (r[lags] >= nxt) & (r[lags] > 0)
    metrical = _metrical_autocorrelation(r, lags.astype(float))
    score = np.where(
        is_peak, np.maximum(metrical, 0.0) * tempo_prior(bpm, prior_bpm=prior_bpm), 0.0
    )
    best_lag = float(lags[int(np.argmax(score))])
    period = _refine_period(x, best_lag)
    period = _settle_level(x, period, lag_min=lag_min, lag_max=lag_max)
    period = _settle_swing(x, period, lag_min=lag_min, lag_max=lag_max)
    _, phase = _comb_score(x, period)
    swing = swing_of(x, period, phase)
    if swing is not None and swing < 0.5:
        # the pulse train sits on the swung eighths: the beat is the onset the long
        # interval follows, ``1 - swing`` of a beat later
        phase = (phase + swing * period) % period
        swing = 1.0 - swing
    return TempoEstimate(period, phase, 60.0 * fps / period, swing)


def _metrical_autocorrelation(r: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``r(tau) + (r(tau / 2) + r(2 tau)) / 2``, interpolated between frames.

    A beat period sits inside a metrical tree: its half (the subdivision) and its double
    (half a bar) repeat too. A lag of 1.5 or 2/3 beats, the 3:2 confusion of syncopated
    pieces whose dotted rhythms make ``r(1.5 T)`` as high as ``r(T)``, has no such
    support: its half, 0.75 beat, is where the autocorrelation is lowest.
    """
    grid = np.arange(r.shape[0], dtype=np.float64)
    at = lambda m: np.interp(m * lags, grid, r, right=0.0)  # noqa: E731
    return at(1.0) + 0.5 * (at(0.5) + at(2.0))


def pulse_contrast(x: np.ndarray, period: float) -> tuple[float, float]:
    """How a pulse train of ``period`` frames sits on the envelope ``x``.

    With the best phase, ``v_n`` is the envelope's maximum within +-2 frames of pulse
    ``n`` and ``m_n`` the same half a period later. Returns ``(alternation, midpoint)``:
    ``alternation = min(mean v_even, mean v_odd) / max(...)`` (1 when every pulse is
    alike, near 0 when every other pulse is empty) and ``midpoint = mean m / mean v``
    (near 0 when nothing happens between pulses, near 1 when it is just as strong).
    """
    xm = maximum_filter1d(x, size=5, mode="nearest")
    _, phase = _comb_score(xm, period)
    n = x.shape[0]
    count = int((n - 1 - phase) // period) + 1
    if count < 4:
        return 1.0, 0.0
    pos = np.round(phase + period * np.arange(count)).astype(int)
    v = xm[pos]
    mid = xm[np.minimum(np.round(pos + period / 2).astype(int), n - 1)]
    even, odd = float(v[0::2].mean()), float(v[1::2].mean())
    top = max(even, odd)
    if top <= 0:
        return 1.0, 0.0
    return min(even, odd) / top, float(mid.mean()) / float(v.mean())


def beat_profile(x: np.ndarray, period: float, phase: float, fractions: np.ndarray) -> np.ndarray:
    """Mean of ``x`` (max-filtered over +-1 frame) at ``phase + k * period + f * period``.

    The rhythm inside one beat, averaged over every beat of the envelope: for each
    fraction ``f`` of the beat, the mean onset strength that far after each pulse of the
    grid (``period``, ``phase`` in frames). Straight eighths put a peak at 0.5, swung
    ones at about 2/3 (:data:`SWING_RANGE`).

    Parameters
    ----------
    x : np.ndarray [shape=(T,)], non-negative
    period, phase : float [frames]
    fractions : np.ndarray [shape=(F,)] [fractions of the beat]

    Returns
    -------
    np.ndarray [shape=(F,)], float64
    """
    n = x.shape[0]
    fractions = np.asarray(fractions, dtype=np.float64)
    count = int((n - 1 - phase - period * float(fractions.max(initial=0.0))) // period) + 1
    if count < 2:
        return np.zeros(fractions.size)
    xm = maximum_filter1d(np.asarray(x, dtype=np.float64), size=3, mode="nearest")
    pos = phase + period * (np.arange(count)[:, None] + fractions[None, :])
    return np.interp(pos, np.arange(n, dtype=np.float64), xm).mean(axis=0)


def swing_of(x: np.ndarray, period: float, phase: float) -> float | None:
    """Where the swung eighth sits in a beat of ``period`` frames, or None for straight time.

    The profile of :func:`beat_profile` inside the beat (``[0.1, 0.9]``): a beat is
    swung when the strongest point of :data:`SWING_RANGE` (or of ``1 - SWING_RANGE``,
    for a grid that sits on the swung eighths themselves) is at least :data:`SWING_MIN`
    of the beat's own strength and everything else in the beat, more than
    :data:`SWING_APART` from it, is under :data:`STRAIGHT_MAX` of it: the straight eighth
    at 0.5, the mirror image ``1 - swing`` (onsets at both thirds are a triplet feel, or
    a straight beat read at 2/3 of its tempo), any other onset (a half-bar grid holds the
    next beat and its eighth). Not in the paper, which assumes straight time.

    Returns
    -------
    float or None
        The swing fraction as seen from the grid: in ``SWING_RANGE`` when the grid is on
        the beat (the long interval follows it), in ``1 - SWING_RANGE`` when it is on the
        swung eighths (the short one follows).
    """
    fr = np.linspace(0.1, 0.9, 81)
    prof = beat_profile(x, period, phase, np.concatenate([[0.0], fr]))
    base, prof = prof[0], prof[1:]
    if base <= 0:
        return None
    lo, hi = SWING_RANGE
    swung = ((fr >= lo) & (fr <= hi)) | ((fr >= 1 - hi) & (fr <= 1 - lo))
    k = int(np.argmax(np.where(swung, prof, -np.inf)))
    # everything else in the beat must be weak: the straight eighth, the mirror image
    # (onsets at both 1/3 and 2/3 are triplets, or a straight beat read at 2/3 of its
    # tempo), and any other onset (a half-bar grid has the next beat and its eighth)
    rest = np.abs(fr - fr[k]) > SWING_APART
    if prof[k] >= SWING_MIN * base and float(prof[rest].max()) <= STRAIGHT_MAX * prof[k]:
        return float(fr[k])
    return None


def swing_support(x: np.ndarray, period: float, swing: float | None) -> np.ndarray:
    """A beat's salience with its swung eighth's: ``x(t) + SWING_SUPPORT * x(t + swing P)``.

    In swung time the eighth after a beat is often louder than the beat (a ride cymbal,
    comping on the "and"); a tracker that follows the loudest onsets then sits on the
    eighths, a third of a beat early. Here a beat candidate collects the onset one
    long interval (``swing`` of the period ``P``) later; the eighth's own candidate
    finds nothing there (``2 swing P`` after the beat lies in the next beat's short
    interval), so the beat wins. With ``swing=None`` this returns ``x`` unchanged. Not
    in the paper.

    Parameters
    ----------
    x : np.ndarray [shape=(T,)]
    period : float [frames]
    swing : float or None [fraction of the beat]

    Returns
    -------
    np.ndarray [shape=(T,)], float64
    """
    x = np.asarray(x, dtype=np.float64)
    if swing is None:
        return x
    n = x.shape[0]
    xm = maximum_filter1d(x, size=5, mode="nearest")
    later = np.interp(np.arange(n) + swing * period, np.arange(n, dtype=np.float64), xm, right=0.0)
    return x + SWING_SUPPORT * later


def _settle_swing(x: np.ndarray, period: float, *, lag_min: int, lag_max: int) -> float:
    """Move to the metrical level whose beat is swung, where the pulses say so.

    In swung time the eighth notes fall at 0 and about 2/3 of each beat, not at 0 and
    1/2, so the metrical autocorrelation of :func:`estimate_tempo` finds no subdivision
    under the true beat. A fast swing is then read at its half-bar (a 135 BPM swing at
    67 BPM) and a slow one at twice its tempo, the grid on beats and swung eighths
    alike (a 90 BPM swing at 180). Of ``period``, its double and its half, the slowest
    level with a swung profile (:func:`swing_of`) is the beat: the double of a swung beat
    has the beat itself at 0.5 (straight), while the half of one looks swung too (its
    grid on beats and eighths). A straight beat looks swung at none of the three.
    """
    for level in (2.0, 1.0, 0.5):
        other = level * period
        if not lag_min <= other <= lag_max:
            continue
        if level != 1.0:  # the profile smears over a long piece unless the period is exact
            other, phase = _refine(x, other, span=0.01, steps=41)
        else:
            _, phase = _comb_score(x, other)
        if swing_of(x, other, phase) is not None:
            return other
    return period


def _settle_level(x: np.ndarray, period: float, *, lag_min: int, lag_max: int) -> float:
    """Move one metrical level slower or faster where the pulses say so.

    The prior of :func:`estimate_tempo` prefers tempi near 120 BPM, which is right for
    most music but not for a 60 BPM rock beat whose hi-hat plays eighths (it would read
    120) nor for a 180 BPM metronome (it would read 90). Where every other pulse is much
    weaker than its neighbours (alternation below :data:`ALTERNATION_SLOWER`) the weak
    pulses are a subdivision and the period doubles; where the midpoints between pulses
    are as strong as the pulses and the pulses alike (both above :data:`EVEN_FASTER`)
    the period halves. At most one step is taken.
    """
    alternation, midpoint = pulse_contrast(x, period)
    if alternation < ALTERNATION_SLOWER and 2 * period <= lag_max:
        return _refine_period(x, 2 * period, span=0.01, steps=11)
    if alternation > EVEN_FASTER and midpoint > EVEN_FASTER and period / 2 >= lag_min:
        return _refine_period(x, period / 2, span=0.01, steps=11)
    return period


def _refine_period(x: np.ndarray, lag: float, *, span: float = 0.04, steps: int = 41) -> float:
    """Period within ``lag * (1 +- span)`` whose best-phased pulse train collects most of ``x``."""
    return _refine(x, lag, span=span, steps=steps)[0]


def _refine(x: np.ndarray, lag: float, *, span: float, steps: int) -> tuple[float, float]:
    """:func:`_refine_period` with the best phase of that period [frames]: (period, phase)."""
    cands = lag * (1.0 + np.linspace(-span, span, steps))
    scores, phases = _comb_scores(x, cands)
    best = int(np.argmax(scores))
    return float(cands[best]), float(phases[best])


def _trim_to_active(beats: np.ndarray, x: np.ndarray, *, floor: float, margin: float) -> np.ndarray:
    """Drop beats more than ``margin`` frames before the first or after the last onset.

    Inside a piece a rest does not stop the beat, but a lead-in or a tail of silence or
    reverb has none.
    """
    active = np.flatnonzero(x > floor)
    if active.size == 0:
        return beats[:0]
    keep = (beats >= active[0] - margin) & (beats <= active[-1] + margin)
    return beats[keep]


def track_beats_frames(
    D: np.ndarray, tempo: TempoEstimate, *, fps: float, tightness: float = TIGHTNESS
) -> np.ndarray:
    """Beats as local maxima of ``D`` near the expected times, chosen jointly (§5.3).

    The paper "tracks the local maximum around the estimated rhythm". Done greedily, one
    beat after another, a single strong off-grid onset (a syncopation, a fill) pulls the
    next expectation off and the track can slide onto the off-beat for many bars; we
    measured exactly that on 3 of the 10 reference pieces. So every beat is still a
    (smoothed) local maximum near one period after the previous beat, but the whole
    sequence is chosen at once by dynamic programming: it maximises

        ``sum_i x(b_i) - tightness * sum_i log((b_i - b_{i-1}) / P)^2``

    where ``x`` is the envelope less its local mean, smoothed (Gaussian, 1 frame) and
    divided by its standard deviation, and ``P`` the period of :func:`estimate_tempo`.
    Intervals between 0.8 P and 1.25 P are allowed; with ``tightness = 400`` an interval
    5% off costs about one standard deviation of onset strength, so slow drift is
    followed and single stray onsets are not. The pulse-train phase is not needed: the
    optimum finds it, and agrees with it on steady pieces.

    Parameters
    ----------
    D : np.ndarray [shape=(T,)]
    tempo : TempoEstimate
    fps : float > 0 [frames / s]
    tightness : float > 0

    Returns
    -------
    beats : np.ndarray [shape=(n_beats,)], float64 [frames], increasing
    """
    x = swing_support(beat_salience(D, fps=fps), tempo.period_frames, tempo.swing)
    n = x.shape[0]
    period = tempo.period_frames
    lo, hi = max(1, int(np.floor(0.8 * period))), int(np.ceil(1.25 * period))
    intervals = np.arange(lo, hi + 1)
    penalty = tightness * np.log(intervals / period) ** 2
    score = x.copy()
    back = np.full(n, -1, dtype=np.int64)
    for t in range(lo, n):
        prev = t - intervals
        ok = prev >= 0
        cand = np.where(ok, score[np.maximum(prev, 0)] - penalty, -np.inf)
        j = int(np.argmax(cand))
        if cand[j] > 0:  # joining the chain must pay; otherwise t starts a new one
            score[t] = x[t] + cand[j]
            back[t] = prev[j]
    if n == 0:
        return np.zeros(0)
    tail = np.arange(max(0, n - hi), n)
    t = int(tail[np.argmax(score[tail])])
    beats = [t]
    while back[t] >= 0:
        t = int(back[t])
        beats.append(t)
    floor = 0.1 * float(np.mean(x[x > 0])) if np.any(x > 0) else 0.0
    return _trim_to_active(np.asarray(beats[::-1], dtype=float), x, floor=floor, margin=period)


def track_beats(D: np.ndarray, *, fps: float) -> tuple[float, np.ndarray]:
    """Tempo and beat times of a whole piece from its onset envelope.

    Parameters
    ----------
    D : np.ndarray [shape=(T,)]
        Onset envelope, :func:`onset_envelope`.
    fps : float > 0 [frames / s]

    Returns
    -------
    tempo_bpm : float [beats / min]
        From the average beat interval.
    beats_s : np.ndarray [shape=(n_beats,)], float64 [s]
    """
    tempo = estimate_tempo(D, fps=fps)
    beats = track_beats_frames(D, tempo, fps=fps)
    return tempo.bpm, beats / fps


def rhythm_feature(beats_s: np.ndarray, n_frames: int, *, fps: float) -> np.ndarray:
    """The impulse train F_R^Music of Eq. 19: 1 at the frame of each beat, 0 elsewhere.

    Returns
    -------
    np.ndarray [shape=(n_frames,)], uint8
    """
    out = np.zeros(n_frames, dtype=np.uint8)
    idx = np.round(np.asarray(beats_s) * fps).astype(int)
    out[idx[(idx >= 0) & (idx < n_frames)]] = 1
    return out


BEAT_CONFIDENCE_MIN: float = 0.16
"""Below this :func:`beat_confidence` there is no steady beat to dance to. Measured on the
offline envelope: white and pink noise, 20 and 45 s, as WAV and through an OGG Vorbis
encoder (48 signals, six seeds) 0.113 in the mean, at most 0.145; a spoken text (espeak-ng)
0.12; the 10 annotated pieces 0.54-0.77, the four recordings 0.19 (Brahms' Hungarian Dance
No. 5, rubato) to 0.63. With the period's autocorrelation alone (``repeats=1``) noise read
0.13-0.21, the rubato Brahms 0.245: the threshold then at 0.18 took noise for music on 5
of 36 noise signals. A steady sine tone reads anything by its length and phase (its onset
envelope is a numerical ripple, blown up by the normalisation to mean 1, that repeats):
the analysis sets its confidence to 0 where :func:`has_onsets` finds none."""

TONAL_FLUX_MIN: float = 0.8
"""Mean :func:`tonal_onset` (log-compressed against the file's peak, so loudness does not
matter) below which, together with :data:`PERCUSSIVE_FLUX_MIN`, the audio has no onsets at
all and :func:`beat_confidence` is 0. Measured: steady sine tones 0.29-0.42 (5-30 s, 220
and 440 Hz); the 10 annotated pieces and the 4 recordings 1.16-2.03, noise 2.4, speech 3.2."""
PERCUSSIVE_FLUX_MIN: float = 2.0
"""Mean :func:`percussive_flux` below which (with :data:`TONAL_FLUX_MIN`) there are no
onsets: steady sine tones 0.18-0.95 (the only onset is the tone's start); music 10.6-37.8,
noise 70, speech 16."""

CONFIDENCE_WINDOW_S: float = 8.0
""":func:`beat_confidence` judges the pulse in windows this long (half overlapping), so a
tempo that drifts (rubato) is still a pulse within each window [s]."""


def has_onsets(tonal_mean: float, percussive_mean: float) -> bool:
    """Whether the audio changes at all: the mean tonal onset (:func:`tonal_onset`) and the
    mean percussive flux (:func:`percussive_flux`) are not both below their floors
    (:data:`TONAL_FLUX_MIN`, :data:`PERCUSSIVE_FLUX_MIN`). A steady tone's envelope is a
    numerical ripple that :func:`onset_envelope`'s division by its mean blows up to the
    size of a pulse, and it repeats: :func:`beat_confidence` alone read 0.07-0.64."""
    return not (tonal_mean < TONAL_FLUX_MIN and percussive_mean < PERCUSSIVE_FLUX_MIN)


def beat_confidence(D: np.ndarray, fps: float, *, repeats: int = 2) -> float:
    """How beat-like the music is, in [0, 1]: the median over windows of the pulse clarity.

    In each :data:`CONFIDENCE_WINDOW_S` window the onset envelope, less its mean over one
    second and smoothed over 0.1 s (a periodic ripple of a steady tone's envelope is not a
    beat), is autocorrelated (normalised, ``r(0) = 1``); its clarity is the highest mean of
    ``r`` at a beat period ``tau`` of 0.25-1.5 s (40-240 BPM) and at ``2 tau`` (with
    ``repeats=2``): a pulse repeats at its period and at twice it, while the highest of
    noise's chance peaks over some 125 lags has no partner at its double. Not in the paper:
    its tracker (Eq. 19) always finds a beat, in white noise too (191.7 BPM with a full
    grid).

    Parameters
    ----------
    D : np.ndarray [shape=(T,)]
        :func:`onset_envelope`.
    fps : float > 0 [frames / s]
    repeats : {1, 2}
        1: the period's autocorrelation alone. The streaming path's
        :class:`realtime_dance.stream.analysis.Steadiness` uses it: on the online envelope
        (16 s at a time) it separates noise and speech from music better than 2 does
        (at most 0.20 against 0.24 where the tempo estimates disagree; with 2, 0.14
        against 0.15).

    Returns
    -------
    float in [0, 1]; compare with :data:`BEAT_CONFIDENCE_MIN`.
    """
    if repeats not in (1, 2):
        raise ParameterError(f"repeats={repeats} must be 1 or 2")
    d = np.asarray(D, dtype=np.float64)
    if d.size < 4 or float(d.mean()) <= 0:
        return 0.0
    d = d - uniform_filter1d(d, size=max(3, round(fps)), mode="nearest")
    k = max(1, round(0.1 * fps))
    hann = np.hanning(k + 2)[1:-1]
    d = np.convolve(d, hann / hann.sum(), mode="same")
    lo, hi = max(1, round(0.25 * fps)), round(1.5 * fps)
    w = max(hi + 1, round(CONFIDENCE_WINDOW_S * fps))
    values = []
    for a in range(0, max(1, d.size - w + 1), max(1, w // 2)):
        x = d[a : a + w]
        den = float(np.dot(x, x))
        lags = np.arange(lo, min(hi, x.size - 1))
        if den <= 0 or not lags.size:
            values.append(0.0)
            continue
        top = int(min(x.size - 1, repeats * lags[-1]))
        # r[lag - 1] = x[:-lag] . x[lag:] for lag = 1..top (one FFT, not top dot products)
        size = 1 << int(np.ceil(np.log2(x.size + top + 1)))
        spec = np.fft.rfft(x, size)
        r = np.fft.irfft(spec * np.conj(spec), size)[1 : top + 1] / den
        at = r[lags - 1]
        if repeats == 2:
            at = 0.5 * (at + r[np.minimum(2 * lags, top) - 1])
        values.append(float(at.max()))
    return float(np.clip(np.median(values), 0.0, 1.0))
