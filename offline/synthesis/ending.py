"""The end of a dance: after the music's last beat, a closing stance, held, breathing.

The paper's dances end with their music clip. A song's beat stops before its file does (a
last chord, a fade, silence: the reference pieces have 2.5-22 s after their last beat),
and a dancer who stops mid-move and freezes there, one leg up, looks switched off. A
dancer finishes: the move playing runs on while the body blends into a standing pose
(both feet down, arms down) within :data:`CLOSE_BEATS` beats, and then holds it, breathing
and shifting its weight a little (:func:`breathe`).

Both paths use this module: the offline synthesis closes the dance after the last beat
(:func:`close_dance`), and the streaming picker settles into the same kind of pose when the
music stops (:func:`standing_poses`, :func:`breathe`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from offline.errors import DanceError
from offline.fileio import cached_arrays
from offline.motion.database import MotionDatabase, default_cache_dir
from offline.motion.skeleton import Motion, Skeleton, quat_apply, quat_mul, quat_slerp
from offline.synthesis.graph import MotionGraph

if TYPE_CHECKING:
    from offline.motion.body import BodyMap

STAND_FOOT_M: float = 0.04
"""A standing pose has both feet within this height of the clip's lowest [m] (each foot's
lowest point, ankle or toe, where the body map knows the toes; else the ankles) ..."""
STAND_WIDTH_M: float = 0.45
"""... no more than this far apart horizontally [m] ..."""
HANDS_DOWN_M: float = 0.05
"""... and both wrists at most this much above the root (the pelvis) [m]: arms down."""
BREATH_PERIOD_S: float = 4.0
"""While resting: a breath every this many seconds ..."""
BREATH_DEG: float = 1.5
"""... bending the chest this far forward and back [degrees] ..."""
SHIFT_PERIOD_S: float = 7.0
"""... and the weight shifted from foot to foot this slowly [s] ..."""
SHIFT_M: float = 0.012
"""... by this much [m] (the root only: the feet do not move)."""
CLOSE_BEATS: float = 2.0
"""The closing stance is reached within this many beats of the last one."""
CLOSE_SHARE: float = 0.8
"""...the blend into it lasting this share of them (a margin for the frame grid)."""

_UP = 1  # y is up


@dataclass(frozen=True)
class StanceJoints:
    """The joints a stance is judged and a breath is drawn by (indices into the skeleton).

    Attributes
    ----------
    ankles : tuple of int
        Left and right ankle.
    wrists : tuple of int
        Left and right wrist (may be empty: the arms are then not judged).
    chest : int or None
        The joint a breath bends (None: no breath, the weight shift only).
    body : BodyMap or None
        The rig's body map, for the toes (:meth:`feet_low_m`); None: the ankles alone.
    """

    ankles: tuple[int, ...]
    wrists: tuple[int, ...]
    chest: int | None
    body: BodyMap | None = None

    def feet_low_m(self, motion: Motion) -> np.ndarray | None:
        """Height of each foot's lowest point, ankle or toe, per frame: (T, 2) [m], left
        then right; None without a body map. A foot flat on the floor may carry its ankle
        higher than the other's (rigs differ from foot to foot: a CMU salsa take's right
        ankle stands 1 cm above its left), and a foot lifted onto its toe is still down."""
        if self.body is None:
            return None
        pts = self.body.points(motion)
        return np.stack(
            [np.minimum(pts[f"{s}_ankle"][:, _UP], pts[f"{s}_toe"][:, _UP]) for s in "lr"],
            axis=1,
        )

    @classmethod
    def of(cls, skeleton: Skeleton) -> StanceJoints | None:
        """The joints of a rig the body model knows, or None (no recognisable legs)."""
        from offline.motion.body import map_skeleton

        try:
            body = map_skeleton(skeleton)
            ankles = tuple(body.joints[f"{side}_ankle"] for side in ("l", "r"))
            wrists = tuple(body.joints[f"{side}_wrist"] for side in ("l", "r"))
        except (DanceError, KeyError):
            return None
        return cls(ankles, wrists, body.joints.get("chest"), body)


def stands(
    points_m: np.ndarray,
    joints: StanceJoints,
    floor_m: float,
    *,
    feet_low_m: np.ndarray | None = None,
) -> np.ndarray:
    """Which poses stand: both feet down, close together, and the arms down, ``(k,)``.

    Parameters
    ----------
    points_m : np.ndarray [shape=(k, J, 3)] [m]
        Joint positions (y up), the root first.
    joints : StanceJoints
    floor_m : float [m]
        The floor the ankles stand on (the lowest they go), for a rig whose toes are unknown.
    feet_low_m : np.ndarray [shape=(k, 2)] [m], optional
        Each foot's lowest point (:meth:`StanceJoints.feet_low_m`), judged against the
        library's floor, height 0, where :mod:`offline.motion.cleanup` stands every clip
        (a take whose poses mostly lift a foot would put a floor of its own above the
        dance's); without it the ankles against ``floor_m``.
    """
    at = points_m[:, list(joints.ankles)]  # (k, 2, 3)
    if feet_low_m is None:
        low = np.all(at[..., _UP] - floor_m <= STAND_FOOT_M, axis=1)
    else:
        low = np.all(feet_low_m <= STAND_FOOT_M, axis=1)
    apart = at[:, 0] - at[:, 1]
    apart[:, _UP] = 0.0
    ok = low & (np.linalg.norm(apart, axis=1) <= STAND_WIDTH_M)
    if joints.wrists:  # arms down: both wrists below the pelvis's height + a margin
        hips = points_m[:, 0, _UP]
        ok &= np.all(points_m[:, list(joints.wrists), _UP] <= hips[:, None] + HANDS_DOWN_M, axis=1)
    return ok


def standing_poses(
    db: MotionDatabase,
    graph: MotionGraph,
    usable_nodes: np.ndarray,
    joints: StanceJoints | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The standing poses a dance may close or rest on: (clip, clip time [s], node) each.

    Candidates are every usable key-pose node and every clip's first frame (where the
    shipped moves stand at home); a pose stands by :func:`stands` (its feet against the
    library's floor; for a rig whose toes are unknown, its ankles against the lowest they
    go over the candidates, 2nd percentile). ``node`` is the node a
    dance plays on from after a rest (the clip's first for a first frame). Without
    recognisable feet, or where nobody in the library stands still, every usable node.

    Parameters
    ----------
    usable_nodes : np.ndarray [shape=(N,)], bool
        Nodes of ``graph`` a dance may play.
    """
    nc, t = graph.node_clip, graph.node_time_s
    every = np.flatnonzero(usable_nodes)
    if joints is None:
        return nc[every], t[every], every
    clips: list[int] = []
    times: list[float] = []
    nodes: list[int] = []
    for c in range(len(db.clips)):
        idx = np.flatnonzero((nc == c) & usable_nodes)
        if idx.size == 0:
            continue
        cand_t, cand_n = _stances_of_clip(db, c, idx, t[idx], joints)
        clips += [c] * cand_t.size
        times += cand_t.tolist()
        nodes += cand_n.tolist()
    if not clips:
        return nc[every], t[every], every
    return np.asarray(clips), np.asarray(times), np.asarray(nodes, dtype=np.int64)


def _stances_of_clip(
    db: MotionDatabase, c: int, idx: np.ndarray, times_s: np.ndarray, joints: StanceJoints
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`standing_poses` of clip ``c`` whose usable nodes are ``idx`` (at ``times_s``):
    (clip time [s], node) of each pose that stands."""
    cand_t = np.concatenate([[0.0], times_s])
    cand_n = np.concatenate([[idx[0]], idx])
    sample = db.clips[c].motion.sample(cand_t)
    pts = sample.global_transforms()[1]  # (k, J, 3)
    # the ankles' floor: the lowest they go over the candidates (a sample of the clip;
    # the whole clip's transforms would double the picker's start-up)
    floor = float(np.percentile(pts[:, list(joints.ankles), _UP], 2))
    ok = stands(pts, joints, floor, feet_low_m=joints.feet_low_m(sample))
    return cand_t[ok], cand_n[ok].astype(np.int64)


STANCES_VERSION = 1


def library_standing_poses(
    db: MotionDatabase,
    graph: MotionGraph,
    usable_nodes: np.ndarray,
    joints: StanceJoints | None,
    *,
    cache_dir: str | Path | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`standing_poses`, kept in the library's cache beside its motion graph.

    They do not depend on the music, and judging them takes a forward kinematics pass over
    every clip (7 s for a library of 1,400 clips; 0.1 s for the 14 salsa takes).
    """
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    h = hashlib.sha256(f"stances v{STANCES_VERSION}\n".encode())
    h.update(json.dumps([c.key for c in db.clips]).encode())
    h.update(np.packbits(np.asarray(usable_nodes, dtype=bool)).tobytes())
    if joints is not None:
        toes = None if joints.body is None else sorted(joints.body.joints.items())
        h.update(repr((joints.ankles, joints.wrists, joints.chest, toes)).encode())

    def compute() -> dict[str, np.ndarray]:
        clips, times, nodes = standing_poses(db, graph, usable_nodes, joints)
        return {"clips": clips, "times_s": times, "nodes": nodes}

    z = cached_arrays(cache / f"stances-{h.hexdigest()[:40]}.npz", compute, what="stance cache")
    return z["clips"], z["times_s"], z["nodes"]


def breathe(
    root_m: np.ndarray,
    rotations: np.ndarray,
    since_s: np.ndarray,
    yaw: np.ndarray,
    chest: int | None,
) -> None:
    """Breathing and a weight shift, ``since_s`` into a rest, in place.

    The chest bends forward by up to :data:`BREATH_DEG` every :data:`BREATH_PERIOD_S`, and
    the root sways sideways by up to :data:`SHIFT_M` every :data:`SHIFT_PERIOD_S` (the feet
    stay where they are). Both are ``sin^2`` of the time, so zero and still at the rest's
    start: the blend into it is undisturbed.

    Parameters
    ----------
    root_m : np.ndarray [shape=(T, 3)] [m]
    rotations : np.ndarray [shape=(T, J, 4)]
        Local rotations (x, y, z, w).
    since_s : np.ndarray [shape=(T,)] [s]
        Time into the rest (nothing happens where it is <= 0).
    yaw : np.ndarray [shape=(4,)] or [shape=(T, 4)]
        The rest's heading, whose x axis is the body's side.
    chest : int or None
    """
    s = np.maximum(np.asarray(since_s, dtype=np.float64), 0.0)
    breath = np.radians(BREATH_DEG) * np.sin(np.pi * s / BREATH_PERIOD_S) ** 2
    if chest is not None:
        bend = np.zeros((s.size, 4))
        bend[:, 0] = np.sin(0.5 * breath)
        bend[:, 3] = np.cos(0.5 * breath)
        rotations[:, chest] = quat_mul(rotations[:, chest], bend)
    side = quat_apply(yaw, np.array([1.0, 0.0, 0.0]))
    root_m += (SHIFT_M * np.sin(np.pi * s / SHIFT_PERIOD_S) ** 2)[:, None] * side


def _smootherstep(u: np.ndarray) -> np.ndarray:
    """``6u^5 - 15u^4 + 10u^3`` on [0, 1]: first and second derivative zero at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def close_dance(
    motion: Motion,
    last_beat_s: float,
    period_s: float,
    stance: Motion,
    joints: StanceJoints | None,
) -> Motion:
    """``motion`` finishing into ``stance`` after the last beat, then holding it, breathing.

    From ``last_beat_s`` the dance plays on while each joint's rotation is slerped into the
    stance's and the root moves to the stance's height, with weight
    ``w = smootherstep((t - last_beat_s) / blend)`` (C2 at both ends: the dance leaves its
    move without a jerk and arrives at rest with no velocity), ``blend`` being
    :data:`CLOSE_SHARE` of :data:`CLOSE_BEATS` beats. The stance stands where the dance
    was at the last beat and faces as it did (its root yaw taken from the dance's); from
    its arrival it holds, breathing (:func:`breathe`). Not in the paper (module notes).

    Parameters
    ----------
    motion : Motion
        The joined dance, frame ``f`` at ``f / fps`` music seconds, y up.
    last_beat_s, period_s : float [s]
        The music's last beat and its beat period.
    stance : Motion
        One frame: the closing pose (:func:`standing_poses`), same skeleton.
    joints : StanceJoints or None
        For the breath (None: the stance is held still).

    Returns
    -------
    Motion
        Same frame count; ``motion`` itself when the last beat is at or after its end.
    """
    t = motion.times_s
    if motion.n_frames < 2 or last_beat_s >= t[-1] or last_beat_s < 0:
        return motion
    blend = CLOSE_SHARE * CLOSE_BEATS * period_s
    k0 = int(np.searchsorted(t, last_beat_s))
    w = _smootherstep((t[k0:] - last_beat_s) / blend)
    rot = motion.rotations.copy()
    root = motion.root_positions.copy()
    # the stance placed under the dance at the last beat: its heading, its ground position
    at = motion.sample(np.array([last_beat_s]))
    dance_yaw = _yaw_only(at.rotations[0, 0])
    stance_yaw = _yaw_only(stance.rotations[0, 0])
    turn = quat_mul(dance_yaw, _conj(stance_yaw))
    target_rot = stance.rotations[0].copy()
    target_rot[0] = quat_mul(turn, target_rot[0])
    target_root = at.root_positions[0].copy()
    target_root[_UP] = stance.root_positions[0, _UP]
    rot[k0:] = quat_slerp(rot[k0:], np.broadcast_to(target_rot, rot[k0:].shape), w[:, None])
    root[k0:] = (1.0 - w)[:, None] * root[k0:] + w[:, None] * target_root
    if joints is not None:
        arrive = last_beat_s + blend
        breathe(root[k0:], rot[k0:], t[k0:] - arrive, dance_yaw, joints.chest)
    return motion._with(rotations=rot, root_positions=root)


def _yaw_only(q: np.ndarray) -> np.ndarray:
    """The rotation about the vertical of a quaternion (x, y, z, w), as a quaternion."""
    yaw = 2.0 * np.arctan2(q[_UP], q[3])
    out = np.zeros(4)
    out[_UP] = np.sin(0.5 * yaw)
    out[3] = np.cos(0.5 * yaw)
    return out


def _conj(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def idle(db: MotionDatabase, duration_s: float, fps: float) -> Motion:
    """What the dancer does to music without a steady beat: stands and breathes.

    The first clip of ``db`` whose first frame stands (:func:`stands`; the shipped moves
    start at home), else the first clip's first frame, held for ``duration_s`` with
    :func:`breathe`; ``round(duration_s * fps) + 1`` frames, as a dance of the same music.

    Raises
    ------
    DanceError
        The library is empty.
    """
    if not db.clips:
        raise DanceError("the motion library has no clip to stand in")
    chosen = db.clips[0].motion
    for clip in db.clips:
        joints = StanceJoints.of(clip.motion.skeleton)
        if joints is None:
            continue
        first = clip.motion.cut(0, 1)
        pts = first.global_transforms()[1]
        floor = float(pts[0, list(joints.ankles), _UP].min())
        if bool(stands(pts, joints, floor, feet_low_m=joints.feet_low_m(first))[0]):
            chosen = clip.motion
            break
    n = round(duration_s * fps) + 1
    rot = np.repeat(chosen.rotations[:1], n, axis=0)
    root = np.repeat(chosen.root_positions[:1], n, axis=0)
    q = rot[0, 0]
    yaw = _yaw_only(q)
    joints = StanceJoints.of(chosen.skeleton)
    breathe(root, rot, np.arange(n) / fps, yaw, None if joints is None else joints.chest)
    return Motion(chosen.skeleton, fps, root, rot, name="idle")
