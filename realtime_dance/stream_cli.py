"""``dance play``, ``dance live`` and ``dance devices``: the streaming dancer's commands."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from offline.errors import DanceError, ParameterError

if TYPE_CHECKING:
    from realtime_dance.picker import Picker
    from realtime_dance.session import SessionStats

DEFAULT_SAMPLERATE: int = 44100
"""Rate ``dance live`` opens the capture device at [Hz]."""


def _picker(motions: str, cache: str | None) -> Picker:
    from offline.motion.database import MotionDatabase
    from offline.synthesis.graph import build_graph
    from realtime_dance.picker import Picker

    db = MotionDatabase.build(motions, cache_dir=cache)
    if not db.clips:
        raise DanceError(f"no usable motion clip in {motions!r}; run `dance db info {motions}`")
    return Picker(db, build_graph(db, cache_dir=cache))


def _parse_stall(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        at, ms = text.split(":")
        stall = (float(at), float(ms) / 1000.0)
    except ValueError:
        raise ParameterError(
            f"--inject-stall {text!r} must look like AT_S:MS, e.g. 10:200"
        ) from None
    if stall[0] < 0 or not 0 < stall[1] <= 10:
        raise ParameterError(f"--inject-stall {text!r}: AT_S >= 0 and 0 < MS <= 10000")
    return stall


def _require_headless(args: argparse.Namespace) -> None:
    if not args.headless:
        raise DanceError(
            "the skeleton window is not part of this version yet; run with --headless "
            "(and --events OUT.jsonl to see what the dancer does)"
        )


@contextlib.contextmanager
def _quiet_portaudio() -> Iterator[None]:
    """Silence what PortAudio's C code writes to file descriptor 2 while a device runs.

    Its ALSA layer prints ``Expression '...' failed in 'src/hostapi/alsa/...'`` lines when
    a device disappears; our own one-line error says what happened. Python's
    ``sys.stderr`` keeps writing to the real standard error meanwhile.
    """
    try:
        saved = os.dup(2)
    except OSError:  # no descriptor 2 (a daemon): nothing to silence
        yield
        return
    old_stderr = sys.stderr
    try:
        sys.stderr.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)
        sys.stderr = os.fdopen(os.dup(saved), "w", buffering=1)
        yield
    finally:
        sys.stderr.flush()
        if sys.stderr is not old_stderr:
            sys.stderr.close()
        sys.stderr = old_stderr
        os.dup2(saved, 2)
        os.close(saved)


def _finish(stats: SessionStats, events: str | None) -> int:
    print(stats.summary())
    if events and events != "-":
        print(f"wrote {events}")
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    """``dance play AUDIO``: play a file and dance to exactly what is played."""
    from offline.audio import check_analysable, load_audio
    from realtime_dance import audio_io
    from realtime_dance.session import EventLog, LoopedFeeder, make_ring, run_session

    _require_headless(args)
    stall = _parse_stall(args.inject_stall)
    if args.loop < 1:
        raise ParameterError(f"--loop {args.loop} must be at least 1")
    if args.loop > 1 and not args.fast:
        raise ParameterError("--loop is for --fast runs (long-run tests); add --fast")
    events = EventLog(args.events)
    y, sr = load_audio(args.audio, sr=None)
    check_analysable(y, sr, what=repr(str(args.audio)))
    picker = _picker(args.motions, args.cache)
    ring = make_ring(sr, 1)
    source: audio_io.AudioSource
    if args.fast:
        source = LoopedFeeder(y, ring, samplerate=sr, loops=args.loop)
    elif args.no_audio_out:
        source = audio_io.PacedFeeder(y, ring, samplerate=sr)
    else:
        source = audio_io.PlaybackStream(y, ring, samplerate=sr, device=args.device)
    quiet = contextlib.nullcontext() if args.fast or args.no_audio_out else _quiet_portaudio()
    with events, quiet:
        stats = run_session(source, picker, events=events, fast=args.fast, stall=stall)
    if args.loop > 1:
        print(f"RSS {stats.rss_start_mb:.1f} MB at the start, {stats.rss_end_mb:.1f} MB at the end")
    return _finish(stats, args.events)


def cmd_live(args: argparse.Namespace) -> int:
    """``dance live``: dance to a capture device (a microphone, a line-in, a monitor)."""
    from realtime_dance import audio_io
    from realtime_dance.session import EventLog, make_ring, run_session

    _require_headless(args)
    if args.duration is not None and args.duration <= 0:
        raise ParameterError(f"--duration {args.duration} must be a positive number of seconds")
    events = EventLog(args.events)
    picker = _picker(args.motions, args.cache)
    ring = make_ring(args.samplerate, 1)
    capture = audio_io.CaptureStream(ring, device=args.device, samplerate=args.samplerate)
    until = f" for {args.duration:g} s" if args.duration else "; Ctrl-C stops"
    print(f"listening to {capture.device_name} at {args.samplerate} Hz{until}", flush=True)
    with events, _quiet_portaudio():
        stats = run_session(
            capture, picker, events=events, max_audio_s=args.duration, check=capture.check
        )
    return _finish(stats, args.events)


def cmd_devices(args: argparse.Namespace) -> int:
    """``dance devices``: the capture devices ``dance live --device`` accepts."""
    from realtime_dance import audio_io

    print(audio_io.format_devices())
    return 0


def _common(p: argparse.ArgumentParser, default_motions: Path) -> None:
    p.add_argument(
        "--motions",
        metavar="DIR",
        default=str(default_motions),
        help="the motion library (default: the one shipped in assets/motions)",
    )
    p.add_argument(
        "--events",
        metavar="OUT.jsonl",
        help="write every beat (t_s, emitted_at_s), committed segment and played key-pose "
        "as JSON lines ('-' for standard output)",
    )
    p.add_argument("--headless", action="store_true", help="no window")
    p.add_argument(
        "--cache",
        metavar="DIR",
        help="where the motion library's analysis is cached "
        "(default: $DANCE_CACHE_DIR or ~/.cache/realtime-dance)",
    )


def add_commands(sub: argparse._SubParsersAction, default_motions: Path) -> None:
    """Register ``play``, ``live`` and ``devices`` on the ``dance`` parser."""
    pl = sub.add_parser(
        "play",
        help="play a music file and dance to it as it plays (the streaming path)",
        description="Plays AUDIO through the output device while exactly the samples played "
        "feed the streaming analysis (sliding CQT, online beats) and the picker.",
    )
    pl.add_argument("audio", metavar="AUDIO", help="a WAV, FLAC, OGG or MP3 file")
    _common(pl, default_motions)
    pl.add_argument("--device", help="output device (index or part of its name)")
    pl.add_argument(
        "--no-audio-out", action="store_true", help="play nothing; pace by the wall clock"
    )
    pl.add_argument(
        "--fast", action="store_true", help="no device, a simulated clock, as fast as it goes"
    )
    pl.add_argument(
        "--loop", type=int, default=1, metavar="N", help="with --fast: the file N times over"
    )
    pl.add_argument(
        "--inject-stall",
        metavar="AT_S:MS",
        help="(testing) stall the analysis loop once for MS milliseconds at AT_S seconds",
    )
    pl.set_defaults(func=cmd_play)

    lv = sub.add_parser(
        "live",
        help="dance to a capture device (microphone, line-in, a sound server's monitor)",
        description="Captures audio through sounddevice and dances to it as it comes.",
    )
    lv.add_argument("--device", help="capture device: index or part of its name (dance devices)")
    lv.add_argument(
        "--samplerate",
        type=int,
        default=DEFAULT_SAMPLERATE,
        metavar="HZ",
        help=f"capture rate (default {DEFAULT_SAMPLERATE})",
    )
    lv.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    _common(lv, default_motions)
    lv.set_defaults(func=cmd_live)

    dv = sub.add_parser("devices", help="list the capture devices")
    dv.set_defaults(func=cmd_devices)
