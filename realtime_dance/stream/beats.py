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
comb decides, over one period from the earliest publishable time.

Stability rules, so that the grid neither wobbles nor flips: an estimate within 5% of the
current period nudges it (a quarter of the way); a different tempo is taken after
:data:`CHANGE_AFTER` agreeing estimates in a row; a metrical relative (twice, half,
1.5x or 2/3 the period), which the estimator may prefer for a moment on a fill, only after
:data:`FLIP_AFTER` more agreeing than disagreeing estimates (8 s or more). A stretch of
:data:`SILENCE_S` below :data:`SILENCE_LEVEL` stops the beats; they resume, re-anchored,
after :data:`RELOCK_S` of sound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offline.errors import ParameterError
from offline.rhythm import BPM_MAX, BPM_MIN, TIGHTNESS, beat_salience, estimate_tempo

WINDOW_S: float = 8.0
"""Onset history the tempo is estimated from [s]."""
TEMPO_EVERY_S: float = 0.25
"""Interval between tempo estimates [s]."""
MIN_TEMPO_S: float = 2.5
"""Sound needed before the first tempo estimate [s]."""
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
"""Agreeing estimates in a row before a new tempo is taken."""
FLIP_AFTER: int = 32
"""Estimates in a row before a metrical relative of the current tempo is taken."""
SILENCE_LEVEL: float = 1e-4
"""CQT magnitude below which a frame is silent (a full-scale sine reads 0.5)."""
SILENCE_S: float = 1.0
"""Silence that stops the beats [s]."""
PHASE_SWITCH: float = 1.2
"""The half-beat-later grid must collect this many times more onset to take over."""
PHASE_AFTER: int = 8
"""Beats in a row it must do so."""
RELOCK_S: float = 1.5
"""Sound after a silence before beats resume [s]."""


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
        The beat period at publication.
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


