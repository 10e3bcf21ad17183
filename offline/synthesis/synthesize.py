"""The whole dance synthesis of the paper's §6-7: ``synthesize(music, library) -> Dance``.

1. The music is cut into slots (:func:`~offline.synthesis.candidates.make_slots`).
2. Each slot gets its rhythm candidates (§6.1, Eq. 22); a pinned segment (§7) gets only the
   pinned clip.
3. Consecutive candidates are connectable where the motion graph (§6.2, Eq. 23-24) has an
   edge between the key-pose that ends one and the key-pose that starts the next.
4. The sequence that maximises the Bhattacharyya coefficient of the intensity histograms
   (§6.3, Eq. 25) is found exactly.
5. Each chosen piece is time-warped so that its key-poses land on their beats, and the
   pieces are joined with C2 transitions that carry root position and heading over (§6.4).
   After the last beat the dance finishes into a standing pose and holds it
   (:func:`offline.synthesis.ending.close_dance`).

When no connectable sequence exists, the connectivity thresholds are relaxed step by step,
as the paper's "re-evaluates the motion and music features under this constraint": all
seams together, to the strictest step at which the song connects, except a seam that no
pair of its candidates crosses short of the last step (any pair), which is let through
alone. Once repeated sections are fixed (below), the seams they cannot join are loosened
one at a time (:func:`_relaxed_edges`), not the whole song, and a repeat's end slot that
still joins only with any pair is freed, its copy kept as one of its choices (offering the
slots beside a repeat what led into and out of it the first time was tried: on the ten
annotated pieces with the salsa takes one such piece scored on the beats, and none was
chosen). The report says how far the loosest seam was relaxed. (Relaxing every seam for
one fixed slot let chemistry_lab's pieces join anything anywhere: seam jerk 0.5 -> 2.5; a
repeat that nothing joined blended hands 44-50 cm apart in a quarter second.)

Repeated music, repeated dance (not in the paper, whose segments are matched one by one):
when a section of the music comes back (the same label in
:attr:`offline.structure.Structure.sections`, the phrases a listener hears), its slots get
the pieces the section's first occurrence danced, fixed like pins, and the rest is solved
again around them (``repeat="same"``, the default, as choreographers repeat a phrase's
steps: ChoreoMaster's structure consistency); ``"mirror"`` dances them mirrored left for
right (:func:`offline.motion.mirror.mirror_motion`); ``"free"`` matches every section
afresh (the paper's way). The variety rules (:func:`_vary`) then act on the other slots
only: a minute that holds a section and its repeat may show fewer than
:data:`DISTINCT_PER_MIN` moves, which is the point of repeating it (a test song with
repeated phrases: 3 moves in its fullest-repeated minute against 6 with ``"free"``).

Feet that stay (not in the paper): Eq. 25 is solved with a skating term taken off its
``A`` (:func:`skating_penalty`): among passages of the same intensity, the one whose
feet slide less in its own capture is preferred. Without it the intensity matching picks
the busiest footwork of the takes, and the dance skated more than its source clips do.
"""

from __future__ import annotations

import re
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from offline.dsp import hermite, pchip_slopes
from offline.errors import DanceError
from offline.motion.cleanup import lift_above_floor, plant_feet
from offline.motion.database import MotionDatabase, move_name
from offline.motion.mirror import mirror_motion
from offline.motion.skeleton import Motion
from offline.music import MusicAnalysis
from offline.progress import Stages
from offline.synthesis import graph as graph_mod
from offline.synthesis.candidates import (
    HALF_TIME_WEIGHT,
    INDEX_MIN_CLIPS,
    TOLERANCE_S,
    Candidate,
    Slot,
    find_candidates,
    make_slots,
    pinned_candidates,
    rhythm_index,
    rhythm_scores,
    span_intensity,
    span_skating,
)
from offline.synthesis.ending import StanceJoints, close_dance, library_standing_poses
from offline.synthesis.facing import SPIN_MATCH_DEG_S, face_front, heading_rates_deg_s
from offline.synthesis.intensity_match import MatchResult, best_sequence
from offline.synthesis.transitions import join_pieces

