"""Eq. 25: the exact search equals brute force, and a plain sum of terms would not."""

from __future__ import annotations

import numpy as np
import pytest

from offline.errors import ParameterError
from offline.synthesis import intensity_match as IM


def random_instance(rng: np.random.Generator, n_seg: int, n_cand: int, density: float):
    music = rng.uniform(0.5, 3.0, n_seg)
    motion = [rng.uniform(0.2, 5.0, rng.integers(1, n_cand + 1)) for _ in range(n_seg)]
    edges = [rng.random((motion[j].size, motion[j + 1].size)) < density for j in range(n_seg - 1)]
    return music, motion, edges


@pytest.mark.parametrize("seed", range(200))
def test_exact_search_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_seg = int(rng.integers(1, 6))
    music, motion, edges = random_instance(rng, n_seg, 4, density=float(rng.uniform(0.3, 1.0)))
    fast = IM.best_sequence(music, motion, edges)
    slow = IM.brute_force(music, motion, edges)
    if slow is None:
        assert fast is None
        return
    assert fast is not None
    assert fast.coefficient == pytest.approx(slow.coefficient, abs=1e-12)
    # the sequence it returns really scores that, and really connects
    m = np.array([motion[j][c] for j, c in enumerate(fast.choice)])
    assert IM.coefficient(IM.histogram(music), m) == pytest.approx(fast.coefficient, abs=1e-12)
    assert all(edges[j][fast.choice[j], fast.choice[j + 1]] for j in range(n_seg - 1))


def test_per_segment_greedy_is_not_the_optimum() -> None:
    """Matching each segment on its own (a sum of terms) misses the normalisation of Eq. 25."""
    misses = 0
    for seed in range(100):
        rng = np.random.default_rng(1000 + seed)
        music, motion, _ = random_instance(rng, 5, 4, 1.0)
        edges = [np.ones((motion[j].size, motion[j + 1].size), bool) for j in range(4)]
        p = IM.histogram(music)
        # greedy: the candidate whose share of its own segment's mean best matches p_j
        greedy = [int(np.argmin(np.abs(mj / mj.sum() - p[j]))) for j, mj in enumerate(motion)]
        g = IM.coefficient(p, np.array([motion[j][c] for j, c in enumerate(greedy)]))
        best = IM.best_sequence(music, motion, edges)
        assert best is not None and best.coefficient >= g - 1e-12
        misses += best.coefficient > g + 1e-9
    assert misses > 20


def test_proportional_intensities_score_one() -> None:
    music = np.array([1.0, 2.0, 3.0])
    motion = [np.array([5.0, 2.0]), np.array([4.0, 1.0]), np.array([6.0, 9.0])]
    edges = [np.ones((2, 2), bool), np.ones((2, 2), bool)]
    best = IM.best_sequence(music, motion, edges)
    assert best is not None and best.choice == [1, 0, 0]  # 2 : 4 : 6 = 1 : 2 : 3
    assert best.coefficient == pytest.approx(1.0)


def test_no_connectable_sequence() -> None:
    motion = [np.array([1.0]), np.array([2.0])]
    assert IM.best_sequence(np.ones(2), motion, [np.zeros((1, 1), bool)]) is None


def test_bad_shapes() -> None:
    with pytest.raises(ParameterError, match="edge matrices"):
        IM.best_sequence(np.ones(2), [np.ones(2), np.ones(2)], [])
    with pytest.raises(ParameterError, match="> 0"):
        IM.best_sequence(np.ones(1), [np.array([0.0])], [])


@pytest.mark.parametrize("seed", range(100))
def test_the_penalised_search_equals_brute_force(seed: int) -> None:
    """With a penalty per candidate (the skating term) the search is still exact: it
    maximises (A - P) / sqrt(B), and reports Eq. 25's own coefficient of its choice."""
    rng = np.random.default_rng(5000 + seed)
    n_seg = int(rng.integers(2, 6))
    music, motion, edges = random_instance(rng, n_seg, 4, density=float(rng.uniform(0.4, 1.0)))
    # a penalty a tenth of A's terms at most, either sign (a residual)
    pen = [rng.uniform(-0.05, 0.05, mj.size) * np.sqrt(mj / n_seg) for mj in motion]
    fast = IM.best_sequence(music, motion, edges, penalty=pen)
    slow = IM.brute_force(music, motion, edges, penalty=pen)
    if slow is None:
        assert fast is None
        return
    assert fast is not None and fast.choice == slow.choice
    m = np.array([motion[j][c] for j, c in enumerate(fast.choice)])
    assert fast.coefficient == pytest.approx(IM.coefficient(IM.histogram(music), m), abs=1e-12)


def test_a_penalty_moves_the_choice_to_the_cleaner_of_two_equals() -> None:
    """Two candidates of equal intensity: without a penalty either is optimal; a penalty on
    one picks the other, at the same Eq. 25."""
    music = np.array([1.0, 2.0])
    motion = [np.array([1.0, 1.0]), np.array([2.0])]
    edges = [np.ones((2, 1), bool)]
    plain = IM.best_sequence(music, motion, edges)
    assert plain is not None and plain.choice[0] == 0
    pen = [np.array([0.01, 0.0]), np.array([0.0])]
    moved = IM.best_sequence(music, motion, edges, penalty=pen)
    assert moved is not None and moved.choice == [1, 0]
    assert moved.coefficient == pytest.approx(plain.coefficient, abs=1e-12)
    with pytest.raises(ParameterError, match="penalty"):
        IM.best_sequence(music, motion, edges, penalty=[np.zeros(1), np.zeros(1)])
