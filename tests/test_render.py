"""The skeleton scene (realtime_dance.render.scene), drawn offscreen on Mesa's EGL.

One OpenGL context for the module (the ``renderer`` fixture, as moderngl's own tests do);
every test draws into its small framebuffer and judges pixels against where
:meth:`Camera.project` says the bones are.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import AbstractContextManager, nullcontext
from typing import Any

import numpy as np
import pytest
from motion_helpers import cmu_like_skeleton
from scipy.spatial.transform import Rotation

from offline.errors import ParameterError
from realtime_dance.render import DisplayError
from realtime_dance.render.pose import BodyLayout, body_layout, pose_points, skeleton_parents
from realtime_dance.render.scene import (
    BONE_RADIUS_PER_M,
    FOOT_SHADOW_ALPHA,
    FOOT_SHADOW_FADE_M,
    JOINT_RADIUS_RANGE_M,
    JOINT_RADIUS_SCALE,
    Camera,
    Framer,
    OffscreenRenderer,
    foot_shadow_alpha,
)

WIDTH, HEIGHT = 160, 120

# A T-pose stick figure 1.7 m tall standing at the origin (y up, facing the camera at +z).
T_POSE = np.array(
    [
        [0.00, 0.95, 0.00],  # 0 pelvis (root)
        [0.00, 1.45, 0.00],  # 1 neck
        [0.00, 1.70, 0.00],  # 2 head top
        [-0.75, 1.45, 0.00],  # 3 left hand
        [0.75, 1.45, 0.00],  # 4 right hand
        [-0.12, 0.90, 0.00],  # 5 left hip
        [-0.12, 0.48, 0.02],  # 6 left knee
        [-0.12, 0.05, 0.00],  # 7 left ankle
        [0.12, 0.90, 0.00],  # 8 right hip
        [0.12, 0.48, 0.02],  # 9 right knee
        [0.12, 0.05, 0.00],  # 10 right ankle
    ]
)
T_PARENTS = np.array([-1, 0, 1, 1, 1, 0, 5, 6, 0, 8, 9])


@pytest.fixture(scope="module")
def offscreen() -> Iterator[OffscreenRenderer]:
    """The one GL context of this module: a 160 x 120 offscreen renderer."""
    try:
        r = OffscreenRenderer(WIDTH, HEIGHT)
    except DisplayError as e:
        pytest.skip(f"no OpenGL 3.3 through EGL here: {e}")
    with r:
        yield r


@pytest.fixture
def renderer(offscreen: OffscreenRenderer) -> OffscreenRenderer:
    """The module's renderer with a fresh, default camera (tests may move it)."""
    offscreen.camera = Camera()
    assert offscreen.ctx.error == "GL_NO_ERROR"
    return offscreen


def background_u8(r: OffscreenRenderer) -> np.ndarray:
    return np.round(255 * np.asarray(r.scene.background)).astype(int)


def differs(img: np.ndarray, bg: np.ndarray, levels: int = 6) -> np.ndarray:
    """Pixels whose colour is more than ``levels`` away from ``bg`` in some channel."""
    return np.abs(img.astype(int) - bg).max(axis=-1) > levels


def figure_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the dancer: its colours are warm (red > blue), the floor and sky are blue."""
    return img[..., 0].astype(int) - img[..., 2].astype(int) > 8


def segment_distance(px: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of every pixel centre ``px`` (P, 2) to the segments ``a[k]-b[k]`` (K, 2)."""
    ab = b - a
    t = np.einsum("pkd,kd->pk", px[:, None, :] - a, ab) / np.maximum((ab**2).sum(1), 1e-12)
    closest = a + np.clip(t, 0, 1)[..., None] * ab
    return np.linalg.norm(px[:, None, :] - closest, axis=-1)


