"""The ``dance`` command line (DESIGN.md §5).

Exit codes: 0 success; 2 bad input or usage (one line on stderr, no traceback);
1 an unexpected failure (a bug: the traceback is printed so it can be reported).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from offline.errors import DanceError
from realtime_dance import __version__
from realtime_dance.stream_cli import add_commands, add_library_options

if TYPE_CHECKING:
    from offline.motion.database import MotionDatabase
    from offline.music import MusicAnalysis


EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


def _format_summary(analysis: MusicAnalysis) -> str:
    """A short human summary of a MusicAnalysis."""
    name = Path(analysis.source).name
    beats = analysis.beats_s
    lines = [
        f"{name}: {analysis.duration_s:.1f} s, tempo {analysis.tempo_bpm:.1f} BPM, "
        f"{beats.size} beats"
        + (f" ({beats[0]:.2f} s to {beats[-1]:.2f} s)" if beats.size else "")
        + f", beat confidence {analysis.beat_confidence:.2f}",
        f"sections (the phrases you hear): "
        f"{' '.join(lab for *_, lab in analysis.structure.sections)}",
        f"segments (what the dance is cut into): {' '.join(s.label for s in analysis.segments)}",
        "segments:",
    ]
    for s in analysis.segments:
        lines.append(
            f"  {s.label:>3}  {s.start_s:7.2f} - {s.end_s:7.2f} s  ({s.duration_s:5.2f} s)"
            f"  intensity {s.intensity:6.2f}"
        )
    total = sum(analysis.timings_s.values())
    lines.append(f"analysed in {total:.2f} s")
    return "\n".join(lines)


def cmd_analyze(args: argparse.Namespace) -> int:
    """``dance analyze AUDIO [--json OUT] [--plot PNG]``."""
    from offline.fileio import check_output_path, write_text_atomic
    from offline.music import analyze_music

    if args.json and args.json != "-":
        check_output_path(args.json, what="JSON file")
    if args.plot:
        check_output_path(args.plot, what="plot")
    from offline.music import ANALYSIS_STAGES
    from offline.progress import Stages

    with Stages(f"analysing {Path(args.audio).name}", ANALYSIS_STAGES) as bar:
        analysis = analyze_music(args.audio, progress=bar)
    print(_format_summary(analysis))  # standard error when the JSON goes to standard output
    if not analysis.has_beat:
        print(_no_beat_warning(analysis), file=sys.stderr)
    if args.json:
        write_text_atomic(
            args.json, json.dumps(analysis.to_json(), indent=2) + "\n", what="JSON file"
        )
        _wrote(args.json)
    if args.plot:
        from offline.plots import plot_music_analysis

        plot_music_analysis(analysis, args.plot)
        _wrote(args.plot)
    return EXIT_OK


def _wrote(path: str) -> None:
    if path != "-":
        print(f"wrote {path}")


def _build_db(folder: str, cache: str | None, workers: int | str | None = None) -> MotionDatabase:
    from offline.motion.database import MotionDatabase

    return MotionDatabase.build(folder, cache_dir=cache, workers=workers)


def _print_skipped(db: MotionDatabase) -> None:
    for name, reason in db.skipped:
        # the reader's message names the file by its full path: once is enough
        full = str(Path(db.folder) / name)
        for form in (repr(full), full, repr(name), name, Path(name).name):
            if reason.startswith(form):
                reason = reason[len(form) :].lstrip(" :")
                break
        print(f"  skipped {name}: {reason}")


def _no_clips(folder: object) -> DanceError:
    from offline.errors import MotionError

    return MotionError(f"no usable motion clip in {str(folder)!r} (see the skipped files above)")


def _workers(text: str) -> int | str:
    from offline.motion.database import DASK_SCHEMES

    if text.startswith(DASK_SCHEMES):
        if not text.split("://", 1)[1]:
            raise argparse.ArgumentTypeError(f"{text!r}: give the scheduler as dask://HOST:PORT")
        return text
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a number of processes nor a Dask scheduler (dask://HOST:PORT)"
        ) from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} processes: give 1 or more")
    return n


def _add_workers_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--workers",
        type=_workers,
        metavar="N",
        help="processes that analyse the clips not yet in the cache (default: every core), "
        "or a Dask scheduler, dask://HOST:PORT, whose workers analyse them (pip install "
        "'realtime-dance[cluster]')",
    )


def cmd_db_build(args: argparse.Namespace) -> int:
    """``dance db build DIR``: analyse (or load from the cache) every clip of a folder."""
    db = _build_db(args.folder, args.cache, args.workers)
    print(
        f"{db.folder}: {len(db.clips)} clips, {db.total_duration_s:.1f} s of motion "
        f"({db.analysed} analysed, {db.cached} from the cache) in {db.seconds:.2f} s"
    )
    if db.skipped:
        print(f"{len(db.skipped)} file(s) skipped:")
        _print_skipped(db)
    if not db.clips:
        raise _no_clips(db.folder)
    from offline.synthesis.candidates import INDEX_MIN_CLIPS, rhythm_index

    if len(db.clips) > INDEX_MIN_CLIPS:  # what `dance synth` of a big library reads first
        t0 = time.perf_counter()
        rhythm_index(db, cache_dir=args.cache)
        print(
            f"rhythm index of the {len(db.clips)} clips ready in {time.perf_counter() - t0:.2f} s"
        )
    return EXIT_OK


def cmd_db_info(args: argparse.Namespace) -> int:
    """``dance db info DIR``: what the library holds."""
    db = _build_db(args.folder, args.cache)
    info = db.summary()
    if args.json:
        from offline.fileio import write_text_atomic

        write_text_atomic(args.json, json.dumps(info, indent=2) + "\n", what="JSON file")
    if not db.clips:
        _print_skipped(db)
        raise _no_clips(db.folder)
    width = max(len(c.name) for c in db.clips)
    print(
        f"{'clip':<{width}}  {'fps':>5}  {'frames':>6}  {'dur s':>6}  {'keyposes':>8}  "
        f"{'per s':>5}  intensity (Eq. 6)"
    )
    for row in info["clips"]:  # type: ignore[attr-defined]
        lo, hi = row["intensity_min"], row["intensity_max"]
        rng = "-" if lo is None else f"{lo:.2f} .. {hi:.2f}"
        print(
            f"{row['name']:<{width}}  {row['fps']:>5g}  {row['frames']:>6}  "
            f"{row['duration_s']:>6.1f}  {row['keyposes']:>8}  {row['keyposes_per_s']:>5.2f}  {rng}"
        )
    rates = [c.features.keypose_rate() for c in db.clips]
    fis = [v for c in db.clips for v in c.features.interval_intensity]
    print(
        f"{len(db.clips)} clips, {db.total_duration_s:.1f} s; key-poses {min(rates):.2f}-"
        f"{max(rates):.2f} per second; intensity "
        + (f"{min(fis):.2f}-{max(fis):.2f}" if fis else "-")
        + f"; frame rates {', '.join(sorted({f'{c.fps:g}' for c in db.clips}))} fps"
    )
    if db.skipped:
        print(f"{len(db.skipped)} file(s) skipped:")
        _print_skipped(db)
    return EXIT_OK


def cmd_motion_plot(args: argparse.Namespace) -> int:
    """``dance motion-plot CLIP --plot PNG``: Fig. 2 for one clip."""
    from offline.fileio import check_output_path
    from offline.motion.database import ClipAnalysis, analyse_motion, read_clip
    from offline.plots import plot_motion_features

    check_output_path(args.plot, what="plot")
    path = Path(args.clip)
    motion = read_clip(path)
    body, feats = analyse_motion(motion)
    clip = ClipAnalysis(path.name, motion, body, feats, key="")
    plot_motion_features(clip, args.plot)
    print(
        f"{path.name}: {motion.fps:g} fps, {motion.duration_s:.1f} s, "
        f"{feats.keyposes.size} key-poses ({feats.keypose_rate():.2f} per second)"
    )
    print(f"wrote {args.plot}")
    return EXIT_OK


DEFAULT_MOTIONS = Path(__file__).resolve().parents[1] / "assets" / "motions"
"""``--motions`` default: the library shipped in ``assets/motions``."""


def cmd_synth(args: argparse.Namespace) -> int:
    """``dance synth AUDIO -o OUT.bvh``: the paper's offline dance synthesis (§6-7)."""
    from offline.fileio import check_output_path, write_text_atomic
    from offline.motion.bvh import write_bvh
    from offline.music import analyze_music
    from offline.synthesis.report import dance_report
    from offline.synthesis.synthesize import parse_pin, synthesize

    if args.output != "-":
        check_output_path(args.output, what="BVH file")
    from offline.music import ANALYSIS_STAGES
    from offline.progress import Stages
    from offline.synthesis.synthesize import SYNTH_STAGES

    pins = [parse_pin(p) for p in args.pin]
    name = Path(args.audio).name
    with Stages(f"analysing {name}", ANALYSIS_STAGES) as bar:
        music = analyze_music(args.audio, progress=bar)
    db = _build_db(args.motions, args.cache, args.workers)
    if not db.clips:
        _print_skipped(db)
        raise _no_clips(db.folder)
    if not music.has_beat:
        return _synth_idle(args, music, db)
    with Stages(f"dancing to {name}", SYNTH_STAGES) as bar:
        dance = synthesize(
            music, db, pins=pins, cache_dir=args.cache, repeat=args.repeat, progress=bar
        )
        bar.start("report")
        report = dance_report(dance, music, db)
        write_bvh(dance.motion, args.output, on_floor=True)
    if args.report:
        write_text_atomic(args.report, json.dumps(report, indent=2) + "\n", what="report")
    if args.plot:
        from offline.plots import plot_dance

        plot_dance(dance, music, db, args.plot)
    m = report["metrics"]
    print(
        f"{Path(args.audio).name}: {music.duration_s:.1f} s, {music.tempo_bpm:.1f} BPM, "
        f"{len(music.segments)} segments -> {len(dance.chosen)} pieces from "
        f"{len({c.clip for c in dance.chosen})} clips of {db.folder}"
    )
    for p in report["pieces"]:
        print(
            f"  {p['start_s']:7.2f}-{p['end_s']:7.2f} s  {p['label']:>2}  {p['clip']:<28} "
            f"from {p['clip_start_s']:6.2f} s  x{p['stretch']:.2f}"
            f"{' half-time' if p['half_time'] else ''}  rhythm {p['rhythm_score']:.2f}"
        )
    print(
        f"intensity match (Eq. 25) {dance.coefficient:.3f}; beat alignment "
        f"{m['beat_alignment_music_to_motion']:.2f}; key-pose hit F {m['keypose_hit_f']:.2f}; "
        f"foot skating {m['foot_skating_ratio']:.3f} (sources {m['source_foot_skating_ratio']:.3f})"
    )
    from offline.synthesis.graph import MOVE_MIN, POSE_MIN

    if dance.relaxed != (POSE_MIN, MOVE_MIN):
        print(
            f"note: no sequence met the connectivity thresholds at every seam; the loosest "
            f"seam was relaxed to pose >= {dance.relaxed[0]:g}, move >= {dance.relaxed[1]:g}"
        )
    if args.output != "-":
        print(
            f"wrote {args.output} ({dance.motion.n_frames} frames at {dance.motion.fps:g} fps, "
            "metres, y up)"
        )
    for path in (args.report, args.plot):
        if path:
            _wrote(path)
    return EXIT_OK