MIN_BEATS: int = 4
"""Fewest beats a piece of music needs to be danced to: one bar."""
MIN_MUSIC_S: float = 3.0
"""Shortest music a dance is made for [s]."""
SNAP_TOLERANCE_S: float = 0.07
"""A key-pose this close to a target beat (music time) is moved onto it by the time warp."""
CONTINUATION_S: float = 0.1
"""A piece that starts within this of where the previous one ended, in the same clip,
simply continues it: always connectable."""
KEYPOSE_DWELL: float = 0.5
"""How much the time warp slows a clip down as a key-pose lands on its beat: there the clip
plays at ``1 - KEYPOSE_DWELL`` of the speed the plain (PCHIP) warp gives it, and faster
between the beats, so the stop on the beat is held a little: a hit. Not in the paper, which
only moves key-poses onto beats. On the 10 reference pieces (benchmarks/synthesis.py, all
else as now) 0 -> 0.5 raised the key-pose hit F from 0.60-0.87 to 0.62-0.97 (pieces at
>= 0.7: 7 -> 9) and music -> motion beat alignment from 1.2-2.7x the baseline's to
3.0-7.0x."""
MAX_RUN_S: float = 16.0
"""Longest one move may play in a row [s] (slots of the same move back to back; the tempo
variants of a move are one move, :func:`offline.motion.database.move_name`)."""
DISTINCT_PER_MIN: int = 6
"""Fewest distinct moves in any minute of the dance (pro rata for shorter music)."""
MAX_VARY_ROUNDS: int = 200
"""Most bans :func:`_vary` adds before it settles for what it has."""
RELAX_STEPS: tuple[tuple[float, float], ...] = (
    (graph_mod.POSE_MIN, graph_mod.MOVE_MIN),
    (0.75, 0.2),
    (0.6, 0.1),
    (0.3, 0.0),
    (-1.0, 0.0),
)
"""(pose, move) thresholds tried in turn when no connectable sequence exists."""
MAX_FREED_ROUNDS: int = 4
"""Most times the end slots of repeated sections are freed when nothing joins them (one
slot per end each time)."""
SKATING_WEIGHT: float = 0.1
"""Weight of the skating term of :func:`skating_penalty`, in units of Eq. 25's coefficient
per unit of skating share over the whole dance. Measured with the 14 CMU salsa takes on the
10 annotated pieces (`benchmarks/synthesis.py`, 2026-12-25): 0 -> 0.1 takes the dance's foot
skating 0.334 -> 0.285 (under the source clips' on 6 -> 10 of 10), Eq. 25 0.970 -> 0.967,
beat alignment 0.568 -> 0.583, and the per-slot intensity correlation 0.702 -> 0.637 (the
cost); 0.05: 9/10, 0.669; 0.07: 10/10, 0.663; 0.15: 10/10, 0.622 (0.1 for a margin on
other songs)."""


@dataclass(frozen=True)
class Ending:
    """How a dance ends (:func:`closing`): after ``last_beat_s`` [s] it finishes into
    ``stance`` (one frame) within two beats of ``period_s`` [s] and holds it, breathing by
    ``joints`` (None: still)."""

    last_beat_s: float
    period_s: float
    stance: Motion
    joints: StanceJoints | None


@dataclass(frozen=True)
class Pin:
    """An animator's choice (§7): music segment ``segment`` plays ``clip`` from ``start_s``."""

    segment: int
    clip: str
    start_s: float | None = None


def parse_pin(text: str) -> Pin:
    """``SEG=CLIP[:START_S]``, e.g. ``3=jump_turn`` or ``0=60_01_scaled.bvh:4.5``.

    ``SEG`` is the index of a music segment as ``dance analyze`` lists them (from 0).
    """
    m = re.fullmatch(r"\s*(\d+)\s*=\s*([^:]+?)\s*(?::\s*([0-9]*\.?[0-9]+)\s*)?", text)
    if not m:
        raise DanceError(
            f"--pin {text!r} is not SEG=CLIP[:START_S] (e.g. 2=jump_turn or 0=wave.bvh:1.5)"
        )
    return Pin(int(m.group(1)), m.group(2), float(m.group(3)) if m.group(3) else None)


@dataclass
class Dance:
    """A synthesized dance and how it was made.

    Attributes
    ----------
    motion : Motion
        The dance, as long as the music, at the library's frame rate.
    slots : list of Slot
    chosen : list of Candidate
        One per slot.
    seam_frames : np.ndarray [shape=(n_slots - 1,)], int
        First frame of each piece after the first.
    coefficient : float
        Eq. 25 of the chosen sequence.
    relaxed : tuple of float
        The loosest (pose, move) connectivity thresholds any seam was relaxed to (the
        strict ones where none was).
    timings_s : dict of str -> float
    """

    motion: Motion
    slots: list[Slot]
    chosen: list[Candidate]
    seam_frames: np.ndarray
    coefficient: float
    relaxed: tuple[float, float]
    timings_s: dict[str, float] = field(default_factory=dict)
    variety_bans: int = 0


def music_histogram(values: np.ndarray) -> np.ndarray:
    """Music intensities (Eq. 21, a logarithm that may be negative) as histogram bins.

    Shifted so that the quietest segment is a small positive bin (a tenth of the range,
    or 1 when all are equal): a histogram needs non-negative bins, and a shift keeps the
    differences between segments that the listener hears.
    """
    v = np.asarray(values, dtype=np.float64)
    span = float(v.max() - v.min()) if v.size else 0.0
    return v - v.min() + (0.1 * span if span > 0 else 1.0)


def _resolve_pins(
    pins: Sequence[Pin], music: MusicAnalysis, db: MotionDatabase
) -> dict[int, tuple[int, float | None]]:
    out: dict[int, tuple[int, float | None]] = {}
    n_seg = len(music.segments)
    for pin in pins:
        if not 0 <= pin.segment < n_seg:
            raise DanceError(
                f"--pin {pin.segment}={pin.clip}: there is no music segment {pin.segment}; "
                f"this music has segments 0 to {n_seg - 1} (see dance analyze)"
            )
        if pin.segment in out:
            raise DanceError(f"--pin: music segment {pin.segment} is pinned twice")
        clip = db.clip(pin.clip)  # raises, naming the clips, if absent
        idx = db.clips.index(clip)
        if pin.start_s is not None and not 0 <= pin.start_s < clip.duration_s:
            raise DanceError(
                f"--pin {pin.segment}={pin.clip}:{pin.start_s:g}: the clip lasts only "
                f"{clip.duration_s:.2f} s"
            )
        out[pin.segment] = (idx, pin.start_s)
    return out


