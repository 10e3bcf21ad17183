"""The paper's human body model (§4.1, Fig. 1): a body-centre frame and 17 link directions.

Per frame, the body-centre coordinate ``{R, t}``: origin ``t`` at the waist (the root
joint), ``r_x`` from the left to the right thigh, ``r_y`` forward, ``r_z`` vertically up,
each of unit length; and the 17 unit vectors ``v_n``, the directions of the body links
expressed in that frame.

Files are y-up (BVH, CMU ASF/AMC); the paper is z-up. :data:`Y_UP_TO_Z_UP` turns one into
the other, here and nowhere else.

Joint names of several conventions are mapped onto the links by :func:`map_skeleton`:
CMU/cgspeed (``hip``, ``abdomen``, ``chest``, ``rThigh`` ...), the common
``Hips``/``Spine``/``LeftUpLeg`` names, Mixamo (``mixamorig:`` + the same), the
``UpperLeg_L`` style (Bandai Namco) and game-engine names (``pelvis``, ``spine_03``,
``upperarm_l``, ``calf_l``). Exported rigs carry more than the body model needs: helper
and twist bones, finger chains, a root under the hips, End Sites at OFFSET 0 0 0. Extra
joints are simply not mapped; a link that the named joints would make zero-length is
mapped onto the nearest joint that gives it a length (:func:`map_skeleton`). A skeleton
that lacks a link gets one error naming what is missing and the names tried.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from offline.errors import MotionError
from offline.motion.skeleton import Motion, Skeleton

Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""File axes (x, y up, z) to the paper's (x, y, z up): ``p_zup = Y_UP_TO_Z_UP @ p_yup``.

A proper rotation (determinant +1, -90 degrees about x), so handedness is kept."""

LINKS: tuple[tuple[str, str, str], ...] = (
    ("spine", "pelvis", "chest"),
    ("neck", "chest", "neck"),
    ("head", "neck", "head"),
    ("l_clavicle", "l_collar", "l_shoulder"),
    ("r_clavicle", "r_collar", "r_shoulder"),
    ("l_upper_arm", "l_shoulder", "l_elbow"),
    ("r_upper_arm", "r_shoulder", "r_elbow"),
    ("l_forearm", "l_elbow", "l_wrist"),
    ("r_forearm", "r_elbow", "r_wrist"),
    ("l_hand", "l_wrist", "l_hand_end"),
    ("r_hand", "r_wrist", "r_hand_end"),
    ("l_thigh", "l_hip", "l_knee"),
    ("r_thigh", "r_hip", "r_knee"),
    ("l_shin", "l_knee", "l_ankle"),
    ("r_shin", "r_knee", "r_ankle"),
    ("l_foot", "l_ankle", "l_toe"),
    ("r_foot", "r_ankle", "r_toe"),
)
"""The 17 links of Fig. 1 as (link, from-role, to-role), in a fixed order."""

LINK_NAMES: tuple[str, ...] = tuple(name for name, _, _ in LINKS)

# Candidate joint names per role, most specific first, compared case-insensitively after
# stripping any namespace prefix ("mixamorig:Hips" -> "hips"). "{s}" is the side: the
# patterns are tried with l/left/L and r/right/R in each convention's own spelling.
_ROLE_NAMES: dict[str, tuple[str, ...]] = {
    "pelvis": ("hip", "hips", "pelvis", "root"),
    "chest": ("chest", "upperchest", "spine2", "spine3", "spine1", "chest2", "spine"),
    "neck": ("neck", "neck1", "neck01"),
    "head": ("head",),
    "collar": ("{s}collar", "{S}Shoulder", "Shoulder_{X}", "Clavicle_{X}", "{S}Clavicle"),
    "shoulder": ("{s}Shldr", "{S}Arm", "UpperArm_{X}", "{S}UpperArm", "{s}Humerus"),
    "elbow": ("{s}ForeArm", "{S}ForeArm", "LowerArm_{X}", "{S}LowerArm", "ForeArm_{X}"),
    "wrist": ("{s}Hand", "{S}Hand", "Hand_{X}"),
    "hip": ("{s}Thigh", "{S}UpLeg", "UpperLeg_{X}", "{S}UpperLeg", "Thigh_{X}", "{S}Thigh"),
    "knee": ("{s}Shin", "{S}Leg", "LowerLeg_{X}", "{S}LowerLeg", "Shin_{X}", "Calf_{X}"),
    "ankle": ("{s}Foot", "{S}Foot", "Foot_{X}"),
    "toe": ("{s}Toe", "{S}ToeBase", "{S}Toe", "Toes_{X}", "Toe_{X}", "{S}Toes", "ball_{X}"),
}
_SIDES = {"l": ("l", "Left", "L"), "r": ("r", "Right", "R")}
_ENDS = {"head", "hand_end", "toe"}  # roles that may be an end site or a child joint

