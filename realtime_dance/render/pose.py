"""From a pose (root position and local rotations) to the points the scene draws."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offline.errors import DanceError
from offline.motion.body import LINKS, map_skeleton
from offline.motion.skeleton import Motion, Skeleton


def skeleton_parents(skeleton: Skeleton) -> np.ndarray:
    """Parents of the drawn points: the joints, then one point per end site.

    Returns
    -------
    np.ndarray [shape=(J + E,)], int; -1 for the root.
    """
    parents = list(int(p) for p in skeleton.parents)
    for j, e in enumerate(skeleton.end_sites):
        if e is not None:
            parents.append(j)
    return np.asarray(parents, dtype=np.int64)


def motion_points(motion: Motion) -> np.ndarray:
    """World positions of the joints and end sites of every frame, ``(T, J + E, 3)`` [m]."""
    transforms = motion.global_transforms()
    ends = motion.end_site_positions(transforms)
    parts = [transforms[1]] + [ends[j][:, None, :] for j in sorted(ends)]
    return np.concatenate(parts, axis=1)


def pose_points(skeleton: Skeleton, root: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """World positions ``(J + E, 3)`` [m] of one pose: ``root`` (3,), ``rotations`` (J, 4) xyzw."""
    one = Motion(skeleton, 1.0, root[None, :], rotations[None, :, :])
    return motion_points(one)[0]


# Bone radii of a body with volume [m]: (at the link's near end, at its far end), per link
# of the body model (offline.motion.body.LINKS); bones on no link keep the thin default.
LINK_RADII_M: dict[str, tuple[float, float]] = {
    "spine": (0.115, 0.135),
    "neck": (0.05, 0.045),
    "l_clavicle": (0.05, 0.055),
    "r_clavicle": (0.05, 0.055),
    "l_upper_arm": (0.05, 0.04),
    "r_upper_arm": (0.05, 0.04),
    "l_forearm": (0.038, 0.03),
    "r_forearm": (0.038, 0.03),
    "l_hand": (0.03, 0.022),
    "r_hand": (0.03, 0.022),
    "l_thigh": (0.075, 0.055),
    "r_thigh": (0.075, 0.055),
    "l_shin": (0.05, 0.04),
    "r_shin": (0.05, 0.04),
    "l_foot": (0.04, 0.03),
    "r_foot": (0.04, 0.03),
}
PELVIS_RADIUS_M = 0.09
"""The bar from hip to hip (the pelvis) [m]."""
SHOULDER_RADIUS_M = 0.065
"""The bar from shoulder to shoulder (the upper chest) [m]."""


@dataclass(frozen=True)
class BodyLayout:
    """Which drawn points are which part of a body, for a figure with volume and a front.

    Attributes
    ----------
    radii_m : np.ndarray [shape=(P, 2)] [m]
        Radius of the bone ending at each point, at its parent's end and at its own; 0
        where the scene's thin default applies, -1 for a bone not drawn (inside the head).
    bars : np.ndarray [shape=(B, 2)], int
        Extra bones between points (hip to hip, shoulder to shoulder) ...
    bar_radii_m : np.ndarray [shape=(B,)] [m]
        ... and their radii.
    head : tuple of (int, int)
        Points (neck, head end): the head is a sphere between them.
    hips, shoulders : tuple of (int, int)
        (left, right) points: the body's right axis, hence its front.
    ankles : tuple of (int, int)
        (left, right): a contact shadow under each.
    """

    radii_m: np.ndarray
    bars: np.ndarray
    bar_radii_m: np.ndarray
    head: tuple[int, int]
    hips: tuple[int, int]
    shoulders: tuple[int, int]
    ankles: tuple[int, int]


def body_layout(skeleton: Skeleton) -> BodyLayout | None:
    """The :class:`BodyLayout` of a skeleton's drawn points (:func:`skeleton_parents` order),
    or None when its joints cannot be mapped onto the body model (it is drawn thin)."""
    try:
        body = map_skeleton(skeleton)
    except DanceError:
        return None
    parents = skeleton_parents(skeleton)
    end_point = {j: skeleton.n_joints + k for k, j in enumerate(sorted(
        j for j, e in enumerate(skeleton.end_sites) if e is not None
    ))}  # fmt: skip

    def point(role: str) -> int | None:
        if role in body.joints:
            return body.joints[role]
        if role in body.end_sites:
            return end_point.get(body.end_sites[role])
        return None  # an extended hand tip: not a drawn point

    radii = np.zeros((parents.size, 2))
    for link, near, far in LINKS:
        a, b = point(near), point(far)
        if a is None or b is None or link not in LINK_RADII_M:
            continue
        chain = [b]
        while chain[-1] != a and parents[chain[-1]] >= 0:
            chain.append(int(parents[chain[-1]]))
        if chain[-1] != a:
            continue  # not an ancestor (a collar mapped on the chest, say)
        r_near, r_far = LINK_RADII_M[link]
        k = len(chain) - 1  # bones from a to b
        for i, child in enumerate(reversed(chain[:-1])):  # from a's side
            radii[child] = (
                r_near + (r_far - r_near) * i / k,
                r_near + (r_far - r_near) * (i + 1) / k,
            )
    head = point("neck")
    if head is not None:  # the head sphere stands for everything above the neck
        for k in range(parents.size):
            up = k
            while up >= 0 and up != head:
                up = int(parents[up])
            if up == head and k != head:
                radii[k] = -1.0
    pairs = [("l_hip", "r_hip", PELVIS_RADIUS_M), ("l_shoulder", "r_shoulder", SHOULDER_RADIUS_M)]
    bars, bar_r = [], []
    for left, right, r in pairs:
        pl, pr = point(left), point(right)
        if pl is not None and pr is not None:
            bars.append((pl, pr))
            bar_r.append(r)
    need = {r: point(r) for r in ("neck", "head", "l_hip", "r_hip", "l_shoulder", "r_shoulder",
                                   "l_ankle", "r_ankle")}  # fmt: skip
    if any(v is None for v in need.values()):
        return None
    idx = {r: int(v) for r, v in need.items() if v is not None}
    return BodyLayout(
        radii,
        np.asarray(bars, dtype=np.int64).reshape(-1, 2),
        np.asarray(bar_r, dtype=np.float64),
        (idx["neck"], idx["head"]),
        (idx["l_hip"], idx["r_hip"]),
        (idx["l_shoulder"], idx["r_shoulder"]),
        (idx["l_ankle"], idx["r_ankle"]),
    )
