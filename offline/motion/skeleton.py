"""Skeletons and motions: dense arrays, forward kinematics, operations that return new objects.

Glossary (used in names throughout ``offline.motion``):

- ``J`` joints, ``T`` frames, ``fps`` frames per second.
- ``p`` a position (3,) [m]; ``Q`` a unit quaternion (4,) in **xyzw** order (scipy's);
  ``R`` a rotation matrix (3, 3).
- Rotations are *local*: joint ``j``'s orientation relative to its parent, applied after
  the parent's. The world orientation is ``Q_world[j] = Q_world[parent] * Q[j]``.
- Positions are in metres in the file's own axes (BVH: y up); :mod:`offline.motion.body`
  turns them into the paper's z-up body frame, in one place.

A joint's local translation is its rest ``offset`` unless the joint has position channels
(the root always; any other joint where the file says so), in which case the per-frame
``translations`` replace the offset, as Blender and most BVH readers do.

Example: a 120 Hz clip of 240 frames lasts ``(240 - 1) / 120 = 1.9917`` s from first to
last frame (:attr:`Motion.duration_s`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from offline.errors import MotionError, ParameterError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint names, hierarchy, rest offsets and per-joint BVH channels. Immutable.

    Attributes
    ----------
    names : tuple of str [J]
        Unique joint names; joint 0 is the root.
    parents : np.ndarray [shape=(J,)], int
        Parent index of each joint, -1 for the root; every parent precedes its children.
    offsets : np.ndarray [shape=(J, 3)], float64 [m]
        Rest translation of each joint from its parent, in the parent's frame.
    channels : tuple of tuple of str [J]
        BVH channel names per joint in file order, e.g. ``("Zrotation", "Xrotation",
        "Yrotation")``; position channels mark joints with per-frame translations.
    end_sites : tuple of (np.ndarray [shape=(3,)] or None) [J]
        Offset of the "End Site" under a joint [m], if it has one (kept for writing BVH).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[np.ndarray | None, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.names)
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if n == 0:
            raise MotionError("a skeleton needs at least one joint")
        if len(set(self.names)) != n:
            dup = sorted({x for x in self.names if self.names.count(x) > 1})
            raise MotionError(f"joint names must be unique; repeated: {', '.join(dup)}")
        if parents.shape != (n,) or offsets.shape != (n, 3) or len(self.channels) != n:
            raise MotionError(
                f"skeleton arrays disagree: {n} names, parents {parents.shape}, "
                f"offsets {offsets.shape}, {len(self.channels)} channel lists"
            )
        if parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, n)):
            raise MotionError(
                "joint 0 must be the only root and every parent must precede its child"
            )
        end_sites = self.end_sites or (None,) * n
        if len(end_sites) != n:
            raise MotionError(f"end_sites has {len(end_sites)} entries for {n} joints")
        for name, chans in zip(self.names, self.channels, strict=True):
            bad = [c for c in chans if c not in POSITION_CHANNELS + ROTATION_CHANNELS]
            if bad:
                raise MotionError(f"joint {name!r} has unknown channel(s) {', '.join(bad)}")
        parents.setflags(write=False)
        offsets.setflags(write=False)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "end_sites", tuple(end_sites))

    @property
    def n_joints(self) -> int:
        """J, the number of joints."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (``MotionError`` naming it if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise MotionError(f"the skeleton has no joint {name!r}") from None

    @property
    def has_position(self) -> np.ndarray:
        """(J,) bool: which joints carry per-frame translations (position channels)."""
        return np.array([any(c in POSITION_CHANNELS for c in ch) for ch in self.channels])

    def children(self, j: int) -> list[int]:
        """Indices of the joints whose parent is ``j``."""
        return [int(i) for i in np.flatnonzero(self.parents == j)]

    def scaled(self, factor: float) -> Skeleton:
        """The same skeleton with all lengths multiplied by ``factor`` (e.g. 0.01 cm -> m)."""
        return Skeleton(
            self.names,
            self.parents.copy(),
            self.offsets * factor,
            self.channels,
            tuple(None if e is None else e * factor for e in self.end_sites),
        )

    def same_as(self, other: Skeleton, *, atol: float = 1e-9) -> bool:
        """Equal names, hierarchy, channels and offsets (within ``atol`` metres)."""
        return (
            self.names == other.names
            and np.array_equal(self.parents, other.parents)
            and self.channels == other.channels
            and np.allclose(self.offsets, other.offsets, atol=atol)
        )


