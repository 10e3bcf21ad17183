"""Dance synthesis (offline.synthesis) on the 10 annotated pieces with the CMU salsa clips.

    python benchmarks/synthesis.py [--data DIR] [--repeat N] [--pieces N] [--only-contact]
                                   [--only-speed] [--libraries DIR]

(a) Quality, per piece: ours next to a baseline that joins random library pieces with the
same transitions (no rhythm or intensity matching): beat alignment music -> motion
(sigma 50 ms, motion beats from the independent joint-speed detector) and its ratio to the
baseline (check >= 1.5); key-pose hit F against the beats (+-70 ms; check >= 0.7); foot
skating of the dance against the source clips' own (check: no worse than theirs + 0.02);
seam jerk ratio (check <= 1.5).
(c) Contact, seams and the ending (issue 15), per piece, read from the BVH file
``dance synth`` writes (:func:`offline.motion.bvh.write_bvh` with ``on_floor``): frames with
a foot more than 1 cm under the floor (check 0 %); the largest per-frame joint displacement
within 0.25 s of a seam against the source clips' 99th percentile of the same (check <=),
beside the same of the pieces as their clips play them (no join) and within 50 ms of a seam;
the beat alignment against the annotated beats beside the report's own (against our
tracker's beats); after the last beat + 2 beats the fastest joint-speed frame (check: still,
< 0.03 m/s mean over joints, breathing only) and whether the final pose stands (both feet
down: each foot's lowest point within 4 cm of the floor; the ankles no more than 45 cm apart).
(b) Speed: 60 s of music (Vibe Ace) with the salsa library, time per stage, median of N
(target: under 10 s in all), and how it grows with the library: 1x, 10x and 100x the clips
(time-shifted copies; check: 100x <= 10x the 1x time), beside the whole search of every
clip for every slot (what the rhythm index saves, and what it costs the dance). Then
what a user waits for: the command ``dance synth`` of Vibe Ace with the 14 clips from start
to exit, warm cache, wall time of N runs after one that warms it (check: median <= 3 s).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import fmt, make_parser, median_time, print_header, require_dir, table

from offline import metrics
from offline.motion.body import body_frames
from offline.motion.bvh import write_bvh
from offline.motion.database import MotionDatabase
from offline.motion.features import motion_features
from offline.music import MusicAnalysis, analyze_music
from offline.synthesis.candidates import STRETCHES, make_slots, rhythm_scores
from offline.synthesis.report import dance_metrics, random_dance
from offline.synthesis.synthesize import (
    SNAP_TOLERANCE_S,
    Dance,
    library_fps,
    played_pieces,
    synthesize,
    time_map,
)


def quality(data: Path, cache: Path, n_pieces: int) -> None:
    db = MotionDatabase.build(data / "motion" / "cmu_salsa", cache_dir=cache, progress=False)
    rows = []
    loss_rows = []
    checks = {"align": 0, "f": 0, "skate": 0, "jerk": 0}
    pieces = sorted((data / "music" / "beats").glob("*.ogg"))[:n_pieces]
    for path in pieces:
        music = analyze_music(path)
        dance = synthesize(music, db, cache_dir=str(cache))
        ours = dance_metrics(dance, music, db)
        loss_rows.append([path.stem, *hit_f_losses(dance, music, db)])
        base = dance_metrics(random_dance(music, db, seed=0, cache_dir=str(cache)), music, db)
        truth = np.loadtxt(path.with_suffix(".beats"), comments="#", ndmin=2)[:, 0]
        kp = motion_features(body_frames(dance.motion)).keyposes_s
        f_truth = metrics.hit_f_measure(truth, kp)[0]
        ratio = ours["beat_alignment_music_to_motion"] / max(
            base["beat_alignment_music_to_motion"], 1e-9
        )
        skate_ok = ours["foot_skating_ratio"] <= ours["source_foot_skating_ratio"] + 0.02
        checks["align"] += ratio >= 1.5
        checks["f"] += ours["keypose_hit_f"] >= 0.7
        checks["skate"] += skate_ok
        checks["jerk"] += ours["seam_jerk_ratio"] <= 1.5
        rows.append(
            [
                path.stem,
                fmt(music.tempo_bpm, ".0f"),
                fmt(ours["beat_alignment_music_to_motion"]),
                fmt(base["beat_alignment_music_to_motion"]),
                fmt(ratio, ".2f"),
                fmt(ours["keypose_hit_f"], ".2f"),
                fmt(f_truth, ".2f"),
                fmt(base["keypose_hit_f"], ".2f"),
                fmt(ours["foot_skating_ratio"]),
                fmt(ours["source_foot_skating_ratio"]),
                fmt(base["foot_skating_ratio"]),
                fmt(ours["seam_jerk_ratio"], ".2f"),
                fmt(base["seam_jerk_ratio"], ".2f"),
                fmt(ours["intensity_correlation"], ".2f"),
            ]
        )
    n = len(rows)
    print(
        table(
            [
                "piece",
                "BPM",
                "align",
                "base",
                "x base",
                "hit F",
                "F annot",
                "base F",
                "skate",
                "source",
                "base skate",
                "seam jerk",
                "base jerk",
                "int corr",
            ],
            rows,
        )
    )
    print(
        f"\nchecks met: alignment >= 1.5x baseline {checks['align']}/{n}; hit F >= 0.7 "
        f"{checks['f']}/{n}; skating <= source + 0.02 {checks['skate']}/{n}; seam jerk <= 1.5 "
        f"{checks['jerk']}/{n}"
    )
    print(
        "align: music -> motion beat alignment (sigma 50 ms); base: random pieces, same joins;\n"
        "hit F against our tracker's beats (what the dance was made for), F annot against the\n"
        "annotated beats.\n"
    )
    print("Where the key-pose hit F is lost:")
    print(
        table(
            ["piece", "oracle", "chosen", "planned F", "hit F", "kept far", "kept at seam"],
            loss_rows,
        )
    )
    print(
        "oracle: per slot the best on-beat rhythm score of any clip, stretch and anchor (Eq. 22,\n"
        "beat-weighted mean); chosen: the chosen pieces' scores; planned F: the clips' key-poses\n"
        "mapped through the time warp, against the beats; hit F: key-poses re-detected on the\n"
        "finished dance; kept: share of the key-poses snapped onto a beat that are re-detected\n"
        "within 70 ms, farther than 0.25 s from a seam and nearer.\n"
    )


def hit_f_losses(dance: Dance, music: MusicAnalysis, db: MotionDatabase) -> list[str]:
    """The hit F from the best possible rhythm score to the re-detected key-poses."""
    beats = np.asarray(music.beats_s)
    best, weights = [], []
    for slot in make_slots(music):
        rel = slot.beats_s - slot.start_s
        if rel.size == 0:
            continue
        top = 0.0
        for clip in db.clips:
            keys = clip.features.keyposes_s
            for st in STRETCHES:
                anchors = keys - st * rel[0]
                ok = (anchors >= 0) & (anchors + st * slot.duration_s <= clip.duration_s)
                if ok.any():
                    sc = rhythm_scores(anchors[ok], float(st), rel, keys, slot.duration_s)
                    top = max(top, float(sc.max()))
        best.append(top)
        weights.append(rel.size)
    planned = []
    for cand, slot in zip(dance.chosen, dance.slots, strict=True):
        keys = db.clips[cand.clip].features.keyposes_s
        t = np.linspace(slot.start_s, slot.end_s, 4000)
        tau = time_map(cand, slot, keys, t, tolerance_s=SNAP_TOLERANCE_S)
        inside = keys[(keys >= tau[0]) & (keys < tau[-1])]
        planned.extend(np.interp(inside, tau, t))
    planned_s = np.asarray(planned)
    found = motion_features(body_frames(dance.motion)).keyposes_s
    snapped = planned_s[np.min(np.abs(planned_s[:, None] - beats[None, :]), axis=1) < 0.002]
    dist = np.min(np.abs(snapped[:, None] - found[None, :]), axis=1)
    seams = dance.seam_frames / dance.motion.fps
    near = (
        np.min(np.abs(snapped[:, None] - seams[None, :]), axis=1) < 0.25
        if seams.size
        else np.zeros(snapped.size, dtype=bool)
    )
    kept = dist <= metrics.WINDOW_S

    def share(mask: np.ndarray) -> str:
        return fmt(float(kept[mask].mean()), ".2f") if mask.any() else "-"

    return [
        fmt(float(np.average(best, weights=weights)), ".2f"),
        fmt(float(np.mean([c.score for c in dance.chosen])), ".2f"),
        fmt(metrics.hit_f_measure(beats, planned_s)[0], ".2f"),
        fmt(metrics.hit_f_measure(beats, found)[0], ".2f"),
        share(~near),
        share(near),
    ]


def passages_skating(dance: Dance, db: MotionDatabase) -> float:
    """Foot skating of the passages the dance is made of, each as its clip plays it: the
    chosen piece's span of its clip at its stretch (the linear map), no seams, no facing,
    no foot planting; frames pooled over the pieces."""
    hits = frames = 0
    for cand, slot in zip(dance.chosen, dance.slots, strict=True):
        clip = db.clips[cand.clip].motion
        tt = cand.clip_time(np.arange(slot.start_s, slot.end_s, 1.0 / clip.fps), slot)
        tt = tt[(tt >= 0.0) & (tt <= clip.duration_s)]
        if tt.size < 4:
            continue
        # a mirrored piece skates as its original: left for right, the same speeds
        ratio = metrics.foot_skating_ratio(clip.sample(tt))
        hits += ratio * tt.size
        frames += tt.size
    return hits / frames if frames else float("nan")


def played_steps(dance: Dance, db: MotionDatabase) -> np.ndarray:
    """The largest joint displacement between frames ``f`` and ``f + 1`` [m] of the pieces
    as their clips play them (time-warped onto their slots, not joined: no blend, facing,
    lift or planting), shape ``(T - 1,)`` like the dance's; NaN across each seam."""
    fps = library_fps(db)
    duration = (dance.motion.n_frames - 1) / fps
    out = []
    for piece in played_pieces(dance.chosen, dance.slots, db, fps=fps, duration_s=duration):
        out.append(np.linalg.norm(np.diff(piece.positions(), axis=0), axis=-1).max(axis=1))
        out.append(np.full(1, np.nan))
    return np.concatenate(out)[: dance.motion.n_frames - 1]


