"""Signal routines of our own: peaks with their bases, polyphase resampling, the monotone
cubic of the key-pose time map, and the 1-D filters (running minimum, maximum and mean,
Gaussian smoothing).

Each follows the definition of its scipy namesake (``scipy.signal.find_peaks`` with
``distance``, ``prominence`` and ``plateau_size``; ``resample_poly`` with its
Kaiser-windowed filter; ``scipy.interpolate.PchipInterpolator`` and
``CubicHermiteSpline``; ``scipy.ndimage``'s ``minimum_filter1d``, ``maximum_filter1d``,
``uniform_filter1d`` and ``gaussian_filter1d``), and the tests check them against it, the
filters to the bit. Why not call scipy: SciPy 1.17 builds its array-API wrappers and
parses every docstring at import, so importing ``scipy.signal`` took 1.2 s here,
``scipy.interpolate`` 0.6 s and ``scipy.ndimage`` 0.35 s, the largest part of a ``dance
synth`` that should take 3 s in all, while these needs are a few dozen lines each.
"""

from __future__ import annotations

import math

import numpy as np

from offline.errors import ParameterError

KAISER_BETA: float = 5.0
"""Kaiser window of the anti-aliasing filter (as ``resample_poly``'s default)."""
HALF_TAPS_PER_RATE: int = 10
"""Half the filter length per unit of ``max(up, down)`` (as ``resample_poly``)."""


def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Midpoints of the local maxima of ``x`` (a flat top counts once, at its middle,
    rounded down), never the first or last sample; ``(P,)`` int."""
    n = x.size
    if n < 3:
        return np.zeros(0, dtype=np.int64)
    # runs of equal values: each run's first index, its value, its length
    change = np.flatnonzero(np.diff(x) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [n]]) - 1  # inclusive
    vals = x[starts]
    up = np.zeros(starts.size, dtype=bool)
    down = np.zeros(starts.size, dtype=bool)
    up[1:] = vals[1:] > vals[:-1]
    down[:-1] = vals[:-1] > vals[1:]
    top = up & down  # higher than the run before and the run after
    return (starts[top] + ends[top]) // 2


def _keep_apart(peaks: np.ndarray, priority: np.ndarray, distance: int) -> np.ndarray:
    """Which peaks survive when, highest first, each removes the lower ones nearer than
    ``distance`` samples; ``(P,)`` bool."""
    keep = np.ones(peaks.size, dtype=bool)
    order = np.argsort(priority)
    for j in order[::-1].tolist():
        if not keep[j]:
            continue
        lo = int(np.searchsorted(peaks, peaks[j] - distance, side="right"))
        hi = int(np.searchsorted(peaks, peaks[j] + distance, side="left"))
        keep[lo:j] = False
        keep[j + 1 : hi] = False
    return keep


def _bases(x: np.ndarray, peaks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prominence of each peak and its left and right bases.

    From a peak, walk outwards on each side while the signal is no higher than the peak;
    the base on that side is where the walk saw its lowest value (the first such sample
    from the peak); the prominence is the peak's height over the higher of the two bases.
    """
    n = x.size
    prom = np.empty(peaks.size)
    left = np.empty(peaks.size, dtype=np.int64)
    right = np.empty(peaks.size, dtype=np.int64)
    for k, p in enumerate(peaks.tolist()):
        h = x[p]
        a = _first_higher(x, p, h, -1) + 1  # the walk left stops before a higher sample
        seg = x[a : p + 1]
        left[k] = p - int(np.argmin(seg[::-1]))  # the lowest, nearest the peak on ties
        b = _first_higher(x, p, h, +1)
        b = n - 1 if b >= n else b
        right[k] = p + int(np.argmin(x[p : b + 1]))
        prom[k] = h - max(x[left[k]], x[right[k]])
    return prom, left, right


def _first_higher(x: np.ndarray, p: int, h: float, step: int) -> int:
    """Index of the first sample higher than ``h`` from ``p`` in direction ``step``
    (-1 or n when there is none), searched in doubling windows: the walk is usually short,
    and scanning the whole side for every peak made the search quadratic (0.57 s for a
    30-minute dance, against scipy's 3 ms)."""
    n = x.size
    width = 16
    pos = p
    while True:
        if step < 0:
            lo = max(0, pos - width)
            hit = np.flatnonzero(x[lo:pos] > h)
            if hit.size:
                return lo + int(hit[-1])
            if lo == 0:
                return -1
            pos = lo
        else:
            hi = min(n, pos + 1 + width)
            hit = np.flatnonzero(x[pos + 1 : hi] > h)
            if hit.size:
                return pos + 1 + int(hit[0])
            if hi == n:
                return n
            pos = hi - 1
        width *= 2


