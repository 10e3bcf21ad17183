"""Intensity matching of the paper's §6.3 (Eq. 25): the exact optimum over connectable sequences.

The problem: music segments ``j = 0..n-1`` with music intensities ``F_I^Music(j)`` (fixed),
each with candidate motion pieces ``c`` of motion intensity ``m_j(c) > 0``; consecutive
choices must be connectable (``edges[j][a, b]``). Eq. 25 picks the sequence ``D`` that
maximises the Bhattacharyya coefficient of the two intensity histograms,

    ``BC(D) = sum_j sqrt( p_j * m_j(d_j) / sum_k m_k(d_k) )``,  ``p_j = F(j) / sum_k F(k)``,

which is ``A(D) / sqrt(B(D))`` with ``A = sum_j sqrt(p_j m_j(d_j))`` and ``B = sum_j m_j(d_j)``:
because of the normalisation over the whole sequence it is not a sum of per-segment terms,
and a dynamic programme on it directly is wrong.

The exact method used here. Write every sequence as the point ``(B, A)``. The level set
``A = c sqrt(B)`` of the objective is a concave curve, so its tangent at the optimum lies
above it, and no sequence lies above that tangent (it would beat the optimum): the optimum
maximises the *linear* objective ``A - lambda* B`` for ``lambda* = A* / (2 B*)``, and is a
vertex of the upper convex hull of all ``(B, A)`` points. For any fixed ``lambda`` the
linear objective is a sum of per-segment terms ``sqrt(p_j m) - lambda m``, which a Viterbi
pass over the layered graph solves exactly. The hull vertices are found by the classic
recursive search on ``lambda`` (each call finds a new vertex or proves an edge of the hull),
costing two Viterbi passes per vertex; the best vertex by ``A / sqrt(B)`` is the optimum.
The search is pruned (branch and bound, still exact): the vertices between two found ones
lie in the triangle their supporting lines make, where ``A / sqrt(B)`` is largest at a
corner, so a stretch whose corners cannot beat the best vertex so far is not searched.
On a 5-minute song (96 slots, 19 candidates each) the hull has 435 vertices; the pruned
search solves far fewer.

An additive ``penalty`` per candidate (not in the paper; the foot skating term of
:mod:`offline.synthesis.synthesize`) is taken off ``A``: the objective becomes
``(A(D) - P(D)) / sqrt(B(D))``, ``P = sum_j penalty_j(d_j)``. ``A - P`` is still a sum of
per-segment terms, so everything above holds for it unchanged while the optimum has
``A - P > 0`` (a penalty small beside ``A``); the reported coefficient is Eq. 25's own,
of the sequence chosen.
:func:`brute_force` enumerates every sequence for the tests.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from offline.errors import ParameterError

_EPS = 1e-12


@dataclass(frozen=True)
class MatchResult:
    """The chosen sequence and its score.

    Attributes
    ----------
    choice : list of int
        Candidate index per segment.
    coefficient : float
        The Bhattacharyya coefficient of Eq. 25, in ``[0, 1]``.
    hull_points : int
        Sequences on the upper hull that were examined (for reports).
    """

    choice: list[int]
    coefficient: float
    hull_points: int


def histogram(values: np.ndarray) -> np.ndarray:
    """``p_j = F(j) / sum_k F(k)`` for non-negative ``F`` (zeros if they sum to 0)."""
    v = np.asarray(values, dtype=np.float64)
    total = float(v.sum())
    return v / total if total > 0 else np.zeros_like(v)


def coefficient(p: np.ndarray, m: np.ndarray) -> float:
    """Eq. 25 for one sequence: ``sum_j sqrt(p_j m_j / sum_k m_k)``."""
    m = np.asarray(m, dtype=np.float64)
    total = float(m.sum())
    if total <= 0:
        return 0.0
    return float(np.sum(np.sqrt(np.asarray(p) * m / total)))


def _check(p: np.ndarray, m: Sequence[np.ndarray], edges: Sequence[np.ndarray]) -> None:
    n = len(m)
    if n == 0:
        raise ParameterError("need at least one segment to match")
    if p.shape != (n,):
        raise ParameterError(f"p has shape {p.shape}, expected ({n},)")
    if len(edges) != n - 1:
        raise ParameterError(f"need {n - 1} edge matrices between {n} segments, got {len(edges)}")
    for j, mj in enumerate(m):
        if mj.ndim != 1 or mj.size == 0:
            raise ParameterError(f"segment {j} has no candidates")
        if np.any(mj <= 0) or not np.all(np.isfinite(mj)):
            raise ParameterError(f"segment {j}: motion intensities must be finite and > 0")
    for j, e in enumerate(edges):
        if e.shape != (m[j].size, m[j + 1].size):
            raise ParameterError(
                f"edges[{j}] has shape {e.shape}, expected ({m[j].size}, {m[j + 1].size})"
            )


def _viterbi(
    gains: Sequence[np.ndarray], edges: Sequence[np.ndarray]
) -> tuple[list[int], float] | None:
    """Best path maximising the sum of per-node ``gains`` through allowed ``edges``."""
    score = gains[0].astype(np.float64).copy()
    back: list[np.ndarray] = []
    for j, e in enumerate(edges):
        cand = np.where(e, score[:, None], -np.inf)  # (a, b)
        best_prev = np.argmax(cand, axis=0)
        best = cand[best_prev, np.arange(e.shape[1])]
        back.append(best_prev)
        score = best + gains[j + 1]
    end = int(np.argmax(score))
    if not np.isfinite(score[end]):
        return None
    path = [end]
    for bp in reversed(back):
        path.append(int(bp[path[-1]]))
    path.reverse()
    return path, float(score[end])


def best_sequence(
    music_intensity: np.ndarray,
    motion_intensity: Sequence[np.ndarray],
    edges: Sequence[np.ndarray],
    penalty: Sequence[np.ndarray] | None = None,
) -> MatchResult | None:
    """The connectable sequence that maximises Eq. 25 (exactly; see the module notes).

    Parameters
    ----------
    music_intensity : np.ndarray [shape=(n,)], non-negative
        F_I^Music per segment (already made non-negative by the caller).
    motion_intensity : list of np.ndarray [shape=(n_j,)], positive
        Motion intensity of each candidate of segment j.
    edges : list of np.ndarray [shape=(n_j, n_{j+1})], bool
        Which candidate of segment j may be followed by which of segment j+1.
    penalty : list of np.ndarray [shape=(n_j,)], optional
        Taken off ``A`` per candidate (module notes); None: Eq. 25 as it is.

    Returns
    -------
    MatchResult, or None when no connectable sequence exists.
    """
    p = histogram(np.asarray(music_intensity, dtype=np.float64))
    m = [np.asarray(x, dtype=np.float64) for x in motion_intensity]
    edges = [np.asarray(e, dtype=bool) for e in edges]
    _check(p, m, edges)
    sp = np.sqrt(p)
    gain_a = [sp[j] * np.sqrt(m[j]) for j in range(len(m))]  # A's terms
    if penalty is not None:
        pen = [np.asarray(x, dtype=np.float64) for x in penalty]
        if len(pen) != len(m) or any(x.shape != mj.shape for x, mj in zip(pen, m, strict=True)):
            raise ParameterError("penalty needs one value per candidate of every segment")
        gain_a = [g - x for g, x in zip(gain_a, pen, strict=True)]

    def solve(lam: float) -> tuple[list[int], float, float] | None:
        gains = [gain_a[j] - lam * m[j] for j in range(len(m))]
        res = _viterbi(gains, edges)
        if res is None:
            return None
        path = res[0]
        a = float(sum(gain_a[j][c] for j, c in enumerate(path)))
        b = float(sum(m[j][c] for j, c in enumerate(path)))
        return path, a, b

    first = solve(0.0)  # the largest A
    if first is None:
        return None
    big = 1e6 * (max(float(x.max()) for x in m) + 1.0) / min(float(x.min()) for x in m)
    last = solve(big)  # the smallest B
    assert last is not None
    hull: dict[tuple[int, ...], tuple[float, float]] = {
        tuple(first[0]): (first[1], first[2]),
        tuple(last[0]): (last[1], last[2]),
    }

    def value(a: float, b: float) -> float:
        return a / np.sqrt(b) if b > 0 else 0.0

    best = [max(value(first[1], first[2]), value(last[1], last[2]))]

    def bound(
        left: tuple[list[int], float, float], lam_l: float,
        right: tuple[list[int], float, float], lam_r: float,
    ) -> float:  # fmt: skip
        """The best Eq. 25 any hull vertex between ``left`` and ``right`` can reach."""
        (_, a1, b1), (_, a2, b2) = left, right
        # the vertices lie under both supporting lines, A <= a_i + lam_i (B - b_i): in the
        # triangle of left, right and the lines' crossing, where A / sqrt(B), along each
        # side of the form (c + lam B) / sqrt(B), is largest at a corner
        if lam_r - lam_l <= _EPS:
            return max(value(a1, b1), value(a2, b2))
        b3 = (a2 - a1 + lam_l * b1 - lam_r * b2) / (lam_l - lam_r)
        b3 = min(max(b3, b2), b1)
        a3 = a1 + lam_l * (b3 - b1)
        return max(value(a1, b1), value(a2, b2), value(a3, b3))

    def explore(
        left: tuple[list[int], float, float], lam_l: float,
        right: tuple[list[int], float, float], lam_r: float,
    ) -> None:  # fmt: skip
        # left has the larger B and A; the line through both, A - lam B = const
        (_, a1, b1), (_, a2, b2) = left, right
        if b1 - b2 <= _EPS:
            return
        if bound(left, lam_l, right, lam_r) <= best[0] + 1e-15:
            return  # nothing between them can beat the best found (branch and bound)
        lam = (a1 - a2) / (b1 - b2)
        mid = solve(lam)
        assert mid is not None
        _, a3, b3 = mid
        if a3 - lam * b3 <= a1 - lam * b1 + 1e-12 * (1 + abs(a1)):
            return  # no point above the chord: left-right is an edge of the hull
        hull[tuple(mid[0])] = (a3, b3)
        best[0] = max(best[0], value(a3, b3))
        explore(left, lam_l, mid, lam)
        explore(mid, lam, right, lam_r)

    explore(first, 0.0, last, big)
    best_path, best_val = None, -1.0
    for path, (a, b) in hull.items():
        val = value(a, b)
        if val > best_val + 1e-15:
            best_path, best_val = list(path), val
    assert best_path is not None
    if penalty is not None:  # Eq. 25's own coefficient of the sequence chosen
        best_val = coefficient(p, np.array([m[j][c] for j, c in enumerate(best_path)]))
    return MatchResult(best_path, float(best_val), len(hull))


def brute_force(
    music_intensity: np.ndarray,
    motion_intensity: Sequence[np.ndarray],
    edges: Sequence[np.ndarray],
    penalty: Sequence[np.ndarray] | None = None,
) -> MatchResult | None:
    """Eq. 25 (with ``penalty`` as :func:`best_sequence` takes it) by enumerating every
    connectable sequence (small cases only, for tests)."""
    p = histogram(np.asarray(music_intensity, dtype=np.float64))
    m = [np.asarray(x, dtype=np.float64) for x in motion_intensity]
    best: tuple[float, list[int]] | None = None
    count = 0
    for path in itertools.product(*[range(x.size) for x in m]):
        if any(not edges[j][path[j], path[j + 1]] for j in range(len(path) - 1)):
            continue
        count += 1
        chosen = np.array([m[j][c] for j, c in enumerate(path)])
        val = coefficient(p, chosen)
        if penalty is not None:
            taken = sum(float(penalty[j][c]) for j, c in enumerate(path))
            val -= taken / float(np.sqrt(chosen.sum()))
        if best is None or val > best[0] + 1e-15:
            best = (val, list(path))
    if best is None:
        return None
    if penalty is not None:
        best = (coefficient(p, np.array([m[j][c] for j, c in enumerate(best[1])])), best[1])
    return MatchResult(best[1], best[0], count)