MIN_LINK_M = 0.005
"""A link shorter than this in the rest pose [m] is degenerate (:func:`map_skeleton`)."""

HAND_EXTEND = 0.6
"""Where a rig has no hand tip (the wrist's End Site at its origin, no finger joint), the
hand point continues the forearm by this fraction of its length (see :class:`BodyMap`)."""


def _strip(name: str) -> str:
    """Compare names without namespace, case, separators or leading zeros of numbers:
    ``mixamorig:LeftArm`` -> ``leftarm``, ``spine_03`` -> ``spine3``, ``Hand_L`` ->
    ``handl``."""
    base = name.rsplit(":", 1)[-1].lower()
    base = "".join(c for c in base if c.isalnum())
    out, prev_digit = [], False
    for i, c in enumerate(base):
        nxt_digit = i + 1 < len(base) and base[i + 1].isdigit()
        if c == "0" and not prev_digit and nxt_digit:
            continue  # a leading zero of a number
        out.append(c)
        prev_digit = c.isdigit()
    return "".join(out)


def _candidates(role: str) -> list[str]:
    side = ""
    base = role
    if role[:2] in ("l_", "r_"):
        side, base = role[0], role[2:]
    if base == "hand_end":
        return []
    pats = _ROLE_NAMES[base]
    if not side:
        return [_strip(p) for p in pats]
    s, big, x = _SIDES[side]
    return [_strip(p.format(s=s, S=big, X=x)) for p in pats]


def _tried(role: str) -> str:
    """The spellings :func:`map_skeleton` looked for, for an error message."""
    side = role[0] if role[:2] in ("l_", "r_") else ""
    base = role[2:] if side else role
    pats = _ROLE_NAMES.get(base, ())
    if side:
        s, big, x = _SIDES[side]
        pats = tuple(p.format(s=s, S=big, X=x) for p in pats)
    return "/".join(pats[:4]) + ("/..." if len(pats) > 4 else "")


@dataclass(frozen=True)
class BodyMap:
    """Where each role of :data:`LINKS` sits on a skeleton.

    Attributes
    ----------
    joints : dict of str -> int
        Role -> joint index, for roles that are joints.
    end_sites : dict of str -> int
        Role -> index of the joint whose End Site is that point (hand and toe tips when
        the skeleton has no finger or toe joint).
    extended : dict of str -> (int, int)
        Role -> (joint ``j``, joint ``k``): the point is ``p_j + HAND_EXTEND (p_j - p_k)``,
        a hand tip continuing the forearm on a rig that has none (the paper's body model
        has a hand link, Fig. 1; such a rig cannot say where the hand points, so its
        direction is taken as the forearm's).
    """

    joints: dict[str, int]
    end_sites: dict[str, int]
    extended: dict[str, tuple[int, int]] = field(default_factory=dict)

    def points(self, motion: Motion) -> dict[str, np.ndarray]:
        """World position (T, 3) [m, file axes] of every role of :data:`LINKS`."""
        transforms = motion.global_transforms()
        p_world = transforms[1]
        sites = motion.end_site_positions(transforms) if self.end_sites else {}
        out = {role: p_world[:, j] for role, j in self.joints.items()}
        out |= {role: sites[j] for role, j in self.end_sites.items()}
        for role, (j, k) in self.extended.items():
            out[role] = p_world[:, j] + HAND_EXTEND * (p_world[:, j] - p_world[:, k])
        return out