def test_bones_where_projected_and_sky_empty(renderer: OffscreenRenderer) -> None:
    img = renderer.render(T_POSE, T_PARENTS)
    assert renderer.ctx.error == "GL_NO_ERROR"
    assert img.shape == (HEIGHT, WIDTH, 3) and img.dtype == np.uint8
    bg = background_u8(renderer)
    lit = differs(img, bg)
    cam = renderer.camera
    children = np.flatnonzero(T_PARENTS >= 0)
    t = np.linspace(0.0, 1.0, 9)[:, None, None]
    samples = (1 - t) * T_POSE[T_PARENTS[children]] + t * T_POSE[children]  # (9, bones, 3)
    px = cam.project(samples.reshape(-1, 3), WIDTH, HEIGHT)
    for x, y in np.floor(px).astype(int):
        assert 0 <= x < WIDTH and 0 <= y < HEIGHT
        window = lit[max(y - 1, 0) : y + 2, max(x - 1, 0) : x + 2]  # within 1 px
        assert window.any(), f"no bone drawn near pixel ({x}, {y})"

    # Above the horizon (where the floor at infinity is seen) only the figure is drawn:
    # pixels more than 4 px from every projected bone show the background.
    forward = cam.target - cam.eye
    forward[1] = 0.0
    far_floor = cam.eye + 90.0 * forward / np.linalg.norm(forward)
    far_floor[1] = 0.0
    horizon_row = cam.project(far_floor[None, :], WIDTH, HEIGHT)[0, 1]
    assert HEIGHT * 0.2 < horizon_row < HEIGHT * 0.8
    rows = int(horizon_row) - 2
    yy, xx = np.mgrid[0:rows, 0:WIDTH]
    centres = np.stack([xx.ravel(), yy.ravel()], 1) + 0.5
    a = cam.project(T_POSE[T_PARENTS[children]], WIDTH, HEIGHT)
    b = cam.project(T_POSE[children], WIDTH, HEIGHT)
    far = segment_distance(centres, a, b).min(axis=1) > 4.0
    sky = img[:rows].reshape(-1, 3)[far].astype(int)
    assert far.sum() > 0.8 * far.size  # most of the sky is far from the figure
    assert np.abs(sky - bg).max() <= 3
    assert np.array_equal(img[0, 0], bg) and np.array_equal(img[0, -1], bg)  # top corners
    assert renderer.ctx.error == "GL_NO_ERROR"


def test_silhouette_extent_matches_projection(renderer: OffscreenRenderer) -> None:
    img = renderer.render(T_POSE, T_PARENTS)
    cols = np.flatnonzero(figure_mask(img).any(axis=0))
    rows = np.flatnonzero(figure_mask(img).any(axis=1))
    hand_r = JOINT_RADIUS_RANGE_M[1]  # the 0.75 m arm bones are as thick as bones get
    head_r = JOINT_RADIUS_SCALE * BONE_RADIUS_PER_M * 0.25  # the 0.25 m head bone's cap
    edges = np.array([[-0.75 - hand_r, 1.45, 0.0], [0.75 + hand_r, 1.45, 0.0]])
    left, right = renderer.camera.project(edges, WIDTH, HEIGHT)[:, 0]
    top = renderer.camera.project(np.array([[0.0, 1.70 + head_r, 0.0]]), WIDTH, HEIGHT)[0, 1]
    # the first and last lit pixel columns and the first lit row, each within one pixel
    assert abs(cols[0] - left) <= 1.0 and abs(cols[-1] + 1 - right) <= 1.0
    assert abs(rows[0] - top) <= 1.0


def test_short_bones_are_skipped(renderer: OffscreenRenderer) -> None:
    pose = T_POSE.copy()
    pose[7] = pose[6] + [0.0, 0.0005, 0.0]  # 0.5 mm
    renderer.render(pose, T_PARENTS)
    assert renderer.scene.bones_drawn == len(T_PARENTS) - 2
    renderer.render(T_POSE, T_PARENTS)
    assert renderer.scene.bones_drawn == len(T_PARENTS) - 1


def test_moving_the_dancer_right_moves_its_pixels_right(renderer: OffscreenRenderer) -> None:
    cam = renderer.camera  # fixed: never updated between the two frames
    here = renderer.render(T_POSE, T_PARENTS)
    there = renderer.render(T_POSE + np.array([1.0, 0.0, 0.0]), T_PARENTS)
    xs = np.arange(WIDTH) + 0.5
    cx_here = float((figure_mask(here) * xs).sum() / figure_mask(here).sum())
    cx_there = float((figure_mask(there) * xs).sum() / figure_mask(there).sum())
    pelvis = cam.project(np.array([[0.0, 0.95, 0.0], [1.0, 0.95, 0.0]]), WIDTH, HEIGHT)
    expected = pelvis[1, 0] - pelvis[0, 0]  # 1 m at 4 m: about 41 px
    assert expected > 20
    assert 0.7 * expected < cx_there - cx_here < 1.3 * expected
    assert renderer.ctx.error == "GL_NO_ERROR"


