"""The onset envelope ``D(t)`` of §5.3 (Eq. 17-18), causal, one frame at a time.

The same quantities as :func:`offline.rhythm.onset_envelope`, computed as frames arrive:

- the tonal part ``D_tonal(t) = sum_k d(t, k)`` of Eq. 17-18 on log-compressed CQT
  magnitudes (:func:`offline.rhythm.compress`); ``d(t, k)`` needs frame ``t + 1``, so the
  envelope of frame ``t`` is known when frame ``t + 1`` arrives (one hop of latency);
- the percussive spectral flux above C6 (:func:`offline.rhythm.percussive_flux`).

Two departures from the whole-file version, both because the future is unknown:

- ``compress`` divides by the file's maximum magnitude. Here it divides by a running
  peak: the largest magnitude seen so far, decaying with a half-life of
  :data:`PEAK_HALF_LIFE_S` so that a loud intro does not flatten a quiet verse. With
  ``reference=`` fixed peaks (the tests pass the file's maxima) the tonal and percussive
  parts equal the offline ones exactly.
- Each part is divided by its mean over the whole file offline; here by a running mean
  (the mean of everything so far for the first :data:`MEAN_WINDOW_S`, then an
  exponential average with that time constant).
"""

from __future__ import annotations

import numpy as np

from offline.errors import ParameterError
from offline.rhythm import COMPRESSION, PERCUSSIVE_WEIGHT

PEAK_HALF_LIFE_S: float = 20.0
"""Half-life of the running peak that stands in for the file's maximum [s]."""
MEAN_WINDOW_S: float = 10.0
"""Time constant of the running means that normalise the two parts [s]."""


