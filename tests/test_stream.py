"""The streaming analysis: sliding CQT, online onset, online beat tracker (issue 5).

Each component gets the four-part equivalence test (STYLE.md, after madmom): the whole
signal at once = hop by hop = random block sizes = a second run after ``reset()``; and
without ``reset()`` the second run differs. The CQT and the onset parts also equal the
offline whole-file functions.
"""

from __future__ import annotations

import numpy as np
import pytest

from offline import cqt as offline_cqt
from offline import rhythm
from offline.errors import ParameterError
from offline.metrics import hit_f_measure
from offline.signals import (
    break_with_pickup,
    click_track,
    drum_pattern,
    offbeat_intro,
    swung_band,
    wander_tempo,
)
from realtime_dance.stream.analysis import StreamAnalyzer
from realtime_dance.stream.beats import (
    FLIP_AFTER,
    FREE_S,
    MIN_LEAD_S,
    RISE_UNTIL_S,
    SILENCE_LEVEL,
    Beat,
    OnlineBeatTracker,
)
from realtime_dance.stream.cqt import SlidingCQT
from realtime_dance.stream.onset import OnlineOnset
from realtime_dance.stream.ring import RingBuffer

SR = 22050


def _blocks(n: int, rng: np.random.Generator, *, high: int = 1500) -> list[tuple[int, int]]:
    out, a = [], 0
    while a < n:
        b = min(n, a + int(rng.integers(1, high)))
        out.append((a, b))
        a = b
    return out


def _sliding_frames(sc: SlidingCQT, y: np.ndarray, blocks: list[tuple[int, int]]) -> np.ndarray:
    frames = []
    for a, b in blocks:
        n = sc.push(y[a:b])
        frames.append(sc.frames[:n].copy())
    n = sc.flush()
    frames.append(sc.frames[:n].copy())
    return np.concatenate(frames)


# ---------------------------------------------------------------- ring buffer


def test_ring_buffer_wraps_and_reports_positions() -> None:
    ring = RingBuffer(10, channels=2)
    data = np.arange(40, dtype=np.float32).reshape(20, 2)
    out = np.zeros((4, 2), dtype=np.float32)
    got = []
    for k in range(0, 20, 3):
        ring.write(data[k : k + 3])
        start, n = ring.read_into(out)
        got.append((start, out[:n].copy()))
    assert [s for s, _ in got] == [0, 3, 6, 9, 12, 15, 18]
    np.testing.assert_array_equal(np.concatenate([g for _, g in got]), data)
    assert ring.dropped_frames == 0


def test_ring_buffer_overflow_drops_the_oldest() -> None:
    ring = RingBuffer(8, channels=1)
    ring.write(np.arange(20, dtype=np.float32).reshape(-1, 1))
    out = np.zeros((16, 1), dtype=np.float32)
    start, n = ring.read_into(out)
    assert (start, n) == (12, 8)
    np.testing.assert_array_equal(out[:n, 0], np.arange(12, 20))
    assert ring.dropped_frames == 12


def test_ring_buffer_write_does_not_allocate() -> None:
    import tracemalloc

    ring = RingBuffer(4410, channels=2)
    block = np.ones((441, 2), dtype=np.float32)
    ring.write(block)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(500):
        ring.write(block)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 4096  # a 441 x 2 float32 copy per call would be 1.7 MB


# ---------------------------------------------------------------- sliding CQT


@pytest.fixture(scope="module")
def song() -> np.ndarray:
    y, _ = drum_pattern(120, 6.0, sr=SR, phase_s=0.13, rng=np.random.default_rng(5))
    tone = 0.2 * np.sin(2 * np.pi * 330 * np.arange(y.size) / SR).astype(np.float32)
    return (y + tone).astype(np.float32)


def test_sliding_cqt_equals_offline_cqt(song: np.ndarray) -> None:
    sc = SlidingCQT(SR, max_frames=2048)
    online = _sliding_frames(sc, song, [(0, song.size)])
    offline = offline_cqt.cqt(song, sr=SR, hop_length=sc.hop_length)
    assert online.shape == offline.shape
    np.testing.assert_allclose(online, offline, rtol=1e-5, atol=1e-5 * float(offline.max()))


