"""Write the exported-rig fixtures ``bandai_rig.bvh`` and ``mixamo_rig.bvh`` (run once).

Both carry the motion of one of our own default clips (4 s of
``assets/motions/step_touch.bvh`` as it was then, now ``.bvh.gz``; procedural, the
project's licence, frozen in ``rig_source.bvh``) retargeted onto the joint layout of a
real exporter, so a test can load a rig as such tools write it without shipping anyone's data:

- ``bandai_rig.bvh``: the Bandai Namco Research Motion Dataset layout. Root
  ``joint_Root`` on the floor under the hips, child ``Hips``, then ``Spine, Chest, Neck,
  Head``, ``Shoulder_L, UpperArm_L, LowerArm_L, Hand_L``, ``UpperLeg_L, LowerLeg_L,
  Foot_L, Toes_L`` (and ``_R``); 6 channels (position + ZXY rotation) on every joint,
  centimetres, 30 fps, every End Site at OFFSET 0 0 0.
- ``mixamo_rig.bvh``: the Mixamo layout. ``mixamorig:Hips`` (6 channels), ``Spine,
  Spine1, Spine2, Neck, Head, HeadTop_End``, ``LeftShoulder, LeftArm, LeftForeArm,
  LeftHand`` with five 4-joint finger chains, ``LeftUpLeg, LeftLeg, LeftFoot,
  LeftToeBase, LeftToe_End`` (and ``Right``); 3 rotation channels (ZXY) elsewhere,
  centimetres, 30 fps, zero-length End Sites on the finger and toe tips.

Usage::

    python tests/data/make_rig_fixtures.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from offline.motion.bvh import read_bvh, write_bvh  # noqa: E402
from offline.motion.skeleton import Motion, Skeleton, quat_apply, quat_mul  # noqa: E402

FROM = ROOT / "assets" / "motions" / "step_touch.bvh.gz"
SOURCE = Path(__file__).resolve().parent / "rig_source.bvh"
"""The source motion, frozen: 4 s of ``FROM`` at 30 fps, written on the first run, so the
fixtures and the tests that compare them with it do not change when the library does."""
FPS = 30.0
SECONDS = 4.0
CM = 100.0
POS_ZXY = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ZXY = ("Zrotation", "Xrotation", "Yrotation")


def _inv(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


class _Rig:
    """A target joint list: each joint's world position and rotation per frame."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.parents: list[int] = []
        self.pos: list[np.ndarray] = []  # (T, 3) world [m]
        self.rot: list[np.ndarray] = []  # (T, 4) world xyzw
        self.end: list[np.ndarray | None] = []

    def add(self, name: str, parent: str | None, pos: np.ndarray, rot: np.ndarray) -> None:
        self.names.append(name)
        self.parents.append(-1 if parent is None else self.names.index(parent))
        self.pos.append(pos)
        self.rot.append(rot)
        self.end.append(None)

    def motion(self, channels: list[tuple[str, ...]], name: str) -> Motion:
        """The rig as a motion in centimetres: local rotations, offsets from frame 0."""
        n_t, n_j = self.pos[0].shape[0], len(self.names)
        local_r = np.zeros((n_t, n_j, 4))
        local_t = np.zeros((n_t, n_j, 3))
        for j, p in enumerate(self.parents):
            if p < 0:
                local_r[:, j] = self.rot[j]
                local_t[:, j] = self.pos[j]
            else:
                inv = _inv(self.rot[p])
                local_r[:, j] = quat_mul(inv, self.rot[j])
                local_t[:, j] = quat_apply(inv, self.pos[j] - self.pos[p])
        offsets = local_t[0].copy()
        offsets[0] = 0.0
        sk = Skeleton(
            tuple(self.names),
            np.array(self.parents),
            offsets * CM,
            tuple(channels),
            tuple(None if e is None else e * CM for e in self.end),
        )
        moving = sk.has_position
        trans = np.broadcast_to(offsets * CM, local_t.shape).copy()
        trans[:, moving] = local_t[:, moving] * CM
        return Motion(sk, FPS, local_t[:, 0] * CM, local_r, trans, name=name)


def _source() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    if not SOURCE.exists():
        write_bvh(read_bvh(FROM).resample(FPS).cut(0, round(SECONDS * FPS)), SOURCE)
    m = read_bvh(SOURCE)
    q, p = m.global_transforms()
    sites = m.end_site_positions((q, p))
    names = m.skeleton.names
    pos = {n: p[:, i] for i, n in enumerate(names)}
    rot = {n: q[:, i] for i, n in enumerate(names)}
    tips = {names[j]: s for j, s in sites.items()}
    return pos, rot, tips