def test_flash_changes_the_image(renderer: OffscreenRenderer) -> None:
    plain = renderer.render(T_POSE, T_PARENTS, flash=0.0)
    flashed = renderer.render(T_POSE, T_PARENTS, flash=1.0)
    again = renderer.render(T_POSE, T_PARENTS, flash=0.0)
    assert np.array_equal(plain, again)  # deterministic
    changed = np.abs(plain.astype(int) - flashed.astype(int)).max(axis=-1) > 10
    assert changed[figure_mask(plain)].mean() > 0.5  # bones and joints are tinted
    assert changed.sum() > 2 * figure_mask(plain).sum()  # and the floor grid too
    assert renderer.ctx.error == "GL_NO_ERROR"


FACTORIES = (
    "buffer", "vertex_array", "simple_vertex_array", "program", "texture", "texture_array",
    "texture3d", "texture_cube", "depth_texture", "renderbuffer", "depth_renderbuffer",
    "framebuffer", "simple_framebuffer", "sampler", "query", "scope", "compute_shader",
)  # fmt: skip


def test_frames_create_no_gpu_objects(
    renderer: OffscreenRenderer, monkeypatch: pytest.MonkeyPatch, rng: np.random.Generator
) -> None:
    ctx = renderer.ctx
    made: list[str] = []

    def spy(name: str) -> Any:
        real = getattr(ctx, name)

        def counted(*args: Any, **kwargs: Any) -> Any:
            made.append(name)
            return real(*args, **kwargs)

        return counted

    for name in FACTORIES:
        monkeypatch.setattr(ctx, name, spy(name))
    scene = renderer.scene
    before = {k: (v, v.glo) for k, v in vars(scene).items() if hasattr(v, "glo")}
    assert len(before) >= 10  # programs, meshes, instance buffers, vertex arrays
    for i in range(100):
        pose = T_POSE + 0.05 * rng.standard_normal(T_POSE.shape)
        pose[7] = pose[6]  # a zero-length bone now and then is skipped, not drawn
        renderer.camera.update(pose[0], 1.0 / 60)
        renderer.render(pose, T_PARENTS, flash=(i % 10) / 9)
    sk, layout = _body()
    for i in range(50):  # the body with volume: its bars, head and visor as well
        yaw = Rotation.from_euler("y", 7.0 * i, degrees=True).as_quat()
        points = _body_points(sk, yaw)
        renderer.framer.update(points, 1.0 / 60, WIDTH / HEIGHT)
        renderer.render(points, skeleton_parents(sk), layout=layout, floor_y=0.0)
    assert made == []
    after = {k: (v, v.glo) for k, v in vars(scene).items() if hasattr(v, "glo")}
    assert all(after[k][0] is v and after[k][1] == glo for k, (v, glo) in before.items())
    assert ctx.error == "GL_NO_ERROR"


def _body() -> tuple[Any, BodyLayout]:
    sk = cmu_like_skeleton()
    layout = body_layout(sk)
    assert layout is not None
    return sk, layout


def _body_points(sk: Any, root_quat: np.ndarray) -> np.ndarray:
    """The test skeleton's rest pose, feet on the floor, its root turned by ``root_quat``."""
    rot = np.zeros((sk.n_joints, 4))
    rot[:, 3] = 1.0
    rot[0] = root_quat
    pts = pose_points(sk, np.array([0.0, 0.0, 0.0]), rot)
    return pts - np.array([0.0, pts[:, 1].min(), 0.0])


def test_body_layout_of_a_cmu_skeleton() -> None:
    sk, layout = _body()
    r = layout.radii_m
    thigh, shin = r[sk.index("lShin")], r[sk.index("lFoot")]  # bones ending at knee, ankle
    assert thigh[0] > shin[0] > 0
    assert r[sk.index("head")][0] < 0  # above the neck: the head sphere stands for it
    assert layout.hips == (sk.index("lThigh"), sk.index("rThigh"))
    assert len(layout.bars) == 2


