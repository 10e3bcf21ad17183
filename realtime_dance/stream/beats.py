"""Online beat tracking (§5.3, streaming): tempo, phase, and the next beat predicted ahead.

Two schedules, as in causal trackers (BTrack): every hop the onset envelope ``D(t)`` is
stored in a ring; every :data:`TEMPO_EVERY_S` the tempo is re-estimated from the last
:data:`WINDOW_S` of it with the offline estimator (:func:`offline.rhythm.estimate_tempo`:
the autocorrelation of §5.3 with its metrical score and prior), and once per beat the
next beat is *predicted* and published at least :data:`MIN_LEAD_S` (and at least half a
beat) before it happens, because the picker must plan the motion that lands a key-pose on
it. The CQT and the onset function see the audio :attr:`OnlineBeatTracker.latency_s` late,
so a beat cannot be detected in time, only foreseen.

The prediction is the paper's "local maximum around the estimated rhythm" turned
causal: for each candidate time ``c`` near ``last beat + period`` the envelope is read
one, two, ... :data:`COMB_BEATS` periods earlier (weights decaying by :data:`COMB_DECAY`
per period), and the candidate scores that sum less the penalty of the offline tracker,
``TIGHTNESS * log((c - last) / period)^2`` (:func:`offline.rhythm.track_beats_frames`).
With no previous beat (at the start, after a silence, after a tempo change) only the
comb decides, over one period from the earliest publishable time. Before each prediction
the last :data:`HINDSIGHT_BEATS` beats of the grid are re-placed by the offline tracker's
dynamic programme (:meth:`OnlineBeatTracker._hindsight`), and the newest one moves to where
that path puts it: a greedy prediction, each beat paying the continuity penalty against
the one before, cannot take back a phase error, while the path through eight beats pays
it once against the onsets of all of them. This is what lets the grid follow a player.

Stability rules, so that the grid neither wobbles nor flips: an estimate within 5% of the
current period nudges it (a quarter of the way); a different tempo is taken after
:data:`CHANGE_AFTER` more estimates for it than against it (a leaky count: an estimate of
another tempo, or of the current one, takes one off); a metrical relative (twice, half,
1.5x or 2/3 the period), which the estimator may prefer for a moment on a fill, only after
:data:`FLIP_AFTER` more for it than against it (8 s or more). Where the estimates disagree
about the metrical level (:data:`LEVEL_DOUBT`), the offline estimator is also run over the
whole long history (:meth:`OnlineBeatTracker._update_level`), and its level prevails. A
stretch of :data:`SILENCE_S` below :data:`SILENCE_LEVEL` stops the beats; they resume, re-anchored,
after :data:`RELOCK_S` of sound.

The phase has a judge (:meth:`OnlineBeatTracker._judge`): once per beat the grid is
compared with the grids a half (and, in swung time, a third) of a beat away, on the
pulse-train cross-correlation of the last bars (a quarter of a beat away too, where a loud
sixteenth took the first grid; swung beats scored with
:func:`offline.rhythm.swing_support`) and on the same over the last minute
(:func:`offline.rhythm.pulse_train_means`, the offline estimator's cross-correlation).
During the first :data:`FREE_S` of sound the grid follows the recent bars (a first grid is
published about two seconds after the sound starts and re-decided through the first bars,
where another grid has won them for :data:`FREE_EVIDENCE_S`, or at once where the music
has just grown: the band coming in); after that another grid is taken only on
:data:`JUDGE_AFTER` beats in a row of clear evidence (:data:`JUDGE_RATIO`) that the minute
agrees with, unless the music has just grown within the first :data:`RISE_UNTIL_S` of
sound (an intro longer than the free bars, whose minute is mostly the intro). So an
off-beat intro is left a few beats after the band comes in, and a syncopated passage
mid-song does not pull a grid that the song has confirmed.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from offline.dsp import maximum_filter1d
from offline.errors import ParameterError
from offline.rhythm import (
    BPM_MAX,
    BPM_MIN,
    TIGHTNESS,
    beat_salience,
    estimate_tempo,
    pulse_train_means,
    swing_support,
)

WINDOW_S: float = 8.0
"""Onset history the tempo is estimated from, and the swing measured on [s]."""
LONG_S: float = 60.0
"""Onset history the phase judge's long comb reads [s]."""
TEMPO_EVERY_S: float = 0.25
"""Interval between tempo estimates [s]."""
FIRST_TEMPO_EVERY_S: float = 0.1
"""Interval between tempo estimates while there is no tempo yet [s]: a first grid sooner."""
MIN_TEMPO_S: float = 1.5
"""Sound needed before the first tempo estimate [s]; until :data:`WINDOW_S` of it has been
heard the slowest tempo searched is the one of which two periods fit the history."""
MIN_LEAD_S: float = 0.25
"""A beat is published at least this long before it happens [s] (and at least half a beat)."""
COMB_BEATS: int = 8
"""Periods of history the phase comb reads."""
COMB_DECAY: float = 0.85
"""Weight ratio between successive periods of the comb."""
SEARCH: float = 0.2
"""Candidates for the next beat lie within this fraction of a period of the expected one."""
NUDGE: float = 0.25
"""Share of the way a close tempo estimate moves the current period."""
SAME_TEMPO: float = 0.05
"""Relative difference below which an estimate is the current tempo."""
CHANGE_AFTER: int = 4
"""Estimates for a new tempo, net of those against it, before it is taken (a leaky count)."""
FLIP_AFTER: int = 32
"""The same for a metrical relative of the current tempo (after the free bars)."""
SILENCE_LEVEL: float = 1e-4
"""Level below which a frame is silent: its largest CQT magnitude, or its largest magnitude
above C6 where that is louder (:class:`~realtime_dance.stream.analysis.StreamAnalyzer`;
a full-scale sine reads 0.5 in both)."""
SILENCE_S: float = 1.0
"""Silence that stops the beats [s]."""
FREE_S: float = 10.0
"""Sound after a (re-)anchor during which tempo and phase are re-decided freely [s]."""
JUDGE_OFFSETS: tuple[float, ...] = (0.5, 0.25, 0.75, 1.0 / 3.0, 2.0 / 3.0)
"""Grids the judge weighs against the current one [fractions of a beat later]; the thirds
only in swung time, where a grid may sit on the swung eighths, the halves and quarters
only in straight time (the quarters after :data:`FREE_S`, :data:`QUARTER_AFTER`)."""
JUDGE_LOCAL: float = 0.06
"""Each other grid is scored at its best within this fraction of a beat."""
SWING_VOTES: int = 8
"""Net tempo estimates that must find swung time (2 s of them) before the judge takes the
swing into account, and as many straight ones before it stops."""
FREE_DECAY: float = 0.55
"""Per-period weight ratio of the judge's comb during :data:`FREE_S`: the newest bars decide
(with 0.85, as after them, an off-beat intro was left 5 beats after the band came in; with
0.55, 3, and the mean F of the ten reference pieces went from 0.969 to 0.971)."""
FREE_RATIO: float = 1.2
"""During :data:`FREE_S`, another grid's comb must beat the current one's by this ratio..."""
FREE_EVIDENCE_S: float = 1.2
"""... on the beats in a row of at least this long (at most :data:`FREE_AFTER` beats) [s],
unless the music has just grown (:data:`RISE_RATIO`). Taken at once on one beat, as
before, a grid a loud off-beat figure had pulled off the beat for one comb moved the
right grid away: coconut_run2 (180 BPM) went off the beat 0.8 s after its tempo was found,
for 1.8 s; no_work_song_redfarn at 6.5 s for 4.4 s; ultimate_run's first grid was left
and retaken for 5 s (replaying the ten reference pieces' envelopes: mean trimmed F 0.976
-> 0.979, median lock-in 2.82 -> 2.42 s). The price is an off-beat intro that ends
without a rise: harp_harmony's lock-in 10.2 -> 14.8 s (F 0.960 -> 0.924)."""
FREE_AFTER: int = 3
"""Most beats in a row a free switch needs (see :data:`FREE_EVIDENCE_S`)."""
RISE_S: float = 2.0
"""The music has just grown when the mean onset envelope of the last :data:`RISE_S` ..."""
RISE_RATIO: float = 1.2
"""... is this many times that of the :data:`RISE_BEFORE_S` before (the band coming in
after an intro): then the newest bars decide on one beat. The synthetic off-beat intros
grow 1.5-2x at the band's entry."""
RISE_BEFORE_S: float = 4.0
RISE_UNTIL_S: float = 20.0
"""Sound [s] until which a rise (:data:`RISE_RATIO`) after the free bars lets the last bars
(weighted as in them, :data:`FREE_DECAY`) move the grid on :data:`JUDGE_AFTER` beats
without the minute's agreement: an off-beat intro longer than :data:`FREE_S`. Without it
the band's beats had to outweigh the intro in the minute's comparison: 15 s intros of
off-beat stabs at 90-150 BPM were held 29 beats to more than 48 after the band came in
(4 with it), harp_harmony's 14.8 s lock-in was 13.4 s; the ten reference pieces and the
other synthetic cases are unchanged (replaying their envelopes). Later in the song a
rise may be a loud syncopated passage: coconut_run2 (F 0.960) fell to 0.92 without the
limit, where its band comes back after a break at 18 s."""
JUDGE_RATIO: float = 1.15
"""After :data:`FREE_S`, another grid's comb must beat the current one's by this ratio..."""
JUDGE_AFTER: int = 2
"""...on this many beats in a row, and lead the comb over :data:`LONG_S` too."""
QUARTER_AFTER: int = 4
"""The same for the grids a quarter of a beat away (:data:`JUDGE_OFFSETS`), which are not
weighed during :data:`FREE_S`. A grid that the first comb put on a loud sixteenth (the
snare of a dembow groove, on the "a" before the kick) was never left: the half-beat grid
misses the kicks too, and the hindsight may move a beat only 0.2 of a period
(:data:`SEARCH`). On synthetic dembow at 95 and 100 BPM (40 s, six seeds each at 22.05
and 44.1 kHz), F after 20 s: 16 of 24 stayed a sixteenth early (mean 0.37), now 0.98-0.99
on all 24. With 2 beats, as for the half-beat grid, and in the free bars too, the four real
recordings went
0.704 -> 0.684 against the offline tracker (a grid a quarter beat off for 6 s of Let's Go
Fishin', Vibe Ace's first bars re-decided five times); with 4 beats and not in the free
bars they are unchanged, as are the ten reference pieces and every synthetic case."""
AGREE_ESTIMATES: int = 64
"""Tempo estimates kept for :attr:`OnlineBeatTracker.recent_periods` (16 s of them)."""
LOCAL_PERIOD: float = 0.06
"""The next beat is also searched at local periods within this fraction of the tempo's
(:meth:`OnlineBeatTracker._predict`)..."""
LOCAL_STEPS: int = 13
"""... in this many steps (odd: the middle one is the tempo's period), ..."""
LOCAL_MARGIN: float = 0.2
"""... and a local period is taken only where it scores this much more than the tempo's
[units of the salience's standard deviation]. Measured on drum grooves whose tempo wanders
+-3 % over 20 s at 96 and 128 BPM: online F 0.40-0.54 -> 0.87-1.00; the ten reference
pieces and the other synthetic cases unchanged. Without the margin a steady recording's
small leanings walked the grid: Let's Go Fishin' (177 BPM) drifted 0.1 s early over 20 s
(agreement with the offline tracker 0.755 -> 0.587); with it 0.755. Not reached: a wander of
+-6 % over 15 s (F 0.2-0.35: the tempo estimate lags by more than the local periods
reach). Tried and not kept: the local period nudging the tempo (the reference pieces' mean
F -0.004 to -0.014), its continuity term a quarter as strong (-0.08: a syncopation pulled
the grid), twice or four times as strong (the wander at 0.71-1.00, 0.54-0.63)."""
LEVEL_EVERY_S: float = 4.0
"""Interval between estimates of the metrical level over the long history [s]
(:meth:`OnlineBeatTracker._update_level`)..."""
LEVEL_MIN_S: float = 16.0
"""... once this much sound has been heard [s], over at most :data:`LONG_S` of it; ..."""
LEVEL_AFTER: int = 2
"""... a metrical relative of the current tempo that they read is taken after this many
more of them for it than against it (a leaky count)."""
LEVEL_DOUBT: float = 0.2
"""They are made while at least this share of the recent tempo estimates
(:attr:`OnlineBeatTracker.recent_periods`) read a metrical relative of the current tempo,
or the last of them did."""
HINDSIGHT_BEATS: int = 8
"""Beats of the grid the offline tracker's path re-places before each prediction
(:meth:`OnlineBeatTracker._hindsight`). Measured (ten reference pieces, mean online F):
5 beats 0.980, 8 0.985, 12 0.986; the jitter and +-3 % wander cases the same at 8 and 12.
Tried and not kept: half the offset (0.983, drum grooves on random tempo curves 0.99 ->
0.95), an offset taken only where the path scores 0.5 more than with the beat left where
it is (harp_harmony 0.957 -> 0.935), offsets of a frame or less ignored (0.935 again);
the local periods (:data:`LOCAL_PERIOD`) are still needed: without them a wander of +-6 %
over 15 s went 0.31-0.55 -> 0.12-0.27 (measured before the new grid after a tempo change)."""
RELOCK_S: float = 1.5
"""Sound after a silence before beats resume [s]."""
QUIET_PERIODS: float = 1.5
"""Periods of envelope before a beat that must hold an onset for it to be published."""
QUIET_RATIO: float = 0.05
"""...an onset being at least this share of the typical beat's strongest onset (the median
over the last :data:`PEAK_BEATS` beats); below it the beat is kept on the grid but not
published. The envelope is log-compressed (Eq. 17), so 0.05 is far below a quiet verse
after a loud chorus."""
QUIET_DB: float = 30.0
"""...and the sound either this far below the typical beat's loudest frame [dB]..."""
FALL_DB: float = 3.0
"""...or fading: the beat's loudest frame this far below the previous beat's, two beats in
a row [dB]. A breakdown of pads has few onsets but holds its level after the drums stop;
the last chord rings out."""
PEAK_BEATS: int = 64
"""Beats whose strongest onsets make the typical one (:data:`QUIET_RATIO`)."""


