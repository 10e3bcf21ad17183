"""From a pose (root position and local rotations) to the points the scene draws."""

from __future__ import annotations

import numpy as np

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
