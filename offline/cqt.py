"""Constant-Q transform of the paper's §5.1 (Eq. 7-10): 37 semitones, C3 to C6.

The kernels come from one function, :func:`cqt_kernels`, which the streaming CQT of
``realtime_dance.stream`` reuses unchanged: a frame of the whole-file transform is one
matrix-vector product of the kernel matrix with the ``n_window`` samples around the frame's
centre, so the sliding transform equals this one frame for frame.

Glossary: ``K`` bins, ``T`` frames, ``n_window`` samples in the longest (lowest) kernel.
Frame ``t`` is centred on sample ``t * hop_length``, i.e. at ``t * hop_length / sr`` seconds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from offline.errors import ParameterError

N_BINS: int = 37
"""Semitones analysed: C3..C6 inclusive (the paper's 37 notes)."""
FMIN_HZ: float = 130.8128
"""f_0 of Eq. 8, the pitch of C3 [Hz]."""
BINS_PER_OCTAVE: int = 12
"""N_octave of Eq. 8-9."""
HOP_S: float = 0.010
"""Target hop between frames [s]; the hop in samples is ``round(sr * HOP_S)``."""


def hop_length_for(sr: int, *, hop_s: float = HOP_S) -> int:
    """Hop in samples closest to ``hop_s`` at ``sr`` (220 at 22 050 Hz, i.e. 9.98 ms)."""
    if sr <= 0:
        raise ParameterError(f"sr={sr} must be a positive sample rate in Hz")
    return max(1, round(sr * hop_s))


def q_factor(bins_per_octave: int = BINS_PER_OCTAVE) -> float:
    """Q of Eq. 9: ``f_k / (f_{k+1} - f_k) = 1 / (2^(1/N_octave) - 1)``; 16.82 at 12 bins/octave."""
    return 1.0 / (2.0 ** (1.0 / bins_per_octave) - 1.0)


def cqt_frequencies(
    n_bins: int = N_BINS, *, fmin_hz: float = FMIN_HZ, bins_per_octave: int = BINS_PER_OCTAVE
) -> np.ndarray:
    """Centre frequencies of Eq. 8, ``f_k = f_0 * 2^(k / N_octave)``.

    Returns
    -------
    freqs_hz : np.ndarray [shape=(n_bins,)], float64 [Hz]
        130.8 Hz (C3) ... 1046.5 Hz (C6) with the defaults.
    """
    return fmin_hz * 2.0 ** (np.arange(n_bins) / bins_per_octave)


@dataclass(frozen=True)
class CQTKernels:
    """The kernel matrix of Eq. 7 and the facts needed to apply it.

    Attributes
    ----------
    basis : np.ndarray [shape=(2 * K, n_window)], float32
        Rows ``0..K-1`` are the real parts, rows ``K..2K-1`` the imaginary parts of the
        kernels, each centred in the window; ``basis @ x`` for a window ``x`` of
        ``n_window`` samples gives the real and imaginary parts of every bin at once.
    lengths : np.ndarray [shape=(K,)], int
        N_k of Eq. 10 [samples].
    freqs_hz : np.ndarray [shape=(K,)]
        f_k of Eq. 8 [Hz].
    sr : int
        Sample rate the kernels are built for [Hz].
    """

    basis: np.ndarray
    lengths: np.ndarray
    freqs_hz: np.ndarray
    sr: int

    @property
    def n_bins(self) -> int:
        """K, the number of bins."""
        return int(self.freqs_hz.shape[0])

    @property
    def n_window(self) -> int:
        """Samples spanned by the longest kernel; frame centre is at ``n_window // 2``."""
        return int(self.basis.shape[1])


def cqt_kernels(
    sr: int,
    *,
    n_bins: int = N_BINS,
    fmin_hz: float = FMIN_HZ,
    bins_per_octave: int = BINS_PER_OCTAVE,
) -> CQTKernels:
    """Build the Hamming-windowed constant-Q kernels of Eq. 7 and 10.

    Kernel ``k`` is ``w(n) exp(-j 2 pi Q n / N_k)`` for ``n = 0..N_k-1`` with
    ``N_k = floor(sr Q / f_k)`` (Eq. 10) and ``w`` a Hamming window of ``N_k`` samples.

    Departures from the text, and why:

    - Eq. 7 divides by ``N_k``; we divide by ``sum(w)`` instead, so that a sinusoid of
      amplitude ``a`` at ``f_k`` reads ``a / 2`` in every bin whatever its window length
      (with ``1/N_k`` a Hamming window would read ``0.27 a``: the same up to a constant).
    - All kernels are centred on one sample (``n_window // 2``) rather than starting at the
      frame's first sample, so every bin of a frame describes the same instant. Onsets of
      low and high notes then line up in the onset function (Eq. 17) instead of being
      spread by up to half the C3 window (64 ms). The price is a fixed look-ahead of
      ``n_window // 2`` samples, which the streaming tracker absorbs by predicting beats.

    Parameters
    ----------
    sr : int > 0 [Hz]
        Sample rate of the audio the kernels will be applied to.
    n_bins : int > 0
        Number of semitone bins K (37: C3..C6).
    fmin_hz : float > 0 [Hz]
        Lowest centre frequency f_0.
    bins_per_octave : int > 0
        N_octave.

    Returns
    -------
    CQTKernels
        ``basis`` of shape ``(2 * n_bins, n_window)`` with ``n_window = N_0`` rounded up to
        an odd number (2835 at 22 050 Hz).
    """
    if sr <= 0:
        raise ParameterError(f"sr={sr} must be a positive sample rate in Hz")
    if n_bins <= 0 or bins_per_octave <= 0:
        raise ParameterError(
            f"n_bins={n_bins} and bins_per_octave={bins_per_octave} must be positive"
        )
    freqs = cqt_frequencies(n_bins, fmin_hz=fmin_hz, bins_per_octave=bins_per_octave)
    if freqs[-1] >= sr / 2:
        raise ParameterError(
            f"highest bin {freqs[-1]:.1f} Hz must be below the Nyquist frequency sr/2={sr / 2:g} Hz"
        )
    q = q_factor(bins_per_octave)
    lengths = np.floor(sr * q / freqs).astype(int)  # Eq. 10
    n_window = int(lengths[0]) | 1  # odd, so the centre is one sample
    centre = n_window // 2
    basis = np.zeros((2 * n_bins, n_window), dtype=np.float64)
    for k, n_k in enumerate(lengths):
        n = np.arange(n_k)
        window = np.hamming(n_k)
        kernel = window * np.exp(-2j * np.pi * q * n / n_k) / window.sum()  # Eq. 7
        start = centre - n_k // 2
        basis[k, start : start + n_k] = kernel.real
        basis[n_bins + k, start : start + n_k] = kernel.imag
    return CQTKernels(basis.astype(np.float32), lengths, freqs, int(sr))


def cqt_frame_magnitude(kernels: CQTKernels, products: np.ndarray) -> np.ndarray:
    """Magnitudes ``|X(k)|`` from stacked real/imaginary kernel products.

    Parameters
    ----------
    products : np.ndarray [shape=(..., 2 * K)]
        ``basis @ window`` for one or many windows.

    Returns
    -------
    np.ndarray [shape=(..., K)], float32
    """
    k = kernels.n_bins
    return np.hypot(products[..., :k], products[..., k:]).astype(np.float32, copy=False)


def n_frames_for(n_samples: int, hop_length: int) -> int:
    """Number of frames of a signal of ``n_samples``: one centred on every hop, the first at 0."""
    return 1 + max(0, n_samples - 1) // hop_length


def cqt(
    y: np.ndarray,
    *,
    sr: int,
    hop_length: int | None = None,
    kernels: CQTKernels | None = None,
    chunk_frames: int = 1024,
    on_progress: Callable[[float], None] | None = None,
) -> np.ndarray:
    """Whole-file constant-Q magnitude spectrogram X(t, k) of §5.1.

    The signal is padded with ``n_window // 2`` zeros on both sides, and frame ``t`` is the
    kernel matrix applied to the window centred on sample ``t * hop_length`` (Eq. 7), like
    a short-time Fourier transform with centred frames.

    Parameters
    ----------
    y : np.ndarray [shape=(n_samples,)]
        Mono audio, full scale 1.0.
    sr : int > 0 [Hz]
        Its sample rate.
    hop_length : int > 0 [samples] or None
        Hop between frames; ``None`` means :func:`hop_length_for` (about 10 ms).
    kernels : CQTKernels or None
        Reuse prebuilt kernels (must match ``sr``); built with the defaults otherwise.
    chunk_frames : int > 0
        Frames per matrix product; bounds memory at ``chunk_frames * n_window`` floats.
    on_progress : callable(fraction), optional
        Told after each chunk how much of the signal is done (a progress bar).

    Returns
    -------
    X : np.ndarray [shape=(T, K)], float32
        Magnitudes, ``T = 1 + (n_samples - 1) // hop_length``.
    """
    y = np.asarray(y)
    if y.ndim != 1:
        raise ParameterError(f"y must be mono with shape (n_samples,), got shape {y.shape}")
    if hop_length is None:
        hop_length = hop_length_for(sr)
    if hop_length <= 0:
        raise ParameterError(f"hop_length={hop_length} must be a positive number of samples")
    if kernels is None:
        kernels = cqt_kernels(sr)
    elif kernels.sr != sr:
        raise ParameterError(f"kernels were built for sr={kernels.sr} Hz, not sr={sr} Hz")
    half = kernels.n_window // 2
    padded = np.zeros(y.shape[0] + 2 * half, dtype=np.float32)
    padded[half : half + y.shape[0]] = y
    n_frames = n_frames_for(y.shape[0], hop_length)
    windows = np.lib.stride_tricks.sliding_window_view(padded, kernels.n_window)[::hop_length]
    windows = windows[:n_frames]
    out = np.empty((n_frames, kernels.n_bins), dtype=np.float32)
    basis_t = np.ascontiguousarray(kernels.basis.T)
    for start in range(0, n_frames, chunk_frames):
        stop = min(n_frames, start + chunk_frames)
        products = np.ascontiguousarray(windows[start:stop]) @ basis_t
        out[start:stop] = cqt_frame_magnitude(kernels, products)
        if on_progress is not None:
            on_progress(stop / n_frames)
    return out


def frame_times_s(n_frames: int, *, sr: int, hop_length: int) -> np.ndarray:
    """Centre time of each frame [s]: ``t * hop_length / sr``."""
    return np.arange(n_frames) * (hop_length / sr)
