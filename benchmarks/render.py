"""Frame rate of the skeleton scene offscreen (EGL; Mesa llvmpipe where there is no GPU).

    python benchmarks/render.py [--repeat N] [--frames N]

A 31-joint skeleton (the CMU ASF hierarchy: legs, spine, neck, head, arms with hands,
fingers and thumbs) moving every frame, framed as ``dance render`` frames it (the
:class:`~realtime_dance.render.scene.Framer`: two thirds of the frame's height), drawn by
``realtime_dance.render.scene`` at
1280x720 and 640x480, and at 1280x720 with 4x MSAA. Per size: milliseconds per frame and
frames per second for "draw" (``OffscreenRenderer.draw`` and ``ctx.finish()``, i.e. the
frame complete on the GPU, as a window would show it) and "draw+read" (``render``: draw,
MSAA resolve, ``fbo.read`` into a top-row-first RGB array, as a video needs it). Each is the
median of N runs of ``--frames`` frames (the two kinds alternate run by run), after 10
uncounted warm-up frames. Target: >= 60 fps at 1280x720.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import fmt, make_parser, print_header, table

from offline.errors import DanceError
from offline.motion.skeleton import Skeleton
from realtime_dance.render.pose import BodyLayout, body_layout
from realtime_dance.render.scene import OffscreenRenderer

# (name, parent, offset from the parent [m]): the 31 joints of a CMU ASF skeleton, y up.
CMU_31: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("root", None, (0.0, 0.95, 0.0)),
    ("lhipjoint", "root", (0.09, -0.06, 0.02)),
    ("lfemur", "lhipjoint", (0.03, -0.05, 0.0)),
    ("ltibia", "lfemur", (0.0, -0.40, 0.0)),
    ("lfoot", "ltibia", (0.0, -0.40, 0.0)),
    ("ltoes", "lfoot", (0.0, -0.03, 0.13)),
    ("rhipjoint", "root", (-0.09, -0.06, 0.02)),
    ("rfemur", "rhipjoint", (-0.03, -0.05, 0.0)),
    ("rtibia", "rfemur", (0.0, -0.40, 0.0)),
    ("rfoot", "rtibia", (0.0, -0.40, 0.0)),
    ("rtoes", "rfoot", (0.0, -0.03, 0.13)),
    ("lowerback", "root", (0.0, 0.10, -0.01)),
    ("upperback", "lowerback", (0.0, 0.12, 0.0)),
    ("thorax", "upperback", (0.0, 0.12, 0.0)),
    ("lowerneck", "thorax", (0.0, 0.09, 0.0)),
    ("upperneck", "lowerneck", (0.0, 0.08, 0.01)),
    ("head", "upperneck", (0.0, 0.10, 0.01)),
    ("lclavicle", "thorax", (0.05, 0.07, 0.0)),
    ("lhumerus", "lclavicle", (0.15, 0.0, 0.0)),
    ("lradius", "lhumerus", (0.28, 0.0, 0.0)),
    ("lwrist", "lradius", (0.25, 0.0, 0.0)),
    ("lhand", "lwrist", (0.06, 0.0, 0.0)),
    ("lfingers", "lhand", (0.07, 0.0, 0.0)),
    ("lthumb", "lwrist", (0.04, 0.0, 0.04)),
    ("rclavicle", "thorax", (-0.05, 0.07, 0.0)),
    ("rhumerus", "rclavicle", (-0.15, 0.0, 0.0)),
    ("rradius", "rhumerus", (-0.28, 0.0, 0.0)),
    ("rwrist", "rradius", (-0.25, 0.0, 0.0)),
    ("rhand", "rwrist", (-0.06, 0.0, 0.0)),
    ("rfingers", "rhand", (-0.07, 0.0, 0.0)),
    ("rthumb", "rwrist", (-0.04, 0.0, 0.04)),
)

SIZES = ((1280, 720, 0), (640, 480, 0), (1280, 720, 4))
TARGET_FPS = 60.0


def skeleton_frames(n_frames: int, fps: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """``(positions (n_frames, 31, 3) [m], parents (31,))``: a swaying, turning skeleton."""
    names = [name for name, _, _ in CMU_31]
    parents = np.array([-1 if p is None else names.index(p) for _, p, _ in CMU_31])
    offsets = np.array([o for _, _, o in CMU_31])
    rest = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        rest[j] = offsets[j] if p < 0 else rest[p] + offsets[j]
    t = np.arange(n_frames)[:, None] / fps  # (T, 1) [s]
    phase = 2 * np.pi * (1.5 * t + np.arange(len(rest))[None, :] / 7.0)  # (T, J)
    x = rest[None, :, 0] + 0.04 * np.sin(phase)
    y = rest[None, :, 1] + 0.03 * np.cos(phase)
    z = rest[None, :, 2] + 0.0 * phase
    yaw = 0.6 * np.sin(2 * np.pi * 0.25 * t)  # turning left and right [rad]
    c, s = np.cos(yaw), np.sin(yaw)
    turned = np.stack([c * x + s * z, y, -s * x + c * z], axis=-1)
    return turned, parents


BVH_NAMES = {
    "root": "Hips", "lhipjoint": "LHipJoint", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg",
    "lfoot": "LeftFoot", "ltoes": "LeftToeBase", "lowerback": "LowerBack",
    "upperback": "Spine", "thorax": "Spine1", "lowerneck": "Neck", "upperneck": "Neck1",
    "head": "Head", "lclavicle": "LeftShoulder", "lhumerus": "LeftArm",
    "lradius": "LeftForeArm", "lwrist": "LeftHand", "lhand": "LeftFingerBase",
    "lfingers": "LeftHandIndex1", "lthumb": "LThumb",
}  # fmt: skip
"""The CMU BVH names of the ASF joints (the right side by ``l`` -> ``r``, Left -> Right)."""


def _bvh_name(asf: str) -> str:
    if asf in BVH_NAMES:
        return BVH_NAMES[asf]
    left = BVH_NAMES["l" + asf[1:]]
    return left.replace("Left", "Right").replace("LHip", "RHip").replace("LThumb", "RThumb")


def cmu_layout() -> BodyLayout | None:
    """The body (volume, head, visor, foot shadows) of the 31-joint skeleton."""
    names = tuple(_bvh_name(name) for name, _, _ in CMU_31)
    asf = [name for name, _, _ in CMU_31]
    parents = np.array([-1 if p is None else asf.index(p) for _, p, _ in CMU_31])
    offsets = np.array([o for _, _, o in CMU_31])
    root_ch = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    channels = tuple(root_ch if p < 0 else ("Zrotation", "Xrotation", "Yrotation") for p in parents)
    ends: tuple[np.ndarray | None, ...] = tuple(None for _ in names)
    return body_layout(Skeleton(names, parents, offsets, channels, ends))


def wall_s(fn: Callable[[], object]) -> float:
    """Wall time of one call of ``fn`` [s]."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> int:
    p = make_parser(__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=120, help="frames per run (default: 120)")
    p.add_argument("--no-video", action="store_true", help="skip the dance render timing")
    args = p.parse_args()
    print_header("Skeleton scene (realtime_dance.render.scene), offscreen", repeat=args.repeat)
    frames, parents = skeleton_frames(args.frames)
    layout = cmu_layout()
    rows: list[list[str]] = []
    for (width, height, samples), (scene, body) in [
        (size, kind) for size in SIZES for kind in (("thin", None), ("body", layout))
    ]:
        t0 = time.perf_counter()
        try:
            renderer = OffscreenRenderer(width, height, samples=samples)
        except DanceError as e:
            print(f"{width}x{height} samples={samples}: {e}")
            continue
        setup_s = time.perf_counter() - t0
        with renderer:
            if not rows:
                info = renderer.ctx.info
                print(f"GL        {info['GL_RENDERER']}, {info['GL_VERSION']}")
                print(f"setup     context + framebuffer + scene {1000 * setup_s:.0f} ms\n")
            ctx = renderer.ctx

            def draw_only(r: OffscreenRenderer = renderer, body: BodyLayout | None = body) -> None:
                for k, pose in enumerate(frames):
                    r.framer.update(pose, 1.0 / 60, r.width / r.height)
                    r.draw(pose, parents, flash=(k % 30) / 30, layout=body)
                    r.ctx.finish()

            def draw_read(r: OffscreenRenderer = renderer, body: BodyLayout | None = body) -> None:
                for k, pose in enumerate(frames):
                    r.framer.update(pose, 1.0 / 60, r.width / r.height)
                    r.render(pose, parents, flash=(k % 30) / 30, layout=body)

            for pose in frames[:10]:  # warm-up: shader compilation, first allocations
                renderer.render(pose, parents, layout=body)
            # the two kinds alternate run by run, so load from other processes hits both alike
            runs = [(wall_s(draw_only), wall_s(draw_read)) for _ in range(max(1, args.repeat))]
            t_draw = statistics.median(a for a, _ in runs)
            t_read = statistics.median(b for _, b in runs)
            error = ctx.error
        ms_draw = 1000 * t_draw / len(frames)
        ms_read = 1000 * t_read / len(frames)
        rows.append(
            [
                f"{width}x{height}",
                scene,
                f"{samples}x" if samples else "off",
                fmt(ms_draw, ".2f"),
                fmt(1000 / ms_draw, ".0f"),
                fmt(ms_read, ".2f"),
                fmt(1000 / ms_read, ".0f"),
                fmt(ms_read - ms_draw, ".2f"),
                error,
            ]
        )
    print(
        table(
            [
                "size",
                "scene",
                "MSAA",
                "draw ms",
                "draw fps",
                "draw+read ms",
                "draw+read fps",
                "read ms",
                "ctx.error",
            ],
            rows,
        )
    )
    print(
        f"\n31 joints, 30 bones; {args.frames} frames per run. Target >= {TARGET_FPS:.0f} fps "
        "at 1280x720 (draw). read ms = draw+read - draw (resolve, fbo.read, row flip).\n"
        "thin: the skeleton alone; body: with pose.body_layout (tapered limbs, torso, pelvis, "
        "head and visor, rim light, two contact shadows)."
    )
    if not args.no_video:
        video(args.repeat)
    return 0


def video(repeat: int) -> None:
    """``dance render`` on the demo song: output frames per second, both modes, 1280x720."""
    import tempfile
    from pathlib import Path

    from realtime_dance.render.video import render_video

    root = Path(__file__).resolve().parents[1]
    song = root / "assets" / "music" / "demo.ogg"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("offline", "streaming"):
            runs = []
            for _ in range(max(1, min(repeat, 3))):
                res = render_video(
                    song,
                    Path(tmp) / f"{mode}.mp4",
                    motions=root / "assets" / "motions",
                    mode=mode,
                    size=(1280, 720),
                    fps=30.0,
                    cache=tmp,
                    progress=False,
                )
                runs.append(res.seconds)
            t = statistics.median(runs)
            rows.append(
                [
                    mode,
                    str(res.frames),
                    fmt(t, ".1f"),
                    fmt(res.frames / t, ".1f"),
                    fmt(res.duration_s / t, ".2f"),
                ]
            )
    print(f"\ndance render {song.name} at 1280x720, 30 fps, median of {min(repeat, 3)}:")
    print(table(["mode", "frames", "seconds", "output fps", "x real time"], rows))


if __name__ == "__main__":
    sys.exit(main())
