"""Music structure of the paper's §5.2 (Eq. 11-16): repeated phrases and music segments.

Works on any sequence of CQT feature vectors, never on audio (as librosa's ``segment``
module does). :func:`analyze_structure` runs the whole chain:

1. beat-synchronous CQT vectors (one per beat, :func:`sync_features`), each scaled to
   unit length;
2. the timbre-independent distance of Eq. 11-15 between every pair of them
   (:func:`harmonic_weights`, :func:`pair_distance`, :func:`distance_matrix`);
3. the similarity matrix ``S = 1 / D`` and the time-lag matrix of Eq. 16
   (:func:`time_lag`);
4. erosion and dilation along time, thresholding, and the horizontal lines that are
   repeated phrases (:func:`repeated_phrases`);
5. music segments cut at phrase boundaries, each labelled with the phrase it repeats
   (:func:`segments_from_phrases`).

Units: a *unit* is one beat-synchronous frame; :class:`Structure` converts to seconds.
"""

from __future__ import annotations

import itertools
import string
from dataclasses import dataclass, field

import numpy as np

from offline.dsp import maximum_filter1d, minimum_filter1d
from offline.errors import ParameterError

CONTEXT_UNITS: int = 2
"""N_r of Eq. 15: the distance of two frames averages ``2 N_r`` aligned neighbours."""
MIN_PHRASE_UNITS: int = 8
"""Shortest repeated phrase, and the erosion/dilation length along time [units, beats]."""
MIN_SEGMENT_UNITS: int = 8
"""Shortest music segment [units, beats]; boundaries closer than this are merged."""
MAX_SEGMENT_UNITS: int = 16
"""Longest music segment [units, beats]: four bars of 4/4; longer ones are halved."""
MIN_SECTION_UNITS: int = 16
"""Shortest section, the phrase a listener hears [units, beats]: four bars; cuts closer
than this to a better-supported one are dropped."""
MAX_SECTION_UNITS: int = 32
"""Longest section [units, beats]: eight bars, the phrase of most popular music; a
repeated unit of sixteen bars is read as two phrases (halved on its middle bar line)."""
LINE_DISTANCE: float = 0.4
"""A line is where the eroded distance stays below this fraction of the median distance."""
SIMILARITY_OFFSET: float = 0.05
"""``S = 1 / (D / median(D) + offset)``: identical passages stay finite."""
FALLBACK_UNIT_S: float = 0.5
"""Unit length when a piece has too few beats to synchronise on [s]."""


def spiral_position(m: np.ndarray | int) -> np.ndarray:
    """Position of pitch class ``m`` on Chew's spiral array, Eq. 14.

    ``p(m) = [sin(m pi / 2), cos(m pi / 2), m pi / 2]``: one turn every four steps, so
    neighbours on the line of fifths are near and a major third lies directly above.

    Returns
    -------
    np.ndarray [shape=(..., 3)]
    """
    m = np.asarray(m, dtype=np.float64)
    a = m * np.pi / 2.0
    return np.stack([np.sin(a), np.cos(a), a], axis=-1)


def harmonic_weights(n: int = 37) -> np.ndarray:
    """The weighting vector ``w(m)`` of Eq. 13 for lags ``m = 0..n-1`` [semitones].

    ``w(m) = |p(7 m mod 12) - p(0)| / A`` with ``A`` such that ``sum(w) = 1``: ``7 m mod 12``
    is the place of interval ``m`` on the line of fifths, so octaves (``m = 12, 24``)
    weigh 0 and fifths and fourths (``m = 7, 19, 5``) little, while the non-harmonic
    intervals weigh most. A difference vector whose autocorrelation (Eq. 11) peaks only at
    harmonic lags, the overtones of one pitch played by another instrument, is thus
    near; one that peaks elsewhere, another pitch, is far.

    Returns
    -------
    w : np.ndarray [shape=(n,)], float64, non-negative, sums to 1
    """
    m = np.arange(n)
    w = np.linalg.norm(spiral_position((7 * m) % 12) - spiral_position(0), axis=-1)
    return w / w.sum()


