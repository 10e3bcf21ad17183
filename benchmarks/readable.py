"""A dancer you can read (issue 14): framing and facing of the dance as drawn.

    python benchmarks/readable.py [--pieces N] [--size WxH]

Per piece of ``../shared/data/music/beats``, with the default library and with the CMU
salsa clips, both paths: ``dance synth`` (what ``dance render`` draws offline) and
``dance play --fast --bvh`` (what it draws streaming: the same session, recorded). The
drawn points of every video frame (30 fps) go through the renderer's own
:class:`~realtime_dance.render.scene.Framer` and :meth:`Camera.project`, as ``dance
render`` does, and are scored:

- height: the projected pose's height over the frame's height (median; share of frames at
  60-75 %);
- inside: share of frames with every point inside the frame;
- front: share of frames whose body faces within 60 degrees of the camera (the forward axis
  from the hips, ``up x (right hip - left hip)``, against the direction to the eye).

Targets (issue 14): height 60-75 % on >= 95 % of frames, inside on all, front >= 80 %.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import fmt, make_parser, print_header, require_dir, table

from offline.motion.body import map_skeleton
from offline.motion.bvh import read_bvh
from realtime_dance.render.pose import motion_points
from realtime_dance.render.scene import Camera, Framer

FPS = 30.0


def scores(bvh: Path, size: tuple[int, int]) -> dict[str, float]:
    """Height, inside and front shares of a drawn dance (module notes)."""
    motion = read_bvh(bvh)
    motion = motion.sample(np.arange(0.0, motion.duration_s, 1.0 / FPS))
    points = motion_points(motion)
    roles = map_skeleton(motion.skeleton).points(motion)
    across = roles["r_hip"] - roles["l_hip"]
    forward = np.cross([0.0, 1.0, 0.0], across)
    forward[:, 1] = 0.0
    forward /= np.maximum(np.linalg.norm(forward, axis=1, keepdims=True), 1e-9)
    w, h = size
    cam = Camera()
    framer = Framer(cam)
    share, inside, front = [], [], []
    for k, p in enumerate(points):
        framer.update(p, 1.0 / FPS, w / h)
        px = cam.project(p, w, h)
        share.append(float(np.ptp(px[:, 1])) / h)
        inside.append(bool(np.all((px >= 0) & (px < [w, h]))))
        to_eye = cam.eye - p[0]
        to_eye[1] = 0.0
        to_eye /= max(float(np.linalg.norm(to_eye)), 1e-9)
        front.append(float(forward[k] @ to_eye) >= np.cos(np.radians(60.0)))
    s = np.asarray(share)
    return {
        "height": float(np.median(s)),
        "in band": float(np.mean((s >= 0.6) & (s <= 0.75))),
        "inside": float(np.mean(inside)),
        "front": float(np.mean(front)),
    }


def main() -> int:
    p = make_parser(__doc__.splitlines()[0])
    p.add_argument("--pieces", type=int, default=10, help="annotated pieces (default 10)")
    p.add_argument("--size", default="1280x720", help="frame size (default 1280x720)")
    args = p.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    beats = args.data / "music" / "beats"
    salsa = args.data / "motion" / "cmu_salsa"
    if not require_dir(beats, "annotated music") or not require_dir(salsa, "CMU salsa clips"):
        return 0
    print_header("A dancer you can read: framing and facing as drawn", repeat=1)
    root = Path(__file__).resolve().parents[1]
    libraries = {"default": root / "assets" / "motions", "salsa": salsa}
    songs = sorted(beats.glob("*.ogg"))[: args.pieces]
    dance = [sys.executable, "-m", "realtime_dance"]
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "cache")
        for lib, folder in libraries.items():
            rows, met = [], np.zeros(3, dtype=int)
            for song in songs:
                row = [song.stem]
                for mode in ("offline", "streaming"):
                    out = Path(tmp) / f"{mode}.bvh"
                    if mode == "offline":
                        cmd = [*dance, "synth", str(song), "-o", str(out)]
                    else:
                        cmd = [*dance, "play", str(song), "--fast", "--bvh", str(out)]
                    cmd += ["--motions", str(folder), "--cache", cache]
                    subprocess.run(cmd, check=True, capture_output=True)
                    s = scores(out, (w, h))
                    met += [s["in band"] >= 0.95, s["inside"] == 1.0, s["front"] >= 0.8]
                    row += [
                        fmt(100 * s["height"], ".0f"),
                        fmt(100 * s["in band"], ".0f"),
                        fmt(100 * s["inside"], ".1f"),
                        fmt(100 * s["front"], ".0f"),
                    ]
                rows.append(row)
            heads = ["piece"]
            for mode in ("off", "str"):
                heads += [
                    f"{mode} height %",
                    f"{mode} 60-75 %",
                    f"{mode} inside %",
                    f"{mode} front %",
                ]
            print(f"\n{lib} library, {w}x{h}, {FPS:.0f} fps (off = dance synth, str = streamed)")
            print(table(heads, rows))
            n = 2 * len(songs)
            print(
                f"checks met (of {n} dances): height 60-75 % on >= 95 % of frames {met[0]}; "
                f"every point inside on every frame {met[1]}; front >= 80 % {met[2]}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
