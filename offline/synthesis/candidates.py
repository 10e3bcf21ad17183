"""Rhythm matching of the paper's §6.1 (Eq. 22): candidate motion pieces for each slot of music.

A *slot* is a stretch of a music segment a few bars long (:func:`make_slots`): the music
segments of §5.2 last up to four bars plus, and a library of short clips could not fill
one with a single piece, so each segment is cut on beats into slots of at most
:data:`MAX_SLOT_BEATS` beats; every slot gets one motion piece, and the slots of a segment
share its music intensity.

A *candidate* for a slot is a clip, the clip time at which it starts, and a stretch ``s``
(motion seconds per music second, within [0.9, 1.1] as in Eq. 22), optionally *half-time*
(a key-pose every second beat). Its score is Eq. 22 with a tolerance: exact coincidence of
two impulse trains at 120 Hz almost never happens, so a music beat and a key-pose coincide
when they are within :data:`TOLERANCE_S` of each other (in music time). Eq. 22's sum of
``F_R^Music F_R^Motion / (F_R^Music + F_R^Motion)`` gives 1/2 per coincidence; we divide by
half the number of impulses of both trains, ``score = 2 hits / (n_beats + n_keyposes)``, so
that 1 means every beat has a key-pose and every key-pose a beat, whatever the slot length.
A half-time candidate's score is that against its own beats times :data:`HALF_TIME_WEIGHT`.
Offsets ``f_o`` are not scanned frame by frame: a good candidate has a key-pose on the
slot's first beat, so each key-pose of each clip is tried as that anchor.

A big library is not searched whole for every slot. :class:`RhythmIndex` holds, per clip and
per beat period (clip time, 1 % apart), the best score Eq. 22 gives any of its key-pose
anchors against a steady beat of 1 to 8 beats; it is built once per library and cached.
A slot of a library of more than :data:`INDEX_MIN_CLIPS` clips reads off each clip's best at
the slot's own period over the stretches (a maximum over 21 numbers), and only the
:data:`INDEX_MIN_CLIPS` clips that promise most are searched exactly. The exact search per
slot then costs the same whatever the library's size; what grows with it is one
table look-up per clip (about a thousandth of a clip's exact search). Libraries of up to
:data:`INDEX_MIN_CLIPS` clips are searched whole, as without the index.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from offline.errors import DanceError
from offline.fileio import cached_arrays
from offline.motion.database import ClipAnalysis, MotionDatabase, default_cache_dir, move_name
from offline.music import MusicAnalysis

STRETCHES = np.round(np.arange(0.90, 1.1001, 0.01), 2)
"""The stretch grid of Eq. 22: s in [0.9, 1.1] by 0.01."""
TOLERANCE_S: float = 0.07
"""A beat and a key-pose within this many seconds (music time) coincide."""
MAX_SLOT_BEATS: int = 8
"""Longest slot [beats]; segments are cut into the fewest slots of at most this many."""
KEEP_PER_SLOT: int = 15
"""Candidates kept per slot (best rhythm scores), at most :data:`KEEP_PER_CLIP` per move
(the tempo variants of a move together, :func:`offline.motion.database.move_name`); then
the next moves' best, up to :data:`MIN_MOVES` moves."""
KEEP_PER_CLIP: int = 6
MIN_MOVES: int = 8
"""Fewest moves a slot offers (their best candidates added past :data:`KEEP_PER_SLOT`)
where that many score above the floor."""
MIN_SCORE: float = 0.5
"""Candidates below this rhythm score are dropped (the "thresholding" of §6.1), unless a
slot would be left with none, in which case its best ones are kept."""
SCORE_MARGIN: float = 0.2
"""Candidates more than this below their slot's best rhythm score are dropped too: rhythm
first, and the intensity matching chooses among the well-timed."""

