"""The incremental segment picker: the motion graph extended one beat at a time (§6, online).

The offline synthesis (``offline.synthesis``) chooses a whole dance at once; here the
music arrives a beat at a time and the dance must be decided before it is seen. The unit
is the motion graph's edge (``offline.synthesis.graph``): a *move* plays a clip from one
key-pose node to its next key-pose, time-warped so that the next key-pose lands on a beat
(§6.1's rhythm match, with the beat predicted rather than known), and a jump between
clips follows an edge whose end and start postures are similar (Eq. 23-24).

Schedule. When the tracker publishes beat ``b`` (at least a quarter second ahead), the
picker

1. *retimes* the move that is playing so that its closing key-pose lands on ``b``: from
   the pose shown now, at the speed it has, to that key-pose (a speed change of a few
   per cent spread over what is left of the move). If that would need a speed outside
   [:data:`RETIME_MIN`, :data:`RETIME_MAX`] (a tempo jump, a re-anchored grid), another
   key-pose of the clip is chosen, the one whose speed is closest to 1 (*re-anchor*);
   if none fits (the move started just before ``b``), the move lands on the beat after
   ``b`` instead, and the next move is committed then;
2. *commits* the move that starts at ``b``. **Phrases first** (:meth:`Picker._choose`):
   the clip plays on whenever its next key-pose (or one of the next :data:`MAX_SPAN`)
   is one or two beats away at a stretch within [:data:`CONT_MIN`, :data:`CONT_MAX`],
   unless the music or the rules ask to leave it: the repeat rule (the node played in the
   last :data:`REPEAT_S`), a run of :data:`MAX_RUN_S`, or an intensity change of
   :data:`CHANGE_Q` in quantile since the run began (the streaming path has no structure
   analysis; this is its segment boundary). Only then is an edge of the graph taken, to
   the node whose next key-pose fits the beat at a stretch within Eq. 22's range, whose
   motion intensity (Eq. 6) is nearest to the running music intensity (Eq. 21; both as
   quantiles, as the histograms of Eq. 25), not a repeat, least used in the last minute
   (:data:`USAGE_WEIGHT`), with a long run ahead (:data:`RUNWAY_KEYS`), in a clip whose
   key-poses are visible stops (:data:`STOP_WEIGHT`), whose feet do not slide
   (:data:`SKATE_WEIGHT`), and that goes on at about the pace the body had
   (:data:`SPEED_WEIGHT`: not from jumping jacks into a sway). Its end is provisional
   (one period later) until the next beat is published.

Fallbacks, so that it never stalls, each honouring the repeat rule where it can: no edge
fits the stretch: the clip plays on if it can, else the nearest stretch among the edges
(``fallback="stretch"``); a node with no edge at all (a clip's last key-pose): the most
similar posture (``"nearest"``); no beat before the lock: :meth:`Picker.extend_idle` plays
the clip at its own speed from key-pose to key-pose (``"idle"``). When the music stops,
:meth:`Picker.settle` brings the dancer within a beat into a standing pose where it rests
(breathing, a weight shift) until a beat is published again, and plays on from there.

Seams (:meth:`Picker.sample`). Each move maps music time onto its clip at a pace that dips
into the key-poses at both ends (:data:`DWELL`, :data:`DIP`; as the offline time warp's
dwell) and makes the time up between them, so the body holds the stop on the beat; the root
is turned about the vertical and moved so that a jump carries on where the previous clip
stood (heading and root position; placing it on the outgoing pose's planted foot instead
made the feet slide more at the seams: 10 % of the frames within 0.25 s of a seam against
3 %, 80 s planned on the shipped library). A jump's seam is the
offline synthesis's C2 offset blend (``offline.synthesis.transitions.seam_offsets``, the
one transition of both paths): the jump in value, velocity and acceleration of the two
poses at the beat is cancelled by smooth offsets shared by the two sides, so a stop on the
beat stays a stop there. It is planned when the jump is committed, a beat's lead before
the seam: the outgoing half runs over what is not yet drawn (:data:`SEAM_S`, less the
time already shown), the incoming half over up to :data:`SEAM_S` after the beat.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from offline.errors import DanceError
from offline.motion.database import MotionDatabase, move_name
from offline.motion.skeleton import Motion, Skeleton, quat_apply, quat_mul
from offline.synthesis.candidates import STRETCHES
from offline.synthesis.ending import StanceJoints, breathe, standing_poses
from offline.synthesis.facing import (
    SPIN_MATCH_DEG_S,
    heading_rates_deg_s,
    headings_rad,
    motion_weight,
    pivots,
    rest_heading_rad,
    steer_pivoted,
    yaw_quats,
)
from offline.synthesis.graph import MOVE_MIN, POSE_MIN, MotionGraph
from offline.synthesis.transitions import (
    from_chart,
    seam_chart,
    seam_jump,
    seam_offsets,
    to_chart,
)

STRETCH_MIN: float = float(STRETCHES[0])
"""Slowest stretch of a move (clip seconds per music second), as Eq. 22's range."""
STRETCH_MAX: float = float(STRETCHES[-1])
DWELL: float = 0.3
"""How much a move's pace dips into a key-pose that shows a stop in its clip
(:meth:`Move.clip_time`); see :data:`DWELL_MOVING`."""
DWELL_MOVING: float = 0.7
"""... and into one its clip moves through (:attr:`Picker._hidden_at`: the salsa takes'
two thirds, the default library's phrase turns)."""
DIP: float = 0.25
"""Share of a move at each end over which its pace dips into the key-pose, as a parabola
(:func:`_dipped`); the pace between is raised by ``1 / (1 - (d0 + d1) DIP / 3)`` to make
the time up (1.05-1.13x). Why, measured with ``dance play --fast`` on the ten annotated
pieces (drawn motion against the annotated beats, music -> motion, mean of ten; largest
per-frame joint displacement within the sources' 99th percentile, 8.7 cm, on how many):
with moves mapped linearly the pace changed at each key-pose by the ratio of the two moves'
stretches, and the drawn body's joint-speed minimum lay a frame or two off the beat on half
the beats: 0.893 (8/10). A cubic (the offline warp's shape) slowing to 0.5x at both ends
gave 0.942 but played the middle of a move 1.25x as fast (4/10: the largest displacements
in the middle of the fastest moves, disco_point at 180 BPM, march at 175); 0.3 and 0.5 where
the clip moves through the key-pose, 0.943 (6/10); these dips (0.3, 0.7 over a quarter),
0.946 (8/10). The cleaned salsa takes of ``assets/motions/cmu_salsa``: 0.271 linear,
0.531 cubic, 0.534 dipped, their largest displacements 13.6-16.8 cm (cubic 15.0-18.3)."""
RETIME_MIN: float = 0.5
"""Slowest speed a playing move may be retimed to before another key-pose is chosen."""
RETIME_MAX: float = 2.0
REPEAT_S: float = 8.0
"""A node played within this many seconds is not chosen again (unless nothing else fits)."""
SEAM_S: float = 0.25
"""Each side of a jump's seam over which its offset blend runs [s] (the offline
synthesis's ``blend_s``); the side before the seam is what is not yet drawn when the jump
is committed (the beat's lead, less :data:`SEAM_MARGIN_S`), the side after at most 60 %
of the move."""
SEAM_MARGIN_S: float = 1.0 / 60.0
"""Time kept between the commit and the first frame the seam may change [s] (a frame)."""
SEAM_DT: float = 1.0 / 120.0
"""Sample step of the poses either side of a seam when its jump is fitted [s]."""
INTENSITY_WEIGHT: float = 1.0
"""Cost per unit of |quantile difference| between a move's intensity (Eq. 6) and the
music's (Eq. 21) in a jump's choice. Higher weights follow a change of the music more
(4: loud music's moves 0.24 of a quantile above quiet music's, against 0.12, over 27
synthetic tempi and block lengths) but chase a steady song's beat-to-beat wander: 15-23 %
of seams changed the body's pace by 1.5x, against 4 % (``test_seams_keep_the_pace``)."""
STRETCH_WEIGHT: float = 2.0
"""Cost per unit of |log stretch| in the choice (against |quantile difference| of intensity)."""
HISTORY_S: float = 12.0
"""Moves ended longer ago than this are forgotten."""
WIDE_MIN: float = 0.8
"""Slowest stretch a move may take when every move within Eq. 22's range is a repeat."""
WIDE_MAX: float = 1.25
CONT_MIN: float = 0.75
"""Slowest stretch at which a clip plays on to its next key-pose (a phrase goes on a little
further than a jump may: it needs no seam) ..."""
CONT_MAX: float = 1.35
"""... and the fastest (salsa, whose key-poses come unevenly: jumps per beat 0.25 -> 0.22
on city_blues_redfarn and 0.26 -> 0.22 on tttheme2 against [0.8, 1.25])."""
OUTSIDE_WEIGHT: float = 10.0
"""Cost per unit of log stretch outside [:data:`STRETCH_MIN`, :data:`STRETCH_MAX`]: a move
at 0.8 or 1.25 costs about one extra repeat (:data:`REPEAT_S`), so it is taken only to
leave a loop (one song was danced with the same two key-poses for three minutes)."""
MAX_SPAN: int = 3
"""Most key-pose intervals one move may play (see :meth:`Picker._choose`)."""
SPAN_COST: float = 0.4
"""Cost per key-pose a move passes between beats (an accent off the beat). On the motion as
drawn (benchmarks/library.py, joint-speed beats against the exact beats) 0.15 -> 0.4 raised
the hit F of city_blues_redfarn 0.655 -> 0.686 and of keep_on_rolling 0.597 -> 0.627."""
MAX_RUN_S: float = 16.0
"""Longest one phrase, and one move (its tempo variants and places together), should play in
a row [s] (as the offline synthesis's variety rule): past it the phrase is left, a jump
goes to another move where an edge leads to one, and staying costs :data:`RUN_PENALTY`.
With only the cost, the pace term (:data:`SPEED_WEIGHT`) once kept harp_harmony on one
move's variants for 20.8 s."""
RUN_PENALTY: float = 2.0
USAGE_S: float = 60.0
"""Window over which the picker counts how long each clip has played [s]."""
USAGE_WEIGHT: float = 1.0
"""Cost of a clip per share of the last :data:`USAGE_S` it has played: a clip that filled
the last minute costs as much as the worst intensity match, so other moves get a turn."""
CHANGE_Q: float = 0.4
"""A change of the music intensity quantile since the run began this large asks for
another move (the streaming path has no structure analysis: an intensity change is its
segment boundary). 0.3 until the picker left clips for stops (:data:`HIDDEN_COST`); with
both (measured with :data:`HIDDEN_COST` at 1.0), jumps rose to 27 % on two of the ten
annotated pieces, and 0.4 brought them back to at most 25 % (alignment 0.901 -> 0.912 in
the mean; the correlation of the running music intensity with the drawn body's speed over
4 s, a noisy measure, 0.19 -> 0.10 in the mean, where it had been 0.10 before both)."""
MIN_RUN_BEATS: int = 4
"""A run is not left for an intensity change, or to leave half time, before it has played
this many beats."""
RUNWAY_KEYS: int = 8
"""A jump prefers a node with at least this many key-poses it can play on to in its clip
before the clip ends or reaches one played in the last :data:`REPEAT_S`
(:meth:`Picker._fresh_left`) ..."""
RUNWAY_COST: float = 0.15
"""... costing this much more for a node with none (linearly in between). Counting the
key-poses left in the clip alone, a jump landed just before a stretch the dancer had played
seconds earlier, and the repeat rule ended the run there: on coconut_run2 (180 BPM) "repeat"
was the commonest reason to leave a phrase, and it jumped on 26 % of the beats, median run 3
beats. Counting only the fresh ones (``dance play --fast``, the ten annotated pieces, drawn
motion): default library jumps per beat 19.0 % -> 17.8 % in the mean (coconut_run2 26 -> 23 %),
median runs 5.0 -> 5.2 beats (coconut_run2 3 -> 4), alignment 0.946 / 0.945 -> 0.945 / 0.945;
the salsa takes 21.8 -> 21.7 %, 4.5 -> 4.5, 0.571 / 0.795 -> 0.561 / 0.795. With 0.3 the
runs grew longer still (16.1 %, 5.5 beats) but the moves followed the music's intensity less
(loud minus quiet quantile over five tempi 0.12 -> 0.065, ``test_intensity_follows_the_music``;
with 0.15 0.104, and over six other tempi 0.044 -> 0.092)."""
SKATE_WEIGHT: float = 1.0
"""Cost of a jump to a clip per share of its frames in which a planted foot slides
(:func:`offline.metrics.foot_skating_ratio` of the clip as it is): motion capture whose
feet slide (the CMU salsa, 0.43 on average; the procedural moves 0.05) is chosen less,
as the offline synthesis, whose rhythm score favours clean stops, chooses it less."""
REST_S: float = 0.5
"""Time the dancer takes to settle into a standing pose when the music stops [s] (at most
a beat), longer where the poses are far apart, up to what :meth:`Picker.settle` is
allowed (the session: within two beats of the music's end)."""
REST_HOLD_S: float = 3600.0
"""Provisional length of a rest [s]: it lasts until a beat is published again."""
SPEED_WEIGHT: float = 1.0
"""Cost per unit of ``|log(v_in / v_out)|`` beyond :data:`SPEED_FREE` in a jump's choice,
``v`` the mean joint speed of the beat before and after the seam as drawn [m/s]: a jump
from jumping jacks into a sway (or back) is a jolt a viewer sees, and it hides the stop on
the seam's beat from the eye. On four of the annotated pieces (``dance play --fast``, the
drawn motion), 27 of 127 seams changed the speed by more than 2x, and the joint-speed
detector (``offline.metrics.motion_beats``) found no stop within 100 ms of 81 % of those
seams' beats, against 2 % where the speed changed by less than 1.35x; with this term 3 of
126 seams changed it by 2x (benchmarks/streaming.py (f), "pace")."""
SPEED_FREE: float = 0.25
"""Change of speed across a seam that costs nothing (``|log|``; 0.25 is about 1.3x)."""
STOP_WEIGHT: float = 2.0
"""Cost of a jump to a clip per share of its key-poses that are no visible stop: not
within :data:`STOP_WINDOW_S` of a minimum of its joint speed
(:func:`offline.metrics.motion_beats`). Salsa keeps moving through most of its weight-effort
key-poses (a quarter are stops; the procedural moves 0.82); a dance watched on the beat
needs stops there, which the offline synthesis's rhythm score over a whole slot favours.
Measured on the drawn dance (alignment music -> motion, default library): 1.0 -> 2.0 raised
the mean of five pieces 0.877 -> 0.896 and left five others as they were (0.852 -> 0.856);
3.0 gave 0.887."""
STOP_WINDOW_S: float = 0.05
HIDDEN_COST: float = 0.5
"""Cost of landing a beat on a key-pose that is no visible stop (no minimum of the clip's
joint speed within :data:`STOP_WINDOW_S`): a jump pays it for the key-pose it lands on,
and the clip playing on is left for a jump that costs less than it where its next
key-pose is one. 13 % of the default library's key-poses are (the phrase's turns, where
a big change of the arms carries through the key: ``shoulder_shimmy``'s leaning-back
keys, ``step_touch``'s touches), and they were half the beats of the drawn dance with no
stop within 100 ms. Salsa keeps moving through three quarters of its key-poses; there
the best jump costs 2.5-3.4 (the default library's 0.25-0.94, median 0.43) and the clip
plays on. Measured on the ten annotated pieces (``dance play --fast``, the drawn motion,
annotated beats), with :data:`CHANGE_Q` 0.4: music -> motion alignment 0.875 -> 0.894 in
the mean (1.0: 0.906, but the intensity match lost: loud music's moves 0.08 quantile above
quiet music's, 0.25 at 0.5 and without the term); with the salsa takes 0.225 -> 0.270
(1.0: 0.309); jumps per beat 15-22 % and 20-24 %, as before."""
HIDDEN_MIN_BEATS: int = 2
"""Beats a run plays before it is left for a stop (at once, with :data:`HIDDEN_COST` 1.0:
tttheme2's median run fell to 3 beats)."""
HALF_TIME_COST: float = 0.1
HALF_JUMP_COST: float = 0.5
"""Cost of a move that spans two beats (half time): the beat between has no stop."""
SEAM_PEAK_DEG_S: float = 900.0
"""A jump whose blend would turn a joint faster than this (on top of its own motion) is
traded for a gentler edge, of up to :data:`SEAM_TRIES` [degrees/s; 15 degrees a frame at
60 fps]."""
SEAM_TRIES: int = 4
FRONT_DT_S: float = 0.05
"""Spacing of the facing correction's knots [s] (:meth:`Picker._publish`)."""
FRONT_AHEAD_S: float = 8.0
"""The correction is computed at most this far into the last move [s]."""
FRONT_KEEP: int = 2400
"""Knots kept (two minutes): :meth:`Picker.sample` is asked for recent times only."""
_UP = 1  # y is up in the file axes