AT_SEAM_S: float = 0.05
"""(c)'s narrow window: the frames within this of a seam are the join itself [s]."""


def contact(data: Path, cache: Path, n_pieces: int) -> None:
    """(c): contact with the floor, seam jumps and the ending, on the written BVH files."""
    from offline.metrics import foot_points, joint_speed
    from offline.motion.body import map_skeleton
    from offline.motion.bvh import read_bvh

    db = MotionDatabase.build(data / "motion" / "cmu_salsa", cache_dir=cache, progress=False)
    src = np.concatenate(
        [
            np.linalg.norm(np.diff(c.motion.positions(), axis=0), axis=-1).max(axis=1)
            for c in db.clips
        ]
    )
    p99, src_max = float(np.percentile(src, 99)), float(src.max())
    names = ("floor", "seam", "played", "excess", "at", "skate", "passages", "still", "stand")
    rows, checks = [], {k: 0 for k in names}
    pieces = sorted((data / "music" / "beats").glob("*.ogg"))[:n_pieces]
    tmp = Path(tempfile.mkdtemp(prefix="dance-bench-bvh-"))
    try:
        for path in pieces:
            music = analyze_music(path)
            dance = synthesize(music, db, cache_dir=str(cache))
            ours = dance_metrics(dance, music, db)
            bvh = tmp / f"{path.stem}.bvh"
            write_bvh(dance.motion, bvh, on_floor=True)
            m = read_bvh(bvh)
            fps = m.fps
            lowest = foot_points(m)[..., 1].reshape(-1, m.n_frames).min(axis=0)
            under = float(np.mean(lowest < -0.01))
            step = np.linalg.norm(np.diff(m.positions(), axis=0), axis=-1).max(axis=1)
            t = (np.arange(step.size) + 0.5) / fps
            seams = np.asarray(dance.seam_frames, dtype=float) / fps
            played = played_steps(dance, db)
            near = np.zeros(step.size, dtype=bool)
            at = np.zeros(step.size, dtype=bool)
            excess = 0.0  # the most a seam's window moves faster than its pieces do
            for s_ in seams:
                w = np.abs(t - s_) <= 0.25
                near |= w
                at |= np.abs(t - s_) <= AT_SEAM_S
                if w.any() and np.isfinite(played[w]).any():
                    excess = max(excess, float(step[w].max() - np.nanmax(played[w])))
            seam_max = float(step[near].max()) if near.any() else 0.0
            played_max = float(np.nanmax(played[near])) if near.any() else 0.0
            at_max = float(step[at].max()) if at.any() else 0.0
            skate = metrics.foot_skating_ratio(m)
            passages = passages_skating(dance, db)
            truth = np.loadtxt(path.with_suffix(".beats"), comments="#", ndmin=2)[:, 0]
            mb = metrics.motion_beats(m)
            align_true = metrics.beat_alignment(truth[truth >= 5.0], mb)
            last = float(music.beats_s[-1])
            period = float(np.median(np.diff(music.beats_s)))
            speed_ = joint_speed(m)
            tt = np.arange(m.n_frames) / fps
            after = tt > last + 2 * period
            still = float(speed_[after].max()) if after.any() else float("nan")
            pts = map_skeleton(m.skeleton).points(m)
            feet_low = foot_points(m)[..., 1][:, :, -1].min(axis=1)  # each foot, last frame
            gap = pts["l_ankle"][-1] - pts["r_ankle"][-1]
            stands = bool(np.all(feet_low <= 0.04) and np.hypot(gap[0], gap[2]) <= 0.45)
            checks["floor"] += under == 0.0
            checks["seam"] += seam_max <= p99
            checks["played"] += played_max <= p99
            checks["excess"] += excess <= 0.01
            checks["at"] += at_max <= p99
            checks["skate"] += skate <= ours["source_foot_skating_ratio"]
            checks["passages"] += skate <= passages
            checks["still"] += bool(still < 0.03) if after.any() else True
            checks["stand"] += stands
            rows.append(
                [
                    path.stem,
                    fmt(100 * under, ".1f"),
                    fmt(100 * float(lowest.min()), ".1f"),
                    fmt(100 * seam_max, ".1f"),
                    fmt(100 * played_max, ".1f"),
                    fmt(100 * excess, ".1f"),
                    fmt(100 * at_max, ".1f"),
                    fmt(100 * float(step.max()), ".1f"),
                    fmt(skate),
                    fmt(ours["source_foot_skating_ratio"]),
                    fmt(passages),
                    fmt(ours["beat_alignment_music_to_motion"]),
                    fmt(align_true),
                    fmt(m.duration_s - last, ".1f"),
                    fmt(still, ".3f"),
                    "yes" if stands else "no",
                ]
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = len(rows)
    print(
        table(
            [
                "piece",
                "under 1cm %",
                "lowest cm",
                "seam jump cm",
                "as played cm",
                "excess cm",
                "at seam cm",
                "max jump cm",
                "skating",
                "sources",
                "passages",
                "align (ours)",
                "align (annot)",
                "tail s",
                "still m/s",
                "stands",
            ],
            rows,
        )
    )
    print(
        f"\nchecks met: no foot > 1 cm under the floor {checks['floor']}/{n}; seam jump <= the "
        f"sources' p99 ({100 * p99:.1f} cm per frame; their largest {100 * src_max:.1f}) "
        f"{checks['seam']}/{n}, the pieces' own there (as played) <= it {checks['played']}/{n}, "
        f"no seam more than 1 cm over its pieces {checks['excess']}/{n}, the join itself "
        f"(+-{1000 * AT_SEAM_S:.0f} ms) <= it {checks['at']}/{n}; foot skating <= the source "
        f"clips' {checks['skate']}/{n}, <= the danced passages' own {checks['passages']}/{n}; "
        f"still two beats after the last {checks['still']}/{n}; the last pose stands "
        f"{checks['stand']}/{n}"
    )
    print(
        "jump: the largest displacement of any joint between two frames (at seams: within 0.25 s\n"
        "of one); as played: the same of the pieces as their clips play them, time-warped onto\n"
        "their slots, not joined; excess: the most any seam's window exceeds its pieces' own;\n"
        "at seam: within 50 ms of one (the join itself); skating: frames with a foot sliding\n"
        "faster than 0.75 m/s within 5 cm of the floor (offline.metrics), the dance's and the\n"
        "source clips' it uses (whole), and of the passages it is made of as they play in\n"
        "their clips (each piece's span at its stretch, no seams, facing or planting);\n"
        "align: music -> motion (sigma 50 ms, joint-speed motion\n"
        "beats), against our tracker's beats (the report's) and against the annotated ones after\n"
        "5 s; tail: music after the last beat; still: the fastest frame (mean joint speed) two\n"
        "beats after it.\n"
    )


SHIFT_STEP_S: float = 0.025
"""The n-th copy of a clip in a scaled library starts n times this much later."""
SCALES: tuple[int, ...] = (1, 10, 100)
"""Library sizes of the speed table, in copies of each salsa take."""


def _scaled_library(src: Path, factor: int, root: Path) -> Path:
    """A folder of ``factor`` x the clips of ``src``: each original and ``factor - 1`` copies
    of it, the n-th cut to start ``n`` x :data:`SHIFT_STEP_S` later (its key-poses are the
    original's, moved).

    The copies are written once into ``root/copies`` and kept there (a 100x library is
    1,400 files, two minutes to write); ``root/x<factor>`` links to those it needs.
    (Mirrored copies would be the other natural choice, but the CMU skeleton is not
    left-right symmetric to the millimetre, so a mirror is not the same skeleton.)"""
    from offline.motion.bvh import read_bvh

    copies = root / "copies"
    out = root / f"x{factor}"
    copies.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    for path in sorted(src.glob("*.bvh")):
        m = None
        for k in range(factor):
            name = f"{path.stem}_v{k:02d}.bvh"
            if not (copies / name).is_file():
                m = m or read_bvh(path)
                write_bvh(m.cut(round(k * SHIFT_STEP_S * m.fps), m.n_frames), copies / name)
            if not (out / name).exists():
                (out / name).symlink_to(copies / name)
    return out


def command_wall(data: Path, cache: Path, repeat: int) -> None:
    """Wall time of the whole ``dance synth`` command, start-up and imports included."""
    song = data / "music" / "recordings" / "Kevin_MacLeod_-_Vibe_Ace.hq.ogg"
    if not song.is_file():
        print(f"{song} not found: command timing skipped")
        return
    salsa = data / "motion" / "cmu_salsa"
    # the first run warms the cache
    runs = [_command(str(song.resolve()), salsa, cache) for _ in range(max(1, repeat) + 1)]
    times = [wall for wall, _ in runs[1:]]
    med = statistics.median(times)
    bytecode = "off" if os.environ.get("PYTHONDONTWRITEBYTECODE") else "on"
    print(
        f"`dance synth` of Vibe Ace with the 14 clips, warm cache, wall over {len(times)} runs: "
        f"median {med:.2f} s (min {min(times):.2f}, max {max(times):.2f}; check <= 3 s: "
        f"{'met' if med <= 3.0 else 'not met'}); .pyc caching {bytecode}\n"
    )


def speed(data: Path, cache: Path, libraries: Path, repeat: int) -> None:
    song = data / "music" / "recordings" / "Kevin_MacLeod_-_Vibe_Ace.hq.ogg"
    if not song.is_file():
        print(f"{song} not found: speed table skipped")
        return
    salsa = data / "motion" / "cmu_salsa"
    music = analyze_music(song)
    db = MotionDatabase.build(salsa, cache_dir=cache, progress=False)
    synthesize(music, db, cache_dir=str(cache))  # graph into the cache

    def run():  # type: ignore[no-untyped-def]
        m = analyze_music(song)
        return m, synthesize(m, db, cache_dir=str(cache))

    total, (m, dance) = median_time(run, repeat)
    stages = [["music analysis", fmt(sum(m.timings_s.values()))]]
    stages += [[k, fmt(v)] for k, v in dance.timings_s.items() if k != "total"]
    stages.append(["total (wall)", fmt(total)])
    print(f"Vibe Ace ({music.duration_s:.1f} s) with the 14 salsa clips, median of {repeat}:")
    print(table(["stage", "s"], stages))
    print(f"target: under 10 s in all -> {total:.2f} s ({10 / total:.1f}x under)\n")

    scaling(salsa, music, libraries, repeat)


def scaling(salsa: Path, music: MusicAnalysis, libraries: Path, repeat: int) -> None:
    """Synthesis time against library size (:data:`SCALES`), the index against the whole
    search (offline.synthesis.candidates: above INDEX_MIN_CLIPS clips a slot is searched
    among the clips its rhythm index ranks best)."""
    import offline.synthesis.synthesize as synth_mod

    rows = []
    ref = None
    for factor in SCALES:
        lib = _scaled_library(salsa, factor, libraries)
        n_files = len(list(lib.glob("*.bvh")))
        print(f"  ({factor}x: {n_files} clips, analysed once into the cache ...)", file=sys.stderr)
        MotionDatabase.build(lib, cache_dir=libraries / "cache", progress=False)
        t_load, dbx = median_time(
            lambda lib=lib: MotionDatabase.build(
                lib, cache_dir=libraries / "cache", progress=False
            ),
            1,
        )
        cache = str(libraries / "cache")
        synthesize(music, dbx, cache_dir=cache)  # the index and the stances into the cache
        t, d = median_time(
            lambda dbx=dbx, cache=cache: synthesize(music, dbx, cache_dir=cache), repeat
        )
        ref = ref or t
        limit = synth_mod.INDEX_MIN_CLIPS
        try:
            synth_mod.INDEX_MIN_CLIPS = 1 << 30  # the whole library, every slot
            t_whole = time.perf_counter()
            whole = synthesize(music, dbx, cache_dir=cache)
            t_whole = time.perf_counter() - t_whole
        finally:
            synth_mod.INDEX_MIN_CLIPS = limit
        wall, peak_mb = _command(str(Path(music.source).resolve()), lib, libraries / "cache")
        n_nodes = sum(c.features.keyposes.size for c in dbx.clips)
        rows.append(
            [
                f"{factor}x",
                len(dbx.clips),
                n_nodes,
                fmt(t_load, ".1f"),
                fmt(t),
                fmt(t / ref, ".2f"),
                fmt(d.timings_s["candidates"]),
                fmt(whole.timings_s["candidates"]),
                fmt(t_whole),
                f"{np.mean([c.score for c in d.chosen]):.3f} / "
                f"{np.mean([c.score for c in whole.chosen]):.3f}",
                f"{d.coefficient:.3f} / {whole.coefficient:.3f}",
                f"{d.relaxed[0]:g}, {d.relaxed[1]:g}",
                fmt(wall, ".1f"),
                f"{peak_mb:.0f}",
            ]
        )
    print("synthesis time against library size (library analysed and cached), median of", repeat)
    print(
        table(
            [
                "library",
                "clips",
                "key-poses",
                "load s",
                "synth s",
                "/ 1x",
                "candidates s",
                "whole: cand. s",
                "whole: synth s",
                "rhythm (index / whole)",
                "Eq. 25 (index / whole)",
                "edges at",
                "command s",
                "peak MB",
            ],
            rows,
        )
    )
    print(
        "check: 100x <= 10x the 1x synth time. load: reading the analysed library from the cache\n"
        "(before synthesis, not in synth s). whole: every clip searched for every slot, one run.\n"
        "rhythm: mean Eq. 22 score of the chosen pieces; edges at: the connectivity thresholds\n"
        "(pose, move) the intensity matching ended at (-1, 0: any seam). command: `dance synth`\n"
        "of the song with the library, warm cache, wall from start to exit (library loading\n"
        "included), one run; peak MB: its largest resident memory.\n"
    )


_TIMED = """
import os, subprocess, sys, time
t0 = time.perf_counter()
p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
err = p.stderr.read()
_, status, usage = os.wait4(p.pid, 0)
sys.stderr.buffer.write(err[-500:])
print(time.perf_counter() - t0, usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""
"""Runs a command and prints its wall time [s], peak memory [kB] and exit code. The command
is started from this small process: a child's peak memory counts what it had before its
exec, and a child forked from the benchmark (5 GB with a 100x library loaded) would read
as big as the benchmark."""


def _command(song: str, motions: Path, cache: Path) -> tuple[float, float]:
    """Wall time [s] and peak resident memory [MB] of one ``dance synth`` of ``song``."""
    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "realtime_dance", "synth", song, "-o", f"{tmp}/d.bvh"]
        cmd += ["--motions", str(motions), "--cache", str(cache)]
        r = subprocess.run(
            [sys.executable, "-c", _TIMED, *cmd], cwd=root, capture_output=True, text=True
        )
    wall, peak_kb, code = r.stdout.split()
    if int(code):
        raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr}")
    return float(wall), float(peak_kb) / 1024.0


def main() -> int:
    p = make_parser(__doc__.splitlines()[0])
    p.add_argument("--pieces", type=int, default=10, help="how many annotated pieces (default 10)")
    p.add_argument("--only-contact", action="store_true", help="only table (c)")
    p.add_argument(
        "--only-speed", action="store_true", help="only (b), the speed tables and the command"
    )
    p.add_argument(
        "--libraries",
        type=Path,
        default=None,
        help="folder to keep the scaled libraries of (b) and their analyses in between runs "
        "(default: a temporary one; the 100x library takes about 5 minutes to write and analyse)",
    )
    args = p.parse_args()
    if not require_dir(args.data / "motion" / "cmu_salsa", "CMU salsa clips"):
        return 0
    print_header("Dance synthesis on music/beats with motion/cmu_salsa", repeat=args.repeat)
    cache = Path(tempfile.mkdtemp(prefix="dance-bench-cache-"))
    try:
        if not (args.only_contact or args.only_speed):
            quality(args.data, cache, args.pieces)
        if not args.only_speed:
            contact(args.data, cache, args.pieces)
        if args.repeat > 0 and not args.only_contact:
            libraries = args.libraries or cache / "libraries"
            speed(args.data, cache, libraries, args.repeat)
            command_wall(args.data, cache, args.repeat)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