HALF_TIME_WEIGHT: float = 0.8
"""A half-time candidate's Eq. 22 score (against its every-second beat) is multiplied by
this: it leaves every other beat without a key-pose, so it is taken only where it fits
clearly better than any on-beat one. At 1 the intensity matching gave half-time to 51-73 %
of the slots of the five pieces at 104-120 BPM, whose key-pose hit F (against all beats)
was then 0.67-0.77; at 0.8, to 5-24 % and 0.73-0.86 (benchmarks/synthesis.py)."""


@dataclass(frozen=True)
class Slot:
    """A stretch of music that one motion piece will fill.

    Attributes
    ----------
    index : int
    segment : int
        The music segment it belongs to.
    start_s, end_s : float [s]
    beats_s : np.ndarray [s]
        Music beats inside ``[start_s, end_s)``.
    """

    index: int
    segment: int
    start_s: float
    end_s: float
    beats_s: np.ndarray

    @property
    def duration_s(self) -> float:
        """Length [s]."""
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Candidate:
    """A clip piece that could fill a slot (Eq. 22).

    Attributes
    ----------
    slot : int
    clip : int
        Index into the library's clips.
    start_s : float [s]
        Clip time at the slot's start.
    stretch : float
        ``s``: clip seconds per music second.
    half_time : bool
        Key-poses are matched to every second beat.
    phase : int
        For half-time: 0 matches the slot's 1st, 3rd, ... beats, 1 the 2nd, 4th, ...
    score : float in [0, 1]
        Rhythm agreement (see the module notes).
    intensity : float > 0 [rad / s]
        Mean instant intensity (Eq. 5) over the clip span, times ``s``: with ``s`` clip
        seconds per music second the clip plays ``s`` times as fast, and its joints turn
        ``s`` times as many radians per (music) second.
    mirrored : bool
        The piece is danced mirrored, left for right (a repeated section with
        ``--repeat mirror``; :func:`offline.motion.mirror.mirror_motion`).
    """

    slot: int
    clip: int
    start_s: float
    stretch: float
    half_time: bool
    score: float
    intensity: float
    phase: int = 0
    mirrored: bool = False

    def targets(self, slot: Slot) -> np.ndarray:
        """The music beats [s] this candidate puts key-poses on."""
        return slot.beats_s[self.phase :: 2] if self.half_time else slot.beats_s

    def clip_time(self, t_s: np.ndarray | float, slot: Slot) -> np.ndarray:
        """Clip time shown at music time ``t_s`` (before the key-pose snapping)."""
        return self.start_s + self.stretch * (np.asarray(t_s) - slot.start_s)

    @property
    def key(self) -> tuple[int, int, int, int]:
        """Identity for deduplication: clip, start in ms, stretch in %, half-time."""
        return (
            self.clip,
            round(self.start_s * 1000),
            round(self.stretch * 100),
            self.half_time + 2 * self.phase,
        )


def make_slots(music: MusicAnalysis, *, max_beats: int = MAX_SLOT_BEATS) -> list[Slot]:
    """Cut every music segment on beats into the fewest slots of at most ``max_beats``.

    The first slot of a segment starts at the segment's start, the others on a beat; a
    segment with fewer than two beats is one slot.
    """
    slots: list[Slot] = []
    beats = np.asarray(music.beats_s)
    period = float(np.median(np.diff(beats))) if beats.size >= 2 else 0.5
    longest = max_beats * period
    for j, seg in enumerate(music.segments):
        inside = beats[(beats >= seg.start_s - 1e-6) & (beats < seg.end_s - 1e-6)]
        n_slots = max(1, int(np.ceil(inside.size / max_beats)))
        cuts = [seg.start_s]
        for k in range(1, n_slots):
            cuts.append(float(inside[round(k * inside.size / n_slots)]))
        cuts.append(seg.end_s)
        # where the beat stops (a rest, a fade-out), cut by time: no slot much longer
        # than max_beats beats
        cuts = _split_long(cuts, longest)
        for a, b in itertools.pairwise(cuts):
            if b - a <= 1e-6:
                continue
            sb = beats[(beats >= a - 1e-6) & (beats < b - 1e-6)]
            slots.append(Slot(len(slots), j, float(a), float(b), sb))
    return slots


