"""The streaming session: a source feeds the ring, the analysis loop drains it (DESIGN.md §4).

One loop serves every mode: ``dance play`` (a file through the output device, the exact
samples played feeding the analysis), ``--no-audio-out`` (paced by the wall clock),
``--fast`` (a simulated clock, as fast as the CPU goes) and ``dance live`` (a capture
device). Each pass drains *everything* pending in the ring, so after a stall the loop
catches up in one go; beats are published by the tracker with their stream times, and
the picker commits a move per beat. Key-poses are reported as they are played: when the
audio clock passes the (last retimed) end of a move. Before the first beat the plan is
kept ahead with idle moves; after :data:`SILENCE_S` of silence the dancer settles into a
rest (beats are ignored until sound returns); ``record`` samples the dance as drawn.
"""

from __future__ import annotations

import contextlib
import json
import resource
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from offline.errors import OutputError
from offline.fileio import atomic_output, check_output_path, machine_stdout
from realtime_dance.audio_io import AudioSource, SimulatedFeeder
from realtime_dance.picker import Picker
from realtime_dance.record import Recorder
from realtime_dance.stream.analysis import StreamAnalyzer
from realtime_dance.stream.ring import RingBuffer

RING_S: float = 4.0
"""Ring capacity [s]: how long the analysis may stall before audio is lost."""
FAST_BLOCK_S: float = 0.16
"""Audio fed per pass with ``--fast`` [s]."""
IDLE_HORIZON_S: float = 0.3
"""Without beats, the plan is kept this far ahead of the clock [s]."""
SOUND_LEVEL: float = 1e-3
"""Sample magnitude of the first sound, reported once as a ``sound`` event (-60 dBFS)."""
SILENCE_S: float = 0.25
"""After this long below :data:`SOUND_LEVEL` the music has stopped: the dancer settles
(:meth:`~realtime_dance.picker.Picker.settle`) and beats are ignored until sound returns [s]."""
POLL_S: float = 0.005
"""Sleep between passes of the real-time loop [s]."""


