"""The per-hop analysis chain: samples -> sliding CQT -> onset envelope -> beats, intensity.

One object drives the same causal kernels from any source (a capture stream, a file
being played, a simulated clock); it is fed whatever samples have arrived and returns
the beats it published, so it catches up after a stall simply by being fed more.
"""

from __future__ import annotations

import numpy as np

from offline.cqt import hop_length_for
from offline.errors import ParameterError
from offline.intensity import FLOOR, segment_intensity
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
        self.keep_envelope = keep_envelope
        self.envelope: list[float] = []
        self._block = self.cqt.hop_length * 16

    @property
    def fps(self) -> float:
        """Frames per second of the analysis."""
        return self.cqt.fps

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
                beat = self.tracker.push(d, self.onset.level)
                if beat is not None:
                    beats.append(beat)
        return beats
