"""The sliding constant-Q transform (§5.1, Eq. 7-10) for a stream of samples.

The kernels are :func:`offline.cqt.cqt_kernels`, the same matrix the whole-file
:func:`offline.cqt.cqt` uses. Offline, frame ``t`` is the kernel matrix applied to the
window of ``n_window`` samples centred on sample ``t * hop_length`` (the signal padded
with ``n_window // 2`` zeros on both sides). Streaming, the window is *right-aligned*: it
ends at the newest sample, and frame ``t`` is computed as soon as sample
``t * hop_length + n_window // 2`` has arrived, so the frames are the offline frames, one
matrix-vector product each, ``n_window // 2`` samples (64 ms at any rate) after their
centre. The beat tracker absorbs that latency by predicting beats.

The same window also gives the magnitude spectrum above C6 for the percussive onset of
:func:`offline.rhythm.percussive_flux` (a Hann window of ``n_fft`` samples centred on the
same sample).

Samples are kept in a ring with every sample stored twice (at ``i`` and ``i + n``), so
the current window is always one contiguous view: no copy, no allocation per hop.

The kernels are short where the bins are high (N_k of Eq. 10 halves every octave), so
the matrix is mostly zeros outside each kernel's span. The product is taken one octave
of bins at a time over that octave's span only: the same values up to rounding (the zeros
add nothing) for 57 % of the multiply-adds at 44.1 kHz; 60 -> 49 us per frame here, and
the beats of the ten reference pieces identical to the bit.
"""

from __future__ import annotations

import numpy as np

from offline.cqt import CQTKernels, cqt_kernels, hop_length_for, n_frames_for
from offline.errors import ParameterError
from offline.rhythm import PERCUSSIVE_FMIN_HZ, PERCUSSIVE_N_FFT

REFERENCE_SR: int = 22050
"""The analysis rate of ``offline``; :func:`percussive_n_fft` scales ``n_fft`` from it."""


def percussive_n_fft(sr: int) -> int:
    """FFT size [samples] spanning the same time at ``sr`` as the offline 512 at 22.05 kHz."""
    n = PERCUSSIVE_N_FFT * sr / REFERENCE_SR
    return int(2 ** round(np.log2(n)))


class _Group:
    """Consecutive bins ``first .. first + n - 1`` whose kernels all lie in window samples
    ``start .. stop - 1``: their real rows then imaginary rows of the basis, that span only."""

    def __init__(self, kernels: CQTKernels, first: int, n: int) -> None:
        k = kernels.n_bins
        rows = np.r_[first : first + n, k + first : k + first + n]
        support = np.flatnonzero(np.any(kernels.basis[rows] != 0.0, axis=0))
        self.first, self.n = first, n
        self.start, self.stop = int(support[0]), int(support[-1]) + 1
        self.basis = np.ascontiguousarray(kernels.basis[rows, self.start : self.stop])
        self.products = np.zeros(2 * n, dtype=np.float32)


def _octave_groups(kernels: CQTKernels) -> list[_Group]:
    """The bins split where a kernel is at most half as long as its group's first (a last
    group of fewer than four bins stays with the one before: a product costs a call too)."""
    lengths = np.asarray(kernels.lengths)
    k = kernels.n_bins
    groups, first = [], 0
    for b in range(1, k + 1):
        if b == k or (lengths[b] <= lengths[first] / 2 and k - b >= 4):
            groups.append(_Group(kernels, first, b - first))
            first = b
    return groups