@dataclass(frozen=True)
class Seam:
    """A jump's offset blend (``offline.synthesis.transitions.seam_offsets``), planned when
    the jump is committed.

    Attributes
    ----------
    ref : np.ndarray [shape=(J, 4)]
        Centre of the rotation chart (the seam's midpoint pose).
    rot_jump, root_jump : tuple of np.ndarray
        (value, velocity, acceleration) of the jump of the rotations in the chart (J, 3)
        [rad, rad/s, rad/s^2] and of the placed root (3,) [m, m/s, m/s^2].
    before_s, after_s : float [s]
        Window either side of the seam.
    share_before : float in [0, 1]
        Share of the jump the outgoing side takes.
    """

    ref: np.ndarray
    rot_jump: tuple[np.ndarray, np.ndarray, np.ndarray]
    root_jump: tuple[np.ndarray, np.ndarray, np.ndarray]
    before_s: float
    after_s: float
    share_before: float

    def apply(
        self, root: np.ndarray, rot: np.ndarray, tau_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pose ``tau_s`` from the seam with its offset added (root (3,), rotations (J, 4))."""
        t = np.array([tau_s])
        off_rot = seam_offsets(self.rot_jump, t, self.before_s, self.after_s, self.share_before)
        off_root = seam_offsets(self.root_jump, t, self.before_s, self.after_s, self.share_before)
        x = to_chart(self.ref, rot) + off_rot[0]
        return root + off_root[0], from_chart(self.ref, x)


@dataclass
class Move:
    """One committed piece of the plan: music ``[start_s, end_s]`` shows clip ``[c0, c1]``.

    Attributes
    ----------
    start_s, end_s : float [s]
        Music (stream) time; ``end_s`` is where the closing key-pose lands.
    clip : int
    c0_s, c1_s : float [s]
        Clip times at ``start_s`` and ``end_s`` (``c1_s`` is a key-pose).
    node : int
        Graph node of the closing key-pose.
    beats : int
        Beats it spans (1, or 2 for half-time).
    kind : str
        ``"continue"``, ``"jump"``, ``"stretch"``, ``"nearest"`` or ``"idle"``.
    committed_at_s : float [s]
    seam : Seam or None
        The offset blend of a jump, around ``start_s``.
    place : (np.ndarray, np.ndarray, np.ndarray)
        Root placement: yaw quaternion (4,), clip origin (3,), world origin (3,) [m].
    """

    start_s: float
    end_s: float
    clip: int
    c0_s: float
    c1_s: float
    node: int
    beats: int
    kind: str
    committed_at_s: float
    place: tuple[np.ndarray, np.ndarray, np.ndarray]
    index: int = 0
    beats_left: int = 1
    seam: Seam | None = None
    start_node: int = -1
    """Graph node the move starts from."""
    cut_s: float | None = None
    """Where a rest cut the move short [s] (it is shown up to there)."""
    # retiming: music time `pivot_s` shows clip time `pivot_c` at `pivot_v` clip seconds
    # per music second; before it the original map
    pivot_s: float | None = None
    pivot_c: float = 0.0
    pivot_v: float = 0.0
    before: Move | None = None
    """The move as it was before its last retime: its map is what was shown up to the pivot."""
    dwell0: float = 0.0
    """How much the map slows into the opening key-pose (:data:`DWELL`)..."""
    dwell1: float = 0.0
    """... and into the closing one."""

    @property
    def stretch(self) -> float:
        """Clip seconds per music second over the whole move."""
        return (self.c1_s - self.c0_s) / max(self.end_s - self.start_s, 1e-9)

    @property
    def dwells(self) -> bool:
        """Whether the map slows into its key-poses (:data:`DWELL`): a move on the beat
        grid, not an idle step or a rest."""
        return (self.dwell0 > 0.0 or self.dwell1 > 0.0) and not self.kind.startswith(
            ("idle", "rest")
        )

    def clip_time(self, t_s: float) -> float:
        """Clip time shown at music time ``t_s`` (extrapolated past either end).

        From the opening key-pose to the closing one at an even pace that dips by
        ``dwell0`` and ``dwell1`` into them (:data:`DWELL`, :data:`DWELL_MOVING`, over
        :data:`DIP` of the move; as the offline time warp's dwell,
        :data:`offline.synthesis.synthesize.KEYPOSE_DWELL`, slows into a key-pose on its
        beat) and is a little quicker between, so the stop on the beat is held; after a
        retime, from the pose shown at the pivot at the speed it had there. Idle steps
        and rests map linearly."""
        if not self.dwells:
            if self.pivot_s is not None and t_s >= self.pivot_s:
                span = max(self.end_s - self.pivot_s, 1e-9)
                return self.pivot_c + (self.c1_s - self.pivot_c) * (t_s - self.pivot_s) / span
            if self.pivot_s is not None:
                span = max(self.pivot_s - self.start_s, 1e-9)
                return self.c0_s + (self.pivot_c - self.c0_s) * (t_s - self.start_s) / span
            return self.c0_s + self.stretch * (t_s - self.start_s)
        if self.pivot_s is None:
            return _dipped(
                t_s, self.start_s, self.end_s, self.c0_s, self.c1_s, self.dwell0, self.dwell1, None
            )
        if t_s >= self.pivot_s:
            return _dipped(
                t_s,
                self.pivot_s,
                self.end_s,
                self.pivot_c,
                self.c1_s,
                0.0,
                self.dwell1,
                self.pivot_v,
            )
        if self.before is not None:
            return self.before.clip_time(t_s)
        return _dipped(
            t_s, self.start_s, self.pivot_s, self.c0_s, self.pivot_c, self.dwell0, 0.0, None
        )

    def clip_speed(self, t_s: float) -> float:
        """Clip seconds per music second at ``t_s`` (the map's slope, by a central
        difference of a millisecond)."""
        return (self.clip_time(t_s + 5e-4) - self.clip_time(t_s - 5e-4)) / 1e-3

    def as_event(self, clip_name: str, *, final: bool = False) -> dict[str, object]:
        """The ``--events`` record of this move (DESIGN.md §5).

        ``type`` is ``"segment"`` when it is committed (``end_s`` provisional: the next beat
        retimes it) and ``"keypose"`` when its closing key-pose is played (``t_s`` is then
        the final ``end_s``; ``start_s`` and the clip span are final too). The clip is
        named by its file name in the library (``clip``) and by index (``clip_index``).
        """
        if final:
            return {
                "type": "keypose",
                "t_s": round(self.end_s if self.cut_s is None else self.cut_s, 4),
                "index": self.index,
                "start_s": round(self.start_s, 4),
                "clip": clip_name,
                "clip_index": self.clip,
                "clip_start_s": round(self.c0_s, 4),
                "clip_end_s": round(self.c1_s, 4),
                "kind": self.kind,
            }
        return {
            "type": "segment",
            "t_s": round(self.start_s, 4),
            "end_s": round(self.end_s, 4),
            "index": self.index,
            "clip": clip_name,
            "clip_index": self.clip,
            "clip_start_s": round(self.c0_s, 4),
            "clip_end_s": round(self.c1_s, 4),
            "stretch": round(self.stretch, 4),
            "half_time": self.beats == 2,
            "kind": self.kind,
            "emitted_at_s": round(self.committed_at_s, 4),
        }


def _dipped(
    t: float, a: float, b: float, ca: float, cb: float, d0: float, d1: float, m0: float | None
) -> float:
    """Music time ``a`` to ``b`` [s] onto clip time ``ca`` to ``cb`` [s] at an even pace that
    dips by ``d1`` (a fraction) over the last :data:`DIP` of the span, as a parabola, and
    at the start either dips by ``d0`` likewise or (``m0`` given, clip seconds per music
    second) ramps from the speed ``m0`` over the first :data:`DIP`; the pace between is
    raised to make the time up. Linear outside ``[a, b]`` at the end speeds."""
    span = b - a
    secant = (cb - ca) / span if span > 1e-9 else 0.0
    if secant <= 0.0:
        return ca + secant * (t - a)
    k = DIP / 3.0  # the area under one parabola (1 - x / DIP)^2 over [0, DIP]
    if m0 is None:
        level = 1.0 / (1.0 - (d0 + d1) * k)
        r0 = level * (1.0 - d0)
    else:
        r0 = min(max(m0 / secant, 0.0), 2.0)
        level = (1.0 - r0 * k) / (1.0 - (1.0 + d1) * k)
    r1 = level * (1.0 - d1)
    u = (t - a) / span
    if u <= 0.0:
        return ca + r0 * secant * (t - a)
    if u >= 1.0:
        return cb + r1 * secant * (t - b)
    w = level * u
    head = k * (1.0 - (1.0 - min(u, DIP) / DIP) ** 3)  # area of the start parabola up to u
    w += (r0 - level) * head
    if u > 1.0 - DIP:
        w -= level * d1 * k * ((u - 1.0 + DIP) / DIP) ** 3
    return ca + (cb - ca) * w


def _seam_peak_deg_s(seam: Seam) -> float:
    """Fastest any joint's rotation offset turns across a seam's blend [degrees/s]."""
    lo, hi = -seam.before_s, seam.after_s
    if hi - lo <= 0:
        return 0.0
    t = np.linspace(lo, hi, 25)
    off = seam_offsets(seam.rot_jump, t, seam.before_s, seam.after_s, seam.share_before)
    rate = np.linalg.norm(np.diff(off, axis=0), axis=-1) / np.diff(t)[:, None]
    return float(np.degrees(rate.max(initial=0.0)))


def _yaw(q: np.ndarray) -> float:
    return float(2.0 * np.arctan2(q[_UP], q[3]))


def _yaw_quat(angle: float) -> np.ndarray:
    return np.array([0.0, np.sin(0.5 * angle), 0.0, np.cos(0.5 * angle)])


class Picker:
    """Plans the dance one beat ahead from a library and its motion graph.

    Parameters
    ----------
    db : MotionDatabase
        The library; clips with another joint layout than the first are not used.
    graph : MotionGraph
        ``offline.synthesis.graph.build_graph(db)``.
    """

    def __init__(self, db: MotionDatabase, graph: MotionGraph) -> None:
        if not db.clips:
            raise DanceError(f"the motion library {str(db.folder)!r} has no usable clip")
        graph.require_dense()  # rows of every pair's similarity are read beat by beat
        self.db = db
        self.graph = graph
        # the move of each clip (tempo variants of one move share it): variety counts moves
        moves = sorted({move_name(c.name) for c in db.clips})
        self._move_of = np.array([moves.index(move_name(c.name)) for c in db.clips])
        self._n_moves = len(moves)
        first = db.clips[0].motion.skeleton
        self.skeleton: Skeleton = first
        from offline.motion.body import map_skeleton

        try:
            body = map_skeleton(first)
            self._ankles = [body.joints[f"{side}_ankle"] for side in ("l", "r")]
            self._chest: int | None = body.joints.get("chest")
            self._wrists = [body.joints[f"{side}_wrist"] for side in ("l", "r")]
        except (DanceError, KeyError):  # no recognisable legs: place by the root alone
            self._ankles = []
            self._wrists = []
            self._chest = None
            body = None
        self._body = body if self._ankles else None  # no feet to turn on: not steered
        self._rest_heading: float | None = None
        if self._body is not None:
            try:
                self._rest_heading = rest_heading_rad(first)
            except (DanceError, KeyError):  # no hips to tell the front by: not steered
                self._body = None
        usable = np.array([c.skeleton.names == first.names for c in db.clips])
        nc = graph.node_clip
        n = nc.size
        same_next = np.zeros(n, dtype=bool)
        same_next[:-1] = nc[1:] == nc[:-1]
        self._next = np.where(same_next, np.arange(n) + 1, -1)
        t = graph.node_time_s
        self._gap = np.where(same_next, np.roll(t, -1) - t, np.inf)  # to the next key-pose [s]
        # key-poses left in the clip after each node
        left = np.zeros(n, dtype=np.int64)
        for i in range(n - 2, -1, -1):
            left[i] = left[i + 1] + 1 if same_next[i] else 0
        self._left = left
        # to the key-pose `span` ahead in the same clip [s], per span 1..MAX_SPAN
        spans = [self._gap]
        for k in range(2, MAX_SPAN + 1):
            ahead = np.minimum(np.arange(n) + k, n - 1)
            same = same_next.copy()
            for m in range(1, k):
                same &= np.roll(same_next, -m) & (np.arange(n) + m < n)
            spans.append(np.where(same, t[ahead] - t, np.inf))
        self._span_gap = np.stack(spans)  # (MAX_SPAN, n)
        # Eq. 6 per node: the intensity of the interval it opens
        inten = np.zeros(n)
        pos = 0
        for c in db.clips:
            k = c.features.keyposes.size
            inten[pos : pos + k - 1] = c.features.interval_intensity[: max(0, k - 1)]
            if k:
                inten[pos + k - 1] = inten[pos + k - 2] if k > 1 else 0.0
            pos += k
        self._intensity = inten
        # mean joint speed of the interval each node opens, in clip time [m/s]
        from offline.metrics import joint_speed

        speed = np.zeros(n)
        pos = 0
        for c in db.clips:
            k = c.features.keyposes.size
            if k > 1 and c.motion.n_frames > 1:
                v = joint_speed(c.motion)  # (n_frames,)
                f = np.clip(np.round(np.asarray(c.features.keyposes_s) * c.motion.fps), 0, v.size)
                f = f.astype(np.int64)
                for i in range(k - 1):
                    lo, hi = f[i], max(f[i + 1], f[i] + 1)
                    speed[pos + i] = float(v[lo:hi].mean()) if lo < v.size else 0.0
            pos += k
        self._speed = speed
        # ... and over `span` consecutive intervals, per span 1..MAX_SPAN (MAX_SPAN, n)
        self._span_speed = np.stack(
            [
                np.mean([np.roll(speed, -m) for m in range(k)], axis=0)
                for k in range(1, MAX_SPAN + 1)
            ]
        )

        # measured once when the library analysed the clip (ClipAnalysis.foot_skating)
        self._skate = SKATE_WEIGHT * np.array([c.foot_skating for c in db.clips])
        from offline.metrics import motion_beats

        hidden = []
        # per node: its key-pose is no visible stop (a beat landed on it shows none)
        self._hidden_at = np.zeros(n, dtype=bool)
        pos = 0
        for c in db.clips:
            keys = np.asarray(c.features.keyposes_s, dtype=np.float64)
            stops = motion_beats(c.motion) if c.motion.n_frames > 2 else np.zeros(0)
            near = np.zeros(keys.size, dtype=bool)
            if keys.size and stops.size:
                near = np.min(np.abs(keys[:, None] - stops[None, :]), axis=1) <= STOP_WINDOW_S
            hidden.append(1.0 - float(np.mean(near)) if keys.size else 1.0)
            self._hidden_at[pos : pos + keys.size] = ~near
            pos += keys.size
        self._hidden = STOP_WEIGHT * np.asarray(hidden)
        self._usable = usable[nc] & same_next
        self._rest = self._rest_poses(db, graph, usable)
        self._yaw_rate = self._node_yaw_rates(db, graph)
        self._edges = (graph.pose >= POSE_MIN) & (graph.move >= MOVE_MIN)
        np.fill_diagonal(self._edges, False)
        sorted_int = np.sort(inten[self._usable]) if self._usable.any() else np.sort(inten)
        self._int_sorted = sorted_int
        self._quantile = np.searchsorted(sorted_int, inten) / max(1, sorted_int.size)
        if not self._usable.any():
            raise DanceError(
                f"the motion library {str(db.folder)!r} has no clip with two key-poses to "
                "move between; add longer or livelier clips"
            )
        self.reset()

    def _node_yaw_rates(self, db: MotionDatabase, graph: MotionGraph) -> np.ndarray:
        """Per node: how fast the root's heading turns there [degrees/s]
        (:func:`offline.synthesis.facing.heading_rates_deg_s`)."""
        nc, t = graph.node_clip, graph.node_time_s
        out = np.zeros(nc.size)
        for c, clip in enumerate(db.clips):
            idx = np.flatnonzero(nc == c)
            if idx.size:
                out[idx] = heading_rates_deg_s(clip.motion, t[idx])
        return out

    def _rest_poses(
        self, db: MotionDatabase, graph: MotionGraph, usable: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The standing poses a rest may hold: (clip, clip time [s], node) each
        (:func:`offline.synthesis.ending.standing_poses` over the usable nodes)."""
        joints = (
            StanceJoints(tuple(self._ankles), tuple(self._wrists), self._chest, self._body)
            if self._ankles
            else None
        )
        return standing_poses(db, graph, self._usable, joints)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the plan; the next move starts from the library's first usable node."""
        self.moves: deque[Move] = deque()
        self.view: tuple[Move, ...] = ()
        """The plan as last published: what :meth:`sample` reads (safe from another thread)."""
        self._count = 0
        self._played: deque[tuple[float, int]] = deque()
        self._clip_log: deque[tuple[float, float, int]] = deque()  # (start, end, clip) [s]
        self._run: tuple[int, float] | None = None  # (move, start [s]) of the current run
        self._phrase: tuple[float, float] = (0.0, 0.5)  # (start [s], music quantile) of the
        # clip playing on without a jump
        self._music_history: list[float] = []
        self.music_level: float | None = None
        """The music's intensity at the last beat, as a quantile of the library's moves."""
        self.fallbacks: dict[str, int] = {}
        # knots of the facing correction (offline.synthesis.facing): music time [s], yaw
        # [rad], shift [m] and the pivot [m] of each
        self._front_t = np.zeros(0)
        self._front_c = np.zeros(0)
        self._front_tau = np.zeros((0, 3))
        self._front_pivot = np.zeros(3)
        self._front_points: np.ndarray | None = None  # the body points of the last knot
        self.front: tuple[np.ndarray, np.ndarray, np.ndarray] = (
            self._front_t,
            self._front_c,
            self._front_tau,
        )
        """The facing correction as last published, read by :meth:`sample` (as ``view``)."""

    @property
    def plan_end_s(self) -> float:
        """Music time up to which the dance is planned [s] (``-inf`` before the first move)."""
        return self.moves[-1].end_s if self.moves else -np.inf

    def _music_quantile(self, value: float | None) -> float:
        if value is None or not np.isfinite(value):
            return 0.5
        hist = self._music_history
        hist.append(float(value))
        if len(hist) > 512:
            del hist[: len(hist) - 512]
        if len(hist) < 4:
            return 0.5
        return float(np.mean(np.asarray(hist) < value) + 0.5 * np.mean(np.asarray(hist) == value))

    def _dwell_at(self, node: int) -> float:
        """How much a move slows into key-pose ``node``: :data:`DWELL_MOVING` where its clip
        moves through it, else :data:`DWELL`."""
        return DWELL_MOVING if self._hidden_at[node] else DWELL

    def _recent(self, now_s: float) -> set[int]:
        while self._played and self._played[0][0] < now_s - REPEAT_S:
            self._played.popleft()
        return {node for _, node in self._played}

    def _forget(self, now_s: float) -> None:
        while len(self.moves) > 2 and self.moves[1].end_s < now_s - HISTORY_S:
            self.moves.popleft()

    # ------------------------------------------------------------------ planning
    def _clip_costs(self, start_s: float, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Per clip: the usage cost of its move, and the run cost of 1 and 2 beats [cost]."""
        while self._clip_log and self._clip_log[0][1] < start_s - USAGE_S:
            self._clip_log.popleft()
        used = np.zeros(self._n_moves)
        for a, b, c in self._clip_log:
            used[self._move_of[c]] += max(0.0, min(b, start_s) - max(a, start_s - USAGE_S))
        usage = USAGE_WEIGHT * used / USAGE_S
        run = np.zeros((2, self._n_moves))
        if self._run is not None:
            move, since = self._run
            for k, beats in enumerate((1, 2)):
                if start_s + beats * period_s - since > MAX_RUN_S:
                    run[k, move] = RUN_PENALTY
        # per clip: the cost of its move
        return usage[self._move_of], run[:, self._move_of]

    def _move_ran_out(self, until_s: float) -> bool:
        """Whether the move playing (any of its clips) would have played more than
        :data:`MAX_RUN_S` in a row by ``until_s``."""
        return self._run is not None and until_s - self._run[1] > MAX_RUN_S

    def _lands_hidden(self, nodes: int | np.ndarray, span: int) -> np.ndarray:
        """Whether a move of ``span`` key-pose intervals from ``nodes`` closes on a key-pose
        that shows no stop (:data:`HIDDEN_COST`)."""
        return self._hidden_at[np.minimum(np.asarray(nodes) + span, self._hidden_at.size - 1)]

    def _fresh_left(self, nodes: np.ndarray, recent: set[int]) -> np.ndarray:
        """Key-poses the clip can play on from each of ``nodes`` before it runs out or
        reaches one played in the last :data:`REPEAT_S` (where the repeat rule would end
        the run), at most :data:`RUNWAY_KEYS`."""
        k = np.arange(1, RUNWAY_KEYS + 1)
        ahead = np.minimum(nodes[:, None] + k[None, :], self._left.size - 1)
        good = k[None, :] <= self._left[nodes][:, None]
        if recent:
            good &= ~np.isin(ahead, list(recent))
        return np.cumprod(good, axis=1).sum(axis=1)

    def _continuation(self, node: int, period_s: float) -> tuple[int, float, int] | None:
        """(beats, stretch, span) to play on from ``node`` in its clip, or None: the next
        key-pose (or one of the next :data:`MAX_SPAN`) one or two beats away at a stretch
        within [:data:`CONT_MIN`, :data:`CONT_MAX`], the one nearest Eq. 22's range."""
        if not self._usable[node]:
            return None
        best: tuple[int, float, int] | None = None
        best_cost = np.inf
        for span in range(1, MAX_SPAN + 1):
            for beats in (1, 2):
                s = float(self._span_gap[span - 1, node]) / (beats * period_s)
                if not CONT_MIN <= s <= CONT_MAX:
                    continue
                outside = max(np.log(s / STRETCH_MAX), np.log(STRETCH_MIN / s), 0.0)
                cost = (
                    STRETCH_WEIGHT * abs(np.log(s))
                    + OUTSIDE_WEIGHT * outside
                    + SPAN_COST * (span - 1)
                    + (HALF_TIME_COST if beats == 2 else 0.0)
                )
                if cost < best_cost:
                    best_cost, best = cost, (beats, s, span)
        return best

    def _leave_reason(
        self,
        node: int,
        beats: int,
        period_s: float,
        quantile: float,
        start_s: float,
        span: int = 1,
    ) -> str | None:
        """Why the clip that plays on from ``node`` should be left at ``start_s``, or None."""
        if node in self._recent(start_s):
            return "repeat"  # the clip would loop back onto a stretch played moments ago
        since, q0 = self._phrase
        if start_s + beats * period_s - since > MAX_RUN_S or self._move_ran_out(
            start_s + beats * period_s
        ):
            return "run"
        played_beats = (start_s - since) / max(period_s, 1e-9)
        if played_beats >= MIN_RUN_BEATS - 0.5:
            if beats > 1:
                return "half"  # playing on needs half time: a clip with a stop on every beat
            if abs(quantile - q0) >= CHANGE_Q:
                return "change"
        if self._lands_hidden(node, span) and played_beats >= HIDDEN_MIN_BEATS - 0.5:
            return "hidden"  # the next beat would land on a key-pose that shows no stop
        return None

    def _choose(
        self,
        node: int | None,
        period_s: float,
        quantile: float,
        now_s: float,
        start_s: float | None = None,
        exclude: frozenset[int] = frozenset(),
        speed_before: float | None = None,
    ) -> tuple[int, int, float, str, int]:
        """(start node, beats, stretch, kind, span) of the next move from closing node ``node``.

        Phrases first: the clip plays on whenever its next key-pose fits the next beat
        (:meth:`_continuation`) and nothing asks to leave it (:meth:`_leave_reason`: the
        repeat rule, :data:`MAX_RUN_S`, an intensity change of :data:`CHANGE_Q`). Else an
        edge of the graph (pose and velocity close, Eq. 23-24) to the node whose next
        key-pose fits best, nearest in intensity, least used, with a long run ahead
        (:data:`RUNWAY_KEYS`) and, given ``speed_before`` (the drawn mean joint speed of the
        move that ends at ``node`` [m/s]), close to it in speed (:data:`SPEED_WEIGHT`); with
        no edge, the clip plays on after all.

        ``span`` is how many key-pose intervals the move plays (the key-poses inside it fall
        between the beats; dense clips, such as motion capture with 2-3 key-poses a
        second, fit slow beats this way).
        """
        at_s = now_s if start_s is None else start_s
        cont = self._continuation(node, period_s) if node is not None else None
        for_stop = False  # leaving only because the next key-pose shows no stop
        if cont is not None:
            assert node is not None
            beats_c, s_c, span_c = cont
            why = self._leave_reason(node, beats_c, period_s, quantile, at_s, span_c)
            if why is None:
                return node, beats_c, s_c, "continue", span_c
            for_stop = why == "hidden"
        recent = self._recent(at_s)
        usage, run = self._clip_costs(at_s, period_s)
        if node is None:
            cands = np.flatnonzero(self._usable)
        else:
            ok = self._edges[node] & self._usable
            # a seam cannot take a spin out or put one in: the heading's turn rate must match
            spin_ok = ok & (np.abs(self._yaw_rate - self._yaw_rate[node]) <= SPIN_MATCH_DEG_S)
            if not spin_ok.any() and cont is not None:
                # in a turn no edge leaves: the clip turns on (it stops turning by itself)
                return node, cont[0], cont[1], "continue", cont[2]
            cands = np.flatnonzero(spin_ok if spin_ok.any() else ok)
        if exclude:
            cands = cands[~np.isin(cands, list(exclude))]
        if self._run is not None and self._move_ran_out(at_s + period_s):
            # the move has played MAX_RUN_S in a row (through jumps between its tempo
            # variants and places): another move, where there is one
            other = self._move_of[self.graph.node_clip[cands]] != self._run[0]
            if other.any():
                cands = cands[other]
        if cands.size == 0:
            if cont is not None:
                assert node is not None
                return node, cont[0], cont[1], "continue", cont[2]
            assert node is not None
            # a dead end with no edge: the most similar posture anywhere, not a repeat,
            # whose next key-pose is one beat (or two) away at a stretch within the wide
            # range where there is one (at the raw gap a take with a long stretch between
            # key-poses played 3x as fast: a joint moved 30 cm in a frame)
            sim = np.where(self._usable, self.graph.pose[node], -np.inf)
            fresh = np.where(np.isin(np.arange(sim.size), list(recent)), -np.inf, sim)
            pool = fresh if np.isfinite(fresh).any() else sim
            with np.errstate(divide="ignore", invalid="ignore"):
                s1, s2 = self._gap / period_s, self._gap / (2.0 * period_s)
            one = (s1 >= WIDE_MIN) & (s1 <= WIDE_MAX)
            two = (s2 >= WIDE_MIN) & (s2 <= WIDE_MAX)
            fits = np.where(one | two, pool, -np.inf)
            nearest = int(np.argmax(fits if np.isfinite(fits).any() else pool))
            if not one[nearest] and two[nearest]:
                return nearest, 2, float(s2[nearest]), "nearest", 1
            return nearest, 1, float(s1[nearest]), "nearest", 1
        gap = self._gap[cands]
        clip_of = self.graph.node_clip[cands]
        is_recent = np.isin(cands, list(recent))
        fresh = self._fresh_left(cands, recent)
        runway = RUNWAY_COST * np.clip(1.0 - fresh / RUNWAY_KEYS, 0.0, 1.0)
        best_cost = np.inf
        best: tuple[int, int, float, str, int] = (int(cands[0]), 1, 1.0, "jump", 1)
        # leaving for a stop: a half-time move would leave the beat between without one
        halves = (1,) if for_stop else (1, 2)
        for span, beats in ((k, b) for k in range(1, MAX_SPAN + 1) for b in halves):
            s = self._span_gap[span - 1, cands] / (beats * period_s)
            ok = (s >= WIDE_MIN) & (s <= WIDE_MAX)
            with np.errstate(divide="ignore", invalid="ignore"):  # inf gaps: no next key-pose
                outside = np.maximum(np.log(s / STRETCH_MAX), np.log(STRETCH_MIN / s)).clip(0.0)
            if speed_before is not None and speed_before > 0:
                with np.errstate(divide="ignore", invalid="ignore"):
                    jolt = np.abs(np.log(self._span_speed[span - 1, cands] * s / speed_before))
                jolt = SPEED_WEIGHT * np.nan_to_num(jolt - SPEED_FREE, nan=0.0).clip(0.0)
            else:
                jolt = np.zeros(cands.size)
            cost = (
                INTENSITY_WEIGHT * np.abs(self._quantile[cands] - quantile)
                + jolt
                + STRETCH_WEIGHT * np.abs(np.log(s))
                + OUTSIDE_WEIGHT * outside
                + np.where(is_recent, 1.0, 0.0)
                + (HALF_JUMP_COST if beats == 2 else 0.0)
                + SPAN_COST * (span - 1)
                + usage[clip_of]
                + run[beats - 1, clip_of]
                + runway
                + self._skate[clip_of]
                + self._hidden[clip_of]
                + HIDDEN_COST * self._lands_hidden(cands, span)
            )
            cost = np.where(ok, cost, np.inf)
            i = int(np.argmin(cost))
            if cost[i] < best_cost:
                best_cost = float(cost[i])
                best = (int(cands[i]), beats, float(s[i]), "jump", span)
        if cont is not None and for_stop and best_cost > HIDDEN_COST:
            # playing on into the hidden key-pose costs HIDDEN_COST: cheaper than this jump
            assert node is not None
            return node, cont[0], cont[1], "continue", cont[2]
        if np.isfinite(best_cost):
            if cont is not None and node is not None and node in recent and best[0] in recent:
                # every way out repeats too: playing on is no worse and needs no seam
                return node, cont[0], cont[1], "continue", cont[2]
            return best
        if cont is not None:
            assert node is not None
            return node, cont[0], cont[1], "continue", cont[2]
        # nothing within the stretch range: the nearest stretch (a tempo far from the
        # library's), among the nodes not played in the last REPEAT_S where there are any
        pool = ~is_recent if (~is_recent).any() else np.ones(cands.size, dtype=bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            d1 = np.where(pool, np.abs(np.log(gap / period_s)), np.inf)
            d2 = np.where(pool, np.abs(np.log(gap / (2 * period_s))), np.inf)
        i1, i2 = int(np.argmin(d1)), int(np.argmin(d2))
        if d1[i1] <= d2[i2]:
            return int(cands[i1]), 1, float(gap[i1] / period_s), "stretch", 1
        return int(cands[i2]), 2, float(gap[i2] / (2 * period_s)), "stretch", 1

    def _placement(
        self, prev: Move | None, clip: int, c0_s: float, at_s: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Yaw and origins so that ``clip`` at ``c0_s`` stands where ``prev`` is at ``at_s``."""
        motion = self.db.clips[clip].motion
        one = motion.sample(np.array([c0_s]))
        root_c, q_c = one.root_positions[0], one.rotations[0, 0]
        if prev is None:
            origin_w = root_c.copy()
            origin_w[_UP] = 0.0
            return _yaw_quat(0.0), root_c, origin_w
        root_w, q_w = self._root_of(prev, at_s)
        return _yaw_quat(_yaw(q_w) - _yaw(q_c)), root_c, root_w.copy()

    def _root_of(self, move: Move, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Placed root position (3,) and root rotation (4,) of ``move`` at music time ``t_s``."""
        root, rot = self._pose_of(move, t_s)
        return root, rot[0]

    def _build(
        self,
        prev: Move | None,
        start: int,
        beats: int,
        s: float,
        kind: str,
        span: int,
        start_s: float,
        now_s: float,
    ) -> Move:
        """The move from node ``start`` over ``span`` key-pose intervals at stretch ``s``,
        placed and (after a jump, or out of a rest) with its seam planned."""
        end_node = int(start + span)
        clip = int(self.graph.node_clip[start])
        c0 = float(self.graph.node_time_s[start])
        c1 = float(self.graph.node_time_s[end_node])
        duration = (c1 - c0) / s
        jump = prev is None or start != prev.node
        place = (
            prev.place
            if prev is not None and not jump
            else self._placement(prev, clip, c0, start_s)
        )
        move = Move(
            start_s=start_s,
            end_s=start_s + duration,
            clip=clip,
            c0_s=c0,
            c1_s=c1,
            node=end_node,
            beats=beats,
            kind=kind,
            committed_at_s=now_s,
            place=place,
            index=self._count,
            beats_left=beats,
            start_node=int(start),
            dwell0=self._dwell_at(int(start)),
            dwell1=self._dwell_at(end_node),
        )
        if prev is not None and (jump or prev.kind == "rest"):
            move.seam = self._plan_seam(prev, move, now_s)
        return move

    def _commit(
        self,
        start_s: float,
        period_s: float,
        quantile: float,
        now_s: float,
        *,
        idle: bool = False,
    ) -> Move:
        prev = self.moves[-1] if self.moves else None
        node = prev.node if prev is not None else None
        speed_before = None
        if prev is not None and prev.kind != "rest" and 0 <= prev.start_node < prev.node:
            played = self._speed[prev.start_node : prev.node]
            speed_before = float(played.mean()) * prev.stretch

        if idle:
            if node is not None and self._usable[node]:
                start, beats, s, kind, span = node, 1, 1.0, "idle", 1
            else:
                start, beats, s, kind, span = self._choose(node, period_s, 0.0, now_s, start_s)
                s, kind = 1.0, "idle"
        else:
            start, beats, s, kind, span = self._choose(
                node, period_s, quantile, now_s, start_s, speed_before=speed_before
            )
        move = self._build(prev, start, beats, s, kind, span, start_s, now_s)
        if move.seam is not None and not idle and prev is not None and prev.kind != "rest":
            # a seam whose blend would turn a joint faster than SEAM_PEAK_DEG_S: another
            # edge, the gentlest of up to SEAM_TRIES (the first of equals)
            def excess(m: Move) -> float:
                return (
                    0.0 if m.seam is None else max(0.0, _seam_peak_deg_s(m.seam) - SEAM_PEAK_DEG_S)
                )

            tried = [(excess(move), move)]
            excluded = {start}
            while tried[-1][0] > 0.0 and len(tried) < SEAM_TRIES:
                alt = self._choose(
                    node, period_s, quantile, now_s, start_s, frozenset(excluded), speed_before
                )
                if alt[0] in excluded:
                    break
                excluded.add(alt[0])
                other = self._build(prev, *alt, start_s, now_s)
                tried.append((excess(other), other))
            move = min(tried, key=lambda pair: pair[0])[1]
            kind = move.kind
            if len(tried) > 1:
                self.fallbacks["gentler"] = self.fallbacks.get("gentler", 0) + 1
        self._count += 1
        self.moves.append(move)
        self._played.append((start_s, move.start_node))
        self._clip_log.append((start_s, move.end_s, move.clip))
        move_id = int(self._move_of[move.clip])
        if self._run is None or self._run[0] != move_id:
            self._run = (move_id, start_s)
        if prev is None or move.start_node != prev.node:
            self._phrase = (start_s, quantile)
        self.fallbacks[kind] = self.fallbacks.get(kind, 0) + 1
        self._forget(now_s)
        return move

    def _retime(self, beat_s: float, now_s: float, *, beats_left: int | None = None) -> None:
        """Make the last move's closing key-pose land on ``beat_s`` (see the module notes).

        The move is replaced by a changed copy, never changed in place, so that a reader
        of :attr:`view` (the window's thread) sees either the old or the new one.
        """
        move = self.moves[-1]
        if beats_left is not None:
            move = replace(move, beats_left=beats_left)
            self.moves[-1] = move
        shown = move  # its map is what has been drawn up to the pivot
        pivot = max(now_s, move.start_s)
        if beat_s <= pivot + 1e-3:
            return
        c_now = move.clip_time(pivot)
        speed = (move.c1_s - c_now) / (beat_s - pivot)
        if not RETIME_MIN <= speed <= RETIME_MAX:
            # re-anchor: the key-pose of this clip whose speed is closest to 1
            clip_nodes = np.flatnonzero(self.graph.node_clip == move.clip)
            times = self.graph.node_time_s[clip_nodes]
            ahead = times > c_now + 1e-3
            if not ahead.any():
                return
            speeds = (times[ahead] - c_now) / (beat_s - pivot)
            j = int(np.argmin(np.abs(np.log(speeds))))
            if not RETIME_MIN <= speeds[j] <= RETIME_MAX:
                return
            move = replace(
                move,
                node=int(clip_nodes[ahead][j]),
                c1_s=float(times[ahead][j]),
                dwell1=self._dwell_at(int(clip_nodes[ahead][j])),
                kind=move.kind + "+reanchor",
            )
            self.fallbacks["reanchor"] = self.fallbacks.get("reanchor", 0) + 1
        v_now = max(0.0, shown.clip_speed(pivot)) if move.dwells else 0.0
        self.moves[-1] = replace(
            move,
            pivot_c=c_now,
            pivot_s=pivot,
            pivot_v=v_now,
            end_s=beat_s,
            before=shown if move.dwells and pivot > move.start_s else None,
        )

    def on_beat(
        self, beat_s: float, period_s: float, music_intensity: float | None, now_s: float
    ) -> Move | None:
        """A beat was published: land the playing move on it and commit the next one.

        Parameters
        ----------
        beat_s : float [s]
            The predicted beat (stream time).
        period_s : float [s]
            The beat period at publication.
        music_intensity : float or None
            Running music intensity (Eq. 21) now.
        now_s : float [s]
            Stream time now (what is being shown).

        Returns
        -------
        Move or None
            The move committed to start at ``beat_s``; None when the beat is a half-time
            move's middle beat or already past.
        """
        self.music_level = self._music_quantile(music_intensity)
        move = self._on_beat(beat_s, period_s, self.music_level, now_s)
        self._publish()
        return move

    def _on_beat(
        self, beat_s: float, period_s: float, quantile: float, now_s: float
    ) -> Move | None:
        if beat_s <= now_s:
            return None  # too late to land anything on it (after a stall)
        if not self.moves:
            return self._commit(beat_s, period_s, quantile, now_s)
        last = self.moves[-1]
        if last.kind == "rest":
            # sound again: the rest ends on this beat, and the dance plays on from its pose
            self.moves[-1] = replace(last, end_s=max(beat_s, last.start_s + 1e-3))
            return self._commit(self.moves[-1].end_s, period_s, quantile, now_s)
        if last.beats_left > 1 and last.end_s > beat_s + 0.5 * period_s:
            # the middle beat of a half-time move: keep its end one period later
            self._retime(beat_s + period_s, now_s, beats_left=last.beats_left - 1)
            return None
        if last.end_s < now_s:
            # the plan ran out (the first beat after idle steps, a late beat): the move
            # shown plays on to one of its clip's next key-poses, landed on the beat; if
            # none fits, start afresh at the beat
            self._retime(beat_s, now_s)
            if abs(self.moves[-1].end_s - beat_s) > 1e-9:
                return self._commit(beat_s, period_s, quantile, now_s)
        self._retime(beat_s, now_s)
        if abs(self.moves[-1].end_s - beat_s) > 1e-9:
            # the move cannot land on this beat (the grid moved under it: its start is too
            # close before the beat): land it on the next one instead, and commit then
            self._retime(beat_s + period_s, now_s)
            if abs(self.moves[-1].end_s - (beat_s + period_s)) <= 1e-9:
                self.fallbacks["next-beat"] = self.fallbacks.get("next-beat", 0) + 1
                return None
        return self._commit(self.moves[-1].end_s, period_s, quantile, now_s)

    def extend_idle(self, now_s: float, horizon_s: float, period_s: float = 0.5) -> list[Move]:
        """Keep the plan ``horizon_s`` ahead of ``now_s`` without beats (the idle fallback)."""
        out: list[Move] = []
        while self.plan_end_s < now_s + horizon_s:
            start = max(self.plan_end_s, now_s) if self.moves else now_s
            out.append(self._commit(start, period_s, 0.0, now_s, idle=True))
        if out:
            self._publish()
        return out

    @property
    def resting(self) -> bool:
        """Whether the dancer is resting (settled after the music stopped)."""
        return bool(self.moves) and self.moves[-1].kind == "rest"

    def settle(self, now_s: float, period_s: float, within_s: float | None = None) -> Move | None:
        """The music stopped: settle from ``now_s`` into a standing pose and wait there.

        The standing pose (feet and arms down, :meth:`_rest_poses`) most like the pose
        playing, reached by the seam's offset blend within a beat (at most :data:`REST_S`),
        or up to ``within_s`` where the poses are far apart; moves planned after ``now_s``
        are dropped. The rest lasts until
        the next :meth:`on_beat`, which plays on from it. While resting the dancer
        breathes and shifts its weight (:func:`offline.synthesis.ending.breathe`). Returns the
        rest move (None if already resting or nothing is planned).
        """
        if not self.moves or self.resting:
            return None
        start = now_s + SEAM_MARGIN_S
        while len(self.moves) > 1 and self.moves[-1].start_s >= start:
            self.moves.pop()
        prev = self.moves[-1]
        if prev.end_s > start:
            prev = replace(prev, cut_s=start, kind=prev.kind + "+cut")
            self.moves[-1] = prev
        rest_clip, rest_t, rest_node = self._rest
        k = int(np.argmax(self.graph.pose[prev.node, rest_node]))
        node, clip, c = int(rest_node[k]), int(rest_clip[k]), float(rest_t[k])
        move = Move(
            start_s=start,
            end_s=start + REST_HOLD_S,
            clip=clip,
            c0_s=c,
            c1_s=c,
            node=node,
            beats=1,
            kind="rest",
            committed_at_s=now_s,
            place=self._placement(prev, clip, c, start),
            index=self._count,
        )
        # the blend into the rest: C1 (the acceleration jump out of a fast move into a still
        # pose, fitted over 60 ms, is mostly capture noise and, carried over half a second,
        # flung the limbs), as long as it may be -- from a beat up to `within_s` -- until no
        # joint turns faster than SEAM_PEAK_DEG_S
        longest = max(REST_S, period_s if within_s is None else within_s)
        for after in np.linspace(min(REST_S, period_s), longest, 4):
            seam = self._plan_seam(prev, move, now_s, after_s=float(after))
            zero = (np.zeros_like(seam.rot_jump[2]), np.zeros_like(seam.root_jump[2]))
            seam = replace(
                seam,
                rot_jump=(seam.rot_jump[0], seam.rot_jump[1], zero[0]),
                root_jump=(seam.root_jump[0], seam.root_jump[1], zero[1]),
            )
            if _seam_peak_deg_s(seam) <= SEAM_PEAK_DEG_S:
                break
        move.seam = seam
        self._count += 1
        self.moves.append(move)
        self.fallbacks["rest"] = self.fallbacks.get("rest", 0) + 1
        self._publish()
        return move

    # ------------------------------------------------------------------ poses
    def _publish(self) -> None:
        """Publish the plan (:attr:`view`) and its facing correction (:attr:`front`).

        The correction of :func:`offline.synthesis.facing.steer_pivoted` (the offline
        path's, :func:`~offline.synthesis.facing.face_front`) is computed every
        :data:`FRONT_DT_S` from the last knot up to the end of the plan, on the heading and
        the standing foot the plan has there (seams aside); knots once made never change,
        so no frame already drawn changes. The first knot faces the first pose front.
        """
        view = tuple(self.moves)
        if self._body is not None and self._rest_heading is not None and view:
            first = not self._front_t.size
            t_last = view[0].start_s - FRONT_DT_S if first else float(self._front_t[-1])
            # up to the plan's end, but not through an hour's rest: FRONT_AHEAD_S into the
            # last move at most (later times hold the last knot's correction)
            end = min(view[-1].end_s, view[-1].start_s + FRONT_AHEAD_S)
            n = int(np.floor((end - t_last) / FRONT_DT_S)) + 1
            if n > 0:
                times = t_last + FRONT_DT_S * np.arange(1, n + 1)
                starts = np.array([m.start_s for m in view])
                which = np.maximum(np.searchsorted(starts, times, side="right") - 1, 0)
                roots = np.zeros((n, 3))
                rots = np.zeros((n, len(self.skeleton.names), 4))
                for i in np.unique(which).tolist():
                    sel = which == i
                    roots[sel], rots[sel] = self._poses_of(view[i], times[sel])
                pts = self._body.points(Motion(self.skeleton, 1.0 / FRONT_DT_S, roots, rots))
                piv = pivots(pts["l_ankle"], pts["r_ankle"])
                h = headings_rad(rots[:, 0], self._rest_heading)
                body_pts = np.stack(list(pts.values()), axis=1)
                before = body_pts[:1] if self._front_points is None else self._front_points[None]
                w = motion_weight(np.concatenate([before, body_pts]), FRONT_DT_S)[1:]
                self._front_points = body_pts[-1]
                if first:  # a start: the first pose faces front where it stands
                    c, tau = steer_pivoted(h, piv, FRONT_DT_S, weight=w)
                else:
                    c, tau = steer_pivoted(
                        h,
                        piv,
                        FRONT_DT_S,
                        c0_rad=float(self._front_c[-1]),
                        shift0_m=self._front_tau[-1],
                        pivot0_m=self._front_pivot,
                        weight=w,
                    )
                keep = max(0, FRONT_KEEP - n)
                self._front_t = np.concatenate([self._front_t[len(self._front_t) - keep :], times])
                self._front_c = np.concatenate([self._front_c[len(self._front_c) - keep :], c])
                self._front_tau = np.concatenate(
                    [self._front_tau[len(self._front_tau) - keep :], tau]
                )
                self._front_pivot = piv[-1]
                self.front = (self._front_t, self._front_c, self._front_tau)
        self.view = view

    def _pose_of(self, move: Move, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The placed pose of ``move`` at music time ``t_s``: root (3,) [m], rotations (J, 4)."""
        roots, rots = self._poses_of(move, np.array([t_s]))
        return roots[0], rots[0]

    def _poses_of(self, move: Move, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_pose_of` at many music times ``times_s`` (n,) at once: root positions
        (n, 3) [m], rotations (n, J, 4). One clip sample for all of them (the seams and the
        facing knots need a few dozen poses per beat)."""
        motion = self.db.clips[move.clip].motion
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        c = np.clip([move.clip_time(float(t)) for t in times], 0.0, motion.duration_s)
        many = motion.sample(np.asarray(c, dtype=np.float64).reshape(-1))
        yaw, oc, ow = move.place
        clip_root = many.root_positions
        roots = ow[None, :] + quat_apply(yaw[None, :], clip_root - oc[None, :])
        roots[:, _UP] = clip_root[:, _UP]
        rots = many.rotations.copy()
        rots[:, 0] = quat_mul(yaw[None, :], rots[:, 0])
        if move.kind == "rest":
            breathe(roots, rots, times - move.start_s, yaw, self._chest)
        return roots, rots

    def _plan_seam(
        self, prev: Move, move: Move, now_s: float, *, after_s: float | None = None
    ) -> Seam:
        """The offset blend from ``prev`` into ``move`` around ``move.start_s`` (see
        :data:`SEAM_S`): the jump of the poses either side, fitted over
        ``offline.synthesis.transitions.JUMP_FIT_S``, is shared by the two windows."""
        from offline.synthesis.transitions import JUMP_FIT_S

        s0 = move.start_s
        k = max(3, round(JUMP_FIT_S / SEAM_DT))
        ta = s0 + (np.arange(-k, 0) + 0.5) * SEAM_DT
        tb = s0 + (np.arange(k) + 0.5) * SEAM_DT
        root_a, rots_a = self._poses_of(prev, ta)
        root_b, rots_b = self._poses_of(move, tb)
        ref, xa, xb = seam_chart(rots_a, rots_b)
        # the outgoing half: not yet drawn, and inside the outgoing move (sample() blends a
        # seam into the move just before it only)
        before = float(np.clip(min(s0 - now_s - SEAM_MARGIN_S, s0 - prev.start_s), 0.0, SEAM_S))
        after = (
            float(min(SEAM_S, 0.6 * (move.end_s - move.start_s))) if after_s is None else after_s
        )
        share = before / (before + after) if before + after > 0 else 0.0
        return Seam(
            ref=ref,
            rot_jump=seam_jump(xa, xb, SEAM_DT),
            root_jump=seam_jump(root_a, root_b, SEAM_DT),
            before_s=before,
            after_s=after,
            share_before=share,
        )

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The planned pose at music time ``t_s``: root position (3,) [m], rotations (J, 4).

        The move playing at ``t_s``, with the offset blend of a seam it is inside: its own
        (after a jump into it) or the next move's (before a jump out of it). Before the first
        move, its first pose; None before anything is planned.
        """
        view = self.view  # one snapshot: the analysis thread may publish a new one
        if not view:
            return None
        t_s = max(t_s, view[0].start_s)  # before the first move: its first pose, held
        i = 0
        for k in range(len(view) - 1, -1, -1):
            if view[k].start_s <= t_s:
                i = k
                break
        move = view[i]
        root, rot = self._pose_of(move, t_s)
        seam = move.seam
        if seam is not None and 0.0 <= t_s - move.start_s < seam.after_s:
            root, rot = seam.apply(root, rot, t_s - move.start_s)
        if i + 1 < len(view):
            nxt = view[i + 1]
            if nxt.seam is not None and 0.0 < nxt.start_s - t_s <= nxt.seam.before_s:
                root, rot = nxt.seam.apply(root, rot, t_s - nxt.start_s)
        knots_t, knots_c, knots_tau = self.front
        if knots_t.size:
            c = float(np.interp(t_s, knots_t, knots_c))
            tau = np.array([np.interp(t_s, knots_t, knots_tau[:, k]) for k in range(3)])
            turn = yaw_quats(np.array(-c))
            root = quat_apply(turn, root) + tau
            rot = rot.copy()
            rot[0] = quat_mul(turn, rot[0])
        return root, rot

    def sample_motion(self, times_s: np.ndarray, fps: float) -> Motion:
        """The planned dance at ``times_s`` as a Motion (tests, offline rendering)."""
        roots, rots = [], []
        for t in np.asarray(times_s, dtype=np.float64):
            pose = self.sample(float(t))
            if pose is None:
                raise DanceError("nothing is planned yet")
            roots.append(pose[0])
            rots.append(pose[1])
        return Motion(self.skeleton, fps, np.array(roots), np.array(rots), name="stream")