def test_sliding_cqt_four_part_equivalence(song: np.ndarray, rng: np.random.Generator) -> None:
    sc = SlidingCQT(SR, max_frames=2048)
    hop = sc.hop_length
    whole = _sliding_frames(sc, song, [(0, song.size)])
    sc.reset()
    by_hop = _sliding_frames(
        sc, song, [(a, min(a + hop, song.size)) for a in range(0, song.size, hop)]
    )
    sc.reset()
    random = _sliding_frames(sc, song, _blocks(song.size, rng))
    sc.reset()
    again = _sliding_frames(sc, song, [(0, song.size)])
    np.testing.assert_array_equal(whole, by_hop)
    np.testing.assert_array_equal(whole, random)
    np.testing.assert_array_equal(whole, again)
    # without reset the window still holds the last run's tail, and the count goes on
    sc2 = SlidingCQT(SR, max_frames=2048)
    sc2.push(song)
    n = sc2.push(song)
    assert not np.allclose(sc2.frames[:n], whole[:n])


def test_sliding_cqt_rejects_oversized_blocks() -> None:
    sc = SlidingCQT(SR, max_frames=4)
    with pytest.raises(ParameterError, match="max_frames"):
        sc.push(np.zeros(SR, dtype=np.float32))


# ---------------------------------------------------------------- online onset