def _no_beat_warning(music: MusicAnalysis) -> str:
    from offline.rhythm import BEAT_CONFIDENCE_MIN

    return (
        f"dance: warning: no steady beat found in {Path(music.source).name} (beat confidence "
        f"{music.beat_confidence:.2f}, below {BEAT_CONFIDENCE_MIN:g}): noise, a tone or speech?"
    )


def _synth_idle(args: argparse.Namespace, music: MusicAnalysis, db: MotionDatabase) -> int:
    """``dance synth`` of music without a steady beat: the dancer stands and breathes."""
    from offline.fileio import write_text_atomic
    from offline.motion.bvh import write_bvh
    from offline.synthesis.ending import idle

    print(_no_beat_warning(music) + " The dancer stands and breathes.", file=sys.stderr)
    motion = idle(db, music.duration_s, db.clips[0].fps)
    write_bvh(motion, args.output, on_floor=True)
    if args.report:
        report = {
            "source": music.source,
            "duration_s": round(music.duration_s, 4),
            "beat_confidence": round(music.beat_confidence, 4),
            "idle": True,
            "pieces": [],
        }
        write_text_atomic(args.report, json.dumps(report, indent=2) + "\n", what="report")
        _wrote(args.report)
    if args.plot:
        print(f"no plot: there is no rhythm to draw ({args.plot} not written)", file=sys.stderr)
    if args.output != "-":
        print(f"wrote {args.output} ({motion.n_frames} frames at {motion.fps:g} fps, standing)")
    return EXIT_OK