def test_the_body_has_a_front(renderer: OffscreenRenderer) -> None:
    """Facing the camera the visor shows; facing away it is hidden behind the head."""
    sk, layout = _body()
    accent = []
    for yaw_deg in (0.0, 180.0):
        points = _body_points(sk, Rotation.from_euler("y", yaw_deg, degrees=True).as_quat())
        renderer.camera = Camera()
        renderer.framer = Framer(renderer.camera)
        renderer.framer.update(points, 1.0 / 30, WIDTH / HEIGHT)
        img = renderer.render(points, skeleton_parents(sk), layout=layout).astype(int)
        cyan = (img[..., 2] - img[..., 0] > 60) & (img[..., 1] - img[..., 0] > 60)
        accent.append(int(cyan.sum()))
    assert accent[0] >= 6 and accent[1] == 0, accent


def test_a_planted_foot_has_a_contact_shadow(renderer: OffscreenRenderer) -> None:
    """Seen from above, the floor beside a planted foot is darker with the body's contact
    shadows than without (the thin skeleton has only the blob under the root); a foot
    lifted by the fade height casts none."""
    sk, layout = _body()
    rest = np.tile([0.0, 0.0, 0.0, 1.0], (sk.n_joints, 1))
    points = pose_points(sk, sk.offsets[0], rest)  # stands on y = 0.01
    floor = float(points[:, 1].min())
    ankle = points[sk.index("lFoot")]
    spot = np.array([[ankle[0] + 0.08, floor, ankle[2]]])  # beside the foot, outside
    level = []
    for body in (layout, None):
        renderer.camera = Camera(target=(0.0, 0.5, 0.0), distance_m=3.0, pitch_rad=1.2)
        img = renderer.render(points, skeleton_parents(sk), layout=body, floor_y=floor)
        x, y = renderer.camera.project(spot, WIDTH, HEIGHT)[0].astype(int)
        level.append(float(img[y - 1 : y + 2, x - 1 : x + 2].mean()))
    assert level[0] < level[1] - 2.0, level
    assert foot_shadow_alpha(0.0) == pytest.approx(FOOT_SHADOW_ALPHA)
    assert foot_shadow_alpha(FOOT_SHADOW_FADE_M) == 0.0
    assert 0.0 < foot_shadow_alpha(0.5 * FOOT_SHADOW_FADE_M) < FOOT_SHADOW_ALPHA


def test_up_to_128_joints(renderer: OffscreenRenderer) -> None:
    j = 128
    chain = np.stack([np.linspace(-1, 1, j), np.full(j, 1.0), np.zeros(j)], 1)
    parents = np.arange(-1, j - 1)
    img = renderer.render(chain, parents)
    assert figure_mask(img).any()
    assert renderer.ctx.error == "GL_NO_ERROR"


ok = nullcontext()
bad = pytest.raises(ParameterError)


@pytest.mark.parametrize(
    ("positions", "parents", "expect"),
    [
        (T_POSE, T_PARENTS, ok),
        (T_POSE.astype(np.float32), T_PARENTS.astype(np.int32), ok),
        (T_POSE[:1], np.array([-1]), ok),  # one joint, no bones
        (np.zeros((2, 3)), np.array([-1, 0]), ok),  # a zero-length bone is skipped
        (T_POSE[:, :2], T_PARENTS, bad),  # (J, 2)
        (T_POSE.ravel(), T_PARENTS, bad),  # flat
        (T_POSE[None], T_PARENTS, bad),  # (1, J, 3)
        (np.zeros((0, 3)), np.zeros(0, dtype=int), bad),  # no joints
        (np.zeros((129, 3)), np.arange(-1, 128), bad),  # more than MAX_JOINTS
        (np.where(np.eye(11, 3, dtype=bool), np.nan, T_POSE), T_PARENTS, bad),
        (T_POSE, T_PARENTS[:-1], bad),  # one parent short
        (T_POSE, T_PARENTS.astype(float), bad),  # parents must be integers
        (T_POSE, np.where(T_PARENTS == 9, 11, T_PARENTS), bad),  # out of range
        (T_POSE, np.where(T_PARENTS == 9, 10, T_PARENTS), bad),  # its own parent
        (T_POSE, np.maximum(T_PARENTS, 0), bad),  # no root
    ],
)
def test_input_checks(
    renderer: OffscreenRenderer,
    positions: np.ndarray,
    parents: np.ndarray,
    expect: AbstractContextManager[Any],
) -> None:
    with expect:
        renderer.render(positions, parents)
    assert renderer.ctx.error == "GL_NO_ERROR"