def _split_long(cuts: list[float], longest: float) -> list[float]:
    out = [cuts[0]]
    for a, b in itertools.pairwise(cuts):
        n = max(1, int(np.ceil((b - a) / (1.25 * longest))))
        out.extend(a + (b - a) * k / n for k in range(1, n + 1))
    return out


def rhythm_scores(
    anchors_s: np.ndarray,
    stretch: float | np.ndarray,
    beats_rel_s: np.ndarray,
    keyposes_s: np.ndarray,
    span_s: float,
    *,
    tolerance_s: float = TOLERANCE_S,
) -> np.ndarray:
    """Eq. 22 with a tolerance, for many start times at one stretch.

    Parameters
    ----------
    anchors_s : np.ndarray [shape=(A,)] [s]
        Clip time at the slot start, per candidate.
    stretch : float or np.ndarray [shape=(A,)]
        One stretch for all, or one per candidate.
    beats_rel_s : np.ndarray [shape=(B,)] [s]
        Target beats, relative to the slot start (music time).
    keyposes_s : np.ndarray [shape=(K,)] [s]
        Key-pose times of the clip, increasing.
    span_s : float [s]
        Slot duration (music time).

    Returns
    -------
    np.ndarray [shape=(A,)] in [0, 1]: ``2 hits / (n_beats + n_keyposes in the span)``.
    """
    if keyposes_s.size == 0 or beats_rel_s.size == 0:
        return np.zeros(anchors_s.shape[0])
    s = np.broadcast_to(np.asarray(stretch, dtype=np.float64), anchors_s.shape)
    tau = anchors_s[:, None] + s[:, None] * beats_rel_s[None, :]  # (A, B) clip times
    idx = np.clip(np.searchsorted(keyposes_s, tau), 1, keyposes_s.size - 1)
    left, right = keyposes_s[idx - 1], keyposes_s[idx]
    d = np.minimum(np.abs(tau - left), np.abs(tau - right)) / s[:, None]  # music seconds
    hits = (d <= tolerance_s).sum(axis=1)
    lo = np.searchsorted(keyposes_s, anchors_s - 1e-9)
    hi = np.searchsorted(keyposes_s, anchors_s + s * span_s - 1e-9)
    n_keys = hi - lo
    hits = np.minimum(hits, n_keys)  # two beats on one key-pose are one coincidence
    return 2.0 * hits / (beats_rel_s.size + n_keys)


def span_intensity(clip: ClipAnalysis, start_s: float, stretch: float, span_s: float) -> float:
    """The :attr:`Candidate.intensity` of ``clip`` from ``start_s`` at ``stretch`` over
    ``span_s`` music seconds [rad / s]."""
    values = _span(clip.features.instant_intensity, clip.fps, start_s, stretch, span_s)
    mean = float(values.mean()) if values.size else 0.0
    return max(mean, 1e-6) * stretch  # s clip seconds per music second: s times as fast


def span_skating(clip: ClipAnalysis, start_s: float, stretch: float, span_s: float) -> float:
    """Share of the frames of ``clip`` from ``start_s`` over ``span_s`` music seconds at
    ``stretch`` in which a foot on the floor slides, in [0, 1] (the frames
    :attr:`~offline.motion.database.ClipAnalysis.skating_frames` of the clip as captured:
    a stretch of at most 10 % is not re-measured); 0 for a rig without feet."""
    if clip.skating_frames is None:
        return 0.0
    values = _span(clip.skating_frames, clip.fps, start_s, stretch, span_s)
    return float(values.mean()) if values.size else 0.0