def _unit(q: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(~np.isfinite(n)) or np.any(n == 0):
        raise MotionError("rotations contain NaN, infinite or zero quaternions")
    return q / n


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip: a skeleton, a frame rate, and per-frame root positions and joint rotations.

    Attributes
    ----------
    skeleton : Skeleton
    fps : float > 0 [frames / s]
    root_positions : np.ndarray [shape=(T, 3)], float64 [m]
        Translation of the root in the world (file axes).
    rotations : np.ndarray [shape=(T, J, 4)], float64
        Local unit quaternions, xyzw.
    translations : np.ndarray [shape=(T, J, 3)] or None [m]
        Per-frame local translations of joints with position channels (other rows unused);
        ``None`` when only the root has position channels. Row 0 equals ``root_positions``.
    name : str
        Where the clip came from (a file name), for messages.
    """

    skeleton: Skeleton
    fps: float
    root_positions: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MotionError(f"{self._label()}fps={self.fps} must be a positive frame rate")
        root = np.asarray(self.root_positions, dtype=np.float64)
        rot = np.asarray(self.rotations, dtype=np.float64)
        n_j = self.skeleton.n_joints
        if rot.ndim != 3 or rot.shape[1:] != (n_j, 4) or root.shape != (rot.shape[0], 3):
            raise MotionError(
                f"{self._label()}expected root_positions (T, 3) and rotations (T, {n_j}, 4), "
                f"got {root.shape} and {rot.shape}"
            )
        if not np.all(np.isfinite(root)):
            raise MotionError(f"{self._label()}root positions contain NaN or infinite values")
        rot = _unit(rot)
        trans = self.translations
        if trans is not None:
            trans = np.asarray(trans, dtype=np.float64).copy()
            if trans.shape != (rot.shape[0], n_j, 3) or not np.all(np.isfinite(trans)):
                raise MotionError(f"{self._label()}translations must be finite, shape (T, J, 3)")
            trans[:, 0] = root
            trans.setflags(write=False)
        for a in (root, rot):
            a.setflags(write=False)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "root_positions", root)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "translations", trans)

    def __getstate__(self) -> dict[str, object]:
        """What pickling keeps: the motion, not its kept forward kinematics (which is
        larger than the motion, and computed again where it is needed)."""
        state = dict(self.__dict__)
        state.pop("_fk", None)
        return state

    def _label(self) -> str:
        return f"{self.name}: " if self.name else ""

    # ---------------------------------------------------------------- basic facts

    @property
    def n_frames(self) -> int:
        """T, the number of frames."""
        return int(self.rotations.shape[0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame [s]: ``(T - 1) / fps``."""
        return (self.n_frames - 1) / self.fps

    @property
    def times_s(self) -> np.ndarray:
        """(T,) time of each frame [s]."""
        return np.arange(self.n_frames) / self.fps

    def local_translations(self) -> np.ndarray:
        """(T, J, 3) local translation of every joint [m]: offsets, or the position channels."""
        out = np.broadcast_to(self.skeleton.offsets, (self.n_frames, self.skeleton.n_joints, 3))
        out = np.array(out)
        if self.translations is not None:
            moving = self.skeleton.has_position
            out[:, moving] = self.translations[:, moving]
        out[:, 0] = self.root_positions
        return out

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: world rotations (T, J, 4) xyzw and positions (T, J, 3) [m].

        A motion is immutable (its arrays are read-only), so the result is kept with it and
        later calls return copies of it; a dance's report, its facing, its floor and its
        BVH file each need it (a 60 s dance: 25 passes, 0.8 s, before). Not kept above
        :data:`FK_KEEP` joint-frames (a long dance), where memory matters more.
        """
        kept = self.__dict__.get("_fk")
        if kept is not None:
            return kept[0].copy(), kept[1].copy()
        q_world, p_world = self._forward_kinematics()
        if self.n_frames * self.skeleton.n_joints <= FK_KEEP:
            object.__setattr__(self, "_fk", (q_world.copy(), p_world.copy()))
        return q_world, p_world

    def _forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        sk = self.skeleton
        local_t = self.local_translations()
        q_world = np.empty_like(self.rotations)
        p_world = np.empty_like(local_t)
        for j in range(sk.n_joints):
            parent = int(sk.parents[j])
            if parent < 0:
                q_world[:, j] = self.rotations[:, j]
                p_world[:, j] = local_t[:, j]
            else:
                q_world[:, j] = quat_mul(q_world[:, parent], self.rotations[:, j])
                p_world[:, j] = p_world[:, parent] + quat_apply(q_world[:, parent], local_t[:, j])
        return q_world, p_world

    def positions(self) -> np.ndarray:
        """Forward kinematics: world position of every joint, (T, J, 3) [m]."""
        return self.global_transforms()[1]

    def end_site_positions(
        self, transforms: tuple[np.ndarray, np.ndarray] | None = None
    ) -> dict[int, np.ndarray]:
        """World position (T, 3) [m] of each end site, keyed by the joint that carries it.

        ``transforms`` is :meth:`global_transforms`' result, if the caller has it already.
        """
        q_world, p_world = transforms if transforms is not None else self.global_transforms()
        out = {}
        for j, e in enumerate(self.skeleton.end_sites):
            if e is not None:
                out[j] = p_world[:, j] + quat_apply(
                    q_world[:, j], np.broadcast_to(e, (self.n_frames, 3))
                )
        return out

    # ---------------------------------------------------------------- operations

    def _with(self, **changes: object) -> Motion:
        fields = {
            "skeleton": self.skeleton,
            "fps": self.fps,
            "root_positions": self.root_positions,
            "rotations": self.rotations,
            "translations": self.translations,
            "name": self.name,
        }
        fields.update(changes)
        return Motion(**fields)  # type: ignore[arg-type]

    def cut(self, start: int, stop: int) -> Motion:
        """Frames ``start <= f < stop`` as a new clip."""
        if not 0 <= start < stop <= self.n_frames:
            raise ParameterError(
                f"cut [{start}, {stop}) must be a non-empty range inside [0, {self.n_frames})"
            )
        tr = None if self.translations is None else self.translations[start:stop]
        return self._with(
            root_positions=self.root_positions[start:stop],
            rotations=self.rotations[start:stop],
            translations=tr,
        )

    def sample(self, times_s: np.ndarray) -> Motion:
        """The pose at arbitrary times [s]: slerp for rotations, linear for translations.

        Times outside ``[0, duration_s]`` are clamped. The result keeps this clip's fps
        (a caller that samples at a new rate builds its own times, see :meth:`resample`).
        """
        times = np.clip(np.asarray(times_s, dtype=np.float64), 0.0, self.duration_s)
        if times.ndim != 1 or times.size == 0:
            raise ParameterError("times_s must be a non-empty 1-D array of seconds")
        src = self.times_s
        if self.n_frames == 1:
            idx = np.zeros(times.size, dtype=int)
            return self._with(
                root_positions=self.root_positions[idx],
                rotations=self.rotations[idx],
                translations=None if self.translations is None else self.translations[idx],
            )
        root = np.stack([np.interp(times, src, self.root_positions[:, k]) for k in range(3)], -1)
        pos = times * self.fps
        i0 = np.clip(np.floor(pos).astype(int), 0, self.n_frames - 2)
        frac = np.clip(pos - i0, 0.0, 1.0)
        rot = quat_slerp(self.rotations[i0], self.rotations[i0 + 1], frac[:, None])
        tr = None
        if self.translations is not None:
            flat = self.translations.reshape(self.n_frames, -1)
            tr = np.stack([np.interp(times, src, flat[:, k]) for k in range(flat.shape[1])], -1)
            tr = tr.reshape(times.size, self.skeleton.n_joints, 3)
        return self._with(root_positions=root, rotations=rot, translations=tr)

    def resample(self, fps: float) -> Motion:
        """The clip at another frame rate, over the same duration (first frame kept)."""
        if not (np.isfinite(fps) and fps > 0):
            raise ParameterError(f"fps={fps} must be a positive frame rate")
        n = int(np.floor(self.duration_s * fps + 1e-9)) + 1
        return self.sample(np.arange(n) / fps)._with(fps=float(fps))

    def time_warp(self, source_times_s: np.ndarray, *, fps: float | None = None) -> Motion:
        """A new clip whose frame ``i`` shows this clip at ``source_times_s[i]``.

        Used to stretch a clip (``s`` in Eq. 22) or to move its key-poses onto beats. The
        result's frame rate is ``fps`` (default this clip's).
        """
        return self.sample(source_times_s)._with(fps=float(fps or self.fps))

    def concatenate(self, other: Motion) -> Motion:
        """This clip followed by ``other`` (same skeleton and fps), arrays joined as they are.

        No alignment or blending happens here: transitions belong to the synthesis.
        """
        if not self.skeleton.same_as(other.skeleton):
            raise MotionError(f"cannot join {other.name or 'a clip'}: its skeleton differs")
        if abs(self.fps - other.fps) > 1e-9:
            raise MotionError(f"cannot join clips at {self.fps:g} and {other.fps:g} fps")
        tr = None
        if self.translations is not None or other.translations is not None:
            tr = np.concatenate([self.local_translations(), other.local_translations()])
        return self._with(
            root_positions=np.concatenate([self.root_positions, other.root_positions]),
            rotations=np.concatenate([self.rotations, other.rotations]),
            translations=tr,
        )

    def mirror(self, pairs: Sequence[tuple[str, str]] | None = None, *, axis: int = 0) -> Motion:
        """The clip reflected through the plane normal to ``axis`` (x: left <-> right).

        Left and right joints swap their motion: ``pairs`` lists them by name; by default
        they are found from the names (``l``/``r`` prefixes, ``Left``/``Right``,
        ``_L``/``_R`` suffixes). Offsets must be mirror-symmetric (within 1 mm) for the
        result to be the same skeleton; otherwise ``MotionError``.
        """
        sk = self.skeleton
        pairs = list(pairs) if pairs is not None else mirror_pairs(sk.names)
        perm = np.arange(sk.n_joints)
        for a, b in pairs:
            ia, ib = sk.index(a), sk.index(b)
            perm[ia], perm[ib] = ib, ia
        flip = np.ones(3)
        flip[axis] = -1.0
        mirrored_offsets = sk.offsets[perm] * flip
        if not np.allclose(mirrored_offsets, sk.offsets, atol=1e-3):
            raise MotionError(
                f"{self._label()}the skeleton is not left-right symmetric about axis {axis}; "
                "cannot mirror it onto itself"
            )
        # reflecting a rotation through a plane: keep the axis component along the normal,
        # negate the two in the plane, i.e. q -> (flip * -1 * v, w) up to the normal's sign
        q = self.rotations[:, perm].copy()
        q[..., :3] *= -flip
        root = self.root_positions * flip
        tr = None if self.translations is None else self.translations[:, perm] * flip
        return self._with(root_positions=root, rotations=q, translations=tr)


def mirror_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    """Left/right joint pairs found from naming conventions (each pair listed once)."""
    found: list[tuple[str, str]] = []
    name_set = set(names)
    rules = [
        (lambda n: n.startswith("l") and n[1:2].isupper(), lambda n: "r" + n[1:]),
        (lambda n: "Left" in n, lambda n: n.replace("Left", "Right")),
        (lambda n: "left" in n, lambda n: n.replace("left", "right")),
        (lambda n: n.endswith("_L"), lambda n: n[:-2] + "_R"),
        (lambda n: n.endswith(".L"), lambda n: n[:-2] + ".R"),
    ]
    for n in names:
        for is_left, to_right in rules:
            if is_left(n) and to_right(n) in name_set:
                found.append((n, to_right(n)))
                break
    return found


FK_KEEP: int = 1_000_000
"""Largest motion (frames x joints) whose forward kinematics :meth:`Motion.global_transforms`
keeps (56 MB of float64; a 9-minute dance of 31 joints at 60 fps): a 30-minute dance keeping
it peaked at 1.6 GB in ``dance synth``."""


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of xyzw quaternions, (..., 4): rotate by b, then by a."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from ``a`` to ``b`` (..., 4) at fractions ``t`` (..., or
    broadcastable), the short way round; linear (then normalised) where they nearly agree."""
    dot = np.sum(a * b, axis=-1)
    b = np.where((dot < 0)[..., None], -b, b)
    dot = np.abs(dot)
    t = np.asarray(t, dtype=np.float64)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    safe = np.where(small, 1.0, sin)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(small, t, np.sin(t * theta) / safe)
    q = wa[..., None] * a + wb[..., None] * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (..., 3) arrays, the same products in the same order (bit for bit),
    without its axis handling: forward kinematics calls it per joint on a few frames,
    where that handling cost more than the arithmetic."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit xyzw quaternions ``q`` (..., 4)."""
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def euler_to_quat(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """BVH Euler angles to quaternions: ``order`` like ``"ZXY"`` is intrinsic, file order.

    A BVH channel list ``Zrotation Xrotation Yrotation`` means ``R = Rz Rx Ry`` applied to
    column vectors, which is scipy's intrinsic ``"ZXY"``.

    Parameters
    ----------
    angles_deg : np.ndarray [shape=(..., 3)] [degrees], in the order of ``order``
    order : str of 3 letters from XYZ

    Returns
    -------
    np.ndarray [shape=(..., 4)], xyzw
    """
    from scipy.spatial.transform import Rotation  # 0.5 s to import: only where needed

    a = np.asarray(angles_deg, dtype=np.float64)
    flat = a.reshape(-1, 3)
    q = Rotation.from_euler(order.upper(), flat, degrees=True).as_quat()
    return q.reshape(*a.shape[:-1], 4)


def quat_to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Inverse of :func:`euler_to_quat`: (..., 4) xyzw -> (..., 3) degrees in ``order``.

    Three different axes (every BVH rig we know: ``ZXY``, ``ZYX``, ``XYZ`` ...) are solved
    here from the rotation matrix ``R = R_i(a) R_j(b) R_k(c)``: ``b = asin(+-R[i, k])``,
    ``a`` and ``c`` from the two ``atan2`` of the row and column it leaves; at gimbal lock
    (``|cos b| < 1e-7``) ``c = 0`` and ``a`` takes the whole turn, as scipy does. A
    repeated axis (``ZXZ``) goes to scipy's ``Rotation`` (imported only then: it takes half
    a second to import, more than writing a dance).
    """
    q = np.asarray(q, dtype=np.float64)
    flat = q.reshape(-1, 4)
    seq = order.upper()
    if len(set(seq)) != 3:
        from scipy.spatial.transform import Rotation

        e = Rotation.from_quat(flat).as_euler(seq, degrees=True)
        return e.reshape(*q.shape[:-1], 3)
    i, j, k = ("XYZ".index(c) for c in seq)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for a cyclic order (XYZ, YZX, ZXY)
    R = _quat_matrix(flat / np.linalg.norm(flat, axis=1, keepdims=True))
    sb = np.clip(sign * R[:, i, k], -1.0, 1.0)
    b = np.arcsin(sb)
    cb = np.sqrt(np.maximum(0.0, 1.0 - sb * sb))
    a = np.arctan2(-sign * R[:, j, k], R[:, k, k])
    c = np.arctan2(-sign * R[:, i, j], R[:, i, i])
    lock = cb < 1e-7
    if lock.any():  # R = R_i(a + -c) R_j(+-90): put the whole turn in a
        a[lock] = np.arctan2(sign * R[lock, k, j], R[lock, j, j])
        c[lock] = 0.0
    e = np.degrees(np.stack([a, b, c], axis=1))
    return e.reshape(*q.shape[:-1], 3)


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) xyzw."""
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