class SlidingCQT:
    """CQT magnitudes (and the spectrum above C6) of a sample stream, frame by frame.

    Parameters
    ----------
    sr : int > 0 [Hz]
        Sample rate of the stream; the kernels are built for it.
    hop_length : int > 0 [samples], optional
        Default :func:`offline.cqt.hop_length_for` (10 ms).
    kernels : CQTKernels, optional
        Prebuilt kernels for ``sr``.
    n_fft : int > 0 [samples], optional
        Percussive spectrum size; default :func:`percussive_n_fft`.
    max_frames : int > 0
        Frames one :meth:`push` can return; a longer block is an error.

    Notes
    -----
    After :meth:`push`, :attr:`frames` ``[:n]`` holds the new CQT frames, shape ``(n, K)``,
    and :attr:`percussive` ``[:n]`` the magnitude spectra above C6, ``(n, n_band)``; both
    are overwritten by the next push. :attr:`n_frames` counts frames since :meth:`reset`,
    so the new ones are frames ``n_frames - n .. n_frames - 1`` (frame ``t`` centred at
    ``t * hop_length / sr`` seconds).
    """

    def __init__(
        self,
        sr: int,
        *,
        hop_length: int | None = None,
        kernels: CQTKernels | None = None,
        n_fft: int | None = None,
        max_frames: int = 256,
    ) -> None:
        self.sr = int(sr)
        self.hop_length = hop_length_for(sr) if hop_length is None else int(hop_length)
        if self.hop_length <= 0:
            raise ParameterError(f"hop_length={self.hop_length} must be a positive sample count")
        self.kernels = cqt_kernels(sr) if kernels is None else kernels
        if self.kernels.sr != self.sr:
            raise ParameterError(f"kernels were built for sr={self.kernels.sr} Hz, not {sr} Hz")
        self.n_window = self.kernels.n_window
        self.half = self.n_window // 2
        self.n_fft = percussive_n_fft(sr) if n_fft is None else int(n_fft)
        if not 0 < self.n_fft <= self.n_window:
            raise ParameterError(f"n_fft={self.n_fft} must be in 1..{self.n_window}")
        freqs = np.fft.rfftfreq(self.n_fft, 1.0 / sr)
        # the band the offline analysis sees at 22.05 kHz: above C6, below 11.025 kHz
        self._band = np.flatnonzero((freqs >= PERCUSSIVE_FMIN_HZ) & (freqs <= REFERENCE_SR / 2))
        self._hann = np.hanning(self.n_fft).astype(np.float32)
        k = self.kernels.n_bins
        self._groups = _octave_groups(self.kernels)
        self._windowed = np.zeros(self.n_fft, dtype=np.float32)
        self._store = np.zeros(2 * self.n_window, dtype=np.float32)
        self.max_frames = int(max_frames)
        self.frames = np.zeros((self.max_frames, k), dtype=np.float32)
        self.percussive = np.zeros((self.max_frames, self._band.size), dtype=np.float32)
        self.reset()

    @property
    def latency_s(self) -> float:
        """Time from a frame's centre to when it can be computed [s]."""
        return self.half / self.sr

    @property
    def fps(self) -> float:
        """Frames per second."""
        return self.sr / self.hop_length

    def reset(self) -> None:
        """Back to an empty stream (zeros before the first sample, as offline)."""
        self._store[:] = 0.0
        self._pos = 0  # ring index of the oldest sample of the current window
        self.n_samples = 0
        self.n_frames = 0
        # the window starts as the offline padding: n_window zeros, the stream's first
        # sample will land at its centre + 1 once `half + 1` samples have come in
        self._pending = 0

    def _append(self, x: np.ndarray) -> None:
        n = self.n_window
        m = x.shape[0]
        i = 0
        while i < m:
            pos = self._pos
            take = min(m - i, n - pos)
            self._store[pos : pos + take] = x[i : i + take]
            self._store[pos + n : pos + n + take] = x[i : i + take]
            self._pos = (pos + take) % n
            i += take

    def _window(self) -> np.ndarray:
        return self._store[self._pos : self._pos + self.n_window]

    def _frame(self, row: int) -> None:
        window = self._window()
        out = self.frames[row]
        for g in self._groups:
            np.dot(g.basis, window[g.start : g.stop], out=g.products)
            np.hypot(g.products[: g.n], g.products[g.n :], out=out[g.first : g.first + g.n])
        lo = self.half - self.n_fft // 2
        np.multiply(window[lo : lo + self.n_fft], self._hann, out=self._windowed)
        spec = np.abs(np.fft.rfft(self._windowed))
        self.percussive[row] = spec[self._band]

    def push(self, samples: np.ndarray) -> int:
        """Feed mono samples; returns how many new frames are in :attr:`frames`.

        Parameters
        ----------
        samples : np.ndarray [shape=(n,)], float
        """
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        count = 0
        i = 0
        hop = self.hop_length
        while i < x.shape[0]:
            # frame t is due once sample t * hop + half has arrived
            due = self.n_frames * hop + self.half + 1
            need = due - self.n_samples
            take = min(need, x.shape[0] - i)
            if take > 0:
                self._append(x[i : i + take])
                self.n_samples += take
                i += take
            if self.n_samples >= due:
                if count >= self.max_frames:
                    raise ParameterError(
                        f"a block of {x.shape[0]} samples gives more than max_frames="
                        f"{self.max_frames} frames; push smaller blocks"
                    )
                self._frame(count)
                count += 1
                self.n_frames += 1
        return count

    def flush(self) -> int:
        """End of stream: the remaining frames, with zeros after the last sample (as offline).

        Afterwards :attr:`n_frames` is ``1 + (n_samples - 1) // hop_length``.
        """
        total = n_frames_for(self.n_samples, self.hop_length) if self.n_samples else 0
        count = 0
        zeros = np.zeros(self.hop_length, dtype=np.float32)
        n_real = self.n_samples
        while self.n_frames < total:
            due = self.n_frames * self.hop_length + self.half + 1
            need = due - self.n_samples
            if need > 0:
                self._append(zeros[: min(need, zeros.size)])
                self.n_samples += min(need, zeros.size)
                continue
            if count >= self.max_frames:
                break
            self._frame(count)
            count += 1
            self.n_frames += 1
        self.n_samples = n_real
        return count