def _span(
    per_frame: np.ndarray, fps: float, start_s: float, stretch: float, span_s: float
) -> np.ndarray:
    """The frames of a per-frame clip array that a piece from ``start_s`` over ``span_s``
    music seconds at ``stretch`` plays (both ends included)."""
    a = int(np.floor(start_s * fps))
    b = int(np.ceil((start_s + stretch * span_s) * fps)) + 1
    return per_frame[max(0, a) : min(per_frame.size, b)]


def _content_key(clip: ClipAnalysis, cand: Candidate, span_s: float) -> tuple[object, ...]:
    """What a candidate shows, for telling copies apart from different pieces: its stretch,
    its beat pattern and its clip's instant intensity (Eq. 5) over its span at 10 Hz,
    rounded to 1e-4 rad/s."""
    f = clip.features.instant_intensity
    fps = clip.fps
    a = round(cand.start_s * fps)
    n = round(cand.stretch * span_s * fps)
    values = f[max(0, a) : max(0, a) + n + 1 : max(1, round(fps / 10))]
    return (
        round(cand.stretch * 100),
        cand.half_time + 2 * cand.phase,
        tuple(np.round(values, 4).tolist()),
    )


def find_candidates(
    slot: Slot,
    clips: Sequence[ClipAnalysis],
    *,
    allowed: Sequence[int] | None = None,
    stretches: np.ndarray = STRETCHES,
    keep: int = KEEP_PER_SLOT,
    keep_per_clip: int = KEEP_PER_CLIP,
    min_score: float = MIN_SCORE,
) -> list[Candidate]:
    """The best candidates for one slot over the whole library (§6.1).

    Each clip, each stretch in [0.9, 1.1], each key-pose as the anchor on the slot's
    first target beat, on the beat and half-time (both phases of every second beat);
    candidates must fit inside their clip. The best ``keep`` above ``min_score`` and within
    :data:`SCORE_MARGIN` of the best are kept, at most ``keep_per_clip`` per clip so that
    the intensity matching has a choice.
    ``allowed`` restricts the clips searched (used for pins).
    """
    found: list[Candidate] = []
    blocks: list[tuple[int, bool, int, np.ndarray, np.ndarray, np.ndarray]] = []
    rel = slot.beats_s - slot.start_s
    variants: list[tuple[bool, int, np.ndarray]] = [(False, 0, rel)]
    if rel.size >= 2:
        variants += [(True, 0, rel[0::2]), (True, 1, rel[1::2])]
    if rel.size == 0:
        # no beat to match (a rest, a fade-out): any key-pose may start the piece
        variants = [(False, 0, np.zeros(1))]
    stretches = np.asarray(stretches, dtype=np.float64)
    allowed_set = None if allowed is None else set(allowed)
    for c_idx, clip in enumerate(clips):
        if allowed_set is not None and c_idx not in allowed_set:
            continue
        keys = clip.features.keyposes_s
        duration = clip.duration_s
        if keys.size == 0:
            continue
        for half, phase, target in variants:
            if target.size == 0:
                continue
            # every stretch and every key-pose anchor at once, stretch-major (S, K)
            anchors = keys[None, :] - stretches[:, None] * target[0]
            s_all = np.broadcast_to(stretches[:, None], anchors.shape)
            ok = (anchors >= 0) & (anchors + s_all * slot.duration_s <= duration)
            if not ok.any():
                continue
            a, s_ok = anchors[ok], s_all[ok]
            sc = rhythm_scores(a, s_ok, target, keys, slot.duration_s)
            if half:
                sc = sc * HALF_TIME_WEIGHT
            blocks.append((c_idx, half, phase, a, s_ok, sc))
    if not blocks:
        return []
    best = max(float(b[5].max()) for b in blocks)
    floor = max(min(min_score, best), best - SCORE_MARGIN)
    # Candidate objects only for the scores that can be kept (there are 10^4-10^5 others)
    for c_idx, half, phase, a, s_ok, sc in blocks:
        for k in np.flatnonzero(sc >= floor):
            found.append(
                Candidate(
                    slot.index, c_idx, float(a[k]), float(s_ok[k]), half, float(sc[k]), 0.0, phase
                )
            )
    found.sort(key=lambda c: (-c.score, abs(c.stretch - 1.0), c.half_time, c.clip, c.start_s))
    chosen: list[Candidate] = []
    seen: set[tuple[int, int, int, int]] = set()
    moves = {c.clip: move_name(clips[c.clip].name) for c in found}
    # the best ``keep`` by score (at most ``keep_per_clip`` per move) ...
    by_move: dict[str, list[Candidate]] = {}
    contents: set[tuple[object, ...]] = set()
    for c in found:
        if c.score < floor:
            break
        mine = by_move.get(moves[c.clip], [])
        # the cap is per move: the tempo variants of one move would otherwise fill a slot
        if len(mine) >= keep_per_clip or c.key in seen:
            continue
        # two candidates of one clip starting within a beat of each other are one choice
        if any(o.clip == c.clip and abs(o.start_s - c.start_s) < 0.25 for o in mine):
            continue
        # and so are two of different clips that show the same motion (copies of a take,
        # or the same take under two names): a slot would offer one piece many times
        content = _content_key(clips[c.clip], c, slot.duration_s)
        if content in contents:
            continue
        contents.add(content)
        seen.add(c.key)
        mine.append(c)
        by_move.setdefault(moves[c.clip], mine)
        if len(chosen) < keep:
            chosen.append(c)
    # ... and the best of the next moves until the slot offers MIN_MOVES: with phrase-long
    # clips one move has many perfect anchors, and four moves filled every slot, so the
    # variety rules of offline.synthesis.synthesize had nothing to switch to
    taken = {moves[c.clip] for c in chosen}
    for name, m in by_move.items():  # in order of each move's best score
        if len(taken) >= MIN_MOVES:
            break
        if name not in taken:
            chosen.append(m[0])
            taken.add(name)
    return [
        Candidate(
            c.slot,
            c.clip,
            c.start_s,
            c.stretch,
            c.half_time,
            c.score,
            span_intensity(clips[c.clip], c.start_s, c.stretch, slot.duration_s),
            c.phase,
        )
        for c in chosen
    ]