def _add_cache_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--cache",
        metavar="DIR",
        help="where the motion library's analysis is cached "
        "(default: $DANCE_CACHE_DIR or ~/.cache/realtime-dance)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dance`` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="dance",
        description="A character that dances to music (after Shiratori et al., "
        "Dancing-to-Music Character Animation, Eurographics 2006).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser(
        "analyze",
        help="analyse a piece of music: tempo, beats, repeated phrases, intensity",
        description="Analyse a piece of music as in the paper's section 5: beats (Eq. 17-19), "
        "repeated phrases and segments (Eq. 11-16), intensity per segment (Eq. 20-21).",
    )
    p.add_argument("audio", metavar="AUDIO", help="a WAV, FLAC, OGG or MP3 file")
    p.add_argument(
        "--json",
        metavar="OUT",
        help="write tempo_bpm, beats_s, segments (start_s, end_s, label, intensity), sections ... "
        "as JSON to OUT ('-' for standard output; the summary then goes to standard error)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="draw the similarity and time-lag matrices, phrases, onsets, beats and segments "
        "(.png, .pdf or .svg, by the name)",
    )
    p.set_defaults(func=cmd_analyze)

    db = sub.add_parser("db", help="the motion library: build its analysis, show what it holds")
    db_sub = db.add_subparsers(dest="db_command", metavar="ACTION")
    db_sub.required = True
    for action, func, text in (
        (
            "build",
            cmd_db_build,
            "analyse every BVH/AMC clip under DIR (cached: a second run is instant)",
        ),
        (
            "info",
            cmd_db_info,
            "clips, durations, frame rates, key-poses per second, intensity range",
        ),
    ):
        q = db_sub.add_parser(action, help=text, description=text)
        q.add_argument(
            "folder", metavar="DIR", help="a folder of .bvh files (and/or CMU .amc + .asf)"
        )
        _add_cache_option(q)
        if action == "build":
            _add_workers_option(q)
        if action == "info":
            q.add_argument("--json", metavar="OUT", help="also write the numbers as JSON")
        q.set_defaults(func=func)

    sy = sub.add_parser(
        "synth",
        help="make a dance for a piece of music from a motion library, as BVH",
        description="The paper's dance synthesis (sections 6-7): rhythm candidates (Eq. 22), "
        "connectivity (Eq. 23-24), intensity matching (Eq. 25) and C2 transitions, written "
        "as a BVH file in metres, y up, on the floor.",
    )
    sy.add_argument("audio", metavar="AUDIO", help="a WAV, FLAC, OGG or MP3 file")
    sy.add_argument(
        "-o",
        "--output",
        metavar="OUT.bvh",
        required=True,
        help="the dance to write ('-' for standard output)",
    )
    sy.add_argument(
        "--report",
        metavar="OUT.json",
        help="chosen pieces, scores, timings, metrics ('-' for standard output)",
    )
    sy.add_argument(
        "--pin",
        metavar="SEG=CLIP[:START_S]",
        action="append",
        default=[],
        help="dance CLIP (from START_S seconds) through the whole music segment SEG, again "
        "from the start where the segment is longer (SEG numbered from 0 as dance analyze "
        "lists them); repeatable",
    )
    sy.add_argument(
        "--repeat",
        choices=("same", "mirror", "free"),
        default="same",
        help="what a section dances when the music repeats it: the same pieces as the first "
        "time (default), the same mirrored left for right, or a fresh match",
    )
    sy.add_argument(
        "--plot",
        metavar="FILE",
        help="music and motion rhythm and intensity (Fig. 10; .png, .pdf or .svg)",
    )
    _add_workers_option(sy)
    add_library_options(sy, DEFAULT_MOTIONS)
    sy.set_defaults(func=cmd_synth)

    mp = sub.add_parser(
        "motion-plot",
        help="plot a clip's weight effort, key-poses and intensity (the paper's Fig. 2)",
        description="Weight effort W(f) (Eq. 3), key-poses (Eq. 4) and intensity (Eq. 5-6) "
        "of one clip.",
    )
    mp.add_argument("clip", metavar="CLIP", help="a .bvh file (or a CMU .amc beside its .asf)")
    mp.add_argument(
        "--plot", metavar="FILE", required=True, help="the figure to write (.png, .pdf or .svg)"
    )
    mp.set_defaults(func=cmd_motion_plot)

    add_commands(sub, DEFAULT_MOTIONS)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every ``finally`` runs: temporary files
    are removed, a recording is saved (as on Ctrl-C)."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated


