"""``dance render``: the dance as an MP4 (H.264 video, AAC audio) that ordinary players play.

Frames are drawn offscreen (EGL, :class:`~realtime_dance.render.scene.OffscreenRenderer`)
and piped as raw RGB into the ffmpeg that ships inside the ``imageio-ffmpeg`` wheel, which
also muxes the music in. ``--mode offline`` draws the dance of ``dance synth`` (§6-7);
``--mode streaming`` feeds the file to the streaming path on a simulated clock, as if it
were live, and draws each video frame once the clock has passed it (from then on the
picker's plan for that instant is final). The video has ``round(duration * fps)``
frames, so it lasts as long as the music to within a frame.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from offline.errors import DanceError, ParameterError
from offline.fileio import atomic_output, check_output_path

if TYPE_CHECKING:
    from offline.motion.database import MotionDatabase
    from offline.motion.skeleton import Motion
    from realtime_dance.render.overlay import OverlayInfo
    from realtime_dance.render.pose import BodyLayout
    from realtime_dance.render.scene import OffscreenRenderer

MODES = ("offline", "streaming")
DEFAULT_SIZE = (1280, 720)
DEFAULT_FPS = 30.0
MAX_PIXELS = 3840 * 2160


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720); even sizes between 64 and 3840 x 2160 (H.264 wants even)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(
            f"--size {text!r} must look like WIDTHxHEIGHT, e.g. 1280x720"
        ) from None
    if w < 64 or h < 64 or w * h > MAX_PIXELS or w % 2 or h % 2:
        raise ParameterError(
            f"--size {text!r}: width and height must be even, at least 64, and at most 3840x2160"
        )
    return w, h


def ffmpeg_exe() -> str:
    """The ffmpeg binary of the ``imageio-ffmpeg`` wheel."""
    try:
        import imageio_ffmpeg
    except ImportError:  # pragma: no cover - a declared dependency
        raise DanceError("imageio-ffmpeg is missing: pip install -e . (scripts/setup.sh)") from None
    return str(imageio_ffmpeg.get_ffmpeg_exe())


@dataclass
class RenderResult:
    """What was written."""

    path: Path
    frames: int
    duration_s: float
    seconds: float


class _Encoder:
    """An ffmpeg process reading raw RGB frames on stdin, muxing ``audio`` in."""

    def __init__(self, out: Path, audio: Path, size: tuple[int, int], fps: float) -> None:
        w, h = size
        cmd = [
            ffmpeg_exe(),
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{w}x{h}",
            "-r",
            f"{fps:g}",
            "-i",
            "pipe:0",
            "-i",
            str(audio),
            "-map",
            "0:v:0",
            "-map",
            "1:a:0",
            "-c:v",
            "libx264",
            "-preset",
            "veryfast",
            "-crf",
            "20",
            "-pix_fmt",
            "yuv420p",
            "-c:a",
            "aac",
            "-b:a",
            "160k",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
            str(out),
        ]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(np.ascontiguousarray(rgb).tobytes())
        except BrokenPipeError:
            self.finish()  # raises with ffmpeg's message
        self.frames += 1

    def finish(self) -> None:
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except BrokenPipeError:
                pass
        err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
        if self.proc.wait() != 0:
            last = err.strip().splitlines()[-1] if err.strip() else "no message"
            raise DanceError(f"ffmpeg could not encode the video: {last}")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def render_video(
    audio: str | Path,
    out: str | Path,
    *,
    motions: str | Path,
    mode: str = "offline",
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    cache: str | None = None,
    progress: bool | None = None,
    say: Callable[[str], None] = print,
    bvh: str | Path | None = None,
    on_points: Callable[[int, np.ndarray | None], None] | None = None,
) -> RenderResult:
    """Render the dance to ``audio`` into the MP4 ``out``; see the module notes.

    Parameters
    ----------
    bvh : path, optional
        Also write the motion exactly as drawn, one BVH frame per video frame (``--bvh``);
        written with the video (both or neither).
    on_points : callable(frame, points or None), optional
        Called with the ``(J + E, 3)`` points [m] of every frame drawn (None: the empty
        stage before the first plan); for tests that compare the drawing with the BVH.

    Raises
    ------
    DanceError
        Bad audio, library, mode, size or frame rate; no GL; ffmpeg failed. ``out`` is
        then left as it was.
    """
    import time

    from tqdm import tqdm

    from offline.audio import check_analysable, load_audio
    from offline.motion.database import MotionDatabase
    from realtime_dance.render.scene import OffscreenRenderer

    if mode not in MODES:
        raise ParameterError(f"--mode {mode!r} must be one of {', '.join(MODES)}")
    if not (np.isfinite(fps) and 1 <= fps <= 120):
        raise ParameterError(f"--fps {fps:g} must be between 1 and 120 frames per second")
    out = Path(out)
    check_output_path(out, what="video")
    if bvh is not None:
        if str(bvh) == "-":
            raise ParameterError("--bvh - : the motion goes to a file; name one, e.g. --bvh d.bvh")
        check_output_path(bvh, what="BVH file")
        if Path(bvh).resolve() == out.resolve():
            raise ParameterError(f"--bvh {str(bvh)!r} is the video's own path; name another file")
        if Path(bvh).resolve() == Path(audio).resolve():
            raise ParameterError(f"--bvh {str(bvh)!r} is the input audio file; name another file")
    t0 = time.perf_counter()
    y, sr = load_audio(audio, sr=None)
    check_analysable(y, sr, what=repr(str(audio)))
    duration = y.size / sr
    n_frames = max(1, round(duration * fps))
    db = MotionDatabase.build(motions, cache_dir=cache)
    if not db.clips:
        raise DanceError(
            f"no usable motion clip in {str(motions)!r}; run `dance db info {motions}`"
        )
    renderer = OffscreenRenderer(*size)
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=n_frames, unit="frame", desc=f"render {out.name}", disable=not show)
    try:
        with contextlib.ExitStack() as stack:
            tmp = stack.enter_context(atomic_output(out, what="video"))
            bvh_tmp = (
                None if bvh is None else stack.enter_context(atomic_output(bvh, what="BVH file"))
            )
            enc = _Encoder(tmp, Path(audio), size, fps)
            draw = _Drawer(renderer, enc, bar, on_points)
            try:
                if mode == "offline":
                    drawn = _render_offline(audio, db, cache, draw, n_frames, fps)
                else:
                    drawn = _render_streaming(y, sr, db, cache, draw, n_frames, fps)
                enc.finish()
            except BaseException:
                enc.kill()
                raise
            if bvh_tmp is not None:
                from offline.motion.bvh import format_bvh

                text = format_bvh(drawn, on_floor=True)
                bvh_tmp.write_text(text, encoding="utf-8", newline="\n")
    finally:
        bar.close()
        renderer.release()
    return RenderResult(out, n_frames, n_frames / fps, time.perf_counter() - t0)


class _Drawer:
    """Draws one video frame from the points of a pose (or the empty stage) and encodes it."""

    def __init__(
        self,
        renderer: OffscreenRenderer,
        enc: _Encoder,
        bar: Any,
        on_points: Callable[[int, np.ndarray | None], None] | None,
    ) -> None:
        self.renderer = renderer
        self.enc = enc
        self.bar = bar
        self.on_points = on_points
        self.frames = 0
        self.parents = np.zeros(0, dtype=np.int64)  # of the drawn points; set by the mode
        self.layout: BodyLayout | None = None  # the body they make; set by the mode

    def __call__(
        self, points: np.ndarray | None, flash: float, dt: float, info: OverlayInfo | None = None
    ) -> None:
        r = self.renderer
        if points is not None:
            r.framer.update(points, dt, r.width / r.height)
            frame = r.render(
                points,
                self.parents,
                flash=flash,
                floor_y=r.framer.floor_y,
                layout=self.layout,
                info=info,
            )
        else:  # nothing planned yet: the empty stage, and the overlay's word
            r.fbo.use()
            r.ctx.viewport = (0, 0, r.width, r.height)
            r.ctx.clear(*r.scene.background)
            if info is not None:
                r.overlay.draw(info, (r.width, r.height))
            frame = r.read()
        if self.on_points is not None:
            self.on_points(self.frames, points)
        self.enc.write(frame)
        self.bar.update(1)
        self.frames += 1


def _render_offline(
    audio: str | Path,
    db: MotionDatabase,
    cache: str | None,
    draw: _Drawer,
    n_frames: int,
    fps: float,
) -> Motion:
    """Draw the dance of ``dance synth``; returns the motion as drawn (one frame per frame)."""
    from offline.music import analyze_music
    from offline.synthesis.synthesize import synthesize
    from realtime_dance.render.overlay import OverlayInfo, move_label
    from realtime_dance.render.pose import body_layout, motion_points, skeleton_parents

    music = analyze_music(audio)
    dance = synthesize(music, db, cache_dir=cache)
    beats = tuple(float(b) for b in music.beats_s)
    draw.parents = skeleton_parents(dance.motion.skeleton)
    draw.layout = body_layout(dance.motion.skeleton)
    drawn = dance.motion.sample(np.arange(n_frames) / fps)
    # per slot: where it starts [s], its move's name, the music's intensity (its quantile)
    starts = np.array([slot.start_s for slot in dance.slots])
    names = [move_label(db.clips[c.clip].name) for c in dance.chosen]
    level = np.array([seg.intensity for seg in music.segments], dtype=np.float64)
    quantile = np.argsort(np.argsort(level)) / max(1, level.size - 1)
    seg_of = [slot.segment for slot in dance.slots]
    chunk = 256
    for a in range(0, n_frames, chunk):
        times = np.arange(a, min(n_frames, a + chunk)) / fps
        points = motion_points(dance.motion.sample(times))
        for k, t in enumerate(times):
            flash = _flash(t, beats)
            i = max(0, int(np.searchsorted(starts, t, side="right")) - 1)
            info = OverlayInfo(
                music.tempo_bpm if t >= beats[0] else None,
                names[i] if names else "",
                float(quantile[seg_of[i]]) if seg_of else None,
                flash,
            )
            draw(points[k], flash, 1.0 / fps, info)
    return drawn


def _flash(t: float, beats: tuple[float, ...]) -> float:
    from realtime_dance.render.window import beat_flash

    return beat_flash(t, beats)


def _render_streaming(
    y: np.ndarray,
    sr: int,
    db: MotionDatabase,
    cache: str | None,
    draw: _Drawer,
    n_frames: int,
    fps: float,
) -> Motion:
    """Feed the streaming path as if live and draw each frame once the clock has passed it;
    returns the motion as drawn (the recording, :mod:`realtime_dance.record`)."""
    from offline.synthesis.graph import build_graph
    from realtime_dance.picker import Picker
    from realtime_dance.record import Recorder
    from realtime_dance.render.overlay import OverlayInfo, move_label
    from realtime_dance.render.pose import body_layout, pose_points, skeleton_parents
    from realtime_dance.session import EventLog, LiveStatus, LoopedFeeder, make_ring, run_session

    picker = Picker(db, build_graph(db, cache_dir=cache))
    draw.parents = skeleton_parents(picker.skeleton)
    draw.layout = body_layout(picker.skeleton)
    status = LiveStatus()
    record = Recorder(picker, fps)

    names = [move_label(c.name) for c in db.clips]

    def draw_until(now_s: float) -> None:
        record.until(now_s, limit=n_frames)
        while draw.frames < record.n_frames:
            k = draw.frames
            pose = record.pose(k)
            points = None if pose is None else pose_points(picker.skeleton, *pose)
            flash = _flash(k / fps, status.beats_s)
            view = picker.view
            info = OverlayInfo(
                status.tempo_bpm,
                names[view[-1].clip] if view else "",
                picker.music_level,
                flash,
                "" if status.tempo_bpm else "listening...",
            )
            draw(points, flash, 1.0 / fps, info)

    source = LoopedFeeder(y, make_ring(sr, 1), samplerate=sr)
    with EventLog(None) as events:
        run_session(source, picker, events=events, fast=True, on_frame=draw_until, status=status)
    draw_until(np.inf)
    return record.motion()