def pinned_candidates(
    slots: Sequence[Slot],
    clips: Sequence[ClipAnalysis],
    clip_index: int,
    start_s: float | None,
) -> list[Candidate]:
    """One candidate per slot of a pinned segment: the clip played on from ``start_s``.

    The stretch is the one (in [0.9, 1.1]) with the best summed rhythm score over the
    segment; without ``start_s`` the best anchor key-pose is chosen too.

    Raises
    ------
    DanceError
        The clip is too short to cover the segment from ``start_s`` even at s = 0.9.
    """
    clip = clips[clip_index]
    seg_start = slots[0].start_s
    span = slots[-1].end_s - seg_start
    keys = clip.features.keyposes_s
    if start_s is not None:
        anchors = np.array([float(start_s)])
    else:
        beats = np.concatenate([s.beats_s for s in slots])
        first = (beats[0] - seg_start) if beats.size else 0.0
        anchors = np.unique(np.concatenate([[0.0], keys - first]))
    best: tuple[float, float, float] | None = None
    for s in STRETCHES:
        ok = (anchors >= 0) & (anchors + s * span <= clip.duration_s + 1e-9)
        for a in anchors[ok]:
            total = 0.0
            for sl in slots:
                a_sl = np.array([a + s * (sl.start_s - seg_start)])
                total += float(
                    rhythm_scores(a_sl, float(s), sl.beats_s - sl.start_s, keys, sl.duration_s)[0]
                )
            if best is None or total > best[0] + 1e-12:
                best = (total, float(a), float(s))
    if best is None:
        where = f" from {start_s:g} s" if start_s is not None else ""
        raise DanceError(
            f"clip {clip.name!r} lasts {clip.duration_s:.2f} s, too short to cover music "
            f"segment {slots[0].segment} ({span:.2f} s to its first cut){where} even at "
            f"stretch 0.9 (needs {0.9 * span:.2f} s); pin a longer clip or an earlier start"
        )
    _, a, s = best
    out = []
    for sl in slots:
        start = a + s * (sl.start_s - seg_start)
        sc = float(
            rhythm_scores(np.array([start]), s, sl.beats_s - sl.start_s, keys, sl.duration_s)[0]
        )
        out.append(
            Candidate(
                sl.index,
                clip_index,
                start,
                s,
                False,
                sc,
                span_intensity(clip, start, s, sl.duration_s),
            )
        )
    return out


