"""Clean the CMU salsa clips into the default motion library (``assets/motions/cmu_salsa``).

Usage: ``python scripts/clean_cmu_salsa.py [--src ../shared/data/motion/cmu_salsa]
[--out assets/motions/cmu_salsa]``.

The 14 clips of CMU subjects 60 and 61 (mocap.cs.cmu.edu, free for any use; "The data used
in this project was obtained from mocap.cs.cmu.edu. The database was created with funding
from NSF EIA-0196217.") are real dancing: weight through the hips, soft knees, the torso
and shoulders taking part. The procedural moves of ``scripts/make_motions.py`` share their
body model, so both live in one library and the dance can pass from one to the other.
Per clip, in this order:

1. **The body only.** Fingers and eyes are dropped; the 21 remaining joints keep their
   local rotations and are written on the procedural clips' skeleton (the same offsets to
   0.1 mm, with their hand and head End Sites), so every default clip has one skeleton.
2. **The first-frame glitch cut.** Every take opens with 3-4 frames in which joints move at
   20-30 m/s (the capture settling); the clip starts at the first frame after which no
   joint moves faster than :data:`START_SPEED_MS` or turns faster than
   :data:`GLITCH_TURN_DEG` for :data:`START_CALM_S`.
3. **Marker glitches mended.** A few takes have single-frame jumps mid-clip (a hand at
   20 m/s, a foot at 39 m/s, a neck turning 50 degrees in a frame): frames where a joint
   moves faster than :data:`GLITCH_SPEED_MS` (salsa feet peak at about 7.5 m/s) or turns
   faster than :data:`GLITCH_TURN_DEG`, widened by
   :data:`GLITCH_PAD` frames, are re-interpolated between the good frames around them
   (root linearly, rotations by slerp).
4. **Resampled to 60 fps** (:meth:`offline.motion.skeleton.Motion.resample`).
5. **One floor for all.** The floor of a clip is the median height of the lowest foot
   point (ankle or toe tip) over its stance frames (toe slower than
   :data:`STANCE_SPEED_MS`); the root is shifted so that height is y = 0. The two subjects
   stood 3 and 6 cm above their clips' y = 0.
6. **No foot through the floor.** The rigid foot model (ankle to toe tip, no toe joint)
   dips its tip below the floor when the dancer rises onto the ball of the foot; the
   whole body is lifted by the depth, smoothed over :data:`LIFT_SMOOTH_S`, so no foot
   point is below y = 0 (the lift is at most a few cm, and only in those frames).

Writes one BVH per clip (4 decimals, about 0.5 MB each) and ``README.md`` with what was
done to each. Deterministic.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from offline.metrics import foot_points  # noqa: E402
from offline.motion.bvh import read_bvh, write_bvh  # noqa: E402
from offline.motion.skeleton import Motion, quat_slerp  # noqa: E402

DEFAULT_SRC = REPO.parent / "shared" / "data" / "motion" / "cmu_salsa"
DEFAULT_OUT = REPO / "assets" / "motions" / "cmu_salsa"
SKELETON_FROM = REPO / "assets" / "motions" / "step_touch.bvh.gz"
FPS = 60.0
PRECISION = 4
START_SPEED_MS = 6.0
"""Fastest joint speed [m/s] allowed after the cut at the start of a take."""
START_CALM_S = 0.1
"""How long the joints must stay under :data:`START_SPEED_MS` where the clip starts [s]."""
GLITCH_SPEED_MS = 10.0
"""A joint faster than this [m/s] mid-clip is a marker glitch."""
GLITCH_TURN_DEG = 16.0
"""... and so is a joint turning faster than this per 120 Hz frame (1920 degrees/s; the
takes' 99.9th percentile is 6-12): a flip about the bone that moves no joint (a neck or a
foot spinning on its own axis), which the speed test cannot see."""
GLITCH_PAD = 2
"""Frames mended on each side of a glitch."""
STANCE_SPEED_MS = 0.15
"""A foot whose toe moves slower than this [m/s] is standing."""
LIFT_SMOOTH_S = 0.1
"""Gaussian sigma [s] of the lift that keeps the feet above the floor."""


def _speeds(m: Motion) -> np.ndarray:
    """(T - 1,) fastest joint speed between consecutive frames [m/s]."""
    p = m.positions()
    return np.linalg.norm(np.diff(p, axis=0), axis=2).max(axis=1) * m.fps


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def body_only(source: Motion, like: Motion) -> Motion:
    """The source's body joints on ``like``'s skeleton (same names, rotations copied)."""
    idx = [source.skeleton.index(n) for n in like.skeleton.names]
    return Motion(like.skeleton, source.fps, source.root_positions, source.rotations[:, idx])


def _flips(m: Motion) -> np.ndarray:
    """(T - 1,) whether some joint turns faster than GLITCH_TURN_DEG per 120 Hz frame."""
    q = m.rotations
    turn = 2.0 * np.degrees(np.arccos(np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0.0, 1.0)))
    return turn.max(axis=1) * (m.fps / 120.0) > GLITCH_TURN_DEG


def cut_start(m: Motion) -> tuple[Motion, int]:
    """Drop the frames before the capture settles; returns the clip and frames cut."""
    fast = (_speeds(m) > START_SPEED_MS) | _flips(m)
    calm = max(1, round(START_CALM_S * m.fps))
    for k in range(fast.size - calm):
        if not fast[k : k + calm].any():
            return m.cut(k, m.n_frames), k
    raise SystemExit(f"{m.name}: never settles under {START_SPEED_MS} m/s")


def mend_glitches(m: Motion) -> tuple[Motion, int]:
    """Re-interpolate frames around joint jumps faster than GLITCH_SPEED_MS."""
    fast = np.zeros(m.n_frames, dtype=bool)
    jumps = np.flatnonzero((_speeds(m) > GLITCH_SPEED_MS) | _flips(m))
    for j in jumps:  # the jump is between frames j and j + 1: both sides are suspect
        fast[max(0, j - GLITCH_PAD) : j + 2 + GLITCH_PAD] = True
    root = m.root_positions.copy()
    rot = m.rotations.copy()
    mended = 0
    for a, b in _runs(fast):
        lo, hi = a - 1, b  # the good frames around the run
        if lo < 0 or hi >= m.n_frames:
            raise SystemExit(f"{m.name}: a glitch at the clip's edge (frames {a}-{b})")
        u = (np.arange(a, b) - lo) / (hi - lo)
        root[a:b] = (1 - u)[:, None] * root[lo] + u[:, None] * root[hi]
        for j in range(rot.shape[1]):
            rot[a:b, j] = quat_slerp(
                np.broadcast_to(rot[lo, j], (b - a, 4)), np.broadcast_to(rot[hi, j], (b - a, 4)), u
            )
        mended += b - a
    return Motion(m.skeleton, m.fps, root, rot, name=m.name), mended


def on_the_floor(m: Motion) -> tuple[Motion, float, float]:
    """Stance feet at y = 0 and no foot point below it; returns (clip, shift, max lift) [m]."""
    feet = foot_points(m)  # (2 feet, 2 points, T, 3)
    low = feet[..., 1].min(axis=1)  # (2, T) lowest point of each foot
    toe_speed = np.linalg.norm(np.gradient(feet[:, 1], axis=1), axis=-1) * m.fps
    stance = toe_speed < STANCE_SPEED_MS
    floor = float(np.median(low[stance]))
    depth = np.maximum(0.0, -(low.min(axis=0) - floor))
    sigma = LIFT_SMOOTH_S * m.fps
    # a max filter first so the smoothed lift still covers the deepest frame
    lift = gaussian_filter1d(maximum_filter1d(depth, size=int(4 * sigma) | 1), sigma)
    lift = np.maximum(lift, depth)
    root = m.root_positions.copy()
    root[:, 1] += lift - floor
    return Motion(m.skeleton, m.fps, root, m.rotations, name=m.name), -floor, float(lift.max())


def clean(path: Path, like: Motion) -> tuple[Motion, dict[str, float]]:
    src = read_bvh(path)
    m = body_only(src, like)
    m = Motion(m.skeleton, m.fps, m.root_positions, m.rotations, name=path.name)
    m, cut = cut_start(m)
    m, mended = mend_glitches(m)
    m = m.resample(FPS)
    m = Motion(m.skeleton, m.fps, m.root_positions, m.rotations, name=path.name)
    m, shift, lift = on_the_floor(m)
    return m, {
        "cut": cut,
        "mended": mended,
        "shift_m": shift,
        "lift_m": lift,
        "duration_s": m.duration_s,
        "src_fps": src.fps,
    }


README_HEAD = """# CMU salsa, cleaned