@dataclass(frozen=True)
class Beat:
    """A predicted beat.

    Attributes
    ----------
    t_s : float [s]
        When the beat happens (stream time: samples / sample rate).
    emitted_at_s : float [s]
        Stream time at which it was published.
    period_s : float [s]
        The beat period at publication: the local period the beat was found at
        (:data:`LOCAL_PERIOD`), the tempo's where none was taken or the grid is new. The
        picker plans the beats after it with this; on a tempo that wanders it is the
        better guess (the README's demo song wandering +-3 %: the drawn dance's alignment
        0.90 / 0.85 with the tempo's period, 0.92 / 0.89 with this).
    index : int
        Count of beats published since :meth:`OnlineBeatTracker.reset`.
    reanchored : bool
        Whether it starts a new grid (no previous beat to follow).
    """

    t_s: float
    emitted_at_s: float
    period_s: float
    index: int
    reanchored: bool

    @property
    def bpm(self) -> float:
        """Tempo [beats / min]."""
        return 60.0 / self.period_s


_RELATIVE_LOGS = np.log([2.0, 1.5, 4.0 / 3.0])


def _relatives(ratios: np.ndarray) -> np.ndarray:
    """Whether each ratio of two periods is a metrical relative (x2, x3/2, x4/3 and
    inverses) within 6%."""
    r = np.abs(np.log(np.asarray(ratios, dtype=np.float64)))
    return np.min(np.abs(r[..., None] - _RELATIVE_LOGS), axis=-1) < 0.06


