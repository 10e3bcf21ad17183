"""``dance play``, ``dance live`` and ``dance devices``: the streaming dancer's commands."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from offline.errors import DanceError, ParameterError

if TYPE_CHECKING:
    from realtime_dance.audio_io import AudioSource
    from realtime_dance.picker import Picker
    from realtime_dance.record import Recorder
    from realtime_dance.render.window import DanceWindow
    from realtime_dance.session import EventLog, SessionStats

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


def _need_display(headless: bool) -> None:
    """Fail before any audio starts when a window is wanted and no display exists."""
    from realtime_dance.render import DisplayError
    from realtime_dance.render.window import display_available

    if not headless and not display_available():
        raise DisplayError(
            "no display to open a window on (DISPLAY is not set); add --headless, or make "
            "a video with `dance render`"
        )


def open_window(motions: str) -> DanceWindow:
    """The window, opened before anything slow, saying that the library loads.

    A missing display is then an error before any audio starts, and the first frame is on
    screen within about a second of the command (the imports and the context).
    """
    from realtime_dance.render.window import DanceWindow

    window = DanceWindow(title="dance")
    folder = Path(motions)
    # a count for the line only; the database's own search would import it first (1 s)
    n = sum(1 for p in folder.rglob("*") if p.name.endswith((".bvh", ".bvh.gz", ".amc")))
    window.show_status(f"loading {n} clips..." if n else "loading the motion library...")
    return window


def run_with_window(
    source: AudioSource,
    picker: Picker,
    events: EventLog,
    window: DanceWindow | None = None,
    **session: Any,
) -> SessionStats:
    """The session in a thread and the window on this (the main) thread.

    The window (:func:`open_window`, or one opened here) closes by itself when the session
    ends (the end of the file), and closing it ends the session.
    """
    from realtime_dance.audio_io import PacedFeeder, PlaybackStream
    from realtime_dance.render.overlay import OverlayInfo, move_label
    from realtime_dance.render.pose import body_layout, pose_points, skeleton_parents
    from realtime_dance.render.window import DanceWindow, SmoothClock
    from realtime_dance.session import LiveStatus, run_session

    if window is None:
        window = DanceWindow(title="dance")
    status = LiveStatus()
    stop = threading.Event()
    result: list[SessionStats] = []

    def work() -> None:
        try:
            result.append(
                run_session(source, picker, events=events, stop=stop, status=status, **session)
            )
        except BaseException as e:  # reported on the main thread
            status.error = e
        finally:
            status.finished.set()

    if isinstance(source, PlaybackStream | PacedFeeder):
        window.on_pause = lambda paused: setattr(source, "paused", paused)
    names = [c.name for c in picker.db.clips]

    def points_at(t_s: float) -> np.ndarray | None:
        pose = picker.sample(t_s)
        return None if pose is None else pose_points(picker.skeleton, *pose)

    labels = [move_label(n) for n in names]

    def info(pulse: float) -> OverlayInfo:
        view = picker.view
        return OverlayInfo(
            status.tempo_bpm,
            labels[view[-1].clip] if view else "",
            picker.music_level,
            pulse,
            "" if status.tempo_bpm else "listening...",
        )

    def title() -> str:
        tempo = f"{status.tempo_bpm:.0f} BPM" if status.tempo_bpm else "listening"
        view = picker.view
        move = f"{names[view[-1].clip]} ({view[-1].kind})" if view else "-"
        return f"dance - {tempo} - {move}" + (" - paused" if window.paused else "")

    thread = threading.Thread(target=work, name="analysis", daemon=True)
    thread.start()
    try:
        window.run(
            SmoothClock(source.clock_s),
            points_at,
            skeleton_parents(picker.skeleton),
            layout=body_layout(picker.skeleton),
            beats=lambda: status.beats_s,
            title=title,
            done=status.finished.is_set,
            info=info,
        )
    finally:
        stop.set()
        thread.join(timeout=10)
        window.close()
    if status.error is not None:
        raise status.error
    return result[0]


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


def _recorder(args: argparse.Namespace, picker: Picker) -> Recorder | None:
    """The ``--bvh`` recorder of a session (its path was checked against the inputs and
    the other outputs before anything started: ``realtime_dance.cli._check_io``)."""
    from realtime_dance.record import Recorder

    if args.bvh is None:
        return None
    return Recorder(picker, args.bvh_fps)


@contextlib.contextmanager
def _recording(recorder: Recorder | None, path: str | None) -> Iterator[None]:
    """Save the recording when the session ends: normally, on an error after the dance
    began (a lost device), and on Ctrl-C or SIGTERM (the dance up to that moment)."""
    if recorder is None or path is None:
        yield
        return
    try:
        yield
    except BaseException:
        if recorder.has_pose:
            recorder.save(path)
            print(f"wrote {path} (the dance up to where it stopped)", file=sys.stderr)
        raise
    motion = recorder.save(path)
    print(f"wrote {path} ({motion.n_frames} frames at {motion.fps:g} fps)")


def cmd_play(args: argparse.Namespace) -> int:
    """``dance play AUDIO``: play a file and dance to exactly what is played."""
    stall = _parse_stall(args.inject_stall)
    _need_display(args.headless or args.fast)
    if args.loop < 1:
        raise ParameterError(f"--loop {args.loop} must be at least 1")
    if args.loop > 1 and not args.fast:
        raise ParameterError("--loop is for --fast runs (long-run tests); add --fast")
    # the window first, before the slow imports and the library: its first frame says so
    window = None if args.headless or args.fast else open_window(args.motions)
    from offline.audio import check_analysable, load_audio
    from realtime_dance import audio_io
    from realtime_dance.session import EventLog, LoopedFeeder, make_ring, run_session

    events = EventLog(args.events)
    y, sr = load_audio(args.audio, sr=None)
    check_analysable(y, sr, what=repr(str(args.audio)))
    picker = _picker(args.motions, args.cache)
    recorder = _recorder(args, picker)
    ring = make_ring(sr, 1)
    source: audio_io.AudioSource
    if args.fast:
        source = LoopedFeeder(y, ring, samplerate=sr, loops=args.loop)
    elif args.no_audio_out:
        source = audio_io.PacedFeeder(y, ring, samplerate=sr)
    else:
        source = audio_io.PlaybackStream(y, ring, samplerate=sr, device=args.device)
    quiet = contextlib.nullcontext() if args.fast or args.no_audio_out else _quiet_portaudio()
    with _recording(recorder, args.bvh), events, quiet:
        if args.headless or args.fast:
            stats = run_session(
                source, picker, events=events, fast=args.fast, stall=stall, record=recorder
            )
        else:
            stats = run_with_window(source, picker, events, window, stall=stall, record=recorder)
    if args.loop > 1:
        print(f"RSS {stats.rss_start_mb:.1f} MB at the start, {stats.rss_end_mb:.1f} MB at the end")
    return _finish(stats, args.events)


def cmd_live(args: argparse.Namespace) -> int:
    """``dance live``: dance to a capture device (a microphone, a line-in, a monitor)."""
    from realtime_dance import audio_io
    from realtime_dance.session import EventLog, make_ring, run_session

    if args.duration is not None and args.duration <= 0:
        raise ParameterError(f"--duration {args.duration} must be a positive number of seconds")
    _need_display(args.headless)
    events = EventLog(args.events)
    window = None if args.headless else open_window(args.motions)
    picker = _picker(args.motions, args.cache)
    recorder = _recorder(args, picker)
    ring = make_ring(args.samplerate, 1)
    capture = audio_io.CaptureStream(ring, device=args.device, samplerate=args.samplerate)
    until = f" for {args.duration:g} s" if args.duration else "; Ctrl-C stops"
    print(f"listening to {capture.device_name} at {args.samplerate} Hz{until}", flush=True)
    with _recording(recorder, args.bvh), events, _quiet_portaudio():
        if args.headless:
            stats = run_session(
                capture,
                picker,
                events=events,
                max_audio_s=args.duration,
                check=capture.check,
                record=recorder,
            )
        else:
            stats = run_with_window(
                capture,
                picker,
                events,
                window,
                max_audio_s=args.duration,
                check=capture.check,
                record=recorder,
            )
    return _finish(stats, args.events)


def _render(args: argparse.Namespace, audio: str | Path, mode: str, tail: str) -> int:
    from realtime_dance.render.video import parse_size, render_video

    bvh = getattr(args, "bvh", None)
    result = render_video(
        audio,
        args.output,
        motions=args.motions,
        mode=mode,
        size=parse_size(args.size),
        fps=args.fps,
        cache=args.cache,
        bvh=bvh,
    )
    print(
        f"wrote {result.path} ({result.duration_s:.1f} s, {result.frames} frames, H.264 + AAC) "
        + tail.format(seconds=result.seconds)
    )
    if bvh is not None:
        print(f"wrote {bvh} (the motion as drawn, {result.frames} frames at {args.fps:g} fps)")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    """``dance render AUDIO -o OUT.mp4``: the dance as a video with the music."""
    return _render(args, args.audio, args.mode, "in {seconds:.1f} s")


def cmd_demo(args: argparse.Namespace) -> int:
    """``dance demo``: the demo song and the default motions, in a window or as demo.mp4."""
    from offline.audio import load_audio
    from realtime_dance import audio_io
    from realtime_dance.render.window import display_available
    from realtime_dance.session import EventLog, make_ring

    song = Path(__file__).resolve().parents[1] / "assets" / "music" / "demo.ogg"
    if args.headless or not display_available():
        if not args.headless:
            print("no display: rendering the demo as a video instead")
        return _render(args, song, "streaming", "- open it with any video player")
    window = open_window(args.motions)
    y, sr = load_audio(song, sr=None)
    picker = _picker(args.motions, args.cache)
    ring = make_ring(sr, 1)
    source: audio_io.AudioSource
    try:
        source = audio_io.PlaybackStream(y, ring, samplerate=sr)
    except DanceError:
        print("no sound device to play the song on: the dancer dances in silence")
        source = audio_io.PacedFeeder(y, ring, samplerate=sr)
    with EventLog(None) as events, _quiet_portaudio():
        stats = run_with_window(source, picker, events, window)
    return _finish(stats, None)


def cmd_devices(args: argparse.Namespace) -> int:
    """``dance devices``: the capture devices ``dance live --device`` accepts."""
    from realtime_dance import audio_io

    print(audio_io.format_devices())
    return 0


def add_library_options(p: argparse.ArgumentParser, default_motions: Path) -> None:
    """``--motions DIR`` and ``--cache DIR``, as every command that dances takes them."""
    p.add_argument(
        "--motions",
        metavar="DIR",
        default=str(default_motions),
        help="the motion library (default: the one shipped in assets/motions)",
    )
    p.add_argument(
        "--cache",
        metavar="DIR",
        help="where the motion library's analysis is cached "
        "(default: $DANCE_CACHE_DIR or ~/.cache/realtime-dance)",
    )


def _video_options(p: argparse.ArgumentParser, note: str = "") -> None:
    p.add_argument("--size", default="1280x720", metavar="WxH", help=f"{note}default 1280x720")
    p.add_argument("--fps", type=float, default=30.0, metavar="N", help=f"{note}default 30")


def _common(p: argparse.ArgumentParser, default_motions: Path, *, fast: bool = False) -> None:
    add_library_options(p, default_motions)
    p.add_argument(
        "--events",
        metavar="OUT.jsonl",
        help="write every beat (t_s, emitted_at_s), committed segment and played key-pose "
        "as JSON lines ('-' for standard output)",
    )
    p.add_argument(
        "--headless",
        action="store_true",
        help="no window" + (" (the default with --fast)" if fast else ""),
    )
    p.add_argument(
        "--bvh",
        metavar="OUT.bvh",
        help="record the dance exactly as drawn to a BVH file, written when the session "
        "ends (also on Ctrl-C or SIGTERM: the dance up to then)",
    )
    p.add_argument(
        "--bvh-fps",
        type=float,
        default=60.0,
        metavar="N",
        help="frame rate of the --bvh recording (default 60)",
    )


def add_commands(sub: argparse._SubParsersAction, default_motions: Path) -> None:
    """Register ``play``, ``live``, ``render``, ``demo`` and ``devices`` on the ``dance`` parser."""
    pl = sub.add_parser(
        "play",
        help="play a music file and dance to it as it plays (the streaming path)",
        description="Plays AUDIO through the output device while exactly the samples played "
        "feed the streaming analysis (sliding CQT, online beats) and the picker.",
    )
    pl.add_argument("audio", metavar="AUDIO", help="a WAV, FLAC, OGG or MP3 file")
    _common(pl, default_motions, fast=True)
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

    rn = sub.add_parser(
        "render",
        help="render the dance to a song as an MP4 video with the music",
        description="Draws the dancer offscreen (EGL) and encodes H.264 + AAC with the ffmpeg "
        "of the imageio-ffmpeg wheel.",
    )
    rn.add_argument("audio", metavar="AUDIO", help="a WAV, FLAC, OGG or MP3 file")
    rn.add_argument("-o", "--output", metavar="OUT.mp4", required=True, help="the video to write")
    rn.add_argument(
        "--mode",
        choices=("offline", "streaming"),
        default="offline",
        help="offline: the dance of `dance synth`; streaming: the streaming picker fed as if "
        "live (default offline)",
    )
    _video_options(rn)
    rn.add_argument(
        "--bvh",
        metavar="OUT.bvh",
        help="also write the motion exactly as drawn, one BVH frame per video frame "
        "(written with the video: both or neither)",
    )
    add_library_options(rn, default_motions)
    rn.set_defaults(func=cmd_render)

    dm = sub.add_parser(
        "demo",
        help="the demo song and the default motions: a window, or demo.mp4 without a display",
    )
    dm.add_argument("--headless", action="store_true", help="write the video, open no window")
    dm.add_argument("-o", "--output", default="demo.mp4", metavar="OUT.mp4", help="(headless)")
    _video_options(dm, "(headless) ")
    add_library_options(dm, default_motions)
    dm.set_defaults(func=cmd_demo)

    dv = sub.add_parser("devices", help="list the capture devices")
    dv.set_defaults(func=cmd_devices)
