"""A motion danced mirrored: left for right, across the body's own mid-plane.

Choreographers answer a repeated phrase with the same steps or with their mirror image (to
the other side); ``dance synth --repeat mirror`` does the second. The mirror plane is the
body's sagittal plane in the rest pose (normal: the hip vector, left to right); each joint
takes the rotation of its mirror twin (``LeftArm`` <-> ``RightArm``, ``lFoot`` <-> ``rFoot``,
``Hand_L`` <-> ``Hand_R``), reflected. A rotation ``R`` reflected by ``M = I - 2 n n^T`` is
``M R M``: the same angle about the axis ``-M a``, so the quaternion ``(v, w)`` becomes
``(-M v, w)``. Positions and translations are reflected by ``M``. This is exact for a rig
whose rest pose is symmetric and whose joint frames are aligned at rest (BVH, CMU); a
slightly asymmetric capture rig mirrors to a slightly different body.
"""

from __future__ import annotations

import re

import numpy as np

from offline.errors import DanceError
from offline.motion.skeleton import Motion, Skeleton

_SIDES = (
    (re.compile(r"^(left)(?=[A-Z_ .-]|$)", re.IGNORECASE), {"left": "right", "right": "left"}),
    (re.compile(r"^(right)(?=[A-Z_ .-]|$)", re.IGNORECASE), {"left": "right", "right": "left"}),
    (re.compile(r"^([lr])(?=[A-Z_])"), {"l": "r", "r": "l"}),
    (re.compile(r"^([LR])(?=[_ .])"), {"L": "R", "R": "L"}),
    (re.compile(r"(?<=[_ .])([LRlr])$"), {"L": "R", "R": "L", "l": "r", "r": "l"}),
    (re.compile(r"(?<=[a-z])(Left|Right)(?=[A-Z_]|$)"), {"Left": "Right", "Right": "Left"}),
    (re.compile(r"^([lr])(?=[a-z]{3})"), {"l": "r", "r": "l"}),  # CMU ASF: lhumerus
    (re.compile(r"^([LR])(?=[A-Z][a-z])"), {"L": "R", "R": "L"}),  # CMU ASF: LHipJoint
)


def twin_names(name: str) -> list[str]:
    """Names a joint's mirror twin may have, most likely first (empty on the mid-line).

    Recognises ``Left``/``Right`` (any case) at the start or after a prefix
    (``mixamorig:LeftArm``), a one-letter ``l``/``r`` before a capital (``lFoot``) or
    before a lower-case word (CMU's ``lhumerus``), ``LHipJoint``, and ``_L``/``.R``-style
    suffixes. :func:`twins` takes the first that the skeleton has.
    """
    base, _, last = name.rpartition(":")
    out = []
    for pattern, swap in _SIDES:
        m = pattern.search(last)
        if m:
            word = m.group(1)
            key = word if word in swap else word.lower()
            other = swap[key]
            if word.isupper() and len(word) > 1:
                other = other.upper()
            elif word[0].isupper():
                other = other[0].upper() + other[1:]
            swapped = last[: m.start(1)] + other + last[m.end(1) :]
            out.append(f"{base}:{swapped}" if base else swapped)
    return out


def twins(skeleton: Skeleton) -> np.ndarray:
    """Per joint, the index of its mirror twin (itself on the mid-line), ``(J,)``."""
    index = {n: i for i, n in enumerate(skeleton.names)}
    out = np.arange(len(skeleton.names))
    for i, n in enumerate(skeleton.names):
        found = [index[t] for t in twin_names(n) if t in index]
        if found:
            out[i] = found[0]
    return out


def mirror_normal(skeleton: Skeleton) -> np.ndarray:
    """The mirror plane's normal: the rest pose's hip vector, left to right, made level."""
    from offline.motion.body import map_skeleton

    one = np.zeros((1, skeleton.n_joints, 4))
    one[..., 3] = 1.0
    rest = Motion(skeleton, 30.0, np.zeros((1, 3)), one, name="rest")
    pts = map_skeleton(skeleton).points(rest)
    n = pts["r_hip"][0] - pts["l_hip"][0]
    n[1] = 0.0
    length = float(np.linalg.norm(n))
    if length < 1e-9:
        raise DanceError("the rig's hips are not apart in its rest pose: no mirror plane")
    return n / length


def mirror_motion(motion: Motion) -> Motion:
    """``motion`` mirrored left for right (module notes).

    Raises
    ------
    DanceError
        A rig without recognisable hips, or without any left/right twin joints.
    """
    sk = motion.skeleton
    twin = twins(sk)
    if np.all(twin == np.arange(twin.size)):
        raise DanceError(f"{motion.name}: no left/right joint names to mirror by")
    n = mirror_normal(sk)
    M = np.eye(3) - 2.0 * np.outer(n, n)
    rot = motion.rotations[:, twin].copy()
    rot[..., :3] = -rot[..., :3] @ M.T
    root = motion.root_positions @ M.T
    trans = None
    if motion.translations is not None:
        trans = motion.translations[:, twin] @ M.T
    return motion._with(rotations=rot, root_positions=root, translations=trans)