def _quadratic_form(n: int) -> np.ndarray:
    """Symmetric ``M`` with ``dv^T M dv = sum_m w(m) r(m)`` for the ``r`` of Eq. 11.

    ``sum_m w(m) sum_n dv(n + m) dv(n) = sum_{a >= b} w(a - b) dv(a) dv(b)``.
    """
    w = harmonic_weights(n)
    idx = np.arange(n)
    lag = idx[:, None] - idx[None, :]
    lower = np.where(lag >= 0, w[np.abs(lag)], 0.0)
    return 0.5 * (lower + lower.T)


def pair_distance(x_i: np.ndarray, x_j: np.ndarray) -> float:
    """``w . r(i, j)`` of Eq. 11-13 for two CQT vectors, computed as the paper writes it.

    ``dv(n) = |X(i, n) - X(j, n)|`` (Eq. 12), ``r(m) = sum_n dv(n + m) dv(n)`` (Eq. 11),
    and the distance is the ``w``-weighted sum of ``r`` (Eq. 13). This is the readable
    reference that :func:`distance_matrix` is tested against.
    """
    dv = np.abs(np.asarray(x_i, dtype=np.float64) - np.asarray(x_j, dtype=np.float64))
    n = dv.shape[0]
    r = np.array([np.dot(dv[m:], dv[: n - m]) for m in range(n)])
    return float(np.dot(harmonic_weights(n), r))