def _edge_levels(
    cands: list[list[Candidate]],
    slots: list[Slot],
    graph: graph_mod.MotionGraph,
    rate: _HeadingRates,
) -> list[list[np.ndarray]]:
    """Which candidate of each slot may follow which of the slot before, at each of
    :data:`RELAX_STEPS`: ``levels[step][j]``, shape ``(n_j, n_{j+1})``.

    An edge of the graph (Eq. 23-24) at the step's thresholds whose two ends turn alike
    (:data:`offline.synthesis.facing.SPIN_MATCH_DEG_S`), or a continuation of the same
    clip. The last step lets every pair through, the spin rule too.
    """
    levels: list[list[np.ndarray]] = [[] for _ in RELAX_STEPS]
    for j in range(len(slots) - 1):
        a_list, b_list = cands[j], cands[j + 1]
        ends = [(c.clip, c.start_s + c.stretch * slots[j].duration_s) for c in a_list]
        a_nodes = np.array([graph.nearest_node(cl, t) for cl, t in ends])
        b_nodes = np.array([graph.nearest_node(c.clip, c.start_s) for c in b_list])
        pose, move = graph.pairs(a_nodes, b_nodes)
        rate_a = np.array([rate(cl, t) for cl, t in ends])
        rate_b = np.array([rate(c.clip, c.start_s) for c in b_list])
        turns_alike = np.abs(rate_a[:, None] - rate_b[None, :]) <= SPIN_MATCH_DEG_S
        goes_on = np.zeros((len(a_list), len(b_list)), dtype=bool)
        for ia, (cl, t_end) in enumerate(ends):
            for ib, b in enumerate(b_list):
                goes_on[ia, ib] = b.clip == cl and abs(b.start_s - t_end) <= CONTINUATION_S
        for step, (pose_min, move_min) in enumerate(RELAX_STEPS):
            ok = (pose >= pose_min) & (move >= move_min)
            if pose_min > -1.0 or move_min > 0.0:  # no seam cuts out of a spin or into one
                ok &= turns_alike
            levels[step].append(ok | goes_on)
    return levels


def _relaxed_edges(
    levels: list[list[np.ndarray]], n_first: int, base: int | Sequence[int] = 0
) -> tuple[list[np.ndarray], list[int]]:
    """Per seam, the strictest level of ``levels`` (from :func:`_edge_levels`), from step
    ``base`` on (one for all seams, or one per seam), at which a connectable sequence
    exists, loosening seams one at a time in order: the first seam that no sequence
    reaching it can cross is loosened until one can (module notes).

    Returns
    -------
    (edges, level) : the edge matrix per seam, and the step of :data:`RELAX_STEPS` it is at.
    """
    n_seams = len(levels[0])
    level = [base] * n_seams if isinstance(base, int) else list(base)
    reach = np.ones(n_first, dtype=bool)
    for j in range(n_seams):
        while True:
            nxt = (reach[:, None] & levels[level[j]][j]).any(axis=0)
            if nxt.any() or level[j] == len(levels) - 1:
                break
            level[j] += 1
        reach = nxt
    return [levels[level[j]][j] for j in range(n_seams)], level


def _connectable(edges: list[np.ndarray], n_first: int) -> bool:
    """Whether a sequence crosses every seam of ``edges``."""
    reach = np.ones(n_first, dtype=bool)
    for e in edges:
        reach = (reach[:, None] & e).any(axis=0)
    return bool(reach.any())


SYNTH_STAGES: dict[str, float] = {
    "candidates": 40.0,
    "motion graph": 5.0,
    "intensity match": 15.0,
    "transitions": 25.0,
    "report": 15.0,
}
"""Stages of ``dance synth`` after the analysis and their rough shares of its time."""
REPEAT_MODES: tuple[str, ...] = ("same", "mirror", "free")
"""What a repeated section dances (:func:`synthesize`'s ``repeat``)."""


def _section_copies(music: MusicAnalysis, slots: Sequence[Slot]) -> dict[int, int]:
    """Slot -> slot it repeats: each slot of a section whose label came before, to the slot
    at the same place in that label's first section (sections of the same slot count only,
    their slots within a tenth of each other's length)."""
    sections = music.structure.sections
    if not sections:
        return {}
    starts = np.array([a for a, _, _ in sections])
    per: list[list[int]] = [[] for _ in sections]
    for sl in slots:
        mid = 0.5 * (sl.start_s + sl.end_s)
        per[max(0, int(np.searchsorted(starts, mid, side="right")) - 1)].append(sl.index)
    first: dict[str, int] = {}
    out: dict[int, int] = {}
    for i, (_, _, label) in enumerate(sections):
        if label not in first:
            first[label] = i
            continue
        orig, copy = per[first[label]], per[i]
        if len(orig) != len(copy) or not copy:
            continue
        a = np.array([slots[j].duration_s for j in orig])
        b = np.array([slots[j].duration_s for j in copy])
        if np.all(np.abs(a - b) <= 0.1 * np.maximum(a, b)):
            out.update(zip(copy, orig, strict=True))
    return out