def bandai() -> Motion:
    pos, rot, tips = _source()
    ident = np.zeros_like(rot["hip"])
    ident[:, 3] = 1.0
    rig = _Rig()
    floor = pos["hip"] * np.array([1.0, 0.0, 1.0])
    rig.add("joint_Root", None, floor, ident)
    rig.add("Hips", "joint_Root", pos["hip"], rot["hip"])
    rig.add("Spine", "Hips", pos["abdomen"], rot["abdomen"])
    rig.add("Chest", "Spine", pos["chest"], rot["chest"])
    rig.add("Neck", "Chest", pos["neck"], rot["neck"])
    rig.add("Head", "Neck", pos["head"], rot["head"])
    rig.end[-1] = np.zeros(3)
    for side, s in (("L", "l"), ("R", "r")):
        rig.add(f"Shoulder_{side}", "Chest", pos[f"{s}Collar"], rot[f"{s}Collar"])
        rig.add(f"UpperArm_{side}", f"Shoulder_{side}", pos[f"{s}Shldr"], rot[f"{s}Shldr"])
        rig.add(f"LowerArm_{side}", f"UpperArm_{side}", pos[f"{s}ForeArm"], rot[f"{s}ForeArm"])
        rig.add(f"Hand_{side}", f"LowerArm_{side}", pos[f"{s}Hand"], rot[f"{s}Hand"])
        rig.end[-1] = np.zeros(3)
    for side, s in (("L", "l"), ("R", "r")):
        rig.add(f"UpperLeg_{side}", "Hips", pos[f"{s}Thigh"], rot[f"{s}Thigh"])
        rig.add(f"LowerLeg_{side}", f"UpperLeg_{side}", pos[f"{s}Shin"], rot[f"{s}Shin"])
        rig.add(f"Foot_{side}", f"LowerLeg_{side}", pos[f"{s}Foot"], rot[f"{s}Foot"])
        rig.add(f"Toes_{side}", f"Foot_{side}", tips[f"{s}Foot"], rot[f"{s}Foot"])
        rig.end[-1] = np.zeros(3)
    return rig.motion([POS_ZXY] * len(rig.names), "bandai_rig")


FINGERS = (("Thumb", 0.35, -0.55), ("Index", 0.9, -0.25), ("Middle", 1.0, 0.0))
FINGERS += (("Ring", 0.95, 0.22), ("Pinky", 0.85, 0.42))
"""(name, reach along the hand's tip vector, spread across the palm) of Mixamo's fingers."""


def mixamo() -> Motion:
    pos, rot, tips = _source()
    rig = _Rig()
    x = "mixamorig:"
    neck_off = pos["neck"] - pos["chest"]
    spine2 = pos["chest"] + 0.4 * neck_off
    rig.add(x + "Hips", None, pos["hip"], rot["hip"])
    rig.add(x + "Spine", x + "Hips", pos["abdomen"], rot["abdomen"])
    rig.add(x + "Spine1", x + "Spine", pos["chest"], rot["chest"])
    rig.add(x + "Spine2", x + "Spine1", spine2, rot["chest"])
    rig.add(x + "Neck", x + "Spine2", pos["neck"], rot["neck"])
    rig.add(x + "Head", x + "Neck", pos["head"], rot["head"])
    rig.add(x + "HeadTop_End", x + "Head", tips["head"], rot["head"])
    rig.end[-1] = np.zeros(3)
    for side, s in (("Left", "l"), ("Right", "r")):
        rig.add(f"{x}{side}Shoulder", x + "Spine2", pos[f"{s}Collar"], rot[f"{s}Collar"])
        rig.add(f"{x}{side}Arm", f"{x}{side}Shoulder", pos[f"{s}Shldr"], rot[f"{s}Shldr"])
        rig.add(f"{x}{side}ForeArm", f"{x}{side}Arm", pos[f"{s}ForeArm"], rot[f"{s}ForeArm"])
        hand = f"{x}{side}Hand"
        rig.add(hand, f"{x}{side}ForeArm", pos[f"{s}Hand"], rot[f"{s}Hand"])
        tip = tips[f"{s}Hand"] - pos[f"{s}Hand"]  # (T, 3) wrist -> fingertip
        up = np.cross(tip, pos[f"{s}Hand"] - pos[f"{s}ForeArm"])
        up /= np.linalg.norm(up, axis=1, keepdims=True)
        across = np.cross(up, tip)
        for finger, reach, spread in FINGERS:
            parent = hand
            base = (
                pos[f"{s}Hand"]
                + 0.45 * reach * tip
                + 0.04 * spread * across / np.linalg.norm(across, axis=1, keepdims=True)
            )
            for k in range(4):
                name = f"{x}{side}Hand{finger}{k + 1}"
                rig.add(name, parent, base + (0.55 * reach * tip) * (k / 3.0), rot[f"{s}Hand"])
                parent = name
            rig.end[-1] = np.zeros(3)
    for side, s in (("Left", "l"), ("Right", "r")):
        rig.add(f"{x}{side}UpLeg", x + "Hips", pos[f"{s}Thigh"], rot[f"{s}Thigh"])
        rig.add(f"{x}{side}Leg", f"{x}{side}UpLeg", pos[f"{s}Shin"], rot[f"{s}Shin"])
        rig.add(f"{x}{side}Foot", f"{x}{side}Leg", pos[f"{s}Foot"], rot[f"{s}Foot"])
        toe_base = pos[f"{s}Foot"] + 0.6 * (tips[f"{s}Foot"] - pos[f"{s}Foot"])
        rig.add(f"{x}{side}ToeBase", f"{x}{side}Foot", toe_base, rot[f"{s}Foot"])
        rig.add(f"{x}{side}Toe_End", f"{x}{side}ToeBase", tips[f"{s}Foot"], rot[f"{s}Foot"])
        rig.end[-1] = np.zeros(3)
    channels = [POS_ZXY] + [ZXY] * (len(rig.names) - 1)
    return rig.motion(channels, "mixamo_rig")


def main() -> None:
    here = Path(__file__).resolve().parent
    for make, name in ((bandai, "bandai_rig.bvh"), (mixamo, "mixamo_rig.bvh")):
        m = make()
        write_bvh(m, here / name, precision=4)
        print(f"{name}: {m.skeleton.n_joints} joints, {m.n_frames} frames at {m.fps:g} fps")


if __name__ == "__main__":
    main()