def map_skeleton(skeleton: Skeleton, *, name: str = "") -> BodyMap:
    """Map a skeleton's joint names onto the 17 links of the body model.

    Each role takes the first joint whose name matches (:func:`_strip`). Hand and toe
    tips are a child joint (the middle finger's when there are fingers) or the End Site.
    Then every link is checked in the rest pose: one shorter than :data:`MIN_LINK_M`
    (an End Site at OFFSET 0 0 0, a helper joint on top of its parent, a collar at the
    shoulder) is mapped onto the nearest joint that gives it a length -- the far end
    moves down the chain to the first descendant away from the near end, else the near
    end moves up to the first ancestor away from the far end; a hand tip that has
    neither continues the forearm (:attr:`BodyMap.extended`).

    Raises
    ------
    MotionError
        Naming every link that cannot be found (e.g. a skeleton without legs) with the
        names tried, or a link that stays zero-length with the joints it was mapped to.
    """
    index: dict[str, int] = {}
    for i, n in enumerate(skeleton.names):
        index.setdefault(_strip(n), i)
    joints: dict[str, int] = {}
    end_sites: dict[str, int] = {}
    extended: dict[str, tuple[int, int]] = {}
    roles = sorted({r for _, a, b in LINKS for r in (a, b)})
    for role in roles:
        for cand in _candidates(role):
            if cand in index:
                joints[role] = index[cand]
                break
    joints.setdefault("pelvis", 0)
    # end points: a child joint or the joint's End Site
    for side in ("l", "r"):
        wrist = joints.get(f"{side}_wrist")
        if wrist is not None:
            _end_of(skeleton, wrist, f"{side}_hand_end", joints, end_sites, prefer="mid")
        ankle = joints.get(f"{side}_ankle")
        if ankle is not None and f"{side}_toe" not in joints:
            _end_of(skeleton, ankle, f"{side}_toe", joints, end_sites, prefer="")
    # clavicles start at the chest when a skeleton has no collar joint of its own
    for side in ("l", "r"):
        if f"{side}_collar" not in joints and "chest" in joints:
            joints[f"{side}_collar"] = joints["chest"]
    label = f"{name}: " if name else ""
    missing = [
        (link, r) for link, a, b in LINKS for r in (a, b) if r not in joints and r not in end_sites
    ]
    if missing:
        links = sorted({link for link, _ in missing}, key=LINK_NAMES.index)
        roles_missing = sorted({r for _, r in missing})
        tried = "; ".join(f"{r}: {_tried(r)}" for r in roles_missing if _tried(r))
        raise MotionError(
            f"{label}cannot map the skeleton onto the body model: no joint for "
            f"{', '.join(links)} (looked for {tried}; the skeleton has "
            f"{', '.join(skeleton.names[:12])}{', ...' if skeleton.n_joints > 12 else ''}); "
            "rename the joints to CMU, Hips/LeftUpLeg, Mixamo or UpperLeg_L names"
        )
    _fix_degenerate(skeleton, joints, end_sites, extended, label)
    return BodyMap(joints, end_sites, extended)


def _rest_points(skeleton: Skeleton) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Rest-pose positions [m] of the joints (J, 3) and of each joint's End Site."""
    pos = np.zeros((skeleton.n_joints, 3))
    for j in range(1, skeleton.n_joints):
        pos[j] = pos[int(skeleton.parents[j])] + skeleton.offsets[j]
    ends = [None if e is None else pos[j] + e for j, e in enumerate(skeleton.end_sites)]
    return pos, ends


def _fix_degenerate(
    skeleton: Skeleton,
    joints: dict[str, int],
    end_sites: dict[str, int],
    extended: dict[str, tuple[int, int]],
    label: str,
) -> None:
    """Re-map the ends of links that are zero-length in the rest pose (see map_skeleton)."""
    pos, ends = _rest_points(skeleton)

    def where(role: str) -> np.ndarray:
        if role in joints:
            return pos[joints[role]]
        if role in end_sites:
            e = ends[end_sites[role]]
            assert e is not None
            return e
        j, k = extended[role]
        return pos[j] + HAND_EXTEND * (pos[j] - pos[k])

    def descendants(j: int) -> list[int]:
        out, todo = [], skeleton.children(j)
        while todo:
            k = todo.pop(0)
            out.append(k)
            todo.extend(skeleton.children(k))
        return out

    def short(a: str, b: str) -> bool:
        return bool(np.linalg.norm(where(b) - where(a)) < MIN_LINK_M)

    for link, a, b in LINKS:
        if not short(a, b):
            continue
        # the far end down the chain: the first descendant away from the near end (only
        # tips, which end one link; a joint shared by two links stays where it is)
        start = joints.get(b, end_sites.get(b))
        tip = b in _ENDS or b[2:] in _ENDS
        if start is not None and tip:
            for k in descendants(start):
                if np.linalg.norm(pos[k] - where(a)) >= MIN_LINK_M:
                    end_sites.pop(b, None)
                    joints[b] = k
                    break
        if not short(a, b):
            continue
        if b.endswith("hand_end") and a in joints and a.endswith("wrist"):
            elbow = joints.get(a[:2] + "elbow")
            if elbow is not None and elbow != joints[a]:
                end_sites.pop(b, None)
                joints.pop(b, None)
                extended[b] = (joints[a], elbow)
                if not short(a, b):
                    continue
        # the near end up the chain: the first ancestor away from the far end (only a
        # role that starts this link alone, the collar)
        if a in joints and sum(r == a for _, x, y in LINKS for r in (x, y)) == 1:
            k = int(skeleton.parents[joints[a]])
            while k >= 0 and np.linalg.norm(pos[k] - where(b)) < MIN_LINK_M:
                k = int(skeleton.parents[k])
            if k >= 0:
                joints[a] = k
        if short(a, b):
            na = skeleton.names[joints[a]] if a in joints else "an End Site"
            raise MotionError(
                f"{label}the body link {link} ({a} -> {b}, joint {na}) has no length in the "
                "rest pose and no nearby joint gives it one; the skeleton is degenerate"
            )