def _mirrorable(db: MotionDatabase) -> bool:
    """Whether the library's rig can be mirrored (hips apart at rest, left/right names)."""
    from offline.motion.mirror import mirror_normal, twins

    sk = db.clips[0].motion.skeleton
    try:
        mirror_normal(sk)
    except (DanceError, KeyError):
        return False
    return bool(np.any(twins(sk) != np.arange(sk.n_joints)))


def _copy_candidate(
    orig: Candidate, slot: Slot, db: MotionDatabase, *, mirror: bool
) -> Candidate | None:
    """``orig``'s piece on another slot: the same clip from the same time at the same
    stretch and beat level, scored on this slot's beats; None if it does not fit the clip."""
    clip = db.clips[orig.clip]
    if orig.start_s + orig.stretch * slot.duration_s > clip.duration_s + 1e-9:
        return None
    rel = slot.beats_s - slot.start_s
    target = rel[orig.phase :: 2] if orig.half_time else rel
    keys = clip.features.keyposes_s
    score = 0.0
    if target.size:
        score = float(
            rhythm_scores(np.array([orig.start_s]), orig.stretch, target, keys, slot.duration_s)[0]
        )
    return replace(
        orig,
        slot=slot.index,
        score=score * (HALF_TIME_WEIGHT if orig.half_time else 1.0),
        intensity=span_intensity(clip, orig.start_s, orig.stretch, slot.duration_s),
        mirrored=orig.mirrored != mirror,
    )


def skating_penalty(
    cands: Sequence[Sequence[Candidate]], slots: Sequence[Slot], db: MotionDatabase
) -> list[np.ndarray] | None:
    """The skating term of Eq. 25's search, per candidate (module notes; not in the paper).

    A candidate's skating is the share of its passage's frames in which a foot slides
    (:func:`~offline.synthesis.candidates.span_skating`). Busier passages skate more, and
    the music asks for busy ones where it is intense, so what is penalised is the
    *residual*: the skating above the straight line fitted, over all the song's candidates,
    to skating against log intensity. A passage that slides less than its intensity makes
    usual gains. Each slot counts by its share of the dance's duration, times
    :data:`SKATING_WEIGHT`, and the whole is scaled to Eq. 25's ``A``: ``A`` is about the
    coefficient times ``sqrt(B)``, ``B`` estimated by the sum of each slot's mean candidate
    intensity. None when no candidate's clip has skating frames (a rig without feet) or
    every candidate skates alike.

    Returns
    -------
    list of np.ndarray [shape=(n_j,)] or None
    """
    if SKATING_WEIGHT <= 0 or not cands:
        return None
    skate = [
        np.array(
            [span_skating(db.clips[c.clip], c.start_s, c.stretch, slots[j].duration_s) for c in cl]
        )
        for j, cl in enumerate(cands)
    ]
    log_m = [np.log(np.array([c.intensity for c in cl])) for cl in cands]
    x, y = np.concatenate(log_m), np.concatenate(skate)
    if y.size < 2 or np.ptp(y) <= 0:
        return None
    var = float(np.var(x))
    slope = float(np.mean((x - x.mean()) * (y - y.mean())) / var) if var > 0 else 0.0
    icpt = float(y.mean() - slope * x.mean())
    dur = np.array([max(s.duration_s, 1e-9) for s in slots])
    share = dur / dur.sum()
    scale = SKATING_WEIGHT * float(np.sqrt(sum(float(np.exp(lm).mean()) for lm in log_m)))
    return [scale * share[j] * (skate[j] - (icpt + slope * log_m[j])) for j in range(len(cands))]


def _pinned_edges(edges: list[np.ndarray], fixed: set[int]) -> list[np.ndarray]:
    """``edges`` with every seam between two pinned slots allowed: the animator asked for
    that clip there, and a pin that repeats its clip must be able to start it again."""
    for j, ok in enumerate(edges):
        if j in fixed and j + 1 in fixed:
            ok[:] = True
    return edges


class _HeadingRates:
    """Heading turn rates of library clips at given times [degrees/s], memoised
    (:func:`offline.synthesis.facing.heading_rates_deg_s`)."""

    def __init__(self, db: MotionDatabase) -> None:
        self._db = db
        self._memo: dict[tuple[int, float], float] = {}

    def __call__(self, clip: int, time_s: float) -> float:
        key = (clip, round(time_s, 4))
        if key not in self._memo:
            motion = self._db.clips[clip].motion
            self._memo[key] = float(heading_rates_deg_s(motion, np.array([time_s]))[0])
        return self._memo[key]