def distance_matrix(F: np.ndarray, *, context: int = CONTEXT_UNITS) -> np.ndarray:
    """The distance ``D(i, j)`` of Eq. 15 between all pairs of feature vectors.

    ``D(i, j) = 1 / (2 N_r) sum_{k=-N_r}^{N_r - 1} w . r(i + k, j + k)``: the frame-pair
    distance of :func:`pair_distance`, averaged along the diagonal over ``2 N_r``
    neighbours so that a repeat is judged on a short passage, not on one frame. Pairs
    whose neighbours fall outside the piece average over those that exist.

    Parameters
    ----------
    F : np.ndarray [shape=(U, K)]
        One CQT vector per unit.
    context : int >= 0
        N_r; 0 means no averaging.

    Returns
    -------
    D : np.ndarray [shape=(U, U)], float64, symmetric, non-negative
    """
    F = np.asarray(F, dtype=np.float64)
    if F.ndim != 2:
        raise ParameterError(f"F must have shape (U, K), got {F.shape}")
    n_units, n_bins = F.shape
    M = _quadratic_form(n_bins)
    D0 = np.empty((n_units, n_units))
    rows = max(1, 2**22 // max(1, n_units * n_bins))
    for start in range(0, n_units, rows):
        stop = min(n_units, start + rows)
        dv = np.abs(F[start:stop, None, :] - F[None, :, :])  # Eq. 12, (rows, U, K)
        D0[start:stop] = np.einsum("abk,abk->ab", dv @ M, dv)  # Eq. 11 and 13
    if context <= 0 or n_units < 2:
        return np.maximum(D0, 0.0, out=D0)
    # Eq. 15: mean over k = -N_r .. N_r - 1 of D0(i + k, j + k), along diagonals, summed
    # in place (two (U, U) arrays at most: a 30-minute piece has 3,600 beats).
    total = np.zeros_like(D0)
    for k in range(-context, context):
        src_lo, src_hi = max(0, k), min(n_units, n_units + k)
        dst_lo, dst_hi = src_lo - k, src_hi - k
        total[dst_lo:dst_hi, dst_lo:dst_hi] += D0[src_lo:src_hi, src_lo:src_hi]
    del D0
    # the number of neighbours that exist: k >= -min(i, j) and k <= U - 1 - max(i, j)
    idx = np.arange(n_units)
    rows = max(1, 2**20 // n_units)
    for start in range(0, n_units, rows):
        i = idx[start : start + rows, None]
        lo = np.maximum(-context, -np.minimum(i, idx[None, :]))
        hi = np.minimum(context - 1, n_units - 1 - np.maximum(i, idx[None, :]))
        total[start : start + rows] /= np.maximum(hi - lo + 1, 1)
    return np.maximum(total, 0.0, out=total)


def similarity(
    D: np.ndarray, *, offset: float = SIMILARITY_OFFSET, overwrite: bool = False
) -> np.ndarray:
    """``S = 1 / D`` (§5.2) on the distance relative to its median, kept finite.

    ``S = 1 / (D / median(D) + offset)``: dividing by the median off-diagonal distance
    makes the scale independent of the piece (a typical unrelated pair has ``S`` near 1);
    the offset keeps identical passages (``D = 0``) at ``1 / offset`` instead of infinity.
    ``D`` is symmetric, so the median of the pairs above the diagonal is the median of
    all off-diagonal ones.

    Parameters
    ----------
    D : np.ndarray [shape=(U, U)]
        Eq. 15, symmetric.
    overwrite : bool
        Compute ``S`` in the memory of ``D`` (a float64 ``D`` is then destroyed).

    Returns
    -------
    S : np.ndarray [shape=(U, U)], float64, in ``(0, 1 / offset]``
    """
    D = np.asarray(D, dtype=np.float64)
    n = D.shape[0]
    upper = np.empty(n * (n - 1) // 2)
    at = 0
    for i in range(n - 1):
        upper[at : at + n - 1 - i] = D[i, i + 1 :]
        at += n - 1 - i
    med = float(np.median(upper, overwrite_input=True)) if upper.size else 0.0
    del upper
    if med <= 0:
        med = float(D.max()) if D.size and D.max() > 0 else 1.0
    S = D if overwrite else D.copy()
    S /= med
    S += offset
    return np.reciprocal(S, out=S)


def time_lag(S: np.ndarray) -> np.ndarray:
    """The time-lag matrix of Eq. 16, ``T[i, l] = S[i, i + l]``.

    Row ``i`` is time (a unit), column ``l`` the lag; pairs past the end are NaN. A phrase
    at units ``a..b`` repeated ``l`` units later is a horizontal line ``T[a..b, l]``.

    Returns
    -------
    T : np.ndarray [shape=(U, U)], float64
    """
    n = S.shape[0]
    T = np.full((n, n), np.nan)
    for i in range(n):
        T[i, : n - i] = S[i, i:]
    return T


@dataclass(frozen=True)
class Phrase:
    """A repeated phrase: units ``[start, stop)`` recur at ``[start + lag, stop + lag)``."""

    start: int
    stop: int
    lag: int

    @property
    def length(self) -> int:
        """Units in the phrase."""
        return self.stop - self.start


def clean_time_lag(
    T: np.ndarray, *, min_phrase: int = MIN_PHRASE_UNITS, overwrite: bool = False
) -> np.ndarray:
    """Erosion then dilation along time (§5.2): the lines of the time-lag matrix made clear.

    A grey erosion with a line of ``min_phrase`` units along time keeps, at each place,
    the weakest similarity of the passage around it, so only passages similar all along
    survive; the dilation that follows gives the survivors back their length. Lines
    shorter than ``min_phrase`` disappear. Invalid entries (past the end) count as 0.
    With ``overwrite`` a float64 ``T`` is used as working memory (and destroyed).

    Returns
    -------
    np.ndarray [shape=(U, U)], float64, NaN-free
    """
    T = np.asarray(T, dtype=np.float64)
    R = np.nan_to_num(T, nan=0.0, copy=not overwrite)
    size = max(1, min_phrase)
    # scipy.ndimage's grey erosion and dilation with a (size, 1) line (the dilation's
    # window mirrored, one sample later for an even size), in offline.dsp
    eroded = minimum_filter1d(R, size, axis=0, mode="constant", cval=0.0)
    maximum_filter1d(eroded, size, axis=0, mode="reflect", origin=-1 if size % 2 == 0 else 0, out=R)
    return R


def repeated_phrases(
    T_clean: np.ndarray,
    *,
    min_phrase: int = MIN_PHRASE_UNITS,
    line_distance: float = LINE_DISTANCE,
    offset: float = SIMILARITY_OFFSET,
) -> tuple[list[Phrase], np.ndarray]:
    """Threshold the cleaned time-lag matrix and read its horizontal lines (§5.2).

    The threshold is ``S >= 1 / (line_distance + offset)``: the passage stays within
    ``line_distance`` times the median distance of the piece all along. Lags shorter than
    ``min_phrase`` are skipped (a passage is always a little similar to itself a beat
    later), and of neighbouring lags that describe one repeat only the locally strongest
    is kept (suppression of non-maxima across lags).

    Returns
    -------
    phrases : list of Phrase
        Longest first.
    mask : np.ndarray [shape=(U, U)], bool
        The thresholded matrix (Fig. 4 (d)), before suppression across lags.
    """
    n = T_clean.shape[0]
    mask = T_clean >= 1.0 / (line_distance + offset)
    mask[:, :min_phrase] = False
    strength = np.where(mask, T_clean, 0.0)
    # a ridge across lags: at least as strong as both neighbouring lags (0 past the edges)
    ridge = mask.copy()  # S > 0, so every entry is at least the 0 past the edges
    ridge[:, 1:] &= strength[:, 1:] >= strength[:, :-1]
    ridge[:, :-1] &= strength[:, :-1] >= strength[:, 1:]
    del strength
    phrases: list[Phrase] = []
    for lag in range(min_phrase, n):
        col = ridge[: n - lag, lag]
        if not col.any():
            continue
        edges = np.diff(np.concatenate([[0], col.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if b - a >= min_phrase:
                phrases.append(Phrase(int(a), int(b), lag))
    phrases.sort(key=lambda p: (-p.length, p.start))
    return phrases, mask


def _label_name(k: int) -> str:
    letters = string.ascii_uppercase
    name = ""
    k += 1
    while k > 0:
        k, rem = divmod(k - 1, 26)
        name = letters[rem] + name
    return name


def _cut_points(
    phrases: list[Phrase], n_units: int, *, min_segment: int, max_segment: int
) -> list[int]:
    """Segment boundaries [units]: phrase ends, thinned where close, long gaps halved."""
    votes: dict[int, int] = {}
    for p in phrases:
        for c in (p.start, p.stop, p.start + p.lag, p.stop + p.lag):
            if 0 < c < n_units:
                votes[c] = votes.get(c, 0) + 1
    # keep the best-supported cuts first (more phrases start or end there), then any
    # other that is at least min_segment from every kept cut and from both ends
    kept = [0, n_units]
    for c in sorted(votes, key=lambda c: (-votes[c], c)):
        if all(abs(c - k) >= min_segment for k in kept):
            kept.append(c)
    return _halve(sorted(kept), max_segment=max_segment)


def _halve(cuts: list[int], *, max_segment: int) -> list[int]:
    """``cuts`` [units] with every gap longer than ``max_segment`` (with a quarter's slack
    for a line that ends a beat late) split in the middle, on a bar line (a multiple of 4
    units from its start) where it can be, recursively: phrases come in halves."""
    out = [cuts[0]]
    for a, b in itertools.pairwise(cuts):
        stack = [(a, b)]
        ends: list[int] = []
        while stack:
            lo, hi = stack.pop()
            if hi - lo <= max_segment + max_segment // 4:
                ends.append(hi)
                continue
            mid = lo + 4 * round((hi - lo) / 8) if hi - lo >= 16 else (lo + hi) // 2
            stack.extend([(mid, hi), (lo, mid)])
        out.extend(sorted(ends))
    return out


def segments_from_phrases(
    phrases: list[Phrase],
    mask: np.ndarray,
    n_units: int,
    *,
    min_segment: int = MIN_SEGMENT_UNITS,
    max_segment: int = MAX_SEGMENT_UNITS,
) -> tuple[list[tuple[int, int]], list[str]]:
    """Cut the piece at phrase boundaries and label each segment by what it repeats.

    Boundaries are the starts and ends of every repeated phrase and of its repeat (the
    paper's "dividing the music sequence at the boundaries of resulting repeating
    phrases"). Where two boundaries are closer than ``min_segment`` units the one that
    more phrases start or end at is kept.

    Departure from the text: a segment longer than ``max_segment`` units (four bars) by
    more than a quarter is halved on a bar line, recursively. Repetition alone cannot
    cut A from B in A B A B, where one line at lag ``|A| + |B|`` covers both; musical
    phrases come in halves (8 bars = 4 + 4), and a dancer wants segments of a few bars
    to match a move to. Both copies of a repeat are halved alike, so their halves keep
    matching labels.

    Two segments get one label when the thresholded time-lag matrix holds a line along
    at least half of their aligned overlap (at their own lag, +-1 unit) and their lengths
    differ by less than a third; labels are letters in order of first appearance.

    Returns
    -------
    segments : list of (start, stop) [units]
    labels : list of str
    """
    cuts = _cut_points(phrases, n_units, min_segment=min_segment, max_segment=max_segment)
    segments = [(a, b) for a, b in itertools.pairwise(cuts) if b > a]
    return segments, _labels(segments, mask)


def _labels(segments: list[tuple[int, int]], mask: np.ndarray) -> list[str]:
    """One label per segment: alike where the line mask says one repeats the other
    (:func:`segments_from_phrases`), letters in order of first appearance."""
    parent = list(range(len(segments)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    n = mask.shape[0]
    for p_idx, (a, b) in enumerate(segments):
        for q_idx in range(p_idx + 1, len(segments)):
            c, d = segments[q_idx]
            len_p, len_q = b - a, d - c
            if min(len_p, len_q) / max(len_p, len_q) < 2 / 3:
                continue
            lag = c - a
            rows = np.arange(a, a + min(len_p, len_q))
            hit = np.zeros(rows.shape[0], dtype=bool)
            for lag_k in (lag - 1, lag, lag + 1):
                if 0 < lag_k < n:
                    ok = rows + lag_k < n
                    hit[ok] |= mask[rows[ok], lag_k]
            if hit.mean() >= 0.5:
                parent[find(q_idx)] = find(p_idx)
    names: dict[int, str] = {}
    labels = []
    for i in range(len(segments)):
        root = find(i)
        if root not in names:
            names[root] = _label_name(len(names))
        labels.append(names[root])
    return labels


def _redundant(p: Phrase, phrases: list[Phrase], *, slack: int) -> bool:
    """Whether a longer phrase holds ``p``'s span and repeats it at a lag within ``slack``:
    then ``p`` is a melodic echo inside the longer repeat (a sequence played a few beats
    off), not a phrase of its own."""
    return any(
        q.length > p.length
        and q.start - 2 <= p.start
        and p.stop <= q.stop + 2
        and abs(q.lag - p.lag) < slack
        for q in phrases
    )


def sections_from_phrases(
    phrases: list[Phrase],
    mask: np.ndarray,
    n_units: int,
    *,
    min_section: int = MIN_SECTION_UNITS,
    max_section: int = MAX_SECTION_UNITS,
    min_phrase: int = MIN_PHRASE_UNITS,
) -> tuple[list[tuple[int, int]], list[str]]:
    """The phrases a listener hears: sections cut where repeats start and end, labelled.

    As :func:`segments_from_phrases`, but on the music's own scale: phrases that are
    echoes inside a longer repeat (:func:`_redundant`) cast no cut, cuts are at least
    ``min_section`` apart (four bars), and only a section longer than ``max_section``
    (eight bars) is halved on a bar line. Measured on :func:`offline.signals.phrase_piece`
    pieces of 8-bar phrases (A B A B, A B A A, A B C A B, A A B A, A B A C A B at 96, 120
    and 140 BPM): boundary F (1 s) 0.39 -> 1.00 against the four-bar segments, pairwise
    label F 0.60 -> 0.99. A piece of four-bar phrases reads as phrases of eight (A B as
    one): repetition alone cannot tell A B A B from an eight-bar phrase played twice.

    Returns
    -------
    sections : list of (start, stop) [units]
    labels : list of str
    """
    kept = [p for p in phrases if not _redundant(p, phrases, slack=min_phrase)]
    cuts = _cut_points(kept, n_units, min_segment=min_section, max_segment=max_section)
    sections = [(a, b) for a, b in itertools.pairwise(cuts) if b > a]
    return sections, _labels(sections, mask)


def sync_features(X: np.ndarray, boundaries: np.ndarray) -> np.ndarray:
    """Mean CQT vector between consecutive boundaries, scaled to unit length.

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)]
        CQT magnitudes.
    boundaries : np.ndarray [shape=(U + 1,)], int [frames], increasing

    Returns
    -------
    np.ndarray [shape=(U, K)], float64; a silent unit is all zeros
    """
    X = np.asarray(X, dtype=np.float64)
    b = np.asarray(boundaries, dtype=int)
    csum = np.vstack([np.zeros((1, X.shape[1])), np.cumsum(X, axis=0)])
    sums = csum[b[1:]] - csum[b[:-1]]
    means = sums / np.maximum(b[1:] - b[:-1], 1)[:, None]
    norms = np.linalg.norm(means, axis=1, keepdims=True)
    return np.where(norms > 0, means / np.where(norms > 0, norms, 1.0), 0.0)


@dataclass(frozen=True)
class Structure:
    """Everything §5.2 computes, in units and in seconds.

    Attributes
    ----------
    unit_bounds_s : np.ndarray [shape=(U + 1,)] [s]
        Start of each unit (a beat) and the end of the last.
    distance, similarity, time_lag, time_lag_clean : np.ndarray [shape=(U, U)] or None
        Eq. 15, ``1 / D``, Eq. 16, and Eq. 16 after erosion and dilation; ``None`` unless
        :func:`analyze_structure` was asked to keep them (five of them are 500 MB for a
        30-minute piece; :func:`with_matrices` computes them again for a plot).
    line_mask : np.ndarray [shape=(U, U)], bool, or None
        The thresholded time-lag matrix.
    phrases : list of Phrase
        Repeated phrases, in units.
    segments : list of (start_s, end_s, label)
        Music segments covering the whole piece: what the dance is cut into (at most four
        bars, nested in the sections).
    sections : list of (start_s, end_s, label)
        The phrases a listener hears (:func:`sections_from_phrases`: up to eight bars,
        A B A B), covering the whole piece; a label that comes back is a repeated section.
    """

    unit_bounds_s: np.ndarray
    distance: np.ndarray | None
    similarity: np.ndarray | None
    time_lag: np.ndarray | None
    time_lag_clean: np.ndarray | None
    line_mask: np.ndarray | None
    phrases: list[Phrase] = field(default_factory=list)
    segments: list[tuple[float, float, str]] = field(default_factory=list)
    sections: list[tuple[float, float, str]] = field(default_factory=list)


def unit_boundaries(
    beats_s: np.ndarray, duration_s: float, *, fps: float, n_frames: int
) -> np.ndarray:
    """Frame indices that cut the piece into beat-long units (0.5 s units without beats).

    The lead-in before the first beat and the tail after the last become units of their
    own when they are at least half a beat long, so segments cover the whole piece.

    Returns
    -------
    np.ndarray [shape=(U + 1,)], int [frames], strictly increasing, from 0 to n_frames
    """
    beats_s = np.asarray(beats_s, dtype=np.float64)
    if beats_s.size >= 2 * MIN_SEGMENT_UNITS:
        period = float(np.median(np.diff(beats_s)))
        edges = list(beats_s)
        if edges[0] < 0.5 * period:
            edges[0] = 0.0
        else:
            edges.insert(0, 0.0)
        if duration_s - edges[-1] < 0.5 * period:
            edges[-1] = duration_s
        else:
            edges.append(duration_s)
    else:
        edges = [*list(np.arange(0.0, duration_s, FALLBACK_UNIT_S)), duration_s]
    frames = np.unique(np.clip(np.round(np.asarray(edges) * fps).astype(int), 0, n_frames))
    if frames[0] != 0:
        frames = np.concatenate([[0], frames])
    if frames[-1] != n_frames:
        frames = np.concatenate([frames, [n_frames]])
    return frames


def analyze_structure(
    X: np.ndarray,
    beats_s: np.ndarray,
    *,
    fps: float,
    duration_s: float,
    context: int = CONTEXT_UNITS,
    min_phrase: int = MIN_PHRASE_UNITS,
    min_segment: int = MIN_SEGMENT_UNITS,
    max_segment: int = MAX_SEGMENT_UNITS,
    keep_matrices: bool = True,
) -> Structure:
    """Repeated phrases and music segments of a piece (§5.2).

    Parameters
    ----------
    X : np.ndarray [shape=(T, K)]
        CQT magnitudes (K = 37 semitones).
    beats_s : np.ndarray [shape=(n_beats,)] [s]
        Beat times; the analysis runs on beat-synchronous vectors, so a repeat played a
        little faster still lines up.
    fps : float > 0 [frames / s]
    duration_s : float > 0 [s]
    context, min_phrase, min_segment, max_segment : int [units]
        N_r of Eq. 15 and the constants of the same names.
    keep_matrices : bool
        Keep the (U, U) matrices in the result (for a plot). Without them the chain
        works in place, with at most two (U, U) float arrays alive (about 200 MB for a
        30-minute piece instead of 700 MB); the phrases and segments are the same.

    Returns
    -------
    Structure
    """
    if X.ndim != 2 or X.shape[0] == 0:
        raise ParameterError(f"X must have shape (T, K) with T > 0, got {X.shape}")
    bounds = unit_boundaries(beats_s, duration_s, fps=fps, n_frames=X.shape[0])
    F = sync_features(X, bounds)
    D = distance_matrix(F, context=context)
    S = similarity(D, overwrite=not keep_matrices)  # without keeping: in D's memory
    T = time_lag(S)
    kept: tuple[np.ndarray | None, ...] = (D, S, T) if keep_matrices else (None, None, None)
    del D, S
    T_clean = clean_time_lag(T, min_phrase=min_phrase, overwrite=not keep_matrices)
    del T
    phrases, mask = repeated_phrases(T_clean, min_phrase=min_phrase)
    kept_clean = (T_clean, mask) if keep_matrices else (None, None)
    del T_clean
    n = F.shape[0]
    sec_units, sec_labels = sections_from_phrases(phrases, mask, n, min_phrase=min_phrase)
    if n >= 2 * min_segment:
        # the segments the dance is cut into nest in the sections: each halved to 4 bars
        cuts = _halve([0, *(b for _, b in sec_units)], max_segment=max_segment)
        seg_units = [(a, b) for a, b in itertools.pairwise(cuts) if b > a]
        labels = _labels(seg_units, mask)
    else:
        seg_units, labels = segments_from_phrases(
            phrases, mask, n, min_segment=min_segment, max_segment=max_segment
        )
    bounds_s = bounds / fps
    bounds_s[-1] = duration_s

    def in_seconds(units: list[tuple[int, int]], labs: list[str]) -> list[tuple[float, float, str]]:
        return [
            (float(bounds_s[a]), float(bounds_s[b]), lab)
            for (a, b), lab in zip(units, labs, strict=True)
        ]

    segments = in_seconds(seg_units, labels)
    sections = in_seconds(sec_units, sec_labels)
    return Structure(
        unit_bounds_s=bounds_s,
        distance=kept[0],
        similarity=kept[1],
        time_lag=kept[2],
        time_lag_clean=kept_clean[0],
        line_mask=kept_clean[1],
        phrases=phrases,
        segments=segments,
        sections=sections,
    )


def with_matrices(
    st: Structure, X: np.ndarray, beats_s: np.ndarray, *, fps: float, duration_s: float
) -> Structure:
    """``st`` itself if it kept its (U, U) matrices, else the same analysis run again keeping them.

    Parameters
    ----------
    st : Structure
    X, beats_s, fps, duration_s
        What ``st`` was computed from (:func:`analyze_structure`).
    """
    if st.similarity is not None:
        return st
    return analyze_structure(X, beats_s, fps=fps, duration_s=duration_s, keep_matrices=True)