def _relative(ratio: float) -> bool:
    """:func:`_relatives` of one ratio."""
    return bool(_relatives(np.asarray(ratio)))


class OnlineBeatTracker:
    """Tempo and predicted beats from an onset envelope, one value per hop.

    Parameters
    ----------
    fps : float > 0 [frames / s]
        Envelope rate (the CQT's frames per second).
    latency_s : float >= 0 [s]
        How long after its centre a frame's envelope value is known (CQT half window plus
        the one-hop lag of Eq. 17): stream time "now" is ``frame / fps + latency_s``.
    bpm_min, bpm_max : float [beats / min]
    """

    def __init__(
        self,
        fps: float,
        *,
        latency_s: float = 0.0,
        bpm_min: float = BPM_MIN,
        bpm_max: float = BPM_MAX,
    ) -> None:
        if fps <= 0 or latency_s < 0:
            raise ParameterError(f"fps={fps} must be positive and latency_s={latency_s} >= 0")
        self.fps = float(fps)
        self.latency_s = float(latency_s)
        self.bpm_min = float(bpm_min)
        self.bpm_max = float(bpm_max)
        self._w = round(LONG_S * fps)
        self._short = round(WINDOW_S * fps)
        self._store = np.zeros(2 * self._w, dtype=np.float64)
        self._tempo_every = max(1, round(TEMPO_EVERY_S * fps))
        self._first_every = max(1, round(FIRST_TEMPO_EVERY_S * fps))
        self._min_tempo = round(MIN_TEMPO_S * fps)
        self._silence = round(SILENCE_S * fps)
        self._relock = round(RELOCK_S * fps)
        self._level_every = max(1, round(LEVEL_EVERY_S * fps))
        self._level_min = round(LEVEL_MIN_S * fps)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: no tempo, no beats."""
        self._store[:] = 0.0
        self.n_frames = 0
        self.period: float | None = None  # [frames]
        self._cand: float | None = None
        self._cand_count = 0
        self.last_beat: float | None = None  # [frames]
        self.next_beat: float | None = None  # [frames], published, not yet reached
        self._grid: deque[float] = deque(maxlen=HINDSIGHT_BEATS)  # [frames] the last beats
        self.hindsight_frames = 0.0  # total |correction| [frames]
        self._new_grid = False  # a new tempo was taken: start a new grid at the next beat
        self._quiet = 0
        self._active = 0  # frames of sound since the last silence
        # the last tempo estimates [frames], for realtime_dance.stream.analysis.Steadiness
        self.recent_periods: deque[float] = deque(maxlen=AGREE_ESTIMATES)
        self.n_beats = 0
        self.tempo_estimates = 0
        self.phase_switches = 0
        self._votes = np.zeros(len(JUDGE_OFFSETS), dtype=np.int64)  # beats in a row won
        self._offsets = np.asarray(JUDGE_OFFSETS, dtype=np.float64)
        # the grids weighed in straight time: the halves and quarters of a beat
        self._straight = np.isclose((4.0 * self._offsets) % 1.0, 0.0)
        self._quarter = self._straight & ~np.isclose((2.0 * self._offsets) % 1.0, 0.0)
        self._anchor_active = 0  # self._active at the last re-anchor
        self.swing: float | None = None  # the swing fraction, once sustained (SWING_VOTES)
        self._swing_votes = 0
        self._peaks = np.zeros(PEAK_BEATS, dtype=np.float64)  # ring of beats' strongest onsets
        self._n_peaks = 0
        self._levels = np.zeros(PEAK_BEATS, dtype=np.float64)  # ring of beats' loudest frames
        self._beat_level = 0.0  # loudest frame since the last beat was planned
        self._last_level = 0.0  # the same for the beat before
        self._falls = 0  # beats in a row whose loudest frame fell by FALL_DB
        self.quiet_beats = 0  # beats kept on the grid but not published (no onsets)
        self.late_beats = 0  # of those, published later: the music came back in time
        # a quiet beat: when [frames], when planned [frames], whether it starts a grid
        self._held: tuple[float, float, bool] | None = None
        self.skipped_beats = 0  # beats on the grid too close to publish in time
        self.local_period: float | None = None  # [frames] of the last prediction's comb
        self.long_period: float | None = None  # [frames] the last estimate over LONG_S
        self._level_cand: float | None = None  # [frames] a relative the long estimates read
        self._level_count = 0
        self.level_changes = 0

    # -- envelope history -------------------------------------------------------------
    def _history(self, n: int) -> np.ndarray:
        """The last ``n`` envelope values (``n <= window``), oldest first, as a view."""
        end = self.n_frames % self._w
        start = end + self._w - n
        return self._store[start : end + self._w]

    def envelope_history(self, n: int) -> np.ndarray:
        """The last ``n`` envelope values (``n`` at most :data:`LONG_S` of them), oldest
        first, as a read-only view."""
        view = self._history(n)
        view.flags.writeable = False
        return view

    @property
    def now_frames(self) -> float:
        """Stream time now, in frames: the newest frame plus the latency."""
        return self.n_frames - 1 + self.latency_s * self.fps

    @property
    def tempo_bpm(self) -> float | None:
        """Current tempo [beats / min], or None before the first estimate."""
        return None if self.period is None else 60.0 * self.fps / self.period

    # -- the two schedules -------------------------------------------------------------
    def push(self, d: float, level: float = 1.0) -> Beat | None:
        """Add envelope value ``D(t)`` of the next frame and its level; maybe publish a beat.

        Parameters
        ----------
        d : float >= 0
            :class:`~realtime_dance.stream.onset.OnlineOnset` output.
        level : float >= 0
            The frame's level (:data:`SILENCE_LEVEL`): silence detection, and how loud
            each beat is (:meth:`_quiet_grid`).

        Returns
        -------
        Beat or None
        """
        i = self.n_frames % self._w
        self._store[i] = d
        self._store[i + self._w] = d
        self.n_frames += 1
        if level < SILENCE_LEVEL:
            self._quiet += 1
            if self._quiet >= self._silence:
                # a silence: the beats stop, and the grid is re-anchored when sound returns
                self._active = 0
                self.last_beat = None
                self.next_beat, self._held = None, None
                self.recent_periods.clear()
                self.long_period, self._level_cand, self._level_count = None, None, 0
                return None
        else:
            self._quiet = 0
        self._beat_level = max(self._beat_level, level)
        if self._active == 0 and level < SILENCE_LEVEL:
            return None  # nothing heard yet
        self._active += 1  # frames since the sound (re)started, short gaps included
        every = self._tempo_every if self.period is not None else self._first_every
        if self._active >= self._min_tempo and self._active % every == 0:
            self._update_tempo()
        if (
            self.period is not None
            and self._active >= self._level_min
            and self._active % self._level_every == 0
            and self._in_doubt()
        ):
            self._update_level()
        if self.period is None or self._active < min(self._relock, self._min_tempo):
            return None
        return self._maybe_publish()

    @property
    def active_frames(self) -> int:
        """Frames of sound since the stream (re)started after a silence (0 in a silence)."""
        return self._active

    @property
    def free(self) -> bool:
        """Whether tempo and phase are still re-decided freely (the first bars of sound)."""
        return self._active - self._anchor_active < FREE_S * self.fps

    def _update_tempo(self) -> None:
        n = min(self._short, self._active, self.n_frames)
        # two periods of the slowest tempo must fit the history: [frames/s] * 60 / [frames]
        bpm_min = max(self.bpm_min, 2.0 * 60.0 * self.fps / n)
        if bpm_min >= self.bpm_max:
            return
        try:
            estimate = estimate_tempo(
                self._history(n), fps=self.fps, bpm_min=bpm_min, bpm_max=self.bpm_max
            )
        except ParameterError:  # no onsets in the window yet
            return
        est = estimate.period_frames
        self.tempo_estimates += 1
        self.recent_periods.append(float(est))
        step = 1 if estimate.swing is not None else -1
        self._swing_votes = min(2 * SWING_VOTES, max(0, self._swing_votes + step))
        if self._swing_votes >= SWING_VOTES:
            self.swing = estimate.swing if estimate.swing is not None else self.swing
        elif self._swing_votes == 0:
            self.swing = None
        if self.period is None:
            if self._cand is not None and abs(np.log(est / self._cand)) < SAME_TEMPO:
                self._cand_count += 1
            else:
                self._cand, self._cand_count = est, 1
            if self._cand_count >= 2:  # the first bars may still re-decide it (:attr:`free`)
                self.period, self._cand, self._cand_count = est, None, 0
            return
        ratio = est / self.period
        if abs(np.log(ratio)) < SAME_TEMPO:
            self.period += NUDGE * (est - self.period)
            if self._cand_count > 1:
                self._cand_count -= 1  # leaky: one estimate of the old tempo does not start over
            else:
                self._cand, self._cand_count = None, 0
            return
        if self._cand is not None and abs(np.log(est / self._cand)) < SAME_TEMPO:
            self._cand_count += 1
        elif self._cand_count > 1:
            self._cand_count -= 1  # a leaky count: one stray estimate does not start over
        else:
            self._cand, self._cand_count = est, 1
        # in the first bars a metrical relative is just another tempo: more music decides
        relative = _relative(ratio) and not self.free
        if relative and self.long_period is not None:
            if abs(np.log(est / self.long_period)) >= SAME_TEMPO:
                return  # the minute reads another level (:meth:`_update_level` decides)
        needed = FLIP_AFTER if relative else CHANGE_AFTER
        if self._cand_count >= needed:
            if abs(np.log(est / self.period)) > SEARCH / 2:
                # a new tempo, not a metrical relative: the old grid's phase says little
                self._new_grid = not _relative(ratio)
                self._grid.clear()
            self.period, self._cand, self._cand_count = est, None, 0
            self._votes[:] = 0

    def _in_doubt(self) -> bool:
        """Whether the metrical level is in question (:data:`LEVEL_DOUBT`)."""
        assert self.period is not None
        if self._level_count > 0 or (
            self.long_period is not None
            and abs(np.log(self.long_period / self.period)) >= SAME_TEMPO
        ):
            return True
        p = np.asarray(self.recent_periods, dtype=np.float64)
        if p.size == 0:
            return False
        return bool(np.mean(_relatives(p / self.period)) >= LEVEL_DOUBT)

    def _update_level(self) -> None:
        """The metrical level of the last :data:`LONG_S`, as the offline tracker reads it.

        :func:`offline.rhythm.estimate_tempo` over the long history: an 8 s window reads a
        fast groove (rock at 160-190 BPM) at its half tempo in a third to a half of its
        estimates, and the 60 s window in about one in ten. A metrical relative of the
        current tempo (:func:`_relative`) read :data:`LEVEL_AFTER` more times than the
        current one is taken; while the last long estimate reads the current level, the
        short estimates cannot flip it (:meth:`_update_tempo`). A long estimate of
        another tempo altogether (the minute holds a tempo change) has no say.
        """
        assert self.period is not None
        n = min(self._w, self._active, self.n_frames)
        try:
            estimate = estimate_tempo(
                self._history(n), fps=self.fps, bpm_min=self.bpm_min, bpm_max=self.bpm_max
            )
        except ParameterError:
            return
        est = estimate.period_frames
        ratio = est / self.period
        if abs(np.log(ratio)) < SAME_TEMPO:
            self.long_period = est
            self._level_count = max(0, self._level_count - 1)
            return
        if not _relative(ratio):
            self.long_period = None
            return
        self.long_period = est
        if self._level_cand is not None and abs(np.log(est / self._level_cand)) < SAME_TEMPO:
            self._level_count += 1
        elif self._level_count > 1:
            self._level_count -= 1
        else:
            self._level_cand, self._level_count = est, 1
        if self._level_count >= LEVEL_AFTER:
            self.period, self._level_cand, self._level_count = est, None, 0
            self._cand, self._cand_count = None, 0
            self._votes[:] = 0
            self.level_changes += 1
            self._grid.clear()

    def _lead_frames(self, period: float) -> float:
        # publish early enough that the whole search window is still ahead by the lead
        return max(0.5 * period, MIN_LEAD_S * self.fps) + SEARCH * period

    def _maybe_publish(self) -> Beat | None:
        assert self.period is not None
        now = self.now_frames
        if self.next_beat is not None:
            if now < self.next_beat:
                return self._release_held(now)
            self.last_beat, self.next_beat = self.next_beat, None
            self._held = None
            self._grid.append(self.last_beat)
        if self._new_grid and self.next_beat is None:
            self.last_beat, self._new_grid = None, False  # a new grid from the next beat
        period = self.period
        lead = self._lead_frames(period)
        earliest = now + MIN_LEAD_S * self.fps
        if self.last_beat is not None and self.last_beat + 1.5 * period < earliest:
            self.last_beat = None  # lost (a stall, a tempo change): start a new grid
        if self.last_beat is not None and now < self.last_beat + period - lead:
            return None  # not yet time to plan the next beat
        x, first = self._envelope(period)
        if self.last_beat is not None:
            corr, newest = self._hindsight(x, first, period)
            if corr:
                # the newest heard beat and every one placed after it move with it
                for i in range(newest, len(self._grid)):
                    self._grid[i] += corr
                self.last_beat += corr
                self.hindsight_frames += abs(corr)
            expected = self.last_beat + period
            shift = self._judge(x, first, expected, period)
            if shift:
                # another grid has carried the onsets: move there
                self.last_beat += shift * period
                expected = self.last_beat + period
                self._grid.clear()
                self._grid.append(self.last_beat)
            if expected < earliest:
                # too close to publish in time (the period has just shortened: a faster
                # tempo taken between two beats): skip it rather than move the grid late
                skip = float(np.ceil((earliest - expected) / period))
                self.last_beat += skip * period
                expected += skip * period
                self.skipped_beats += int(skip)
            lo, hi = expected - SEARCH * period, expected + SEARCH * period
        else:
            self._grid.clear()
            lo, hi = earliest, earliest + period
            self._anchor_active = self._active
            self._votes[:] = 0
        lo = max(lo, earliest)
        hi = max(hi, lo + 1.0)
        beat = self._predict(x, first, lo, hi, period)
        reanchored = self.last_beat is None
        self.next_beat = beat
        self._held = None
        if self._quiet_grid(period):
            self.quiet_beats += 1
            self._held = (beat, now, reanchored)
            return None
        return self._publish(beat, now, period, reanchored)

    def _publish(self, beat: float, now: float, period: float, reanchored: bool) -> Beat:
        self.n_beats += 1
        return Beat(
            beat / self.fps,
            now / self.fps,
            (self.local_period if self.local_period is not None and not reanchored else period)
            / self.fps,
            self.n_beats - 1,
            reanchored,
        )

    def _release_held(self, now: float) -> Beat | None:
        """A quiet beat (:meth:`_quiet_grid`) published late, where the music came back.

        A stop-time break (the band silent for half a second, then back on the beat) has
        the beat after it planned in the silence; it is held, and published as soon as an
        onset is heard (:data:`QUIET_RATIO` of the typical beat's) while it is still
        :data:`MIN_LEAD_S` and half a beat ahead, as every beat is published. Without it
        the dancer missed the band's return (coconut_run2 at 16.33 s).
        """
        if self._held is None or self.period is None:
            return None
        beat, planned, reanchored = self._held
        if now > beat - max(0.5 * self.period, MIN_LEAD_S * self.fps):
            self._held = None  # too late to publish: it stays a quiet beat
            return None
        if not self._onsets_in(round(now - planned) + 1):
            return None
        self._held = None
        self.late_beats += 1
        return self._publish(beat, now, self.period, reanchored)

    def _onsets_in(self, n: int) -> bool:
        """Whether the last ``n`` frames hold an onset of at least :data:`QUIET_RATIO` of the
        typical beat's strongest (the median over the last :data:`PEAK_BEATS` beats)."""
        have = min(self._active, self.n_frames)
        m = min(self._n_peaks, PEAK_BEATS)
        typical = float(np.median(self._peaks[:m]))
        return float(self._history(max(1, min(have, n))).max()) >= QUIET_RATIO * typical

    def _quiet_grid(self, period: float) -> bool:
        """Whether the music has no onsets left to carry the next beat.

        The strongest onset of the last :data:`QUIET_PERIODS` periods against the
        typical beat's (the median of the last :data:`PEAK_BEATS` beats' strongest
        onsets, one period each): under :data:`QUIET_RATIO` of it, with the sound fading
        (:data:`FALL_DB` two beats in a row) or far below the typical beat's
        (:data:`QUIET_DB`), the next beat is not published. The grid is kept, so a beat
        carried by onsets again continues it. This is the end of a song: the last chord
        rings on, far above the silence that stops the beats (:data:`SILENCE_LEVEL`), for
        two to eight beats in which there is nothing to dance to; the offline tracker
        trims its beats to the onsets in the same way
        (:func:`offline.rhythm.track_beats_frames`). A breakdown of pads has as few
        onsets but holds its level, and keeps its beats. A beat held so is still published
        if the music comes back while it is far enough ahead (:meth:`_release_held`).

        Measured on the ten reference pieces: the beats published after the last
        annotated one went from 3-7 to 1-5 per piece (several pieces end on a hit a beat
        after it), the mean online F from 0.971 to 0.976; no beat inside the music was
        lost but three in a stop-time break (0.5 s at -94 dB) of ``coconut_run2``.
        Inside the music the onset ratio stays above 0.027; after the last beat it falls
        under 0.02 two to five beats on.
        """
        have = min(self._active, self.n_frames)
        one = self._history(max(1, min(have, round(period))))
        loud, before = self._beat_level, self._last_level
        self._beat_level, self._last_level = 0.0, loud
        i = self._n_peaks % PEAK_BEATS
        self._peaks[i], self._levels[i] = one.max(), loud
        self._n_peaks += 1
        self._falls = self._falls + 1 if loud < before * 10.0 ** (-FALL_DB / 20.0) else 0
        if self._onsets_in(round(QUIET_PERIODS * period)):
            return False
        m = min(self._n_peaks, PEAK_BEATS)
        quiet = float(np.median(self._levels[:m])) * 10.0 ** (-QUIET_DB / 20.0)
        return self._falls >= 2 or loud < quiet

    def _envelope(self, period: float) -> tuple[np.ndarray, int]:
        """The history as the offline tracker sees it, and its first frame.

        :func:`offline.rhythm.beat_salience` (less its local mean, smoothed, unit
        deviation) of the last :data:`LONG_S`; in swung time (the tempo estimates'
        :attr:`swing`, sustained) each beat candidate also collects its swung eighth
        (:func:`offline.rhythm.swing_support`), which is what keeps the grid off the
        eighths when they are the louder onsets.
        """
        n = min(self._w, self._active, self.n_frames)
        x = beat_salience(self._history(n), fps=self.fps)
        first = self.n_frames - n
        return swing_support(x, period, self.swing), first

    def _comb(
        self,
        x: np.ndarray,
        first: int,
        cands: np.ndarray,
        period: float | np.ndarray,
        *,
        decay: float = COMB_DECAY,
    ) -> np.ndarray:
        """Mean of ``x`` one, two, ... :data:`COMB_BEATS` periods before each candidate.

        The pulse-train cross-correlation of §5.3 read backwards from a future beat,
        weights decaying by ``decay`` per period: the recent bars decide.
        """
        n = x.size
        k = np.arange(1, COMB_BEATS + 1, dtype=np.float64)
        pos = cands[:, None] - k[None, :] * np.reshape(period, (-1, 1)) - first
        ok = (pos >= 0) & (pos <= n - 1)
        w = np.where(ok, decay ** (k - 1)[None, :], 0.0)
        vals = np.interp(pos, np.arange(n, dtype=np.float64), x)
        total = w.sum(axis=1)
        return np.where(total > 0, (w * vals).sum(axis=1) / np.maximum(total, 1e-12), 0.0)

    def _judge(self, x: np.ndarray, first: int, expected: float, period: float) -> float:
        """Whether to move the grid, and by how much [fraction of a beat, 0 to stay].

        The short comb of :meth:`_comb` (the last bars) at the expected beat (best within
        +-:data:`SEARCH`) against the same at the grids :data:`JUDGE_OFFSETS` later (best
        within +-:data:`JUDGE_LOCAL`; the thirds only in swung time, the quarters only
        after the free bars and on :data:`QUARTER_AFTER` beats), and the long comb:
        :func:`offline.rhythm.pulse_train_means` over all of :data:`LONG_S` at each
        grid, every beat alike. While :attr:`free` the best grid wins the short comb
        (its newest beats weighted more, :data:`FREE_DECAY`) by :data:`FREE_RATIO` on the
        beats in a row of :data:`FREE_EVIDENCE_S` (at most :data:`FREE_AFTER`), or on one
        beat when the music has just grown (:meth:`_risen`); later another grid must win it by
        :data:`JUDGE_RATIO` on :data:`JUDGE_AFTER` beats in a row *and* lead the long
        comb, except where the music has just grown before :data:`RISE_UNTIL_S`. The long
        comb is what tells an off-beat intro (little history, soon outweighed by the
        band) from a syncopated passage mid-song (a minute of history that the grid has
        collected). Measured while building it on the ten
        reference pieces (replaying their envelopes, before the free bars' decay):
        weighting the long comb's beats by 0.98 or 0.995 per beat instead of alike let
        a 14 s off-beat passage of ``ultimate_run`` pull the grid off (mean F 0.933,
        0.962 against 0.966); 30 s instead of 60 s, 0.947.
        """
        offs = np.concatenate([[0.0], self._offsets])
        width = np.where(offs == 0.0, SEARCH, JUDGE_LOCAL)
        local = np.linspace(-1.0, 1.0, 9)[None, :] * width[:, None] * period
        cands = (expected + offs[:, None] * period + local).reshape(-1)
        free = self.free
        # the band coming in after an intro longer than the free bars: the minute is
        # mostly the intro, so the newest bars decide and need not win it too
        intro = not free and self._active < RISE_UNTIL_S * self.fps and self._risen()
        decay = FREE_DECAY if free or intro else COMB_DECAY
        comb = self._comb(x, first, cands, period, decay=decay)
        comb = comb.reshape(offs.size, -1).max(axis=1)
        # the same comparison over the whole long history, the grids exactly where they are:
        # the offline estimator's pulse-train cross-correlation at these phases
        xm = maximum_filter1d(x, size=5, mode="nearest")  # +-2 frames: 130 BPM is 46 frames
        phases = ((expected + offs * period - first) % period)[None, :]
        long = pulse_train_means(xm, np.array([period]), phases)[0]
        ours = max(float(comb[0]), 1e-9)
        ratio = comb[1:] / ours
        if self.swing is None:
            ratio = np.where(self._straight, ratio, 0.0)
        if free:
            ratio = np.where(self._quarter, 0.0, ratio)
        best = int(np.argmax(ratio))
        needed_ratio = FREE_RATIO if free else JUDGE_RATIO
        won = ratio > needed_ratio
        self._votes = np.where(won, self._votes + 1, 0)
        if not won[best]:
            return 0.0
        if free:
            need = min(FREE_AFTER, int(np.ceil(FREE_EVIDENCE_S * self.fps / period)))
            take = bool(self._votes[best] >= need or self._risen())
        else:
            after = QUARTER_AFTER if self._quarter[best] else JUDGE_AFTER
            take = bool(self._votes[best] >= after and (intro or long[1 + best] > long[0]))
        if take:
            shift = float(self._offsets[best])
            self._votes[:] = 0
            self.phase_switches += 1
            return shift
        return 0.0

    def _hindsight(self, x: np.ndarray, first: int, period: float) -> tuple[float, int]:
        """Where the offline tracker's path through the last beats puts the newest one.

        The dynamic programme of :func:`offline.rhythm.track_beats_frames` (the salience
        at each beat less ``TIGHTNESS * log(interval / P)^2``) over the last
        :data:`HINDSIGHT_BEATS` beats of the grid, each beat free to move within
        +-:data:`SEARCH` of where it was placed: the offset [frames] of the newest beat
        whose whole window has been heard (at fast tempi the one before the last), and
        its index in the grid: it and every beat placed after it move by that offset.

        The greedy prediction (:meth:`_predict`) weighs the continuity penalty of one
        interval against the comb's gain, so a phase error of a tenth of a beat or more,
        which costs ``TIGHTNESS * log(0.9)^2 = 4.4`` to take back, stays; here it is paid
        once against the salience of eight beats, as in the offline tracker. Measured
        (mean online F): the ten reference pieces 0.980 -> 0.985 (harp_harmony 0.935 ->
        0.957, tttheme2 0.968 -> 1.000), drum grooves on random tempo curves ("jitter",
        knots 1.5 s apart, 2 % spread) 0.772 -> 0.988; the four real recordings against
        the offline tracker's beats: Let's Go Fishin' 0.755 -> 0.945, Sugar Plum Fairy
        0.550 -> 0.713, Brahms 0.278 -> 0.294, Vibe Ace 0.950. Two details matter: a gap
        of several periods (a skipped beat) is priced against that many periods, and the
        grid is forgotten when the tempo changes by more than a tenth.
        """
        if len(self._grid) < 3:
            return 0.0, 0
        g = np.asarray(self._grid, dtype=np.float64)
        r = SEARCH * period
        heard = np.flatnonzero((g - r >= first) & (g + r <= first + x.size - 1))
        seen = g[heard]
        if seen.size < 3:
            return 0.0, 0
        d = np.arange(-r, r + 0.25, 0.5)
        emit = np.interp(seen[:, None] + d[None, :] - first, np.arange(x.size, dtype=np.float64), x)
        step = d[None, :] - d[:, None]  # (previous offset, current offset)
        score = emit[0]
        for k in range(1, seen.size):
            gap = seen[k] - seen[k - 1]
            beats = max(1.0, float(np.round(gap / period)))  # a skipped beat between them
            cost = TIGHTNESS * np.log(np.maximum(gap + step, 1e-9) / (beats * period)) ** 2
            score = emit[k] + np.max(score[:, None] - cost, axis=0)
        best = int(np.argmax(score))
        if best in (0, d.size - 1):
            # the path would go further than it may: the grid is off by more than SEARCH
            # (a passage of off-beat stabs pulls it to the edge), not for this to mend
            return 0.0, 0
        return float(d[best]), int(heard[-1])

    def _risen(self) -> bool:
        """Whether the music has just grown (:data:`RISE_RATIO`): new instruments came in."""
        k, b = round(RISE_S * self.fps), round(RISE_BEFORE_S * self.fps)
        n = min(k + b, self._active, self.n_frames)
        if n < 2 * k:
            return False
        h = self._history(n)
        return float(h[-k:].mean()) >= RISE_RATIO * max(float(h[:-k].mean()), 1e-9)

    def _predict(self, x: np.ndarray, first: int, lo: float, hi: float, period: float) -> float:
        """The best next beat in ``[lo, hi]`` frames from the comb and the continuity penalty.

        Following a grid, each candidate is also read at local periods within
        :data:`LOCAL_PERIOD` of the tempo's: the comb at ``c - k P'`` and the continuity
        term ``TIGHTNESS * (log((c - last) / P')^2 + log(P' / P)^2)``. A player's tempo
        wanders by a few percent over seconds, and the tempo estimate (the last
        :data:`WINDOW_S`) follows it seconds late; read at that period, the comb's eight
        beats smear over several frames, the continuity term alone places the beat, and
        the grid slides off the music.
        """
        cands = np.arange(lo, hi + 0.25, 0.5)
        if self.last_beat is None:
            score = self._comb(x, first, cands, period)
            return float(cands[int(np.argmax(score))])
        local = period * (1.0 + np.linspace(-LOCAL_PERIOD, LOCAL_PERIOD, LOCAL_STEPS))
        c = np.repeat(cands, local.size)
        p = np.tile(local, cands.size)
        score = self._comb(x, first, c, p)
        score -= TIGHTNESS * (np.log((c - self.last_beat) / p) ** 2 + np.log(p / period) ** 2)
        best = int(np.argmax(score))
        # the tempo's own period (the middle step) unless a local one is clearly better:
        # otherwise a steady song's small leanings walk the grid off (Let's Go Fishin',
        # 177 BPM, 0.1 s early after 20 s)
        fixed = score.reshape(cands.size, local.size)[:, LOCAL_STEPS // 2]
        at = int(np.argmax(fixed))
        if score[best] < fixed[at] + LOCAL_MARGIN:
            self.local_period = float(period)
            return float(cands[at])
        self.local_period = float(p[best])
        return float(c[best])
