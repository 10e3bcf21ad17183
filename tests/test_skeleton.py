"""Motion operations: each returns a new clip and leaves its input as it was."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline.errors import MotionError, ParameterError
from offline.motion.skeleton import Motion, quat_apply, quat_mul
from tests.motion_helpers import cmu_like_skeleton, still_motion, with_joint_rotation


def swinging(n: int = 121, fps: float = 120.0) -> Motion:
    """Left elbow turning 1 degree a frame, root walking 1 cm a frame along z."""
    m = still_motion(cmu_like_skeleton(), n, fps=fps)
    elbow = Rotation.from_euler("y", np.arange(n)[:, None] * 1.0, degrees=True)
    m = with_joint_rotation(m, "lForeArm", elbow)
    root = m.root_positions + np.arange(n)[:, None] * [0, 0, 0.01]
    return Motion(m.skeleton, fps, root, m.rotations, name="swing")


def test_arrays_are_read_only_and_operations_do_not_mutate() -> None:
    m = swinging()
    before = m.rotations.copy(), m.root_positions.copy()
    with pytest.raises(ValueError):
        m.rotations[0, 0, 0] = 2.0
    for out in (
        m.cut(10, 20),
        m.resample(60),
        m.mirror(),
        m.concatenate(m),
        m.time_warp(np.linspace(0, 0.5, 30)),
    ):
        assert out is not m
    np.testing.assert_array_equal(m.rotations, before[0])
    np.testing.assert_array_equal(m.root_positions, before[1])


def test_duration_as_documented() -> None:
    assert still_motion(cmu_like_skeleton(), 240).duration_s == pytest.approx(1.9917, abs=1e-4)


def test_cut_and_concatenate() -> None:
    m = swinging()
    a, b = m.cut(0, 50), m.cut(50, 121)
    both = a.concatenate(b)
    np.testing.assert_allclose(both.positions(), m.positions(), atol=1e-12)
    with pytest.raises(ParameterError):
        m.cut(50, 50)
    with pytest.raises(MotionError, match="fps"):
        a.concatenate(m.resample(60))


def test_resample_keeps_the_pose_at_common_times() -> None:
    m = swinging()
    half = m.resample(60.0)
    assert half.fps == 60.0 and half.n_frames == 61
    np.testing.assert_allclose(half.positions(), m.positions()[::2], atol=1e-9)
    double = m.resample(240.0)
    np.testing.assert_allclose(double.positions()[::2], m.positions(), atol=1e-9)
    # in between, slerp: the elbow at 0.5 degree steps
    q = double.rotations[1, m.skeleton.index("lForeArm")]
    assert Rotation.from_quat(q).magnitude() == pytest.approx(np.deg2rad(0.5))


def test_time_warp_stretches() -> None:
    m = swinging()
    slow = m.time_warp(np.arange(0, 1.0 + 1e-9, 1 / 240))  # 1 s of motion over 241 frames
    assert slow.n_frames == 241 and slow.fps == m.fps
    np.testing.assert_allclose(slow.positions()[::2], m.positions(), atol=1e-9)


def test_mirror_swaps_sides_and_reflects() -> None:
    m = swinging()
    mm = m.mirror()
    sk = m.skeleton
    perm = [
        sk.index(
            n.replace("l", "r", 1)
            if n[:1] == "l" and n[1:2].isupper()
            else n.replace("r", "l", 1)
            if n[:1] == "r" and n[1:2].isupper()
            else n
        )
        for n in sk.names
    ]
    np.testing.assert_allclose(mm.positions()[:, perm] * [-1, 1, 1], m.positions(), atol=1e-12)
    np.testing.assert_allclose(mm.mirror().positions(), m.positions(), atol=1e-12)


def test_mirror_refuses_an_asymmetric_skeleton() -> None:
    sk = cmu_like_skeleton()
    offsets = sk.offsets.copy()
    offsets[sk.index("lShldr")] = [0.30, 0, 0]
    from offline.motion.skeleton import Skeleton

    lopsided = Skeleton(sk.names, sk.parents, offsets, sk.channels, sk.end_sites)
    with pytest.raises(MotionError, match="symmetric"):
        still_motion(lopsided, 3).mirror()


def test_quaternion_helpers_match_scipy() -> None:
    a, b = Rotation.random(50, random_state=1), Rotation.random(50, random_state=2)
    v = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(
        Rotation.from_quat(quat_mul(a.as_quat(), b.as_quat())).as_matrix(),
        (a * b).as_matrix(),
        atol=1e-12,
    )
    np.testing.assert_allclose(quat_apply(a.as_quat(), v), a.apply(v), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fps": 0.0}, "fps"),
        ({"root_positions": np.full((5, 3), np.nan)}, "NaN"),
        ({"rotations": np.zeros((5, 19, 4))}, "zero quaternions"),
        ({"rotations": np.ones((5, 3, 4))}, "expected"),
    ],
)
def test_bad_motion_arrays(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    base = still_motion(cmu_like_skeleton(), 5)
    fields = {
        "skeleton": base.skeleton,
        "fps": 120.0,
        "root_positions": base.root_positions,
        "rotations": base.rotations,
    }
    fields.update(kwargs)
    with pytest.raises(MotionError, match=match):
        Motion(**fields)


def test_a_pickled_motion_leaves_its_kinematics_behind() -> None:
    """A worker process sends its clips back pickled: the kept forward kinematics (larger
    than the motion) stays behind and is computed again where needed, the same."""
    import pickle

    m = with_joint_rotation(
        still_motion(cmu_like_skeleton(), 50),
        "lForeArm",
        Rotation.from_euler("y", np.linspace(0, 90, 50)[:, None], degrees=True),
    )
    q, p = m.global_transforms()
    assert "_fk" in m.__dict__
    blob = pickle.dumps(m)
    back = pickle.loads(blob)
    assert "_fk" not in back.__dict__
    assert len(blob) < 0.7 * len(pickle.dumps(m.__dict__))
    np.testing.assert_array_equal(back.rotations, m.rotations)
    q2, p2 = back.global_transforms()
    np.testing.assert_array_equal(p2, p)
    np.testing.assert_array_equal(q2, q)