def rss_mb() -> float:
    """Resident set size of this process now [MB] (Linux ``/proc``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * resource.getpagesize() / 1e6
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


class LiveStatus:
    """What a display shows about a running session. Written by the analysis thread
    (each attribute replaced whole, never mutated), read by the window."""

    def __init__(self) -> None:
        self.tempo_bpm: float | None = None
        self.beats_s: tuple[float, ...] = ()
        self.finished = threading.Event()
        self.error: BaseException | None = None


@dataclass
class SessionStats:
    """What a session did; printed at the end and used by the benchmark."""

    beats: int = 0
    moves: int = 0
    keyposes: int = 0
    audio_s: float = 0.0
    wall_s: float = 0.0
    leads_s: list[float] = field(default_factory=list)
    pick_costs_s: list[float] = field(default_factory=list)
    fallbacks: dict[str, int] = field(default_factory=dict)
    dropped_frames: int = 0
    rss_start_mb: float = 0.0
    rss_end_mb: float = 0.0
    tempo_bpm: float | None = None
    unsteady_s: float = 0.0
    """Audio judged to have no steady beat (:class:`~realtime_dance.stream.analysis.Steadiness`),
    during which the dancer stood and breathed [s]."""

    def summary(self) -> str:
        """A few lines for the terminal."""
        lead = f"{np.median(self.leads_s):.3f} s" if self.leads_s else "-"
        tempo = f"{self.tempo_bpm:.1f} BPM" if self.tempo_bpm else "no tempo"
        kinds = ", ".join(f"{k} {v}" for k, v in sorted(self.fallbacks.items()))
        return (
            f"{self.audio_s:.1f} s of audio in {self.wall_s:.1f} s: {tempo}, {self.beats} beats "
            f"(median lead {lead}), {self.moves} moves ({kinds}), {self.keyposes} key-poses"
            + (f", {self.dropped_frames} frames lost" if self.dropped_frames else "")
            + (
                f"; no steady beat for {self.unsteady_s:.1f} s (noise, a tone or speech?): "
                "the dancer stood and breathed"
                if self.unsteady_s > 0
                else ""
            )
        )


class EventLog:
    """``--events`` JSONL (DESIGN.md §5), written to a temporary file and moved into place
    when the session ends, so a session that fails to start leaves nothing behind."""

    def __init__(self, path: str | None) -> None:
        self.path = path
        self._ctx: Any = None
        self._fh: IO[str] | None = None
        self._failed = False
        self.count = 0
        if path is not None and path != "-":
            check_output_path(path, what="events file")

    def __enter__(self) -> EventLog:
        if self.path == "-":
            self._fh = machine_stdout()
        elif self.path is not None:
            self._ctx = atomic_output(Path(self.path), what="events file")
            tmp = self._ctx.__enter__()
            self._fh = open(tmp, "w", encoding="utf-8")
        return self

    def write(self, record: dict[str, Any]) -> None:
        """One event.

        Raises
        ------
        OutputError
            The system refused the write (a full disk): the file is then not kept.
        """
        if self._fh is not None:
            try:
                self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
            except BrokenPipeError:
                raise
            except OSError as e:
                self._failed = True
                where = "standard output" if self.path == "-" else repr(self.path)
                raise OutputError(
                    f"cannot write the events to {where}: {e.strerror or e}; nothing was kept"
                ) from None
            self.count += 1

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._fh is not None and self.path == "-":
            with contextlib.suppress(OSError):
                self._fh.flush()
        elif self._fh is not None:
            try:
                self._fh.close()
            except OSError as e:  # the last buffered lines did not fit
                self._failed = True
                if exc_type is None:
                    exc_type, exc = (
                        OutputError,
                        OutputError(
                            f"cannot write the events to {self.path!r}: {e.strerror or e}; "
                            "nothing was kept"
                        ),
                    )
        if self._ctx is not None:
            if self._failed:  # a half-written file is not kept
                self._ctx.__exit__(exc_type, exc, tb)
                if exc_type is OutputError and exc is not None:
                    raise exc
            elif exc_type is not None and self.count == 0:
                self._ctx.__exit__(exc_type, exc, tb)  # failed before anything: no file
            else:
                # keep what the session produced, also when a device failed mid-way
                self._ctx.__exit__(None, None, None)


def run_session(
    source: AudioSource,
    picker: Picker,
    *,
    events: EventLog,
    fast: bool = False,
    stall: tuple[float, float] | None = None,
    on_frame: Callable[[float], None] | None = None,
    max_audio_s: float | None = None,
    check: Callable[[], None] | None = None,
    collect_costs: bool = False,
    stop: threading.Event | None = None,
    status: LiveStatus | None = None,
    record: Recorder | None = None,
) -> SessionStats:
    """Drive the analysis and the picker from ``source`` until it is finished.

    Parameters
    ----------
    source : AudioSource
        Writes into ``source.ring``; a :class:`SimulatedFeeder` is fed by this loop.
    picker : Picker
    events : EventLog
    fast : bool
        The source is simulated; no sleeping.
    stall : (at_s, length_s), optional
        Sleep ``length_s`` once when the clock passes ``at_s`` (the stall test).
    on_frame : callable(clock_s), optional
        Called once per pass (the renderer hooks in here).
    max_audio_s : float, optional
        Stop after this much audio (``dance live --duration``).
    check : callable, optional
        Raises when the device has failed (``CaptureStream.check``).
    collect_costs : bool
        Record the cost of every picker decision (benchmarks; per-hop costs are timed
        directly on a StreamAnalyzer there).
    stop : threading.Event, optional
        Set by another thread (the window closing) to end the session early.
    status : LiveStatus, optional
        Updated for a display: tempo, recent beats, the move being planned.
    record : Recorder, optional
        Samples the dance as drawn after every pass (``--bvh``); when the source ends, up
        to the length of the audio. An interrupted session leaves it where the clock was.
    """
    sr = source.samplerate
    ring = source.ring
    names = [c.name for c in picker.db.clips]
    analyzer = StreamAnalyzer(sr)
    stats = SessionStats(rss_start_mb=rss_mb())
    chunk = np.zeros((max(1, round(sr * 0.25)), ring.channels), dtype=np.float32)
    fast_block = max(1, round(FAST_BLOCK_S * sr))
    fed = 0  # stream position the analysis has seen [frames]
    emitted_keyposes = -1  # index of the last move whose key-pose was reported
    stalled = stall is None
    t_wall = time.perf_counter()

    def clock() -> float:
        return source.clock_s()

    heard = False
    last_loud = 0  # stream position just after the last loud sample [frames]
    period = 0.5  # the last published beat period [s]

    def silent() -> bool:
        return heard and (fed - last_loud) / sr > SILENCE_S

    steady_state: list[bool] = [True]  # the last judgement published (events, stderr)

    def unsteady() -> bool:
        """No steady beat to dance to (noise, speech): judged by the analysis, once."""
        steady = analyzer.steady
        if steady is None or steady == steady_state[0]:
            return not steady_state[0]
        steady_state[0] = steady
        clarity = analyzer.steadiness.clarity
        agreement = analyzer.steadiness.agreement(analyzer.tracker.recent_periods)
        events.write(
            {
                "type": "steady",
                "t_s": round(fed / sr, 4),
                "steady": steady,
                "clarity": None if clarity is None else round(clarity, 3),
                "agreement": None if agreement is None else round(agreement, 3),
            }
        )
        return not steady

    def drain() -> None:
        nonlocal fed, heard, last_loud, period
        while True:
            start, n = ring.read_into(chunk)
            if n == 0:
                return
            if start > fed:  # frames were lost while we stalled: keep the time base
                analyzer.push(np.zeros(start - fed, dtype=np.float32))
                fed = start
            mono = chunk[:n, 0] if ring.channels == 1 else chunk[:n].mean(axis=1)
            loud = np.flatnonzero(np.abs(mono) > SOUND_LEVEL)
            if loud.size:
                if not heard:
                    heard = True
                    events.write({"type": "sound", "t_s": round((fed + loud[0]) / sr, 5)})
                last_loud = fed + int(loud[-1]) + 1
            beats = analyzer.push(mono)
            fed += n
            now = clock()
            for beat in beats:
                # simulated: the tracker's own stream time; real time: when we got to it
                emitted = beat.emitted_at_s if fast else max(beat.emitted_at_s, now)
                stats.beats += 1
                stats.leads_s.append(beat.t_s - emitted)
                events.write(
                    {
                        "type": "beat",
                        "t_s": round(beat.t_s, 4),
                        "emitted_at_s": round(emitted, 4),
                        "bpm": round(beat.bpm, 2),
                        "index": beat.index,
                        "reanchored": beat.reanchored,
                    }
                )
                period = beat.period_s
                if silent() or unsteady():
                    continue  # the music stopped, or is noise: the dancer rests (see the loop)
                t1 = time.perf_counter()
                move = picker.on_beat(beat.t_s, beat.period_s, analyzer.intensity.value(), emitted)
                if collect_costs:
                    stats.pick_costs_s.append(time.perf_counter() - t1)
                if move is not None:
                    stats.moves += 1
                    events.write(move.as_event(names[move.clip]))
                if status is not None:
                    status.beats_s = (*status.beats_s[-31:], beat.t_s)
                    status.tempo_bpm = beat.bpm

    def report_keyposes(now: float) -> None:
        nonlocal emitted_keyposes
        for move in list(picker.moves):
            end = move.end_s if move.cut_s is None else move.cut_s
            if move.index > emitted_keyposes and end <= now:
                emitted_keyposes = move.index
                stats.keyposes += 1
                events.write(move.as_event(names[move.clip], final=True))

    last_now = 0.0
    source.start()
    try:
        while True:
            if fast:
                assert isinstance(source, SimulatedFeeder)
                source.feed(fast_block)
            elif not stalled and stall is not None and clock() >= stall[0]:
                stalled = True
                time.sleep(stall[1])
            if check is not None:
                check()
            drain()
            now = clock() if not fast else fed / sr
            quiet, no_beat = silent(), unsteady()
            if no_beat:
                stats.unsteady_s += max(0.0, now - last_now)
            last_now = now
            if (quiet or no_beat) and not picker.resting:
                # still within two beats of the music's last sound (or of the judgement)
                within = 2.0 * period - (SILENCE_S if quiet else 0.0)
                rest = picker.settle(now, period, within_s=within)
                if rest is not None:
                    stats.moves += 1
                    events.write(rest.as_event(names[rest.clip]))
            # without beats the plan is kept ahead of the next pass (a simulated pass
            # moves the clock FAST_BLOCK_S), so that idle moves tile time without a gap
            ahead = 0.05 + (FAST_BLOCK_S if fast else 0.0)
            if picker.plan_end_s < now + ahead:
                for move in picker.extend_idle(now, ahead + IDLE_HORIZON_S):
                    stats.moves += 1
                    events.write(move.as_event(names[move.clip]))
            report_keyposes(now)
            if on_frame is not None:
                on_frame(now)
            if record is not None:
                record.until(now)
            if max_audio_s is not None and now >= max_audio_s:
                break
            if stop is not None and stop.is_set():
                break
            if source.finished.is_set() and ring.available == 0:
                if check is not None:
                    # a capture stream never finishes by itself: one that did has lost its
                    # device since the check above, and this says so instead of ending quietly
                    check()
                break
            if not fast:
                time.sleep(POLL_S)
    finally:
        source.stop()
    drain()
    stats.audio_s = fed / sr
    report_keyposes(stats.audio_s)
    if record is not None:
        record.finish(stats.audio_s)
    stats.wall_s = time.perf_counter() - t_wall
    stats.fallbacks = dict(picker.fallbacks)
    stats.dropped_frames = ring.dropped_frames
    stats.rss_end_mb = rss_mb()
    stats.tempo_bpm = analyzer.tracker.tempo_bpm
    return stats


class LoopedFeeder(SimulatedFeeder):
    """:class:`SimulatedFeeder` over ``loops`` back-to-back copies of ``y``, without copying it
    (an hour of 44.1 kHz audio would be 635 MB): for the long-run memory check."""

    def __init__(self, y: np.ndarray, ring: RingBuffer, *, samplerate: int, loops: int = 1):
        super().__init__(y, ring, samplerate=samplerate)
        self.loops = max(1, int(loops))
        self._total = self.y.shape[0] * self.loops
        if self._total:
            self.finished.clear()

    def _feed(self, n_frames: int) -> int:
        n_y = self.y.shape[0]
        done = 0
        while done < n_frames and self._frames < self._total:
            pos = self._frames % n_y
            take = min(n_frames - done, n_y - pos, self._total - self._frames)
            self.ring.write(self.y[pos : pos + take])
            self._frames += take
            done += take
        if self._frames >= self._total:
            self.finished.set()
        return done


def make_ring(samplerate: int, channels: int) -> RingBuffer:
    """The ring a session's source writes into (:data:`RING_S` of audio)."""
    return RingBuffer(round(RING_S * samplerate), channels=channels)
