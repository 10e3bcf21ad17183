"""The streaming dancer (realtime_dance) on the 10 annotated pieces, through the CLI.

    python benchmarks/streaming.py [--data DIR] [--repeat N] [--pieces N] [--hour]

(a) Per piece, ``dance play FILE --headless --fast --no-audio-out --events ev.jsonl`` with
the CMU salsa clips: online beat F-measure against the annotated beats (70 ms), the
median |key-pose time - nearest annotated beat| after the first 5 s, the median and
smallest lead (``t_s - emitted_at_s``) of the published beats, lock-in (the first of 4
consecutive beats within 70 ms of annotated ones), with the offline tracker's F and
lock-in beside them. Checks: mean F >= 0.80, key-pose error <= 40 ms, every lead >= 0.2 s,
median lock-in <= 5 s.
(b) Cost: per 10 ms hop (p50 / p99) and per picker decision, in-process on one file,
median over N runs; the share of one core in all.
(c) With ``--hour``: an hour of streaming (a looped file with --fast), RSS at the start
and the end.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import fmt, make_parser, print_header, require_dir, table

from offline import metrics
from offline.audio import load_audio
from offline.music import analyze_music

ROOT = Path(__file__).resolve().parents[1]
DANCE = [sys.executable, "-m", "realtime_dance"]


def _ref_beats(path: Path) -> np.ndarray:
    return np.loadtxt(path.with_suffix(".beats"), comments="#", usecols=0, ndmin=1)


def lock_in_s(est: np.ndarray, ref: np.ndarray, window_s: float = 0.07) -> float:
    """Time of the first of 4 consecutive estimated beats each within the window of a true one."""
    if est.size < 4 or ref.size == 0:
        return float("nan")
    ok = np.min(np.abs(est[:, None] - ref[None, :]), axis=1) <= window_s
    for i in range(est.size - 3):
        if ok[i : i + 4].all():
            return float(est[i])
    return float("nan")


def read_events(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def quality(data: Path, motions: Path, cache: Path, n_pieces: int) -> None:
    rows = []
    fs, errs, locks, leads_min, fs_off, locks_off = [], [], [], [], [], []
    pieces = sorted((data / "music" / "beats").glob("*.ogg"))[:n_pieces]
    for path in pieces:
        ref = _ref_beats(path)
        with tempfile.TemporaryDirectory() as tmp:
            ev_path = Path(tmp) / "ev.jsonl"
            cmd = [*DANCE, "play", str(path), "--headless", "--fast", "--no-audio-out"]
            cmd += ["--events", str(ev_path), "--motions", str(motions), "--cache", str(cache)]
            subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
            ev = read_events(ev_path)
        beats = np.array([e["t_s"] for e in ev if e["type"] == "beat"])
        lead = np.array([e["t_s"] - e["emitted_at_s"] for e in ev if e["type"] == "beat"])
        keys = np.array([e["t_s"] for e in ev if e["type"] == "keypose"])
        f, _, _ = metrics.hit_f_measure(ref, beats)
        late = keys[keys > 5.0]
        err = float(np.median(np.min(np.abs(late[:, None] - ref[None, :]), axis=1)))
        lock = lock_in_s(beats, ref)
        off = analyze_music(path)
        f_off, _, _ = metrics.hit_f_measure(ref, off.beats_s)
        lock_off = lock_in_s(off.beats_s, ref)
        fs.append(f)
        errs.append(err)
        locks.append(lock)
        leads_min.append(float(lead.min()))
        fs_off.append(f_off)
        locks_off.append(lock_off)
        rows.append(
            [
                path.stem,
                fmt(f, ".3f"),
                fmt(1000 * err, ".0f"),
                fmt(float(np.median(lead)), ".3f"),
                fmt(float(lead.min()), ".3f"),
                fmt(lock, ".2f"),
                fmt(f_off, ".3f"),
                fmt(lock_off, ".2f"),
            ]
        )
    print(
        table(
            [
                "piece",
                "online F",
                "key-pose err ms",
                "lead med s",
                "lead min s",
                "lock-in s",
                "offline F",
                "offline lock s",
            ],
            rows,
        )
    )
    print(
        f"\nmean online F {np.mean(fs):.3f} (check >= 0.80), offline {np.mean(fs_off):.3f}; "
        f"key-pose error median of medians {1000 * np.median(errs):.0f} ms, worst "
        f"{1000 * np.max(errs):.0f} ms (check <= 40); smallest lead {np.min(leads_min):.3f} s "
        f"(check >= 0.2); median lock-in {np.nanmedian(locks):.2f} s (check <= 5), offline "
        f"{np.nanmedian(locks_off):.2f} s\n"
    )


def cost(data: Path, motions: Path, cache: Path, repeat: int) -> None:
    from offline.motion.database import MotionDatabase
    from offline.synthesis.graph import build_graph
    from realtime_dance.picker import Picker
    from realtime_dance.session import EventLog, LoopedFeeder, make_ring, run_session
    from realtime_dance.stream.analysis import StreamAnalyzer

    path = data / "music" / "beats" / "chemistry_lab.ogg"
    y, sr = load_audio(path, sr=None)
    db = MotionDatabase.build(motions, cache_dir=cache, progress=False)
    graph = build_graph(db, cache_dir=cache)
    p50, p99, pick, core = [], [], [], []
    for _ in range(repeat):
        picker = Picker(db, graph)
        source = LoopedFeeder(y, make_ring(sr, 1), samplerate=sr)
        with EventLog(None) as ev:
            stats = run_session(source, picker, events=ev, fast=True, collect_costs=True)
        # per hop exactly: one hop of samples per push, as a 10 ms audio callback delivers
        an = StreamAnalyzer(sr)
        hop = an.cqt.hop_length
        hops = np.empty(len(y) // hop)
        for i in range(hops.size):
            t0 = time.perf_counter()
            an.push(y[i * hop : (i + 1) * hop])
            hops[i] = time.perf_counter() - t0
        p50.append(np.percentile(hops, 50))
        p99.append(np.percentile(hops, 99))
        pick.append(np.median(stats.pick_costs_s))
        core.append(stats.wall_s / stats.audio_s)
    print(f"Cost on {path.name} ({len(y) / sr:.0f} s at {sr} Hz), median of {repeat} runs:")
    print(
        table(
            ["quantity", "value", "target"],
            [
                ["analysis per hop, p50", f"{1000 * np.median(p50):.3f} ms", "<= 0.5 ms"],
                ["analysis per hop, p99", f"{1000 * np.median(p99):.3f} ms", "-"],
                ["picker per decision, median", f"{1000 * np.median(pick):.3f} ms", "<= 5 ms"],
                ["whole loop, share of one core", f"{100 * np.median(core):.1f} %", "< 10 %"],
            ],
        )
    )
    print()


def hour(data: Path, motions: Path, cache: Path) -> None:
    path = data / "music" / "beats" / "chemistry_lab.ogg"
    y, sr = load_audio(path, sr=None)
    loops = int(np.ceil(3600 / (len(y) / sr)))
    t0 = time.perf_counter()
    cmd = [*DANCE, "play", str(path), "--headless", "--fast", "--loop", str(loops)]
    cmd += ["--motions", str(motions), "--cache", str(cache)]
    out = subprocess.run(
        cmd,
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    ).stdout
    print(
        f"An hour of streaming ({loops} x {path.name}, --fast), {time.perf_counter() - t0:.0f} s:"
    )
    print(out.strip())
    print()


def main() -> int:
    parser = make_parser(__doc__.splitlines()[0])
    parser.add_argument("--pieces", type=int, default=10, help="annotated pieces (default 10)")
    parser.add_argument("--hour", action="store_true", help="also stream an hour (about 2 min)")
    args = parser.parse_args()
    data = args.data
    motions = data / "motion" / "cmu_salsa"
    if not require_dir(motions, "CMU salsa clips") or not require_dir(
        data / "music" / "beats", "annotated music"
    ):
        return 0
    print_header("Streaming dancer on music/beats with motion/cmu_salsa", repeat=args.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        if args.pieces > 0:
            quality(data, motions, cache, args.pieces)
        cost(data, motions, cache, args.repeat)
        if args.hour:
            hour(data, motions, cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
