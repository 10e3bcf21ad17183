"""The default motion library (``assets/motions``): does it dance, and how alive does it look.

    python benchmarks/library.py [--data DIR] [--pieces N] [--no-play]

(a) Naturalness, per clip (procedural moves and the cleaned CMU salsa):
:func:`offline.metrics.naturalness` -- joint speed at the clip's accents over its peak
(aim 0.25-0.6), trunk lean range (>= 10 degrees), knee bend while standing (>= 10
degrees), the lowest foot point (never below 0) -- and foot skating
(:func:`offline.metrics.foot_skating_ratio`, no more than the salsa's).
(b) ``dance synth`` (offline.synthesis in-process) with the default library on the 10
annotated pieces, the 4 recordings and two pieces time-stretched to about 60 and 190 BPM
(librosa's phase vocoder, the ``bench`` extra; left out without it): refused or not,
moves used, fewest distinct moves in any minute (check >= 6), longest run of one move
(check <= 16 s; the tempo variants of a procedural move are one move,
:func:`offline.motion.database.move_name`; each salsa take is one), and sync -- the
hit F of the motion beats found by the joint-speed detector
(:func:`offline.metrics.motion_beats`, independent of the planner) against the exact beats
(check >= 0.8 on 9 of the 10), beside our own key-poses' hit F.
(c) The same variety numbers for ``dance play --fast`` (the streaming picker, through
the CLI), from its ``segment`` events; and sync on the motion as drawn: the stream run
in-process as ``dance render`` runs it, the picker's pose sampled at 60 fps exactly as the
renderer samples it, its joint-speed motion beats against the exact beats.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import PROJECT_ROOT, fmt, make_parser, print_header, require_dir, table

from offline import metrics
from offline.errors import DanceError
from offline.motion.body import body_frames
from offline.motion.database import MotionDatabase, move_name
from offline.motion.features import motion_features
from offline.music import MusicAnalysis, analyze_music, analyze_signal
from offline.synthesis.synthesize import synthesize

MOTIONS = PROJECT_ROOT / "assets" / "motions"
DANCE = [sys.executable, "-m", "realtime_dance"]
STRETCHED = (("keep_on_rolling", 104.0, 60.0), ("ultimate_run", 150.0, 190.0))
"""(piece, its tempo, the tempo it is stretched to) for the extreme-tempo rows."""


def variety(spans: list[tuple[float, float, Any]]) -> tuple[int, float, float]:
    """(distinct moves, fewest distinct moves in a minute (pro rata), longest run [s]).

    ``spans``: (start, end, move) of consecutive pieces, in time order.
    """
    longest, start = 0.0, 0
    for k in range(1, len(spans) + 1):
        if k == len(spans) or spans[k][2] != spans[start][2]:
            longest = max(longest, spans[k - 1][1] - spans[start][0])
            start = k
    t_first, t_end = spans[0][0], spans[-1][1]
    window = min(60.0, t_end - t_first)
    fewest = min(
        len({c for a, b, c in spans if b > t0 and a < t0 + window})
        for t0 in np.arange(t_first, t_end - window + 1e-9, 1.0)
    )
    return len({c for *_, c in spans}), fewest * 60.0 / window, longest


def naturalness_table(db: MotionDatabase) -> None:
    rows, groups = [], {"procedural": [], "cmu salsa": []}
    for clip in db.clips:
        n = metrics.naturalness(clip.motion, clip.features.keyposes_s)
        n["skating"] = metrics.foot_skating_ratio(clip.motion)
        groups["cmu salsa" if clip.name.startswith("cmu_salsa/") else "procedural"].append(n)
        rows.append(
            [
                clip.name,
                fmt(n["accent_speed"], ".2f"),
                fmt(n["torso_range_deg"], ".1f"),
                fmt(n["stance_knee_deg"], ".1f"),
                fmt(n["skating"], ".3f"),
                fmt(n["lowest_foot_m"], "+.3f"),
            ]
        )
    n_clips = len(rows)
    for name, values in groups.items():
        if not values:
            continue

        def med(key: str, vals: list[dict[str, float]] = values) -> float:
            return float(np.median([v[key] for v in vals]))

        def share(ok: Any, vals: list[dict[str, float]] = values) -> str:
            return f"{sum(bool(ok(v)) for v in vals)}/{len(vals)}"

        rows.append(
            [
                f"{name}: median",
                fmt(med("accent_speed"), ".2f"),
                fmt(med("torso_range_deg"), ".1f"),
                fmt(med("stance_knee_deg"), ".1f"),
                fmt(med("skating"), ".3f"),
                fmt(min(v["lowest_foot_m"] for v in values), "+.3f"),
            ]
        )
        rows.append(
            [
                f"{name}: meet the aim",
                share(lambda v: 0.25 <= v["accent_speed"] <= 0.6),
                share(lambda v: v["torso_range_deg"] >= 10.0),
                share(lambda v: v["stance_knee_deg"] >= 10.0),
                "",
                share(lambda v: v["lowest_foot_m"] >= -1e-3),
            ]
        )
    print("(a) Naturalness per clip of assets/motions")
    print(
        table(
            ["clip", "accent speed", "trunk range deg", "stance knee deg", "skating", "lowest m"],
            rows,
            rules=[n_clips],
        )
    )
    print(
        "accent speed: median joint speed at the clip's key-poses / its 95th percentile (aim"
        " 0.25-0.6); trunk range: the larger\n  2-98 % range of the pelvis-to-neck lean forward"
        " and sideways in the body frame (aim >= 10); stance knee: median\n  knee bend while a"
        " foot stands (aim >= 10); skating: share of frames a foot in contact slides; lowest:"
        " lowest foot point.\n"
    )


def _stretched(data: Path) -> list[tuple[str, MusicAnalysis | None, np.ndarray | None]]:
    try:
        import librosa
        import soundfile as sf
    except ImportError:
        print("librosa not installed (pip install -e '.[bench]'): no time-stretched rows\n")
        return []
    out: list[tuple[str, MusicAnalysis | None, np.ndarray | None]] = []
    for name, bpm, target in STRETCHED:
        y, sr = sf.read(data / "music" / "beats" / f"{name}.ogg", dtype="float32")
        y = y.mean(axis=1) if y.ndim > 1 else y
        rate = target / bpm
        y = y[: int(sr * 90.0 * rate)]  # 90 s of the stretched piece
        z = librosa.effects.time_stretch(y, rate=rate)
        ref = np.loadtxt(data / "music" / "beats" / f"{name}.beats", comments="#", ndmin=2)
        truth = ref[:, 0] / rate
        music = analyze_signal(z, sr=sr, source=f"{name} at {target:g} BPM")
        out.append((f"{name} -> {target:g} BPM", music, truth[truth < z.size / sr]))
    return out


def synth_table(data: Path, n_pieces: int, db: MotionDatabase, cache: Path) -> None:
    beats_dir = data / "music" / "beats"
    jobs: list[tuple[str, MusicAnalysis | None, np.ndarray | None]] = []
    for p in sorted(beats_dir.glob("*.ogg"))[:n_pieces]:
        truth = np.loadtxt(p.with_suffix(".beats"), comments="#", ndmin=2)[:, 0]
        jobs.append((p.stem, analyze_music(p), truth))
    annotated = {name for name, _, _ in jobs}
    for p in sorted((data / "music" / "recordings").glob("*.ogg")):
        jobs.append((p.stem[:28], analyze_music(p), None))
    jobs += _stretched(data)
    rows, ok = [], {"variety": 0, "sync": 0, "sync_n": 0}
    for name, music, truth in jobs:
        assert music is not None
        try:
            dance = synthesize(music, db, cache_dir=str(cache))
        except DanceError as err:
            rows.append([name, fmt(music.tempo_bpm, ".0f"), f"refused: {err}"] + [""] * 6)
            continue
        spans = [
            (s.start_s, s.end_s, move_name(db.clips[c.clip].name))
            for s, c in zip(dance.slots, dance.chosen, strict=True)
        ]
        n, fewest, longest = variety(spans)
        ok["variety"] += fewest >= 6 and longest <= 16.0
        f_detect = f_keys = float("nan")
        if truth is not None:
            detected = metrics.motion_beats(dance.motion)
            f_detect = metrics.hit_f_measure(truth, detected)[0]
            keys = motion_features(body_frames(dance.motion)).keyposes_s
            f_keys = metrics.hit_f_measure(truth, keys)[0]
            if name in annotated:
                ok["sync"] += f_detect >= 0.8
                ok["sync_n"] += 1
        mocap = sum(db.clips[c.clip].name.startswith("cmu_salsa/") for c in dance.chosen)
        rows.append(
            [
                name,
                fmt(music.tempo_bpm, ".0f"),
                "no",
                str(n),
                fmt(fewest, ".1f"),
                fmt(longest, ".1f"),
                f"{mocap}/{len(dance.chosen)}",
                fmt(f_detect, ".2f"),
                fmt(f_keys, ".2f"),
            ]
        )
    print("(b) dance synth with the default library")
    print(
        table(
            [
                "music",
                "BPM read",
                "refused",
                "moves",
                "fewest/min",
                "longest run s",
                "salsa pieces",
                "hit F (joint speed)",
                "hit F (key-poses)",
            ],
            rows,
        )
    )
    print(
        f"variety met (>= 6 clips in every minute, no run > 16 s) on {ok['variety']}/{len(rows)};"
        f" joint-speed hit F >= 0.8 on {ok['sync']}/{ok['sync_n']} annotated pieces.\n"
        "hit F: mir_eval-style F (+-70 ms) against the exact beats (divided by the stretch for"
        " the stretched rows) of the motion\n  beats of offline.metrics.motion_beats (world"
        " joint speed minima) and of our own key-poses re-detected in the dance.\n"
    )


def drawn_hit_f(path: Path, truth: np.ndarray, db: MotionDatabase, cache: Path) -> float:
    """Hit F of the joint-speed motion beats of the streamed dance as drawn (see (c))."""
    from offline.audio import load_audio
    from offline.motion.skeleton import Motion
    from offline.synthesis.graph import build_graph
    from realtime_dance.picker import Picker
    from realtime_dance.session import EventLog, LoopedFeeder, make_ring, run_session

    y, sr = load_audio(path, sr=None)
    picker = Picker(db, build_graph(db, cache_dir=str(cache)))
    fps = 60.0
    n = int(len(y) / sr * fps)
    roots: list[np.ndarray] = []
    rots: list[np.ndarray] = []
    nxt = 0

    def sample_until(now_s: float) -> None:
        nonlocal nxt
        while nxt < n and nxt / fps <= now_s:
            pose = picker.sample(nxt / fps)
            if pose is not None:
                roots.append(pose[0])
                rots.append(pose[1])
            elif roots:
                roots.append(roots[-1])
                rots.append(rots[-1])
            nxt += 1

    source = LoopedFeeder(np.asarray(y, dtype=np.float32), make_ring(sr, 1), samplerate=sr)
    with EventLog(None) as events:
        run_session(source, picker, events=events, fast=True, on_frame=sample_until)
    sample_until(np.inf)
    start_s = (n - len(roots)) / fps  # before the first pose nothing is drawn
    drawn = Motion(picker.skeleton, fps, np.array(roots), np.array(rots))
    beats = metrics.motion_beats(drawn) + start_s
    return metrics.hit_f_measure(truth[truth >= start_s], beats)[0]


def play_table(data: Path, n_pieces: int, db: MotionDatabase, cache: Path) -> None:
    paths = sorted((data / "music" / "beats").glob("*.ogg"))[:n_pieces]
    paths += sorted((data / "music" / "recordings").glob("*.ogg"))
    rows = []
    met = synced = n_synced = 0
    for path in paths:
        with tempfile.TemporaryDirectory() as tmp:
            ev = Path(tmp) / "ev.jsonl"
            cmd = [*DANCE, "play", str(path), "--headless", "--fast", "--no-audio-out"]
            cmd += ["--events", str(ev), "--cache", str(cache)]
            r = subprocess.run(cmd, capture_output=True, text=True, cwd=PROJECT_ROOT)
            if r.returncode:
                rows.append([path.stem[:28], f"failed: {r.stderr.strip()[-80:]}", "", "", ""])
                continue
            events = [json.loads(line) for line in ev.read_text().splitlines()]
        # the rest the dancer settles into when the music ends is no move, and its end is
        # provisional (REST_HOLD_S) until a beat comes again: it is left out of the runs
        segs = [e for e in events if e["type"] == "segment" and e["kind"] != "rest"]
        spans = [(float(e["t_s"]), float(e["end_s"]), move_name(str(e["clip"]))) for e in segs]
        n, fewest, longest = variety(spans)
        met += fewest >= 6 and longest <= 16.0
        jumps = sum(e["kind"] == "jump" for e in segs) / max(1, len(segs))
        beats_file = path.with_suffix(".beats")
        drawn = float("nan")
        if beats_file.exists():
            truth = np.loadtxt(beats_file, comments="#", ndmin=2)[:, 0]
            drawn = drawn_hit_f(path, truth, db, cache)
            synced += drawn >= 0.8
            n_synced += 1
        rows.append(
            [
                path.stem[:28],
                str(n),
                fmt(fewest, ".1f"),
                fmt(longest, ".1f"),
                fmt(jumps, ".2f"),
                fmt(drawn, ".2f"),
            ]
        )
    print("(c) dance play --fast with the default library (the streaming picker)")
    heads = ["music", "moves", "fewest/min", "longest run s", "share of jumps", "drawn hit F"]
    print(table(heads, rows))
    print(
        f"variety met on {met}/{len(rows)}; drawn hit F >= 0.8 on {synced}/{n_synced}. share of"
        " jumps: moves that change clip or place\n  in it (issue 13 asks for phrases). drawn"
        " hit F: joint-speed motion beats of the pose the renderer draws (60 fps) against\n"
        "  the exact beats, +-70 ms, from the first drawn frame.\n"
    )


def main() -> int:
    parser = make_parser(__doc__.splitlines()[0])
    parser.add_argument("--pieces", type=int, default=10, help="annotated pieces (default 10)")
    parser.add_argument("--no-play", action="store_true", help="skip (c), the streaming runs")
    args = parser.parse_args()
    print_header("The default motion library (assets/motions)")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        db = MotionDatabase.build(MOTIONS, cache_dir=cache, progress=False)
        naturalness_table(db)
        if not require_dir(args.data / "music" / "beats", "music with exact beats"):
            return 0
        synth_table(args.data, args.pieces, db, cache)
        if not args.no_play:
            play_table(args.data, args.pieces, db, cache)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