def _online_onset(
    y: np.ndarray, blocks: list[tuple[int, int]], onset: OnlineOnset, sc: SlidingCQT
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    D, tonal, perc = [], [], []
    for a, b in [*blocks, (-1, -1)]:
        n = sc.push(y[a:b]) if a >= 0 else sc.flush()
        for i in range(n):
            d = onset.push(sc.frames[i], sc.percussive[i])
            if d is not None:
                D.append(d)
                tonal.append(onset.tonal)
                perc.append(onset.percussive_flux)
    return np.array(D), np.array(tonal), np.array(perc)


def test_online_onset_parts_equal_offline(song: np.ndarray) -> None:
    """With the file's peaks as fixed references, Eq. 17-18 and the flux match offline."""
    sc = SlidingCQT(SR, max_frames=2048)
    X = offline_cqt.cqt(song, sr=SR, hop_length=sc.hop_length)
    band = np.fft.rfftfreq(sc.n_fft, 1.0 / SR) >= rhythm.PERCUSSIVE_FMIN_HZ
    # the offline flux normalises by the maximum of the band magnitudes: recompute it
    frames, percs = [], []
    for a in range(0, song.size, 4096):
        n = sc.push(song[a : a + 4096])
        frames.append(sc.frames[:n].copy())
        percs.append(sc.percussive[:n].copy())
    n = sc.flush()
    percs.append(sc.percussive[:n].copy())
    P = np.concatenate(percs)
    assert P.shape[1] == int(band.sum())
    sc.reset()
    onset = OnlineOnset(X.shape[1], fps=sc.fps, reference=(float(X.max()), float(P.max())))
    _, tonal, perc = _online_onset(song, [(0, song.size)], onset, sc)
    want_tonal = rhythm.onset_components(rhythm.compress(X)).sum(axis=1)
    want_perc = rhythm.percussive_flux(song, sr=SR, hop_length=sc.hop_length, n_fft=sc.n_fft)
    m = tonal.size
    np.testing.assert_allclose(tonal, want_tonal[:m], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(perc, want_perc[:m], rtol=1e-4, atol=1e-3)
    # the online envelope is one hop behind: all but the last frame are out
    assert m == X.shape[0] - 1


def test_online_onset_four_part_equivalence(song: np.ndarray, rng: np.random.Generator) -> None:
    sc = SlidingCQT(SR, max_frames=2048)
    onset = OnlineOnset(sc.kernels.n_bins, fps=sc.fps)
    whole = _online_onset(song, [(0, song.size)], onset, sc)[0]
    sc.reset()
    onset.reset()
    hop = sc.hop_length
    by_hop = _online_onset(song, [(a, a + hop) for a in range(0, song.size, hop)], onset, sc)[0]
    sc.reset()
    onset.reset()
    random = _online_onset(song, _blocks(song.size, rng), onset, sc)[0]
    sc.reset()
    onset.reset()
    again = _online_onset(song, [(0, song.size)], onset, sc)[0]
    np.testing.assert_array_equal(whole, by_hop)
    np.testing.assert_array_equal(whole, random)
    np.testing.assert_array_equal(whole, again)
    sc.reset()  # the CQT restarts, the onset keeps its running peaks, means and frames
    stale = _online_onset(song, [(0, song.size)], onset, sc)[0]
    assert not np.allclose(stale[: whole.size], whole)


def test_online_onset_peaks_at_the_clicks() -> None:
    y, beats = click_track(120, 5.0, sr=SR, phase_s=0.25)
    an = StreamAnalyzer(SR, keep_envelope=True)
    an.push(y)
    D = np.array(an.envelope)
    t = np.arange(D.size) / an.fps
    peaks = t[(D > 0.5 * D.max())]
    # every strong value lies within 30 ms of a click
    assert np.all(np.min(np.abs(peaks[:, None] - beats[None, :]), axis=1) < 0.03)


# ---------------------------------------------------------------- beat tracker


def _track(y: np.ndarray, blocks: list[tuple[int, int]], an: StreamAnalyzer) -> list:
    beats = []
    for a, b in blocks:
        beats += an.push(y[a:b])
    return beats


def test_tracker_four_part_equivalence(rng: np.random.Generator) -> None:
    y, _ = drum_pattern(112, 12.0, sr=SR, phase_s=0.31, rng=np.random.default_rng(1))
    an = StreamAnalyzer(SR)
    whole = [b.t_s for b in _track(y, [(0, y.size)], an)]
    an.reset()
    by_hop = [b.t_s for b in _track(y, [(a, a + 220) for a in range(0, y.size, 220)], an)]
    an.reset()
    random = [b.t_s for b in _track(y, _blocks(y.size, rng, high=5000), an)]
    an.reset()
    again = [b.t_s for b in _track(y, [(0, y.size)], an)]
    assert len(whole) > 10
    assert whole == by_hop == random == again
    an.cqt.reset()  # only the CQT restarts: the tracker still has the first run's grid
    an.onset.reset()
    stale = [b.t_s for b in _track(y, [(0, y.size)], an)]
    assert stale != whole


@pytest.mark.parametrize("bpm", [84, 120, 150])
@pytest.mark.parametrize("style", ["rock", "four"])
def test_tracker_locks_and_predicts_ahead(bpm: float, style: str) -> None:
    phase = 0.37
    y, truth = drum_pattern(
        bpm, 20.0, sr=SR, phase_s=phase, style=style, rng=np.random.default_rng(3)
    )
    an = StreamAnalyzer(SR)
    beats = an.push(y)
    t = np.array([b.t_s for b in beats])
    lead = np.array([b.t_s - b.emitted_at_s for b in beats])
    period = 60.0 / bpm
    assert t.size and t[0] < 5.0  # locks within a few beats
    f, _, _ = hit_f_measure(truth[truth > 6.0], t[t > 6.0])
    assert f >= 0.95
    assert np.all(lead >= MIN_LEAD_S - 1e-9)
    assert np.all(lead >= 0.5 * period - 1e-9)


def test_tracker_follows_a_tempo_change() -> None:
    a, _ = click_track(120, 15.0, sr=SR, phase_s=0.1)
    b, beats_b = click_track(138, 15.0, sr=SR, phase_s=0.05)
    y = np.concatenate([a, b])
    truth_b = beats_b + a.size / SR
    an = StreamAnalyzer(SR)
    t = np.array([x.t_s for x in an.push(y)])
    late = t[t > a.size / SR + 6.0]
    f, _, _ = hit_f_measure(truth_b[truth_b > a.size / SR + 6.0], late)
    assert f >= 0.9
    assert an.tracker.tempo_bpm == pytest.approx(138, rel=0.02)


def test_tracker_stops_in_silence_and_recovers() -> None:
    a, _ = click_track(120, 10.0, sr=SR, phase_s=0.1)
    gap = np.zeros(4 * SR, dtype=np.float32)
    b, beats_b = click_track(120, 10.0, sr=SR, phase_s=0.3)
    y = np.concatenate([a, gap, b])
    start_b = (a.size + gap.size) / SR
    an = StreamAnalyzer(SR)
    t = np.array([x.t_s for x in an.push(y)])
    silent = t[(t > a.size / SR + 1.5) & (t < start_b)]
    assert silent.size == 0
    resumed = t[t > start_b]
    assert resumed.size and resumed[0] < start_b + 4.0
    truth = beats_b + start_b
    f, _, _ = hit_f_measure(truth[truth > start_b + 5.0], resumed[resumed > start_b + 5.0])
    assert f >= 0.95


def test_hi_hats_alone_between_the_drums_are_not_silence() -> None:
    """A half-time groove at 70 BPM: kick on 1, snare on 3, closed hats on the eighths. For
    1.5 s between kick and snare only the hats sound, above the C3-C6 CQT; counted as silence
    there, the beats stopped and never started (none in 30 s). The hats keep the stream live,
    and the beats are on the grid."""
    y, truth = drum_pattern(70, 30.0, sr=44100, style="half", rng=np.random.default_rng([7, 70, 0]))
    sc = SlidingCQT(44100)
    frames = _sliding_frames(sc, y[: 44100 * 4], [(a, a + 4410) for a in range(0, 44100 * 4, 4410)])
    assert np.mean(frames.max(axis=1) < SILENCE_LEVEL) > 0.5  # the CQT alone: silent
    an = StreamAnalyzer(44100)
    t = np.array([b.t_s for b in an.push(y)])
    assert t.size > 20
    f, _, _ = hit_f_measure(truth[truth > 8.0], t[t > 8.0])
    assert f >= 0.9


def test_tracker_keeps_its_phase_when_it_takes_a_faster_tempo() -> None:
    """The period halves (100 -> 200 BPM) 0.15 s after a beat, when the next beat of the
    new grid, 0.3 s after it, can no longer be published 0.25 s ahead. It used to be
    published at the earliest time instead, a third of a beat late, and the continuity
    term kept the grid there (a 200 BPM rock groove: F 0.46); it is now skipped and the
    grid keeps its phase."""
    fps = 100.0
    tr = OnlineBeatTracker(fps, latency_s=0.07)
    tr._update_tempo = lambda: None  # type: ignore[method-assign]  # the tempo is given
    tr.period = 60.0  # [frames]: 100 BPM
    onsets = {0: 1.0, 30: 0.6}  # every 0.3 s, the 100 BPM beats louder

    def push(frame: int) -> Beat | None:
        return tr.push(onsets.get(frame % 60, 0.0), 0.5)

    frame = 0
    # on until 15 frames after a beat, the next one not planned yet
    while frame < 1000 or tr.next_beat is not None or tr.now_frames < (tr.last_beat or 0) + 15:
        beat = push(frame)
        frame += 1
        if beat is not None:
            assert round(beat.t_s * fps) % 60 == 0  # on the loud onsets
    tr.period = 30.0  # 200 BPM, taken 15 frames after a beat
    beats = []
    while len(beats) < 10:
        beat = push(frame)
        frame += 1
        if beat is not None:
            beats.append(beat)
    assert tr.skipped_beats >= 1
    t = np.array([b.t_s for b in beats]) * fps
    assert np.all(np.abs(t - 30.0 * np.round(t / 30.0)) <= 1.0)  # on the 200 BPM grid
    assert all(b.t_s - b.emitted_at_s >= MIN_LEAD_S - 1e-9 for b in beats)


@pytest.mark.parametrize(("pattern", "flips"), [((2, 2, 2, 1), True), ((2, 1), False)])
def test_a_metrical_relative_needs_more_estimates_for_it_than_against_it(
    monkeypatch: pytest.MonkeyPatch, pattern: tuple[int, ...], flips: bool
) -> None:
    """After the free bars, estimates of twice the period, three in every four, move the
    tempo (FLIP_AFTER more for it than against it); half of them do not. An estimate of
    the current tempo used to reset the count, so a level the estimator reads nine times
    in ten after 8 s was never taken (synthetic rock at 160-190 BPM: read at half tempo
    for 20 s to all 30 s)."""
    from realtime_dance.stream import beats as beats_module

    fps, period = 100.0, 40.0  # 150 BPM
    calls = []

    def estimate(D: np.ndarray, **_: float) -> rhythm.TempoEstimate:
        if D.size > round(beats_module.WINDOW_S * fps):
            # the long history's estimate (test_the_metrical_level_is_the_minutes) has no say
            raise ParameterError("not in this test")
        p = period * pattern[len(calls) % len(pattern)] if not tr.free else period
        calls.append(p)
        return rhythm.TempoEstimate(p, 0.0, 60.0 * fps / p)

    monkeypatch.setattr(beats_module, "estimate_tempo", estimate)
    tr = OnlineBeatTracker(fps)
    tr.period = period
    frame = 0
    while tr.free:  # the free bars: every estimate the tempo it has
        tr.push(1.0 if frame % 40 == 0 else 0.0, 0.5)
        frame += 1
    calls.clear()
    while len(calls) < 4 * FLIP_AFTER:
        tr.push(1.0 if frame % 40 == 0 else 0.0, 0.5)
        frame += 1
    assert (tr.period == pytest.approx(2 * period)) is flips


@pytest.mark.parametrize(("long_reads", "ends_at"), [(1, 1), (2, 2)])
def test_the_metrical_level_is_the_minutes(
    monkeypatch: pytest.MonkeyPatch, long_reads: int, ends_at: int
) -> None:
    """The 8 s estimates read a fast groove at its half tempo one time in two (synthetic
    rock at 160-190 BPM), which a leaky count never settles. Estimates over the long
    history decide the level whenever the short ones are in doubt: reading the beat, they
    take the tracker there from half tempo; reading the half, they keep it there however
    often the short ones say otherwise."""
    from realtime_dance.stream import beats as beats_module

    fps, period = 100.0, 36.0  # 167 BPM
    short = round(beats_module.WINDOW_S * fps)
    calls = {"short": 0, "long": 0}

    def estimate(D: np.ndarray, **_: float) -> rhythm.TempoEstimate:
        if D.size > short:
            calls["long"] += 1
            p = period * long_reads
        else:
            calls["short"] += 1
            p = period * (1 + calls["short"] % 2) if long_reads == 1 else period
        return rhythm.TempoEstimate(p, 0.0, 60.0 * fps / p)

    monkeypatch.setattr(beats_module, "estimate_tempo", estimate)
    tr = OnlineBeatTracker(fps)
    tr.period = 2 * period  # read at half tempo in the free bars
    frame = 0
    while frame < 60 * fps:
        tr.push(1.0 if frame % 36 == 0 else 0.0, 0.5)
        if tr.free:
            tr.period = 2 * period
        frame += 1
    assert calls["long"] >= 3
    assert tr.period == pytest.approx(ends_at * period, rel=0.06)


@pytest.mark.parametrize("seed", [0, 3])
def test_tracker_follows_a_player_whose_tempo_drifts(seed: int) -> None:
    """A player without a click: each beat interval drifts by up to 5 % along a random
    curve (knots every 7 beats), the beats louder than the eighths between them. The last
    beats are re-placed in hindsight by the offline tracker's path through them, so the
    grid follows the onsets; greedily, each beat against the one before, a phase error
    was never paid back and 25-51 % of the beats after 15 s were within 3 frames."""
    fps = 100.0
    rng = np.random.default_rng(seed)
    k = np.arange(200)
    rate = np.interp(k, np.linspace(0, 200, 30), 1.0 + 0.05 * rng.uniform(-1.0, 1.0, 30))
    onsets = np.cumsum(60.0 * rate) + 100.0  # [frames], about 100 BPM
    env = np.zeros(int(onsets[-1]) + 200)
    env[np.round(onsets).astype(int)] = 1.0
    env[np.round(onsets[:-1] + np.diff(onsets) / 2).astype(int)] = 0.4
    tr = OnlineBeatTracker(fps, latency_s=0.07)
    beats = [b for d in env if (b := tr.push(float(d), 0.5)) is not None]
    t = np.array([b.t_s for b in beats]) * fps
    t = t[t > 15.0 * fps]
    err = np.min(np.abs(t[:, None] - onsets[None, :]), axis=1)
    assert t.size > 100
    assert np.mean(err <= 3.0) >= 0.8
    assert tr.hindsight_frames > 0
    assert all(b.t_s - b.emitted_at_s >= MIN_LEAD_S - 1e-9 for b in beats)


@pytest.mark.parametrize(("bpm", "style"), [(100, "four"), (140, "rock")])
def test_tracker_follows_a_tempo_that_wanders(bpm: int, style: str) -> None:
    """A band without a click: the tempo wanders by +-3 % over 20 s. The tempo estimate
    follows seconds late; the predictions read the comb at local periods too and stay on
    the beat (with the estimate's period alone the grid slid half a beat off and back:
    F 0.37-0.40)."""
    y, b = drum_pattern(bpm, 45.0, sr=SR, style=style, rng=np.random.default_rng(bpm))
    y, truth = wander_tempo(y, b, sr=SR, depth=0.03, cycle_s=20.0)
    t = np.array([x.t_s for x in StreamAnalyzer(SR).push(y)])
    f, _, _ = hit_f_measure(truth[truth > 8.0], t[t > 8.0])
    assert f >= 0.95


def test_a_grid_a_sixteenth_off_is_left() -> None:
    """Dembow: a kick on every beat, the louder snare a sixteenth before beats 2 and 4 (and
    on the "and" of 2 and 4). The first grid lands on the snare; the judge weighs the grids
    a quarter beat away too, and moves onto the kicks after the free bars. Weighing only the
    half-beat grid, it stayed a sixteenth early to the end (F 0.000 after 20 s)."""
    y, truth = drum_pattern(100, 40.0, sr=SR, style="dembow", rng=np.random.default_rng(100))
    an = StreamAnalyzer(SR)
    t = np.array([x.t_s for x in an.push(y)])
    f, _, _ = hit_f_measure(truth[truth > 20.0], t[t > 20.0])
    assert f >= 0.95
    assert an.tracker.phase_switches >= 1


def test_tracker_does_not_flip_metrical_level() -> None:
    """A 60 s groove: the published period never jumps to twice or half itself."""
    y, _ = drum_pattern(96, 60.0, sr=SR, phase_s=0.2, style="half", rng=np.random.default_rng(9))
    an = StreamAnalyzer(SR)
    periods = np.array([b.period_s for b in an.push(y)])
    assert periods.size > 40
    ratio = periods / np.median(periods)
    assert np.all((ratio > 0.9) & (ratio < 1.1))


def _first_run_on(t: np.ndarray, truth: np.ndarray, start_s: float) -> int | None:
    """Beats of ``truth`` from ``start_s`` until the first of 4 estimates in a row on the beat."""
    ok = np.min(np.abs(t[:, None] - truth[None, :]), axis=1) <= 0.07
    for i in range(t.size - 3):
        if t[i] >= start_s - 0.01 and ok[i : i + 4].all():
            return int(np.sum((truth >= start_s - 0.01) & (truth < t[i] - 0.035)))
    return None


def test_tracker_locks_within_about_two_seconds() -> None:
    """A first grid on the beat within 2.5 s of the sound starting, and kept."""
    y, truth = drum_pattern(120, 12.0, sr=SR, phase_s=0.21, rng=np.random.default_rng(11))
    t = np.array([b.t_s for b in StreamAnalyzer(SR).push(y)])
    t = t[t < truth[-1] + 0.25]  # the last prediction may fall after the file
    ok = np.min(np.abs(t[:, None] - truth[None, :]), axis=1) <= 0.07
    assert t[0] - 0.21 < 2.5
    assert ok.all()


@pytest.mark.parametrize(("bpm", "swing"), [(90, 0.67), (120, 0.58), (135, 0.64), (160, 0.70)])
def test_tracker_follows_swung_eighths_on_the_beat(bpm: float, swing: float) -> None:
    """Swung eighths louder than the beat: the notated tempo, not a third of a beat early."""
    y, truth = swung_band(bpm, 30.0, sr=SR, swing=swing, rng=np.random.default_rng(bpm))
    an = StreamAnalyzer(SR)
    t = np.array([b.t_s for b in an.push(y)])
    assert an.tracker.tempo_bpm == pytest.approx(bpm, rel=0.02)
    f, _, _ = hit_f_measure(truth[truth > 5.0], t[t > 5.0])
    assert f >= 0.9


def test_tracker_is_not_a_third_early_when_the_swung_eighths_are_louder() -> None:
    """An envelope of beats (1.0) and louder swung eighths (1.6): the grid is on the beats."""
    fps, bpm, swing = 100.0, 120.0, 0.66
    period = 60 * fps / bpm
    n = round(40 * fps)
    D = np.zeros(n)
    beats = np.arange(0.0, n - period, period)
    D[np.round(beats).astype(int)] = 1.0
    D[np.round(beats + swing * period).astype(int)] = 1.6
    tracker = OnlineBeatTracker(fps)
    t = np.array([b.t_s for d in D if (b := tracker.push(float(d))) is not None])
    assert tracker.swing == pytest.approx(swing, abs=0.03)
    f, _, _ = hit_f_measure(beats[beats > 10 * fps] / fps, t[(t > 10.0) & (t < n / fps - 1)])
    assert f >= 0.95


def test_tracker_leaves_an_off_beat_intro_when_the_band_comes_in() -> None:
    """An intro of off-beat stabs, then the band: on the beat a few beats after it enters."""
    y, truth, band_s = offbeat_intro(150, sr=SR, rng=np.random.default_rng(2))
    assert band_s < FREE_S  # the first bars: re-decided freely
    t = np.array([b.t_s for b in StreamAnalyzer(SR).push(y)])
    late = _first_run_on(t, truth, band_s)
    assert late is not None and late <= 4
    f, _, _ = hit_f_measure(truth[truth > band_s + 4.0], t[t > band_s + 4.0])
    assert f >= 0.95


@pytest.mark.parametrize("bpm", [100, 150])
def test_tracker_leaves_an_intro_longer_than_the_free_bars(bpm: int) -> None:
    """15 s of off-beat stabs, past the free bars, then the band: the grid that locked on
    the stabs is left a few beats after the band comes in (held 29 beats to the end of
    the piece before the band's rise could move it without the minute's agreement)."""
    intro_beats = round(15.0 * bpm / 60.0)
    y, truth, band_s = offbeat_intro(
        bpm, intro_beats=intro_beats, band_beats=32, sr=SR, rng=np.random.default_rng(3)
    )
    assert FREE_S + 2.0 < band_s < RISE_UNTIL_S  # past the free bars (they start at ~2 s)
    an = StreamAnalyzer(SR)
    t = np.array([b.t_s for b in an.push(y)])
    before = t[(t > 6.0) & (t < band_s)]
    on_before, _, _ = hit_f_measure(truth[(truth > 6.0) & (truth < band_s)], before)
    assert on_before < 0.2  # it did lock on the stabs: the case is the one meant
    late = _first_run_on(t, truth, band_s)
    assert late is not None and late <= 5


def test_tracker_holds_the_beat_through_a_syncopated_passage() -> None:
    """30 s of groove, 8 s of loud off-beat stabs, the groove again: the grid the song has
    confirmed is not given up for the passage (a short-memory phase audit is)."""
    bpm = 120
    groove, _ = drum_pattern(bpm, 30.0, sr=SR, style="rock", rng=np.random.default_rng(4))
    stabs, _, band_s = offbeat_intro(bpm, intro_beats=16, sr=SR, rng=np.random.default_rng(5))
    passage = stabs[: round(band_s * SR)]
    again, _ = drum_pattern(bpm, 20.0, sr=SR, style="rock", rng=np.random.default_rng(6))
    y = np.concatenate([groove, passage, again])
    truth = np.arange(0.0, y.size / SR, 60.0 / bpm)
    an = StreamAnalyzer(SR)
    t = np.array([b.t_s for b in an.push(y)])
    start, end = 30.0, 30.0 + passage.size / SR
    inside = (t > start) & (t < end + 10.0)
    f, _, _ = hit_f_measure(truth[(truth > start) & (truth < end + 10.0)], t[inside])
    assert f >= 0.95
    assert an.tracker.phase_switches == 0


def _ringing_chord(seconds: float, *, decay_s: float = 0.8) -> np.ndarray:
    """A C major chord struck once and left to ring (exponential decay), as songs end."""
    t = np.arange(round(seconds * SR)) / SR
    hz = (261.6, 329.6, 392.0, 523.3)
    y = sum(np.sin(2 * np.pi * f * t) for f in hz) * np.exp(-t / decay_s)
    return (0.2 * y).astype(np.float32)


def test_tracker_stops_publishing_when_the_last_chord_rings_out() -> None:
    """A groove, then a chord on the next downbeat ringing for 6 s (far above the silence
    that stops the beats for about 3 s): no beats are published three beats after it (the
    beat after the chord still has its onset; then it must fade two beats in a row)."""
    bpm = 120
    period = 60.0 / bpm
    groove, truth = drum_pattern(bpm, 20.0, sr=SR, style="rock", rng=np.random.default_rng(8))
    y = np.concatenate([groove, _ringing_chord(6.0)])
    end_s = groove.size / SR
    an = StreamAnalyzer(SR)
    t = np.array([b.t_s for b in an.push(y)])
    assert t[t > end_s + 3.0 * period].size == 0
    assert an.tracker.quiet_beats >= 3  # the grid was kept while the chord rang
    f, _, _ = hit_f_measure(truth[truth > 6.0], t[(t > 6.0) & (t < end_s)])
    assert f >= 0.95


def test_tracker_keeps_publishing_through_a_break_of_pads() -> None:
    """A breakdown where only a pad rings is few onsets but loud music: still beats."""
    bpm = 120
    y, truth, start_s, end_s = break_with_pickup(
        bpm, before_beats=32, break_beats=8, after_beats=16, sr=SR, rng=np.random.default_rng(5)
    )
    an = StreamAnalyzer(SR)
    t = np.array([b.t_s for b in an.push(y)])
    inside = truth[(truth > start_s) & (truth < end_s)]
    error_s = np.min(np.abs(inside[:, None] - t[None, :]), axis=1)
    assert inside.size == 7 and np.all(error_s <= 0.07)  # every beat of the break
    assert an.tracker.quiet_beats == 0


def test_the_band_coming_back_after_a_stop_is_danced() -> None:
    """A stop-time break: at 180 BPM the band stops dead for two beats and comes back on
    the beat. The beat after its return is planned in the silence (0.32 s ahead), held as
    quiet, and published late, once the return is heard, still at least MIN_LEAD_S ahead;
    before, it was dropped."""
    y, truth = drum_pattern(180, 30.0, sr=SR, style="rock", rng=np.random.default_rng(180))
    k = int(np.searchsorted(truth, 15.0))
    y = y.copy()
    y[int((truth[k] - 0.01) * SR) : int((truth[k + 2] - 0.01) * SR)] = 0.0
    an = StreamAnalyzer(SR)
    beats = an.push(y)
    t = np.array([b.t_s for b in beats])
    back = truth[k + 2 : k + 5]
    assert np.all(np.min(np.abs(back[:, None] - t[None, :]), axis=1) <= 0.05)
    assert an.tracker.late_beats >= 1
    assert all(b.t_s - b.emitted_at_s >= MIN_LEAD_S - 1e-9 for b in beats)


def test_tracker_rejects_bad_parameters() -> None:
    with pytest.raises(ParameterError):
        OnlineBeatTracker(0.0)
    with pytest.raises(ParameterError):
        StreamAnalyzer(4000)


def test_running_intensity_is_eq21_over_the_window(song: np.ndarray) -> None:
    from offline.intensity import segment_intensity
    from realtime_dance.stream.analysis import INTENSITY_WINDOW_S

    sc = SlidingCQT(SR, max_frames=2048)
    an = StreamAnalyzer(SR)
    an.push(song)
    X = offline_cqt.cqt(song, sr=SR, hop_length=an.cqt.hop_length)
    n = an.cqt.n_frames
    w = round(INTENSITY_WINDOW_S * an.fps)
    want = segment_intensity(X, n - w, n, freqs_hz=sc.kernels.freqs_hz)
    assert an.intensity.value() == pytest.approx(want, abs=1e-4)
    quiet = StreamAnalyzer(SR)
    quiet.push(0.1 * song)
    assert quiet.intensity.value() == pytest.approx(want - 2.0, abs=1e-3)  # Eq. 21: log10 of power


def _with_offbeat_figure(bpm: float, hits: int, at_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A rock beat with a loud figure (a tone and noise burst) on the "and" of ``hits``
    beats from the beat nearest ``at_s``, normalised to full scale."""
    y, truth = drum_pattern(bpm, 16.0, sr=SR, phase_s=0.21, rng=np.random.default_rng(11))
    y = y.copy()
    n = int(0.08 * SR)
    t = np.arange(n) / SR
    noise = np.random.default_rng(1).standard_normal(n)
    stab = (np.sin(2 * np.pi * 180.0 * t) + 0.5 * noise) * np.exp(-t / 0.03)
    first = truth[np.argmin(np.abs(truth - at_s))]
    for k in range(hits):
        s = int((first + (k + 0.5) * 60.0 / bpm) * SR)
        y[s : s + n] += stab
    return (y / np.max(np.abs(y))).astype(np.float32), truth


def test_a_loud_offbeat_figure_in_the_first_bars_does_not_move_the_grid(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Issue 11: during the free first bars another grid must win for FREE_EVIDENCE_S
    (here 3 beats), so two loud off-beat stabs at 5 s leave the grid where it is; taken on
    one beat (FREE_AFTER = 1, as before), they pulled it off the beat and back."""
    import realtime_dance.stream.beats as beats_mod

    y, truth = _with_offbeat_figure(120.0, 2, 5.0)

    def track() -> tuple[int, int]:
        an = StreamAnalyzer(SR)
        t = np.array([b.t_s for b in an.push(y)])
        t = t[(t > 3.0) & (t < truth[-1])]
        off = np.min(np.abs(t[:, None] - truth[None, :]), axis=1) > 0.07
        return int(off.sum()), an.tracker.phase_switches

    assert track() == (0, 0)
    monkeypatch.setattr(beats_mod, "FREE_AFTER", 1)
    off, switches = track()
    assert off >= 1 and switches >= 1, (off, switches)
