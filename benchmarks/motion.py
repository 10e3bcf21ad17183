"""Motion analysis on the CMU salsa clips: key-pose rates, intervals, intensity, speed.

    python benchmarks/motion.py [--data DIR] [--repeat N]

Per clip: duration, key-poses per second, a histogram of key-pose intervals, the range of
the interval intensity (Eq. 6). Then the library build over all 14 clips, cold (empty
cache: parse, body model, features, cache write) and warm (everything from the cache),
each the median of N runs, against the targets of 3 s cold and 0.3 s warm. Last, the cold
build on 1 and 2 processes (``MotionDatabase.build(workers=...)``) of the 14 clips and of 4x
them (time-shifted copies, as ``synthesis.py``'s speed table), median of N, and the ratio.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import fmt, make_parser, median_time, print_header, require_dir, table

from offline.motion.database import MotionDatabase

BINS_S = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, np.inf)


def _histogram(intervals_s: np.ndarray) -> str:
    counts, _ = np.histogram(intervals_s, bins=BINS_S)
    return " ".join(f"{c:3d}" for c in counts)


def main() -> int:
    args = make_parser(__doc__.splitlines()[0]).parse_args()
    folder = args.data / "motion" / "cmu_salsa"
    if not require_dir(folder, "CMU salsa clips"):
        return 0
    print_header("Motion analysis (offline.motion) on motion/cmu_salsa", repeat=args.repeat)
    cache = Path(tempfile.mkdtemp(prefix="dance-bench-cache-"))
    try:
        db = MotionDatabase.build(folder, cache_dir=cache, progress=False)
        rows = []
        all_intervals = []
        for c in db.clips:
            f = c.features
            iv = np.diff(f.keyposes_s)
            all_intervals.append(iv)
            fi = f.interval_intensity
            rows.append(
                [
                    c.name.replace("_scaled.bvh", ""),
                    fmt(c.duration_s, ".1f"),
                    f.keyposes.size,
                    fmt(f.keypose_rate(), ".2f"),
                    fmt(float(np.median(iv)) if iv.size else None, ".2f"),
                    _histogram(iv),
                    f"{fi.min():.1f}..{fi.max():.1f}" if fi.size else "-",
                ]
            )
        iv_all = np.concatenate(all_intervals)
        rates = [c.features.keypose_rate() for c in db.clips]
        rows.append(
            [
                "all",
                fmt(db.total_duration_s, ".1f"),
                sum(c.features.keyposes.size for c in db.clips),
                f"{min(rates):.2f}..{max(rates):.2f}",
                fmt(float(np.median(iv_all)), ".2f"),
                _histogram(iv_all),
                "",
            ]
        )
        edges = " ".join(f"{b:g}" for b in BINS_S[1:-1])
        print(
            table(
                [
                    "clip",
                    "dur s",
                    "keyposes",
                    "per s",
                    "median gap s",
                    f"gaps histogram (edges {edges} s)",
                    "intensity (Eq. 6)",
                ],
                rows,
                rules=[len(rows) - 1],
            )
        )
        print("\nper s: key-poses per second (the check asks 0.5 to 4 in every clip).")
        print("intensity: min..max of the mean instant intensity between key-poses [rad/s].\n")

        def cold() -> MotionDatabase:
            shutil.rmtree(cache, ignore_errors=True)
            return MotionDatabase.build(folder, cache_dir=cache, progress=False)

        def warm() -> MotionDatabase:
            return MotionDatabase.build(folder, cache_dir=cache, progress=False)

        t_cold, d_cold = median_time(cold, args.repeat)
        t_warm, d_warm = median_time(warm, args.repeat)
        print(
            table(
                [
                    "library build, 14 clips",
                    "median s",
                    "analysed",
                    "from cache",
                    "target s",
                    "target / measured",
                ],
                [
                    [
                        "cold (empty cache)",
                        fmt(t_cold),
                        d_cold.analysed,
                        d_cold.cached,
                        "3.0",
                        fmt(3.0 / t_cold, ".1f"),
                    ],
                    [
                        "warm (cached)",
                        fmt(t_warm),
                        d_warm.analysed,
                        d_warm.cached,
                        "0.3",
                        fmt(0.3 / t_warm, ".1f"),
                    ],
                ],
            )
        )
        print(f"\nwarm / cold = {t_warm / t_cold:.3f}")
        pool_table(folder, cache, args.repeat)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return 0


def pool_table(folder: Path, cache: Path, repeat: int) -> None:
    """Cold library builds on one and two processes, the 14 clips and 4x them."""
    from synthesis import _scaled_library

    rows = []
    scratch = Path(tempfile.mkdtemp(prefix="dance-bench-lib-"))
    try:
        for factor in (1, 4):
            lib = folder if factor == 1 else _scaled_library(folder, factor, scratch / "x4")
            times = {}
            for workers in (1, 2):

                def cold(w: int = workers, lib_: Path = lib) -> MotionDatabase:
                    shutil.rmtree(cache, ignore_errors=True)
                    return MotionDatabase.build(lib_, cache_dir=cache, progress=False, workers=w)

                times[workers], db = median_time(cold, repeat)
            rows.append(
                [
                    f"{len(db.clips)} clips",
                    fmt(times[1], ".2f"),
                    fmt(times[2], ".2f"),
                    fmt(times[1] / times[2], ".2f"),
                ]
            )
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print()
    print(table(["cold build", "1 process s", "2 processes s", "speed-up"], rows))
    print(
        "2 processes: this one and one spawned worker, which spends about a second importing\n"
        "before its first clip (offline.motion.database._analyse_in_pool).\n"
    )


if __name__ == "__main__":
    sys.exit(main())