class OnlineOnset:
    """Causal onset envelope from CQT frames and spectra above C6 (:class:`SlidingCQT`).

    Parameters
    ----------
    n_bins : int
        K, CQT bins per frame.
    fps : float > 0 [frames / s]
    weight : float >= 0
        Percussive weight, :data:`offline.rhythm.PERCUSSIVE_WEIGHT`.
    gain : float > 0
        Compression gain, :data:`offline.rhythm.COMPRESSION`.
    reference : (float, float) or None
        Fixed peaks ``(tonal, percussive)`` instead of the running ones.

    Notes
    -----
    :meth:`push` takes frame ``t`` and returns ``D(t - 1)`` (``None`` for the first frame).
    After it, :attr:`tonal` and :attr:`percussive_flux` are the two raw parts of frame
    ``t - 1``, :attr:`level` the largest CQT magnitude of frame ``t`` and
    :attr:`percussive_level` the largest magnitude of its spectrum above C6 (for silence).
    :attr:`n_out` counts envelope values produced since :meth:`reset`.
    """

    def __init__(
        self,
        n_bins: int,
        *,
        fps: float,
        weight: float = PERCUSSIVE_WEIGHT,
        gain: float = COMPRESSION,
        reference: tuple[float, float] | None = None,
    ) -> None:
        if fps <= 0 or n_bins <= 0:
            raise ParameterError(f"fps={fps} and n_bins={n_bins} must be positive")
        self.n_bins = int(n_bins)
        self.fps = float(fps)
        self.weight = float(weight)
        self.gain = float(gain)
        self.reference = reference
        self._decay = 0.5 ** (1.0 / (PEAK_HALF_LIFE_S * fps))
        self._mean_n = max(1, round(MEAN_WINDOW_S * fps))
        k = self.n_bins
        self._prev = np.zeros(k, dtype=np.float32)  # compressed X(t - 2)
        self._cur = np.zeros(k, dtype=np.float32)  # compressed X(t - 1)
        self._nxt = np.zeros(k, dtype=np.float32)  # compressed X(t)
        self._prev_pow = np.zeros(k, dtype=np.float32)
        self._tmp = np.zeros(k, dtype=np.float32)
        self._rise = np.zeros(k, dtype=np.float32)
        self._ok = np.zeros(k, dtype=bool)
        self._perc_prev: np.ndarray | None = None
        self._perc_cur: np.ndarray | None = None
        self._perc_tmp = np.zeros(0, dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        """Forget the stream."""
        self._prev[:] = 0.0
        self._cur[:] = 0.0
        self._nxt[:] = 0.0
        self._peak = 0.0
        self._perc_peak = 0.0
        self._flux_cur = 0.0
        self._n_in = 0
        self.n_out = 0
        self._mean_tonal = 0.0
        self._mean_perc = 0.0
        self.tonal = 0.0
        self.percussive_flux = 0.0
        self.level = 0.0
        self.percussive_level = 0.0

    def _compress(self, x: np.ndarray, peak: float, out: np.ndarray) -> None:
        if peak <= 0.0:
            out[:] = 0.0
            return
        np.multiply(x, self.gain / peak, out=out)
        np.log1p(out, out=out)

    @property
    def mean_tonal(self) -> float:
        """The running mean of the tonal part before normalisation (as :func:`offline.rhythm.
        tonal_onset`'s mean, over :data:`MEAN_WINDOW_S`)."""
        return float(self._mean_tonal)

    @property
    def mean_percussive(self) -> float:
        """The running mean of the percussive flux before normalisation."""
        return float(self._mean_perc)

    def push(self, X: np.ndarray, percussive: np.ndarray) -> float | None:
        """Take CQT frame ``t`` (shape ``(K,)``) and its spectrum above C6; return ``D(t-1)``."""
        X = np.asarray(X, dtype=np.float32)
        P = np.asarray(percussive, dtype=np.float32)
        self.level = float(X.max()) if X.size else 0.0
        self.percussive_level = float(P.max()) if P.size else 0.0
        if self.reference is None:
            self._peak = max(self.level, self._peak * self._decay)
            self._perc_peak = max(self.percussive_level, self._perc_peak * self._decay)
            peak, perc_peak = self._peak, self._perc_peak
        else:
            peak, perc_peak = self.reference
        # shift: X(t-2) <- X(t-1) <- X(t)
        self._prev, self._cur, self._nxt = self._cur, self._nxt, self._prev
        self._compress(X, peak, self._nxt)
        if self._perc_cur is None or self._perc_cur.shape != P.shape:
            # the band's size is known at the first frame; buffers are made once, then reused
            self._perc_cur = np.zeros_like(P)
            self._perc_prev = np.zeros_like(P)
            self._perc_tmp = np.zeros_like(P)
            first = True
        else:
            first = self._n_in == 0
        assert self._perc_prev is not None
        self._perc_prev, self._perc_cur = self._perc_cur, self._perc_prev
        self._compress(P, perc_peak, self._perc_cur)
        flux_t = 0.0
        if not first:
            np.subtract(self._perc_cur, self._perc_prev, out=self._perc_tmp)
            flux_t = float(np.sum(self._perc_tmp, where=self._perc_tmp > 0))
        n_in = self._n_in
        self._n_in += 1
        if n_in == 0:
            self._flux_cur = flux_t
            return None
        # Eq. 18: PrevPow = max(X(t-1, k), X(t-1, k-1), X(t-1, k+1)), for frame t-1
        tonal = 0.0
        if n_in >= 2:
            pp = self._prev_pow
            pp[:] = self._prev
            np.maximum(pp[1:], self._prev[:-1], out=pp[1:])
            np.maximum(pp[:-1], self._prev[1:], out=pp[:-1])
            # Eq. 17: where X(t) and X(t+1) both reach PrevPow, d = max(X(t), X(t+1)) - PrevPow
            lo = np.minimum(self._cur, self._nxt, out=self._tmp)
            np.greater_equal(lo, pp, out=self._ok)
            rise = np.maximum(self._cur, self._nxt, out=self._rise)
            rise -= pp
            tonal = float(np.sum(rise, where=self._ok))
        flux = self._flux_cur
        self._flux_cur = flux_t
        self.tonal = tonal
        self.percussive_flux = flux
        self.n_out += 1
        m = min(self.n_out, self._mean_n)
        self._mean_tonal += (tonal - self._mean_tonal) / m
        self._mean_perc += (flux - self._mean_perc) / m
        d = tonal / self._mean_tonal if self._mean_tonal > 0 else 0.0
        if self.weight > 0 and self._mean_perc > 0:
            d += self.weight * flux / self._mean_perc
        return d