def _end_of(
    skeleton: Skeleton,
    joint: int,
    role: str,
    joints: dict[str, int],
    end_sites: dict[str, int],
    *,
    prefer: str,
) -> None:
    """Put ``role`` on a child of ``joint`` (the one named ``prefer`` if any) or its End Site."""
    kids = skeleton.children(joint)
    if kids:
        named = [k for k in kids if prefer and prefer in _strip(skeleton.names[k])]
        joints[role] = named[0] if named else kids[0]
    elif skeleton.end_sites[joint] is not None:
        end_sites[role] = joint


@dataclass(frozen=True)
class BodyFrames:
    """The body model of a clip, in the paper's z-up axes.

    Attributes
    ----------
    origin : np.ndarray [shape=(T, 3)] [m]
        ``t``: the waist (root joint) position.
    axes : np.ndarray [shape=(T, 3, 3)]
        ``R``: columns ``r_x`` (left -> right thigh), ``r_y`` (forward), ``r_z`` (up).
    links : np.ndarray [shape=(T, 17, 3)]
        ``v_n``: unit link directions in the body frame, in the order of :data:`LINKS`.
    lengths : np.ndarray [shape=(17,)] [m]
        ``l_n``: median length of each link over the clip.
    fps : float [frames / s]
    """

    origin: np.ndarray
    axes: np.ndarray
    links: np.ndarray
    lengths: np.ndarray
    fps: float


def _normalise(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise MotionError(f"{what} has zero length in some frame; the skeleton is degenerate")
    return v / n


def body_frames(motion: Motion, body_map: BodyMap | None = None) -> BodyFrames:
    """The body-centre frame ``{R, t}`` and 17 link directions of every frame (§4.1).

    ``r_z`` is the world vertical; ``r_x`` the horizontal part of the left-to-right hip
    (thigh) vector, normalised; ``r_y = r_z x r_x`` (forward, right-handed). Links are
    ``R^T (p_to - p_from) / |p_to - p_from|``.

    Parameters
    ----------
    motion : Motion
        y-up, metres.
    body_map : BodyMap, optional
        From :func:`map_skeleton`; computed if not given.

    Returns
    -------
    BodyFrames
    """
    bm = body_map or map_skeleton(motion.skeleton, name=motion.name)
    pts = {r: np.einsum("ij,tj->ti", Y_UP_TO_Z_UP, v) for r, v in bm.points(motion).items()}

    def point(role: str) -> np.ndarray:
        return pts[role]

    origin = point("pelvis")
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), origin.shape)
    across = point("r_hip") - point("l_hip")
    across = across - np.sum(across * up, axis=1, keepdims=True) * up
    r_x = _normalise(across, f"{motion.name or 'the clip'}: the left-to-right hip vector")
    r_y = np.cross(up, r_x)
    axes = np.stack([r_x, r_y, up], axis=-1)  # columns
    vecs = np.stack([point(b) - point(a) for _, a, b in LINKS], axis=1)  # (T, 17, 3) world
    norms = np.linalg.norm(vecs, axis=-1)
    lengths = np.median(norms, axis=0)
    flat = np.flatnonzero(np.any(norms < 1e-9, axis=0))
    if flat.size:
        frame = int(np.argmax(np.any(norms[:, flat] < 1e-9, axis=1)))
        raise MotionError(
            f"{motion.name or 'the clip'}: the body link(s) "
            f"{', '.join(LINK_NAMES[i] for i in flat)} are zero-length in frame {frame} "
            "(two of the joints they join coincide there); the skeleton is degenerate"
        )
    dirs = vecs / norms[..., None]
    links = np.einsum("tji,tnj->tni", axes, dirs)  # R^T v
    return BodyFrames(origin, axes, links, lengths, motion.fps)