def test_bad_draw_arguments(renderer: OffscreenRenderer) -> None:
    scene, cam = renderer.scene, renderer.camera
    with pytest.raises(ParameterError):
        scene.draw(T_POSE, T_PARENTS, size=(0, 120), camera=cam)
    with pytest.raises(ParameterError):
        scene.draw(T_POSE, T_PARENTS, size=(160, 120), camera=cam, flash=math.nan)


# --- no GL needed below -----------------------------------------------------------------


def test_camera_follows_smoothly_without_overshoot() -> None:
    cam = Camera()
    goal = np.array([2.0, 0.9, -1.0])
    start = cam.target.copy()
    dist = []
    for _ in range(240):  # 4 s at 60 fps
        cam.update(goal, 1.0 / 60)
        dist.append(float(np.linalg.norm(cam.target - goal)))
    d = np.array(dist)
    assert np.all(np.diff(d) <= 1e-12)  # always closing in: no overshoot
    total = float(np.linalg.norm(start - goal))
    assert 0.3 * total < d[29] < 0.6 * total  # after 0.5 s (the time constant): 59 % done
    assert d[-1] < 1e-3 * total
    # the same 0.5 s in one step or in 30 steps lands in the same place (exact stepping)
    one, many = Camera(), Camera()
    one.update(goal, 0.5)
    for _ in range(30):
        many.update(goal, 0.5 / 30)
    np.testing.assert_allclose(one.target, many.target, atol=1e-9)
    before = many.target.copy()
    many.update(goal, 0.0)
    np.testing.assert_array_equal(many.target, before)


def test_camera_projection() -> None:
    cam = Camera()
    centre = cam.project(cam.target[None, :], 640, 480)[0]
    np.testing.assert_allclose(centre, [320.0, 240.0], atol=1e-9)
    right_up = cam.project(cam.target[None, :] + [[0.5, 0.5, 0.0]], 640, 480)[0]
    assert right_up[0] > 320 and right_up[1] < 240  # x right, y down
    behind = cam.project(cam.eye[None, :] + [[0.0, 0.0, 1.0]], 640, 480)
    assert np.isnan(behind).all()
    cam.orbit(0.3, 10.0)  # pitch is clamped below straight down
    assert cam.pitch_rad < math.pi / 2
    assert np.isfinite(cam.view_matrix()).all()
    with pytest.raises(ParameterError):
        cam.project(np.zeros((2, 2)), 640, 480)
    with pytest.raises(ParameterError):
        cam.update(np.zeros(2), 0.1)
    with pytest.raises(ParameterError):
        cam.update(np.zeros(3), -0.1)


def test_display_error_when_egl_is_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import moderngl

    def no_egl(*args: Any, **kwargs: Any) -> Any:
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(DisplayError, match=r"libEGL.*scripts/setup\.sh"):
        OffscreenRenderer(16, 16)


def test_the_overlay_pulses_on_the_beat_and_shows_the_music(renderer: OffscreenRenderer) -> None:
    """The beat disc (top-right) is bright on a beat and has decayed 0.3 s later; the tempo
    and the move are written top-left; nothing of it is drawn when hidden."""
    from realtime_dance.render.overlay import OverlayInfo
    from realtime_dance.render.window import beat_flash

    big = OffscreenRenderer(640, 360)
    with big:
        beats = (1.0, 1.5)
        frames = {}
        for name, t in (("on", 1.0), ("after", 1.3), ("next", 1.5)):
            info = OverlayInfo(120.0, "step turn", 0.7, beat_flash(t, beats))
            frames[name] = big.render(T_POSE, T_PARENTS, info=info).astype(int)
        big.overlay.visible = False
        bare = big.render(T_POSE, T_PARENTS, info=OverlayInfo(120.0, "x", 0.7, 1.0)).astype(int)
        big.overlay.visible = True
    corner = (slice(0, 90), slice(640 - 90, 640))  # the disc
    disc = {k: float(v[corner].sum(axis=-1).mean()) for k, v in frames.items()}
    assert disc["on"] > disc["after"] + 40 and disc["next"] > disc["after"] + 40, disc
    text = frames["on"][0:70, 0:200]
    assert int((text.min(axis=-1) > 170).sum()) > 100  # white text on the dark sky
    assert int((bare[0:70, 0:200].min(axis=-1) > 170).sum()) == 0