def _violation(
    names: list[str], slots: list[Slot], duration_s: float, skip: set[tuple[int, str]]
) -> tuple[int, str] | None:
    """A (slot, move) whose ban would mend the first break of the variety rules, or None.

    ``names`` are the moves of the slots (:func:`offline.motion.database.move_name`).
    Rule 1: no move plays more than :data:`MAX_RUN_S` in a row -- ban it on the slot where
    its run crosses that length (or, if that was tried, on another slot of the run).
    Rule 2: every window of a minute (the whole dance if it is shorter) holds
    :data:`DISTINCT_PER_MIN` distinct moves, pro rata -- ban the window's most used move
    on its middle slot there. ``skip`` holds the bans tried already.
    """
    n = len(slots)
    start = 0
    for k in range(1, n + 1):
        if k == n or names[k] != names[start]:
            if slots[k - 1].end_s - slots[start].start_s > MAX_RUN_S:
                # the slot where the run crosses the limit, else any other slot of the run
                # (from the crossing back), so that a slot with nothing else to play
                # does not keep the run whole
                cross = next(
                    j for j in range(start, k) if slots[j].end_s - slots[start].start_s > MAX_RUN_S
                )
                for j in [*range(cross, k), *range(cross - 1, start - 1, -1)]:
                    if (j, names[j]) not in skip:
                        return j, names[j]
            start = k
    window = min(60.0, duration_s)
    need = int(np.ceil(DISTINCT_PER_MIN * window / 60.0 - 1e-9))
    end = slots[0].start_s + duration_s
    # the fewest clips a window overlaps changes only where it starts at a slot's start
    # (or ends at the dance's end): those windows are enough
    starts = sorted({s.start_s for s in slots if s.start_s + window <= end + 1e-6} | {end - window})
    for t0 in starts:
        inside = [
            j
            for j in range(n)
            if slots[j].start_s < t0 + window - 1e-9 and slots[j].end_s > t0 + 1e-9
        ]
        used = Counter(names[j] for j in inside)
        if len(used) >= need:
            continue
        for clip, _count in used.most_common():
            at = [j for j in inside if names[j] == clip and (j, clip) not in skip]
            if at:
                return at[len(at) // 2], clip
    return None


def _vary(
    result: MatchResult,
    cands: list[list[Candidate]],
    slots: list[Slot],
    db: MotionDatabase,
    edges: list[np.ndarray],
    slot_music: np.ndarray,
    motion_int: list[np.ndarray],
    fixed: set[int],
    looser: list[list[np.ndarray]],
    penalty: list[np.ndarray] | None = None,
) -> tuple[MatchResult, int]:
    """Variety by constraint generation: ban a clip on a slot where the sequence breaks a
    variety rule (:func:`_violation`), solve Eq. 25 again exactly under the bans, repeat.

    Not in the paper, whose Eq. 25 is indifferent to repetition: with a library of short
    clips its optimum plays the one clip whose intensity fits best again and again (one
    song was 7 pieces of one clip; 54 s of one move). Each round keeps the exact optimum
    of Eq. 25 among the sequences that respect every ban so far. A ban that leaves no
    connectable sequence is tried again with the looser connectivity thresholds of
    :data:`RELAX_STEPS` (``looser``, one edge list per step, then every edge) on the two
    boundaries of the banned slot only; if none connects, it is lifted and not tried again.

    Returns
    -------
    (result, bans) : the final sequence and how many bans it respects.
    """
    if len(slots) < 2:
        return result, 0
    names = [move_name(db.clips[c.clip].name) for c in _choice(cands, result)]
    duration_s = slots[-1].end_s - slots[0].start_s
    skip: set[tuple[int, str]] = set()
    # the edge lists, strictest first; last, every edge (the transitions of §6.4 join any
    # two poses smoothly, only less naturally)
    levels = [edges, *looser, [np.ones_like(e) for e in edges]]
    level = [0] * len(edges)  # per boundary: which of them it uses
    banned = [np.zeros(len(c), dtype=bool) for c in cands]

    def allowed(lv: list[int], ban: list[np.ndarray]) -> list[np.ndarray]:
        return [levels[lv[j]][j] & ~ban[j][:, None] & ~ban[j + 1][None, :] for j in range(len(lv))]

    bans = 0
    for _ in range(MAX_VARY_ROUNDS):
        v = _violation(names, slots, duration_s, skip)
        if v is None:
            break
        k, clip = v
        skip.add(v)
        if k in fixed:
            continue
        out = np.array([move_name(db.clips[c.clip].name) == clip for c in cands[k]])
        if (out | banned[k]).all():
            continue  # the slot has nothing else
        ban = [x.copy() for x in banned]
        ban[k] |= out
        again = None
        for step in range(len(levels)):
            lv = list(level)
            for j in (k - 1, k):  # loosen the banned slot's two boundaries only
                if 0 <= j < len(lv):
                    lv[j] = max(lv[j], step)
            again = best_sequence(slot_music, motion_int, allowed(lv, ban), penalty)
            if again is not None:
                break
        if again is None:
            continue
        banned, level, result, bans = ban, lv, again, bans + 1
        names = [move_name(db.clips[c.clip].name) for c in _choice(cands, result)]
    return result, bans


def _choice(cands: list[list[Candidate]], result: MatchResult) -> list[Candidate]:
    """The candidate chosen for each slot."""
    return [cands[j][k] for j, k in enumerate(result.choice)]


def time_map(
    cand: Candidate,
    slot: Slot,
    keyposes_s: np.ndarray,
    times_s: np.ndarray,
    *,
    tolerance_s: float = TOLERANCE_S,
    dwell: float = KEYPOSE_DWELL,
) -> np.ndarray:
    """Clip times to show at music ``times_s``: key-poses snapped onto their beats (§6.4).

    The linear map ``start + s (t - slot start)`` is bent, by a monotone cubic through the
    matched (beat, key-pose) pairs, so that every key-pose within the tolerance of a target
    beat lands exactly on it; between matches the speed changes smoothly, and where nothing
    matches the map stays linear. The cubic is PCHIP's, except that on a matched beat the
    clip plays ``1 - dwell`` times as fast as PCHIP would have it (:data:`KEYPOSE_DWELL`)
    and makes the time up between beats.
    """
    s = cand.stretch
    targets = cand.targets(slot)
    xs = [slot.start_s]
    ys = [cand.clip_time(slot.start_s, slot).item()]
    for b in targets:
        tau = float(cand.clip_time(b, slot))
        if keyposes_s.size == 0:
            break
        k = keyposes_s[np.argmin(np.abs(keyposes_s - tau))]
        if abs(k - tau) / s <= tolerance_s and b > xs[-1] + 1e-6 and k > ys[-1] + 1e-6:
            xs.append(float(b))
            ys.append(float(k))
    end_tau = float(cand.clip_time(slot.end_s, slot))
    if slot.end_s > xs[-1] + 1e-6 and end_tau > ys[-1] + 1e-6:
        xs.append(slot.end_s)
        ys.append(end_tau)
    if len(xs) < 2:
        return cand.clip_time(times_s, slot)
    x, y = np.array(xs), np.array(ys)
    # PCHIP's slopes keep the map monotone; scaled down by (1 - dwell) they still do
    slopes = pchip_slopes(x, y)
    on_beat = np.isin(x, targets)
    slopes = np.where(on_beat, (1.0 - dwell) * slopes, slopes)
    return hermite(x, y, slopes, times_s)


def closing(
    music: MusicAnalysis,
    db: MotionDatabase,
    graph: graph_mod.MotionGraph,
    chosen: Sequence[Candidate],
    slots: Sequence[Slot],
    *,
    cache_dir: str | None = None,
) -> Ending | None:
    """How the dance ends: the standing pose most like the one danced on the last beat.

    The library's standing poses (:func:`offline.synthesis.ending.standing_poses`, from
    the cache at ``cache_dir``) ranked by posture similarity (Eq. 23) to the key-pose
    nearest the clip time the last beat falls on. None when the music has no beat.
    """
    if music.beats_s.size == 0:
        return None
    last = float(music.beats_s[-1])
    k = next((i for i, sl in enumerate(slots) if sl.start_s <= last < sl.end_s), len(slots) - 1)
    cand, slot = chosen[k], slots[k]
    clip = db.clips[cand.clip]
    tau = time_map(cand, slot, clip.features.keyposes_s, np.array([last]))
    node = graph.nearest_node(cand.clip, float(np.clip(tau[0], 0.0, clip.duration_s)))
    skeleton = clip.skeleton
    same_rig = np.array([c.skeleton.names == skeleton.names for c in db.clips])
    usable = same_rig[graph.node_clip]
    joints = StanceJoints.of(skeleton)
    clips, times, nodes = library_standing_poses(db, graph, usable, joints, cache_dir=cache_dir)
    if clips.size == 0:
        return None
    best = int(np.argmax(graph.pairs(np.array([node]), nodes)[0][0]))
    stance = db.clips[int(clips[best])].motion.sample(np.array([float(times[best])]))
    beats = music.beats_s
    period = float(np.median(np.diff(beats))) if beats.size > 1 else 60.0 / music.tempo_bpm
    return Ending(last, period, stance, joints)


def library_fps(db: MotionDatabase) -> float:
    """The frame rate most of the library's clips have (the dance is made at it)."""
    return Counter(round(c.fps, 6) for c in db.clips).most_common(1)[0][0]


def synthesize(
    music: MusicAnalysis,
    db: MotionDatabase,
    *,
    pins: Sequence[Pin] = (),
    cache_dir: str | None = None,
    blend_s: float = 0.25,
    repeat: str = "same",
    progress: Stages | None = None,
) -> Dance:
    """Make a dance for ``music`` from the clips of ``db`` (§6-7).

    Parameters
    ----------
    pins : sequence of Pin
        Clips the animator asked for on given segments (``--pin``).
    cache_dir : str, optional
        Where the motion graph is cached.
    blend_s : float [s]
        Transition length of §6.4.
    repeat : {'same', 'mirror', 'free'}
        What a repeated section dances (module notes).
    progress : Stages, optional
        A progress bar over :data:`SYNTH_STAGES`, told each stage as it starts.

    Raises
    ------
    DanceError
        No usable clip, music too short for one segment, a pin that names a missing segment
        or clip, or a pinned clip too short for its segment.
    """
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    if not db.clips:
        raise DanceError(f"the motion library {str(db.folder)!r} has no usable clip")
    if music.beats_s.size < MIN_BEATS or music.duration_s < MIN_MUSIC_S or not music.segments:
        raise DanceError(
            f"{music.source}: the music is too short for one segment to dance to "
            f"({music.duration_s:.1f} s, {music.beats_s.size} beats; a dance needs at least "
            f"{MIN_MUSIC_S:g} s and {MIN_BEATS} beats)"
        )
    if repeat not in REPEAT_MODES:
        raise DanceError(f"repeat={repeat!r}: choose one of {', '.join(REPEAT_MODES)}")
    pinned = _resolve_pins(pins, music, db)
    fps = library_fps(db)
    same_rate = [i for i, c in enumerate(db.clips) if abs(c.fps - fps) < 1e-6]
    slots = make_slots(music)
    t = time.perf_counter()
    cands: list[list[Candidate]] = [[] for _ in slots]
    fixed: set[int] = set()  # slots a pin filled: the animator's choice is not varied
    for seg, (clip_idx, start) in pinned.items():
        seg_slots = [s for s in slots if s.segment == seg]
        # the pinned clip dances the whole segment: played on for as many slots as it
        # lasts, then again from the same start, and so on (the seams between the passes
        # are the pin's own, always allowed: _pinned_edges)
        rest = seg_slots
        while rest:
            for k in range(len(rest), 0, -1):
                try:
                    pinned_here = pinned_candidates(rest[:k], db.clips, clip_idx, start)
                except DanceError:
                    if k == 1:
                        raise
                    continue
                break
            for c in pinned_here:
                cands[c.slot] = [c]
                fixed.add(c.slot)
            rest = rest[len(pinned_here) :]
    if progress is not None:
        progress.start("candidates")
    # a big library is searched among the clips its rhythm index ranks best for each slot
    index = rhythm_index(db, cache_dir=cache_dir) if len(same_rate) > INDEX_MIN_CLIPS else None
    same_rate_moves = [move_name(db.clips[c].name) for c in same_rate] if index else []
    for slot in slots:
        if progress is not None:
            progress.within(slot.index / len(slots))
        if not cands[slot.index]:
            pool = (
                same_rate
                if index is None
                else index.rank(slot, same_rate, INDEX_MIN_CLIPS, moves=same_rate_moves)
            )
            cands[slot.index] = find_candidates(slot, db.clips, allowed=pool)
            if not cands[slot.index]:
                raise DanceError(
                    f"no clip of {str(db.folder)!r} is long enough for the music at "
                    f"{slot.start_s:.1f}-{slot.end_s:.1f} s ({slot.duration_s:.1f} s); "
                    "add longer clips"
                )
    timings["candidates"] = time.perf_counter() - t

    t = time.perf_counter()
    if progress is not None:
        progress.start("motion graph")
    graph = graph_mod.build_graph(db, cache_dir=cache_dir)
    timings["graph"] = time.perf_counter() - t

    t = time.perf_counter()
    if progress is not None:
        progress.start("intensity match")
    seg_intensity = music_histogram(np.array([s.intensity for s in music.segments]))
    slot_music = np.array([seg_intensity[s.segment] for s in slots])
    rate = _HeadingRates(db)

    def solve(
        base: int | None = None,
    ) -> tuple[MatchResult, int, int, list[Candidate], int, list[int]]:
        """Eq. 25 over the candidates (relaxing connectivity where it must), then variety.

        ``base`` None: the seams share the strictest step at which the song connects;
        else every seam starts at step ``base`` and those that cannot be crossed are
        loosened one by one (module notes). Also returns the step the seams shared and the
        step of each seam."""
        motion_int = [np.array([c.intensity for c in cl]) for cl in cands]
        penalty = skating_penalty(cands, slots, db)
        levels = [_pinned_edges(lv, fixed) for lv in _edge_levels(cands, slots, graph, rate)]
        if base is None:
            last = len(levels) - 1
            # a seam that no pair of its candidates crosses short of the last step (any
            # pair) is let through alone; the others share the strictest step at which the
            # song connects (the paper's rule, which gives Eq. 25 room) ...
            alone = [last if not levels[last - 1][j].any() else 0 for j in range(len(slots) - 1)]
            shared = next(
                (
                    k
                    for k in range(last + 1)
                    if _connectable(
                        [levels[max(k, a)][j] for j, a in enumerate(alone)], len(cands[0])
                    )
                ),
                last,
            )
            start = [max(shared, a) for a in alone]
        else:
            shared = base
            start = [base] * (len(slots) - 1)
        # ... and, once repeated sections are fixed, their seams are loosened one by one
        edges, level = _relaxed_edges(levels, len(cands[0]), start)
        result = best_sequence(slot_music, motion_int, edges, penalty)
        assert result is not None  # the last step allows every edge
        used = max(level, default=shared)
        # what the variety rounds may loosen a banned slot's seams to, step by step
        looser = [
            [levels[max(level[j], step)][j] for j in range(len(edges))]
            for step in range(1, len(RELAX_STEPS))
        ]
        result, bans = _vary(
            result, cands, slots, db, edges, slot_music, motion_int, fixed, looser, penalty
        )
        chosen = [cands[j][k] for j, k in enumerate(result.choice)]
        return result, used, bans, chosen, shared, level

    result, used, bans, chosen, first_step, _ = solve()
    if repeat != "free":
        # a section that comes back dances what it danced the first time (module notes)
        mirror = repeat == "mirror" and _mirrorable(db)
        copied: list[int] = []
        offered: dict[int, list[Candidate]] = {}  # a repeat's slot's own candidates
        for k, orig in _section_copies(music, slots).items():
            if k in fixed:
                continue
            again = _copy_candidate(chosen[orig], slots[k], db, mirror=mirror)
            if again is not None:
                # the first occurrence keeps what it danced, its repeat follows it
                offered[k] = [*cands[k], again]
                cands[orig] = [chosen[orig]]
                cands[k] = [again]
                fixed.update((orig, k))
                copied.append(k)
        if copied:
            result, used, bans, chosen, _, level = solve(first_step)
            # a repeat's end slot that nothing free can join but with any pair at all is
            # freed (its copy stays one of its choices) and the song solved again
            last = len(RELAX_STEPS) - 1
            for _ in range(MAX_FREED_ROUNDS):
                freed = [
                    k
                    for k in copied
                    if k in fixed
                    and any(
                        0 <= n < len(slots) and n not in fixed and level[min(k, n)] == last
                        for n in (k - 1, k + 1)
                    )
                ]
                if not freed:
                    break
                for k in freed:
                    cands[k] = offered[k]
                    fixed.discard(k)
                result, used, bans, chosen, _, level = solve(first_step)
    timings["intensity"] = time.perf_counter() - t

    t = time.perf_counter()
    if progress is not None:
        progress.start("transitions")
    motion, seams = render(
        chosen,
        slots,
        db,
        fps=fps,
        duration_s=music.duration_s,
        blend_s=blend_s,
        ending=closing(music, db, graph, chosen, slots, cache_dir=cache_dir),
    )
    motion = face_front(motion)  # towards the audience (offline.synthesis.facing)
    motion = lift_above_floor(motion)  # no foot under the floor (clips stand at 0)
    motion = plant_feet(motion)  # a standing foot does not slide (offline.motion.cleanup)
    timings["transitions"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    return Dance(motion, slots, chosen, seams, result.coefficient, RELAX_STEPS[used], timings, bans)


def render(
    chosen: Sequence[Candidate],
    slots: Sequence[Slot],
    db: MotionDatabase,
    *,
    fps: float,
    duration_s: float,
    blend_s: float = 0.25,
    snap: bool = True,
    ending: Ending | None = None,
) -> tuple[Motion, np.ndarray]:
    """Time-warp each chosen piece onto its slot and join them (§6.4).

    With ``snap=False`` the pieces play linearly at their stretch (the benchmark baseline).
    With an ``ending`` the dance finishes into its stance after the last beat
    (:func:`offline.synthesis.ending.close_dance`).

    The dance has ``round(duration_s * fps) + 1`` frames, frame ``f`` at ``f / fps`` s;
    each frame belongs to the slot whose time span holds it.
    """
    pieces = played_pieces(chosen, slots, db, fps=fps, duration_s=duration_s, snap=snap)
    joined, seams = join_pieces(pieces, blend_s=blend_s)
    if ending is not None:
        joined = close_dance(
            joined, ending.last_beat_s, ending.period_s, ending.stance, ending.joints
        )
    return Motion(
        joined.skeleton,
        fps,
        joined.root_positions,
        joined.rotations,
        joined.translations,
        name="dance",
    ), seams


def played_pieces(
    chosen: Sequence[Candidate],
    slots: Sequence[Slot],
    db: MotionDatabase,
    *,
    fps: float,
    duration_s: float,
    snap: bool = True,
) -> list[Motion]:
    """Each chosen piece time-warped onto its slot, as its clip plays it, before the pieces
    are joined (:func:`render`; each in its clip's place and heading): the frames of the
    slot's span, ``round(duration_s * fps) + 1`` in all over the slots that have any."""
    n = round(duration_s * fps) + 1
    times = np.arange(n) / fps
    pieces = []
    mirrored: dict[int, Motion] = {}  # clip -> its mirror image, made once
    for k, (cand, slot) in enumerate(zip(chosen, slots, strict=True)):
        last = k == len(slots) - 1
        mask = (times >= slot.start_s - 1e-9) & ((times < slot.end_s - 1e-9) | last)
        if not mask.any():
            continue
        clip = db.clips[cand.clip]
        keys = clip.features.keyposes_s if snap else np.zeros(0)
        tau = time_map(cand, slot, keys, times[mask], tolerance_s=SNAP_TOLERANCE_S)
        tau = np.clip(tau, 0.0, clip.duration_s)
        source = clip.motion
        if cand.mirrored:
            if cand.clip not in mirrored:
                mirrored[cand.clip] = mirror_motion(clip.motion)
            source = mirrored[cand.clip]
        piece = source.sample(tau)
        pieces.append(
            Motion(
                piece.skeleton,
                fps,
                piece.root_positions,
                piece.rotations,
                piece.translations,
                name=clip.name,
            )
        )
    return pieces