def _relative(ratio: float) -> bool:
    """Whether two periods are metrical relatives (x2, x3/2, x4/3 and inverses) within 6%."""
    return any(abs(np.log(ratio / r)) < 0.06 for r in (2.0, 0.5, 1.5, 2.0 / 3.0, 4.0 / 3.0, 0.75))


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
        self._w = round(WINDOW_S * fps)
        self._store = np.zeros(2 * self._w, dtype=np.float64)
        self._tempo_every = max(1, round(TEMPO_EVERY_S * fps))
        self._min_tempo = round(MIN_TEMPO_S * fps)
        self._silence = round(SILENCE_S * fps)
        self._relock = round(RELOCK_S * fps)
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
        self._quiet = 0
        self._active = 0  # frames of sound since the last silence
        self.n_beats = 0
        self.tempo_estimates = 0
        self._offbeat_run = 0

    # -- envelope history -------------------------------------------------------------
    def _history(self, n: int) -> np.ndarray:
        """The last ``n`` envelope values (``n <= window``), oldest first, as a view."""
        end = self.n_frames % self._w
        start = end + self._w - n
        return self._store[start : end + self._w]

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
            Largest CQT magnitude of the frame (silence detection).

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
                self.next_beat = None
                return None
        else:
            self._quiet = 0
        if self._active == 0 and level < SILENCE_LEVEL:
            return None  # nothing heard yet
        self._active += 1  # frames since the sound (re)started, short gaps included
        if self._active >= self._min_tempo and self._active % self._tempo_every == 0:
            self._update_tempo()
        if self.period is None or self._active < min(self._relock, self._min_tempo):
            return None
        return self._maybe_publish()

    def _update_tempo(self) -> None:
        n = min(self._w, self._active, self.n_frames)
        try:
            est = estimate_tempo(
                self._history(n), fps=self.fps, bpm_min=self.bpm_min, bpm_max=self.bpm_max
            ).period_frames
        except ParameterError:  # no onsets in the window yet
            return
        self.tempo_estimates += 1
        if self.period is None:
            if self._cand is not None and abs(np.log(est / self._cand)) < SAME_TEMPO:
                self._cand_count += 1
            else:
                self._cand, self._cand_count = est, 1
            if self._cand_count >= 2:
                self.period, self._cand, self._cand_count = est, None, 0
            return
        ratio = est / self.period
        if abs(np.log(ratio)) < SAME_TEMPO:
            self.period += NUDGE * (est - self.period)
            self._cand, self._cand_count = None, 0
            return
        if self._cand is not None and abs(np.log(est / self._cand)) < SAME_TEMPO:
            self._cand_count += 1
        elif self._cand_count > 1:
            self._cand_count -= 1  # a leaky count: one stray estimate does not start over
        else:
            self._cand, self._cand_count = est, 1
        needed = FLIP_AFTER if _relative(ratio) else CHANGE_AFTER
        if self._cand_count >= needed:
            self.period, self._cand, self._cand_count = est, None, 0

    def _lead_frames(self, period: float) -> float:
        # publish early enough that the whole search window is still ahead by the lead
        return max(0.5 * period, MIN_LEAD_S * self.fps) + SEARCH * period

    def _maybe_publish(self) -> Beat | None:
        assert self.period is not None
        now = self.now_frames
        if self.next_beat is not None:
            if now < self.next_beat:
                return None
            self.last_beat, self.next_beat = self.next_beat, None
        period = self.period
        lead = self._lead_frames(period)
        earliest = now + MIN_LEAD_S * self.fps
        if self.last_beat is not None and self.last_beat + 1.5 * period < earliest:
            self.last_beat = None  # lost (a stall, a tempo change): start a new grid
        if self.last_beat is not None:
            expected = self.last_beat + period
            if now < expected - lead:
                return None
            if self._audit_phase(period):
                # the grid half a beat later has carried the onsets for a while: move there
                self.last_beat += 0.5 * period
                expected = self.last_beat + period
            lo, hi = expected - SEARCH * period, expected + SEARCH * period
        else:
            lo, hi = earliest, earliest + period
        lo = max(lo, earliest)
        hi = max(hi, lo + 1.0)
        beat = self._predict(lo, hi, period)
        reanchored = self.last_beat is None
        self.next_beat = beat
        self.n_beats += 1
        return Beat(
            beat / self.fps, now / self.fps, period / self.fps, self.n_beats - 1, reanchored
        )

    def _envelope(self) -> tuple[np.ndarray, int]:
        """The history less its local mean, smoothed, unit deviation; and its first frame."""
        n = min(self._w, self._active, self.n_frames)
        return beat_salience(self._history(n), fps=self.fps), self.n_frames - n

    def _audit_phase(self, period: float) -> bool:
        """Whether the off-beat grid has beaten ours by :data:`PHASE_SWITCH` for long enough.

        Once per beat the mean envelope on the current grid (the last beat and the
        periods before it, over the whole history) is compared with the grid half a
        period later. A locked tracker has no reason to leave a grid it chose on little
        evidence (at the start, where an intro may stress the off-beat), so this is the
        one way back; the threshold and the run length keep a syncopated passage from
        pulling a correct grid away.
        """
        assert self.last_beat is not None
        x, first = self._envelope()
        grid = np.arange(x.size, dtype=np.float64)
        pos = self.last_beat - first - period * np.arange(COMB_BEATS * 2)
        pos = pos[pos >= 0]
        if pos.size < 4:
            return False
        ours = float(np.interp(pos, grid, x).mean())
        off = float(np.interp(pos + 0.5 * period, grid, x).mean())
        if off > PHASE_SWITCH * max(ours, 1e-9):
            self._offbeat_run += 1
        else:
            self._offbeat_run = 0
        if self._offbeat_run >= PHASE_AFTER:
            self._offbeat_run = 0
            return True
        return False

    def _predict(self, lo: float, hi: float, period: float) -> float:
        """The best next beat in ``[lo, hi]`` frames from the comb and the continuity penalty."""
        x, first = self._envelope()
        n = x.size
        cands = np.arange(lo, hi + 0.25, 0.5)
        score = np.zeros(cands.size)
        total = np.zeros(cands.size)
        grid = np.arange(n, dtype=np.float64)
        for k in range(1, COMB_BEATS + 1):
            pos = cands - k * period - first
            ok = (pos >= 0) & (pos <= n - 1)
            if not ok.any():
                break
            w = COMB_DECAY ** (k - 1)
            score += np.where(ok, w * np.interp(pos, grid, x), 0.0)
            total += np.where(ok, w, 0.0)
        score = np.where(total > 0, score / np.maximum(total, 1e-12), 0.0)
        if self.last_beat is not None:
            score = score - TIGHTNESS * np.log((cands - self.last_beat) / period) ** 2
        return float(cands[int(np.argmax(score))])