INDEX_MIN_CLIPS: int = 100
"""Above this many clips a slot is searched exactly among the this-many clips the
:class:`RhythmIndex` ranks best for it; up to it, every clip is searched."""
INDEX_PERIODS_S = np.exp(np.arange(np.log(0.2), np.log(3.3), np.log(1.01)))
"""The index's beat periods in clip time [s], 1 % apart (the stretch grid's step), 0.2-3.3 s:
a beat of 40-240 BPM at stretch 0.9-1.1, half-time included."""
INDEX_VERSION = 1


@dataclass(frozen=True)
class RhythmIndex:
    """Each clip's best Eq. 22 score against a steady beat, per period and beat count.

    Attributes
    ----------
    periods_s : np.ndarray [shape=(P,)] [s]
        Beat periods in clip time (:data:`INDEX_PERIODS_S`).
    best : np.ndarray [shape=(C, P, MAX_SLOT_BEATS)], float32
        ``best[c, p, n - 1]``: the highest ``2 hits / (n + n_keyposes)`` of any key-pose of
        clip ``c`` taken as the first of ``n`` beats ``periods_s[p]`` apart, over a span of
        ``n`` periods that ends inside the clip (hits within :data:`TOLERANCE_S`: Eq. 22 at
        stretch 1 on a steady beat, :func:`rhythm_scores`), 0 where none fits.
    """

    periods_s: np.ndarray
    best: np.ndarray

    @classmethod
    def of_clips(cls, clips: Sequence[ClipAnalysis]) -> RhythmIndex:
        """Compute the index (about 4 ms a clip)."""
        periods = INDEX_PERIODS_S
        best = np.zeros((len(clips), periods.size, MAX_SLOT_BEATS), dtype=np.float32)
        j = np.arange(MAX_SLOT_BEATS)
        for c, clip in enumerate(clips):
            keys = clip.features.keyposes_s
            if keys.size == 0:
                continue
            # beat j of a grid anchored on key-pose k at period p: (P, K, J) clip times
            tau = keys[None, :, None] + periods[:, None, None] * j[None, None, :]
            idx = np.clip(np.searchsorted(keys, tau), 1, max(1, keys.size - 1))
            near = np.minimum(np.abs(tau - keys[idx - 1]), np.abs(tau - keys[idx]))
            hits = np.cumsum(near <= TOLERANCE_S, axis=2)  # over the first n beats
            # the key-poses in the n beats' span (the anchor's own included) ...
            ends = keys[None, :, None] + periods[:, None, None] * (j + 1)[None, None, :]
            n_keys = np.searchsorted(keys, ends - 1e-9) - np.arange(keys.size)[None, :, None]
            score = 2.0 * np.minimum(hits, n_keys) / ((j + 1)[None, None, :] + n_keys)
            # ... and only grids that end inside the clip (as a candidate must)
            score[ends > clip.duration_s + 1e-9] = 0.0
            best[c] = score.max(axis=1)
        return cls(periods, best)

    def rank(
        self,
        slot: Slot,
        allowed: Sequence[int],
        keep: int,
        moves: Sequence[str] | None = None,
    ) -> list[int]:
        """The ``keep`` clips of ``allowed`` whose best score at the slot's beat promises most.

        The promise of a clip is its index entry at the slot's period times each stretch
        (the best over them), on the beat and half-time (times :data:`HALF_TIME_WEIGHT`).
        Equal promises are ordered by a hash of (slot, clip), so that the slots of a library
        of many equally good clips do not all draw on its first ones. With ``moves`` (the
        move of each clip of ``allowed``), a move, and a family of clips with the same index
        (:attr:`families`), takes at most ``keep // MIN_MOVES`` places before every other
        has had its turn: the exact search is to offer :data:`MIN_MOVES` moves, and the
        tempo variants of one move, or the copies of one take, would fill the list.
        """
        rel = slot.beats_s - slot.start_s
        pool = np.asarray(allowed, dtype=np.int64)
        promise = np.zeros(pool.size)
        variants: list[tuple[float, np.ndarray]] = [(1.0, rel)]
        if rel.size >= 2:
            variants += [(HALF_TIME_WEIGHT, rel[0::2]), (HALF_TIME_WEIGHT, rel[1::2])]
        for weight, target in variants:
            n = min(target.size, MAX_SLOT_BEATS)
            if n == 0:
                continue
            if target.size >= 2:
                period = float(np.median(np.diff(target)))
                cols = np.flatnonzero(
                    (self.periods_s >= STRETCHES[0] * period * 0.995)
                    & (self.periods_s <= STRETCHES[-1] * period * 1.005)
                )
            else:
                cols = np.arange(self.periods_s.size)
            if cols.size == 0:
                continue
            got = self.best[pool[:, None], cols[None, :], n - 1].max(axis=1) * weight
            promise = np.maximum(promise, got)
        # a multiplicative hash of (slot, clip): the same every run, different per slot
        mask = np.uint64((1 << 32) - 1)
        tie = (pool.astype(np.uint64) + np.uint64(1)) * np.uint64(2654435761) & mask
        tie ^= np.uint64(((slot.index + 1) * 2246822519) & ((1 << 32) - 1))
        tie = tie * np.uint64(2654435761) & mask
        order = np.lexsort((tie, -np.round(promise, 6)))
        if moves is not None:
            cap = max(1, keep // MIN_MOVES)
            family = self.families[pool]
            per_move: dict[str, int] = {}
            per_family: dict[int, int] = {}
            first: list[int] = []
            later: list[int] = []
            for k in order:
                m, f = per_move.get(moves[k], 0), per_family.get(int(family[k]), 0)
                per_move[moves[k]], per_family[int(family[k])] = m + 1, f + 1
                (first if m < cap and f < cap else later).append(k)
            order = np.array(first + later, dtype=np.int64)
        return [int(c) for c in pool[order[:keep]]]

    @functools.cached_property
    def families(self) -> np.ndarray:
        """A label per clip, shared by clips whose whole index agrees to 0.1 (copies of one
        take, cut a little differently; computed once): :meth:`rank` spreads its places over
        them.

        Returns
        -------
        np.ndarray [shape=(C,)], int
        """
        rounded = np.round(self.best.reshape(self.best.shape[0], -1), 1)
        _, labels = np.unique(rounded, axis=0, return_inverse=True)
        return np.asarray(labels).reshape(-1)


def _index_key(db: MotionDatabase) -> str:
    h = hashlib.sha256(f"rhythm index v{INDEX_VERSION} {TOLERANCE_S}\n".encode())
    h.update(json.dumps([c.key for c in db.clips]).encode())
    return h.hexdigest()[:40]


def rhythm_index(db: MotionDatabase, *, cache_dir: str | Path | None = None) -> RhythmIndex:
    """The library's :class:`RhythmIndex`: from the cache if it is there, else built and saved."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = cache / f"rhythm-{_index_key(db)}.npz"

    def compute() -> dict[str, np.ndarray]:
        index = RhythmIndex.of_clips(db.clips)
        return {"periods_s": index.periods_s, "best": index.best}

    z = cached_arrays(entry, compute, what="rhythm index cache")
    return RhythmIndex(z["periods_s"], z["best"])