Real motion capture for the default library: CMU Graphics Lab Motion Capture Database,
subjects 60 (lead) and 61 (follow) dancing salsa together, takes 01-07 of each. **The data
used in this project was obtained from mocap.cs.cmu.edu. The database was created with
funding from NSF EIA-0196217.** Free to use; the data itself may not be resold.

Written by `scripts/clean_cmu_salsa.py` from the cgspeed-style BVH conversion (120 Hz); see
its docstring for each step. Skeleton: the same 21 joints and offsets as the procedural
clips one folder up (fingers and eyes dropped), y up, metres, 60 fps. Key-poses come from
our own analysis (`dance db build`), as for any user's clip.

| file | duration [s] | start cut [120 Hz frames] | mended [frames] | floor shift [m] | lift [m] |
|---|---|---|---|---|---|
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--src", type=Path, default=DEFAULT_SRC, help="the CMU salsa BVH folder")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder to write")
    args = parser.parse_args(argv)
    paths = sorted(args.src.glob("*.bvh"))
    if not paths:
        print(f"no BVH files in {args.src}", file=sys.stderr)
        return 2
    like = read_bvh(SKELETON_FROM)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for path in paths:
        m, info = clean(path, like)
        name = path.name.replace("_scaled", "")
        write_bvh(m, args.out / name, precision=PRECISION)
        rows.append(
            f"| {name} | {info['duration_s']:.2f} | {info['cut']} | {info['mended']} | "
            f"{info['shift_m']:+.3f} | {info['lift_m']:.3f} |"
        )
        print(rows[-1])
    (args.out / "README.md").write_text(README_HEAD + "\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
