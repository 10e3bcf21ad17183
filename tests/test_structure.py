"""Structure (§5.2, Eq. 11-16): distance, time-lag matrix, phrases, segments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from offline import structure as S
from offline.music import analyze_signal
from offline.signals import phrase_piece

SR = 22050


def test_harmonic_weights_follow_eq_13_14() -> None:
    w = S.harmonic_weights(37)
    assert w.sum() == pytest.approx(1.0)
    # octaves sit on the same place of the line of fifths: weight 0
    assert w[0] == w[12] == w[24] == w[36] == 0.0
    # a fifth (7) and a twelfth (19) are near, a semitone (1) and a tritone (6) are far
    assert w[7] < w[1] and w[19] < w[6] and w[7] == pytest.approx(w[19])
    # Eq. 14 by hand for m = 7: 7*7 mod 12 = 1 -> |p(1) - p(0)|
    p1 = np.array([1.0, 0.0, np.pi / 2])
    p0 = np.array([0.0, 1.0, 0.0])
    raw = np.linalg.norm(S.spiral_position((7 * np.arange(37)) % 12) - p0, axis=1)
    assert raw[7] == pytest.approx(np.linalg.norm(p1 - p0))
    np.testing.assert_allclose(w, raw / raw.sum())


def test_fast_distance_matrix_equals_eq_11_to_13_written_out(rng: np.random.Generator) -> None:
    F = rng.random((9, 37))
    D = S.distance_matrix(F, context=0)
    for i in range(9):
        for j in range(9):
            assert D[i, j] == pytest.approx(S.pair_distance(F[i], F[j]), rel=1e-9, abs=1e-12)


def test_context_averages_along_the_diagonal_eq_15(rng: np.random.Generator) -> None:
    F = rng.random((12, 37))
    D0 = S.distance_matrix(F, context=0)
    D = S.distance_matrix(F, context=2)
    i, j = 5, 8
    expected = np.mean([D0[i + k, j + k] for k in range(-2, 2)])
    assert D[i, j] == pytest.approx(expected)


def _harmonic_vector(f0_bin: int, overtone_gains: list[float]) -> np.ndarray:
    v = np.zeros(37)
    for h, g in enumerate(overtone_gains, start=1):
        b = f0_bin + round(12 * np.log2(h))
        if b < 37:
            v[b] += g
    return v / np.linalg.norm(v)


def test_distance_is_timbre_independent() -> None:
    """One pitch on two instruments is nearer than two pitches on one instrument."""
    flute = [1.0, 0.2, 0.05, 0.02]
    brass = [0.6, 1.0, 0.8, 0.5]
    same_pitch = S.pair_distance(_harmonic_vector(3, flute), _harmonic_vector(3, brass))
    other_pitch = S.pair_distance(_harmonic_vector(3, flute), _harmonic_vector(4, flute))
    plain_same = np.linalg.norm(_harmonic_vector(3, flute) - _harmonic_vector(3, brass))
    plain_other = np.linalg.norm(_harmonic_vector(3, flute) - _harmonic_vector(4, flute))
    assert same_pitch < 0.5 * other_pitch
    # a plain Euclidean distance does not see it that way: this is what Eq. 13 adds
    assert plain_same > 0.5 * plain_other


def test_time_lag_is_eq_16() -> None:
    S_ = np.arange(16, dtype=float).reshape(4, 4)
    T = S.time_lag(S_)
    assert T[1, 2] == S_[1, 3] and T[0, 0] == S_[0, 0] and np.isnan(T[3, 1])


def test_erosion_removes_short_lines_and_keeps_long_ones() -> None:
    T = np.ones((40, 40))
    T[5:25, 10] = 20.0  # a 20-unit repeat
    T[30:34, 20] = 20.0  # a 4-unit blip
    clean = S.clean_time_lag(T, min_phrase=8)
    assert clean[5:25, 10].min() == 20.0
    assert clean[30:34, 20].max() == 1.0
    phrases, _ = S.repeated_phrases(clean, min_phrase=8)
    assert [(p.start, p.stop, p.lag) for p in phrases] == [(5, 25, 10)]


FORMS = [("ABAB", 120.0, 0), ("ABAB", 96.0, 1), ("ABAB", 140.0, 2), ("AABA", 128.0, 3)]


@pytest.mark.parametrize(("form", "bpm", "seed"), FORMS)
def test_repeated_phrases_give_labels_and_boundaries(form: str, bpm: float, seed: int) -> None:
    y, _, bounds_s, labels = phrase_piece(form, bpm=bpm, sr=SR, rng=np.random.default_rng(seed))
    analysis = analyze_signal(y, sr=SR)
    segs = analysis.segments
    assert [s.label for s in segs] == labels
    starts = np.array([s.start_s for s in segs] + [segs[-1].end_s])
    np.testing.assert_allclose(starts, bounds_s, atol=1.0)


def test_a_piece_without_repeats_gets_no_repeated_labels() -> None:
    y, _, _, _ = phrase_piece("ABC", bpm=120.0, sr=SR, rng=np.random.default_rng(5), drums=False)
    analysis = analyze_signal(y, sr=SR)
    labels = [s.label for s in analysis.segments]
    assert len(set(labels)) == len(labels)
    assert analysis.structure.phrases == []


def test_segments_cover_the_piece_without_gaps() -> None:
    y, _, _, _ = phrase_piece("ABAB", bpm=110.0, sr=SR, rng=np.random.default_rng(9))
    analysis = analyze_signal(y, sr=SR)
    segs = analysis.segments
    assert segs[0].start_s == 0.0
    assert segs[-1].end_s == pytest.approx(analysis.duration_s)
    for a, b in itertools.pairwise(segs):
        assert a.end_s == b.start_s and a.duration_s > 0


@pytest.mark.parametrize(
    ("form", "bpm"), [("ABAB", 96), ("ABAA", 120), ("ABCAB", 140), ("AABA", 110)]
)
def test_sections_are_the_phrases_a_listener_hears(form: str, bpm: float) -> None:
    """Eight-bar phrases come out as sections, labelled as they repeat; the dance's
    segments are their halves and quarters."""
    import mir_eval

    rng = np.random.default_rng([11, bpm])
    y, _, bounds, labels = phrase_piece(form, bpm=bpm, bars_per_phrase=8, sr=SR, rng=rng)
    st = analyze_signal(y, sr=SR, source=form).structure
    ref = np.c_[bounds[:-1], bounds[1:]]
    est = np.array([[a, b] for a, b, _ in st.sections])
    est[-1, 1] = ref[-1, 1]
    f_bound = mir_eval.segment.detection(ref, est, window=1.0, trim=True)[2]
    f_pair = mir_eval.segment.pairwise(ref, labels, est, [lab for *_, lab in st.sections])[2]
    assert f_bound >= 0.9 and f_pair >= 0.9, (f_bound, f_pair, st.sections)
    # the four-bar segments the dance is cut into nest in the sections
    cuts = {round(a, 6) for a, _, _ in st.segments}
    assert {round(a, 6) for a, _, _ in st.sections} <= cuts
    seg = np.array([b - a for a, b, _ in st.segments[:-1]])
    assert np.all(seg <= 20 * 60.0 / bpm + 1e-6)


def test_the_matrices_are_kept_only_when_asked_and_change_nothing() -> None:
    """Without ``keep_matrices`` the chain runs in place (a long piece in bounded memory):
    the same phrases, segments and sections; a plot computes the matrices again."""
    y, _, _, _ = phrase_piece("ABAB", bpm=120.0, sr=SR, rng=np.random.default_rng(4))
    lean = analyze_signal(y, sr=SR)
    kept = analyze_signal(y, sr=SR, keep_matrices=True)
    a, b = lean.structure, kept.structure
    assert a.similarity is None and a.distance is None and a.line_mask is None
    assert b.similarity is not None and b.line_mask is not None
    assert (a.phrases, a.segments, a.sections) == (b.phrases, b.segments, b.sections)
    assert a.phrases  # the piece repeats: something to compare
    again = S.with_matrices(
        a, lean.cqt, lean.beats_s, fps=lean.sample_rate / lean.hop_length,
        duration_s=lean.duration_s,
    )  # fmt: skip
    for name in ("distance", "similarity", "time_lag", "time_lag_clean", "line_mask"):
        np.testing.assert_array_equal(getattr(again, name), getattr(b, name))
    assert S.with_matrices(b, lean.cqt, lean.beats_s, fps=1.0, duration_s=1.0) is b