def peaks_with_bases(
    x: np.ndarray, *, distance: int = 1, min_prominence: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local maxima of ``x`` at least ``distance`` apart, with their bases.

    As ``scipy.signal.find_peaks(x, distance=distance, prominence=min_prominence,
    plateau_size=1)``: the maxima (a flat top at its middle), thinned so that no two are
    closer than ``distance`` samples (the higher kept), those with a prominence of at least
    ``min_prominence``.

    Returns
    -------
    (peaks, left_bases, right_bases) : np.ndarray [shape=(P,)], int [samples]
    """
    if distance < 1:
        raise ParameterError(f"distance={distance} must be >= 1 sample")
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    peaks = _local_maxima(x)
    if peaks.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    if distance > 1:
        peaks = peaks[_keep_apart(peaks, x[peaks], math.ceil(distance))]
    prom, left, right = _bases(x, peaks)
    ok = prom >= min_prominence
    return peaks[ok], left[ok], right[ok]


def _lowpass(numtaps: int, cutoff: float) -> np.ndarray:
    """A linear-phase low-pass FIR: the windowed sinc of ``cutoff`` (a fraction of the
    Nyquist frequency), Kaiser window, scaled to unit gain at 0 Hz."""
    m = np.arange(numtaps) - 0.5 * (numtaps - 1)
    h = cutoff * np.sinc(cutoff * m) * np.kaiser(numtaps, KAISER_BETA)
    return h / h.sum()


BLOCK_OUT: int = 1 << 18
"""Output samples :func:`resample_poly` computes at a time: memory stays a few MB whatever
the length (a 30-minute file at 44.1 kHz is 80 million samples)."""


def resample_poly(
    x: np.ndarray, up: int, down: int, *, dtype: type[np.floating] = np.float64
) -> np.ndarray:
    """``x`` at ``up / down`` times its rate, by polyphase filtering.

    The signal is (in effect) upsampled by ``up`` with zeros, low-pass filtered at the
    lower Nyquist frequency (:func:`_lowpass`, ``2 * HALF_TAPS_PER_RATE * max(up, down) + 1``
    taps, gain ``up``) and kept every ``down``-th sample, aligned so that output sample
    ``k`` is input time ``k * down / up``; the output has ``ceil(len(x) * up / down)``
    samples, of ``dtype``. Only the needed outputs are computed, :data:`BLOCK_OUT` at a
    time (a convolution per block for a plain decimation, one gather per block otherwise).
    """
    g = math.gcd(int(up), int(down))
    up, down = int(up) // g, int(down) // g
    if up < 1 or down < 1:
        raise ParameterError(f"up={up} and down={down} must be positive")
    x = np.asarray(x).reshape(-1)
    if up == down == 1:
        return x.astype(dtype)
    n_in = x.size
    n_out = -(-n_in * up // down)
    rate = max(up, down)
    half = HALF_TAPS_PER_RATE * rate
    h = _lowpass(2 * half + 1, 1.0 / rate) * up
    y = np.empty(n_out, dtype=dtype)
    if up == 1:  # plain decimation: convolve, keep every down-th sample from the centre
        n_h = h.size
        for a in range(0, n_out, BLOCK_OUT):
            b = min(n_out, a + BLOCK_OUT)
            lo, hi = a * down + half - (n_h - 1), (b - 1) * down + half  # input span, inclusive
            seg = np.zeros(hi - lo + 1)
            src_lo, src_hi = max(lo, 0), min(hi + 1, n_in)
            if src_hi > src_lo:
                seg[src_lo - lo : src_hi - lo] = x[src_lo:src_hi]
            y[a:b] = np.convolve(seg, h, mode="valid")[::down]
        return y
    # output k sits at upsampled index k * down + half (the filter's centre)
    i = np.arange(n_out, dtype=np.int64) * down + half
    phase = i % up
    m0 = i // up  # the newest input sample each output reaches
    taps = -(-h.size // up)  # taps per phase
    hp = np.zeros((up, taps))
    for p in range(up):
        sub = h[p::up]
        hp[p, : sub.size] = sub
    pad = np.concatenate([np.zeros(taps), x.astype(np.float64), np.zeros(taps)])
    t = np.arange(taps)
    block = max(1, min(BLOCK_OUT, 2_000_000 // taps))
    for a in range(0, n_out, block):
        b = min(n_out, a + block)
        idx = m0[a:b, None] - t[None, :] + taps  # into the padded input
        y[a:b] = np.einsum("kt,kt->k", pad[idx], hp[phase[a:b]])
    return y


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes at the knots of the shape-preserving piecewise cubic through ``(x, y)``.

    Fritsch and Carlson's monotone cubic as ``scipy.interpolate.PchipInterpolator`` defines
    it: at an inner knot, 0 where the two neighbouring secants differ in sign or one is
    flat, else their weighted harmonic mean, the weights ``2 h_k + h_{k-1}`` and
    ``h_k + 2 h_{k-1}`` (``h`` the knot spacings); at an end, the three-point estimate,
    set to 0 where its sign is not the end secant's and to 3 times the secant where the
    secants change sign and it is larger than that. Two knots: the secant at both.

    Parameters
    ----------
    x : np.ndarray [shape=(n,)], strictly increasing, n >= 2
    y : np.ndarray [shape=(n,)]

    Returns
    -------
    np.ndarray [shape=(n,)], float64
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ParameterError("pchip_slopes needs n >= 2 strictly increasing x and as many y")
    h = np.diff(x)
    secant = np.diff(y) / h
    if x.size == 2:
        return np.full(2, secant[0])
    d = np.zeros_like(y)
    s0, s1 = secant[:-1], secant[1:]
    mixed = (np.sign(s0) != np.sign(s1)) | (s0 == 0) | (s1 == 0)
    w0, w1 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    inner = ~mixed
    d[1:-1][inner] = (w0 + w1)[inner] / (w0[inner] / s0[inner] + w1[inner] / s1[inner])

    def end(h0: float, h1: float, m0: float, m1: float) -> float:
        e = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        if np.sign(e) != np.sign(m0):
            return 0.0
        if np.sign(m0) != np.sign(m1) and abs(e) > 3 * abs(m0):
            return 3 * m0
        return e

    d[0] = end(h[0], h[1], secant[0], secant[1])
    d[-1] = end(h[-1], h[-2], secant[-1], secant[-2])
    return d


def hermite(x: np.ndarray, y: np.ndarray, slopes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The piecewise cubic Hermite curve through ``(x, y)`` with ``slopes`` at ``t``.

    As ``scipy.interpolate.CubicHermiteSpline(x, y, slopes, extrapolate=True)(t)``: each
    piece is the cubic with the two knots' values and slopes, and before the first or after
    the last knot the end piece goes on.

    Parameters
    ----------
    x : np.ndarray [shape=(n,)], strictly increasing, n >= 2
    y, slopes : np.ndarray [shape=(n,)]
    t : np.ndarray, any shape

    Returns
    -------
    np.ndarray, float64, the shape of ``t``
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    m = np.asarray(slopes, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    i = np.clip(np.searchsorted(x, t, side="right") - 1, 0, x.size - 2)
    h = x[i + 1] - x[i]
    u = (t - x[i]) / h
    u2 = u * u
    u3 = u2 * u
    return (
        (2 * u3 - 3 * u2 + 1) * y[i]
        + (u3 - 2 * u2 + u) * h * m[i]
        + (3 * u2 - 2 * u3) * y[i + 1]
        + (u3 - u2) * h * m[i + 1]
    )


# -- 1-D filters as scipy.ndimage's (whose import, 0.35 s, pulls scipy.special in) ------------

_PAD_MODES = {"nearest": "edge", "reflect": "symmetric", "constant": "constant"}


def _padded(x: np.ndarray, before: int, after: int, mode: str, cval: float) -> np.ndarray:
    """``x`` extended along its first axis as the ndimage ``mode`` does (np.pad is slower
    than the filters themselves on short signals)."""
    if mode not in _PAD_MODES:
        raise ParameterError(f"mode={mode!r}: choose one of {', '.join(_PAD_MODES)}")
    n = x.shape[0]
    if mode == "reflect" and (before > n or after > n):
        width = [(before, after)] + [(0, 0)] * (x.ndim - 1)
        return np.pad(x, width, mode="symmetric")
    p = np.empty((n + before + after, *x.shape[1:]), dtype=x.dtype)
    p[before : before + n] = x
    if mode == "constant":
        p[:before] = cval
        p[before + n :] = cval
    elif mode == "nearest":
        p[:before] = x[:1]
        p[before + n :] = x[n - 1 :]
    else:  # reflect: the edge sample repeated, then the signal backwards
        p[:before] = x[:before][::-1]
        p[before + n :] = x[n - after :][::-1]
    return p


def _extreme_filter(
    x: np.ndarray,
    size: int,
    *,
    kind: str,
    axis: int,
    mode: str,
    cval: float,
    origin: int,
    out: np.ndarray | None,
) -> np.ndarray:
    x = np.asarray(x)
    if size < 1:
        raise ParameterError(f"size={size} must be at least 1")
    axis = axis % max(1, x.ndim)
    # output i looks at inputs i - before .. i - before + size - 1 (scipy's origin convention)
    before = size // 2 + origin
    if not 0 <= before < size:
        raise ParameterError(f"origin={origin} puts the window off its sample (size {size})")
    result = np.empty_like(x) if out is None else out
    ufunc = np.minimum if kind == "min" else np.maximum
    n = x.shape[axis]
    if x.ndim == 1:  # the common case, without the blocks
        p = _padded(x, before, size - 1 - before, mode, cval)
        result[...] = p[:n]
        for j in range(1, size):
            ufunc(result, p[j : j + n], out=result)
        return result
    # in blocks across the other axis, so that the padded copy stays small; each block
    # takes the window's samples one shifted view at a time (contiguous passes)
    other = x.shape[1 - axis] if x.ndim == 2 else 1
    step = max(1, (1 << 20) // max(1, n + size))
    for a in range(0, other, step):
        if x.ndim == 2:
            idx: list[slice] = [slice(None), slice(None)]
            idx[1 - axis] = slice(a, a + step)
            part, dest = x[tuple(idx)], result[tuple(idx)]
        else:
            part, dest = x, result
        p = _padded(np.moveaxis(part, axis, 0), before, size - 1 - before, mode, cval)
        acc = p[:n].copy()
        for j in range(1, size):
            ufunc(acc, p[j : j + n], out=acc)
        dest[...] = np.moveaxis(acc, 0, axis) if axis else acc
    return result


def minimum_filter1d(
    x: np.ndarray,
    size: int,
    *,
    axis: int = -1,
    mode: str = "reflect",
    cval: float = 0.0,
    origin: int = 0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Smallest value within ``size`` samples along ``axis``, as
    ``scipy.ndimage.minimum_filter1d`` (modes ``nearest``, ``reflect``, ``constant``)."""
    return _extreme_filter(
        x, size, kind="min", axis=axis, mode=mode, cval=cval, origin=origin, out=out
    )


def maximum_filter1d(
    x: np.ndarray,
    size: int,
    *,
    axis: int = -1,
    mode: str = "reflect",
    cval: float = 0.0,
    origin: int = 0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Largest value within ``size`` samples along ``axis``, as
    ``scipy.ndimage.maximum_filter1d``."""
    return _extreme_filter(
        x, size, kind="max", axis=axis, mode=mode, cval=cval, origin=origin, out=out
    )


def uniform_filter1d(x: np.ndarray, size: int, *, mode: str = "reflect") -> np.ndarray:
    """Mean over ``size`` samples of a 1-D ``x``, as ``scipy.ndimage.uniform_filter1d``:
    the window sum kept as a running sum, one sample in and one out per step."""
    x = np.asarray(x)
    if x.ndim != 1 or size < 1:
        raise ParameterError("uniform_filter1d takes a 1-D array and size >= 1")
    if x.size == 0:
        return x.copy()
    before = size // 2
    p = _padded(x.astype(np.float64), before, size - 1 - before, mode, 0.0)
    n = x.size
    steps = np.empty(n, dtype=np.float64)
    steps[0] = np.add.accumulate(p[:size])[-1]  # the first window, summed in order
    steps[1:] = p[size : size - 1 + n] - p[: n - 1]
    out = np.add.accumulate(steps) / size
    return out.astype(x.dtype) if np.issubdtype(x.dtype, np.floating) else out


def gaussian_filter1d(
    x: np.ndarray,
    sigma: float,
    *,
    axis: int = -1,
    mode: str = "reflect",
    truncate: float = 4.0,
) -> np.ndarray:
    """Gaussian smoothing along ``axis``, as ``scipy.ndimage.gaussian_filter1d``: the
    normalised kernel ``exp(-k^2 / (2 sigma^2))`` for ``|k| <= int(truncate sigma + 0.5)``,
    the taps summed in pairs from the outermost in, in float64."""
    x = np.asarray(x)
    if sigma <= 0:
        raise ParameterError(f"sigma={sigma} must be positive")
    axis = axis % max(1, x.ndim)
    r = int(truncate * float(sigma) + 0.5)
    k = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-0.5 / (float(sigma) * float(sigma)) * k**2)
    w /= w.sum()
    n = x.shape[axis]
    p = _padded(np.moveaxis(x.astype(np.float64), axis, 0), r, r, mode, 0.0)
    out = p[r : r + n] * w[r]
    for j in range(r, 0, -1):
        out += (p[r - j : r - j + n] + p[r + j : r + j + n]) * w[r + j]
    out = np.moveaxis(out, 0, axis) if axis else out
    return out.astype(x.dtype) if np.issubdtype(x.dtype, np.floating) else out