_TEXT_OUTPUT = {"synth": True}
"""Commands whose ``-o`` is text (a BVH file), and so may be ``-``; others write video."""


def _check_io(args: argparse.Namespace) -> bool:
    """Every output option against every input, before any work (offline.fileio.check_outputs).

    Returns whether a machine format goes to standard output."""
    from offline.fileio import check_outputs, plot_format
    from offline.motion.database import default_cache_dir

    def get(name: str) -> str | None:
        value = getattr(args, name, None)
        return None if value is None else str(value)

    plot = get("plot")
    outputs = [
        ("-o", get("output"), _TEXT_OUTPUT.get(args.command, False)),
        ("--json", get("json"), True),
        ("--report", get("report"), True),
        ("--events", get("events"), True),
        ("--plot", plot, False),
        ("--bvh", get("bvh"), False),
    ]
    if all(path is None for _, path, _ in outputs):
        return False
    motions = get("motions") or get("folder")
    cache = get("cache") or (str(default_cache_dir()) if motions else None)
    inputs = [
        ("input audio", get("audio")),
        ("motion clip", get("clip")),
        ("motion folder", motions),
        ("motion cache", cache),
    ]
    to_stdout = check_outputs(outputs, inputs)
    if plot is not None:
        plot_format(plot)
    return to_stdout


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``dance``; returns the exit code (the console script exits with it)."""
    from offline.fileio import machine_output

    parser = build_parser()
    args = parser.parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        to_stdout = _check_io(args)
        with machine_output(to_stdout):
            code: int = args.func(args)
        return code
    except DanceError as e:
        print(f"dance: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (``| head``): not an error of ours
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as e:  # the system refused something (a vanished device, a full disk)
        where = f"{e.filename}: " if e.filename else ""
        print(f"dance: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("dance: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("dance: interrupted", file=sys.stderr)
        return 130
    except Exception:
        print(
            "dance: internal error (a bug; please report it with this traceback):", file=sys.stderr
        )
        traceback.print_exc()
        return EXIT_FAILURE
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
