"""The per-hop analysis chain: samples -> sliding CQT -> onset envelope -> beats, intensity.

One object drives the same causal kernels from any source (a capture stream, a file
being played, a simulated clock); it is fed whatever samples have arrived and returns
the beats it published, so it catches up after a stall simply by being fed more.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from offline.cqt import hop_length_for
from offline.errors import ParameterError
from offline.intensity import FLOOR, segment_intensity
from offline.rhythm import beat_confidence, has_onsets
from realtime_dance.stream.beats import Beat, OnlineBeatTracker
from realtime_dance.stream.cqt import REFERENCE_SR, SlidingCQT
from realtime_dance.stream.onset import OnlineOnset

INTENSITY_WINDOW_S: float = 4.0
"""Music the running intensity is measured over [s] (about two bars)."""


class RunningIntensity:
    """Eq. 20-21 over the last :data:`INTENSITY_WINDOW_S` of CQT frames.

    ``F_I^Music = log10(sum_{k >= C4} X_peak(k)^2 f_k^2)`` of the mean spectrum of the
    window (:func:`offline.intensity.segment_intensity`, whose segment is here a sliding
    window instead of a structural segment: the streaming path has no structure yet).

    Parameters
    ----------
    freqs_hz : np.ndarray [shape=(K,)] [Hz]
    fps : float [frames / s]
    """

    def __init__(self, freqs_hz: np.ndarray, *, fps: float) -> None:
        self.freqs_hz = np.asarray(freqs_hz, dtype=np.float64)
        self._n = max(1, round(INTENSITY_WINDOW_S * fps))
        self._ring = np.zeros((self._n, self.freqs_hz.size), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        """Forget the stream."""
        self._ring[:] = 0.0
        self._count = 0

    def push(self, X: np.ndarray) -> None:
        """Add one CQT frame (shape ``(K,)``)."""
        self._ring[self._count % self._n] = X
        self._count += 1

    def value(self) -> float:
        """The intensity of the window now (log10 units, as Eq. 21)."""
        # the mean spectrum does not depend on the order of the frames: the ring will do
        m = min(self._count, self._n)
        if m == 0:
            return float(np.log10(FLOOR))
        return segment_intensity(self._ring, 0, m, freqs_hz=self.freqs_hz)


STEADY_WINDOW_S: float = 16.0
"""Envelope each pulse-clarity value of :class:`Steadiness` is taken over [s] ..."""
STEADY_EVERY_S: float = 1.0
"""... one value this often [s] ..."""
STEADY_VALUES: int = 16
"""... and the median of the last this many is the running clarity."""
STEADY_MIN_S: float = 8.0
"""Sound before :class:`Steadiness` judges [s] (until then it says nothing)."""
STEADY_CLARITY: float = 0.21
"""Running pulse clarity below which the stream may have no beat. Measured on the online
envelope (``dance play`` chain), every half second after the first 8 s: white, pink and
Vorbis-encoded white noise and a spoken text (espeak-ng) at most 0.20 (pink); the 10
annotated pieces and the 4 recordings at least 0.22 (keep_on_rolling's quiet bars) and
0.24 (Brahms' Hungarian Dance No. 5, rubato), with ``repeats=1`` (the period alone; the
offline default of the period and its double read noise and speech at most 0.14 here,
Tchaikovsky's Sugar Plum Fairy 0.15). The offline
:data:`offline.rhythm.BEAT_CONFIDENCE_MIN` (0.16, whole file, ``repeats=2``) does not
carry over. A steady tone reads 0.21-0.39 and is told by
its lack of onsets instead (:func:`offline.rhythm.has_onsets`)."""
STEADY_AGREE: float = 0.9
"""Share of the last tempo estimates that agree (within 5 % of their median, metrical
relatives counted; :data:`AGREE_MIN` or more of them) below which the stream may have no
beat: noise at most 0.82, speech 0.73; most music 0.9-1.0 (keep_on_rolling's quiet bars
0.91), a rubato or fading stretch anything down to 0. The stream has no steady beat only
where both fall short (:meth:`Steadiness.steady`): a rubato piece keeps its clarity, a
quiet steady one its agreeing tempo."""
AGREE_MIN: int = 32
"""Fewest tempo estimates (8 s of them) :meth:`Steadiness.agreement` judges."""
_RELATIVES = np.log(np.array([1.0, 2.0, 0.5, 1.5, 2.0 / 3.0, 3.0, 1.0 / 3.0]))


class Steadiness:
    """Whether the stream has a steady beat to dance to (issue 16, streaming).

    Two running measures, each a causal version of what the offline analysis reports:
    the pulse clarity (:func:`offline.rhythm.beat_confidence` of the last
    :data:`STEADY_WINDOW_S` of onset envelope, every :data:`STEADY_EVERY_S`, median of the
    last :data:`STEADY_VALUES`) and the agreement of the tracker's last tempo estimates
    (:attr:`~realtime_dance.stream.beats.OnlineBeatTracker.recent_periods`). Not in the
    paper, whose tracker finds a beat in noise too.

    Parameters
    ----------
    fps : float [frames / s]
    """

    def __init__(self, fps: float) -> None:
        self.fps = float(fps)
        self._n = max(1, round(STEADY_WINDOW_S * fps))
        self._every = max(1, round(STEADY_EVERY_S * fps))
        self._min = round(STEADY_MIN_S * fps)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a silence: the next sound is judged afresh)."""
        self._clarity: deque[float] = deque(maxlen=STEADY_VALUES)

    def update(self, tracker: OnlineBeatTracker) -> None:
        """After each envelope value: a new clarity value every :data:`STEADY_EVERY_S` of
        sound, from the tracker's own envelope history (the sound since it last began)."""
        a = tracker.active_frames
        if a >= self._min and a % self._every == 0:
            x = tracker.envelope_history(min(a, self._n))
            self._clarity.append(beat_confidence(x, self.fps, repeats=1))

    @property
    def clarity(self) -> float | None:
        """The running pulse clarity, None before :data:`STEADY_MIN_S` of sound."""
        return float(np.median(self._clarity)) if self._clarity else None

    @staticmethod
    def agreement(periods: deque[float] | np.ndarray) -> float | None:
        """Share of ``periods`` within 5 % of their median or of a metrical relative of it
        (x2, x3/2, x3 and inverses); None for fewer than :data:`AGREE_MIN`."""
        p = np.asarray(periods, dtype=np.float64)
        if p.size < AGREE_MIN:
            return None
        r = np.log(p / np.median(p))
        return float(np.mean(np.min(np.abs(r[:, None] - _RELATIVES[None, :]), axis=1) < 0.05))

    def steady(self, periods: deque[float] | np.ndarray, onsets: bool = True) -> bool | None:
        """False when neither the clarity nor the tempo estimates' agreement says "beat"
        (:data:`STEADY_CLARITY`, :data:`STEADY_AGREE`), or when there are no onsets at all
        (``onsets``: :func:`offline.rhythm.has_onsets` of the running means; a steady tone,
        whose normalised envelope is a ripple that repeats); None while there is too
        little sound to tell."""
        c, a = self.clarity, self.agreement(periods)
        if c is None or a is None:
            return None
        return onsets and not (c < STEADY_CLARITY and a < STEADY_AGREE)


class StreamAnalyzer:
    """Sliding CQT, online onset, beat tracker and running intensity, chained.

    Parameters
    ----------
    sr : int [Hz]
        Sample rate of the stream.

    Attributes
    ----------
    cqt : SlidingCQT
    onset : OnlineOnset
    tracker : OnlineBeatTracker
    intensity : RunningIntensity
    envelope : list of float
        Every envelope value, when ``keep_envelope`` (tests and plots).
    """

    def __init__(self, sr: int, *, keep_envelope: bool = False) -> None:
        if sr < 8000:
            raise ParameterError(f"sample rate {sr} Hz is too low for the C3-C6 CQT (>= 8000 Hz)")
        self.sr = int(sr)
        # the offline frame rate (220 samples at 22.05 kHz: 100.23 frames/s) at any rate, so
        # that tempo lags fall on the same frame grid as the reference analysis
        hop = round(sr * hop_length_for(REFERENCE_SR) / REFERENCE_SR)
        self.cqt = SlidingCQT(sr, hop_length=hop)
        k = self.cqt.kernels.n_bins
        fps = self.cqt.fps
        self.onset = OnlineOnset(k, fps=fps)
        latency = self.cqt.latency_s + 1.0 / fps
        self.tracker = OnlineBeatTracker(fps, latency_s=latency)
        self.intensity = RunningIntensity(self.cqt.kernels.freqs_hz, fps=fps)
        self.steadiness = Steadiness(fps)
        self.keep_envelope = keep_envelope
        self.envelope: list[float] = []
        self._block = self.cqt.hop_length * 16
        # the percussive spectrum in the CQT's units: a full-scale sine reads 0.5 in both
        # (a Hann window of n_fft samples sums to n_fft / 2)
        self._perc_unit = 2.0 / self.cqt.n_fft

    @property
    def fps(self) -> float:
        """Frames per second of the analysis."""
        return self.cqt.fps

    @property
    def steady(self) -> bool | None:
        """Whether there is a steady beat to dance to (:class:`Steadiness`); None while
        there is too little sound to tell."""
        onsets = has_onsets(self.onset.mean_tonal, self.onset.mean_percussive)
        return self.steadiness.steady(self.tracker.recent_periods, onsets)

    @property
    def latency_s(self) -> float:
        """Stream time from a frame's centre to when its envelope value is known [s]."""
        return self.tracker.latency_s

    def reset(self) -> None:
        """Forget the stream (every stage)."""
        self.cqt.reset()
        self.onset.reset()
        self.tracker.reset()
        self.intensity.reset()
        self.steadiness.reset()
        self.envelope = []

    def push(self, samples: np.ndarray) -> list[Beat]:
        """Feed mono samples (any count); returns the beats published meanwhile."""
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        beats: list[Beat] = []
        for a in range(0, x.shape[0], self._block):
            n = self.cqt.push(x[a : a + self._block])
            for i in range(n):
                frame = self.cqt.frames[i]
                self.intensity.push(frame)
                d = self.onset.push(frame, self.cqt.percussive[i])
                if d is None:
                    continue
                if self.keep_envelope:
                    self.envelope.append(d)
                active = self.tracker.active_frames
                # silence is silence in both bands: a bar of hi-hats alone (a drum machine's
                # half-time groove) has nothing in the C3-C6 CQT between its kicks
                level = max(self.onset.level, self.onset.percussive_level * self._perc_unit)
                beat = self.tracker.push(d, level)
                if self.tracker.active_frames == 0 and active > 0:
                    self.steadiness.reset()  # a silence: the next sound is judged afresh
                else:
                    self.steadiness.update(self.tracker)
                if beat is not None:
                    beats.append(beat)
        return beats
