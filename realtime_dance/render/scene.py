"""The 3D scene of a dancing skeleton (OpenGL 3.3 core through moderngl).

World axes: metres, **y up**, the floor is ``y = 0`` (as BVH files and
:mod:`offline.motion` have them). Matrices are numpy row-major and act on column
vectors (``clip = P @ V @ [x, y, z, 1]``); they are transposed once on upload, since GLSL
wants column-major.

- :class:`Camera` orbits and follows the dancer; :meth:`Camera.project` maps world points to
  pixels with exactly the matrices the shaders get.
- :class:`SkeletonScene` draws a pose into whatever framebuffer is bound (a glfw window's
  screen or an offscreen framebuffer): bones as instanced cylinders, joints as instanced
  icospheres that cap them, a fading floor grid and a blob shadow. Every GPU object is made
  in ``__init__``; a frame writes only uniforms and instance data.
- :class:`OffscreenRenderer` owns a standalone EGL context and a framebuffer and returns
  frames as ``(height, width, 3)`` uint8 arrays, top row first.

Example: at the default 4 m distance and 40 degree field of view the picture is
``2 * 4 * tan(20 deg) = 2.91`` m high, so a 1.7 m dancer fills 58 % of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import TracebackType
from typing import TYPE_CHECKING

import moderngl
import numpy as np

from offline.errors import ParameterError
from realtime_dance.render import DisplayError
from realtime_dance.render.pose import BodyLayout

if TYPE_CHECKING:
    from realtime_dance.render.overlay import Overlay, OverlayInfo

MAX_JOINTS = 128
"""Joints (points) a pose may have; the instance buffers are this large."""

MIN_BONE_M = 1e-3
"""Bones shorter than this [m] are not drawn."""

DEFAULT_TARGET = (0.0, 0.9, 0.0)
"""Where the camera looks before it follows anyone: the body centre above the origin [m]."""

DEFAULT_DISTANCE_M = 4.0
DEFAULT_PITCH_RAD = 0.15
"""The camera looks down on the target by this much (8.6 degrees)."""

DEFAULT_FOV_Y_DEG = 40.0
SMOOTHING_S = 0.5
"""Time constant of the camera's follow [s] (see :meth:`Camera.update`)."""

FRAME_SHARE = 0.705
"""The pose's height over the frame's height that :class:`Framer` aims at (60-75 %; its
envelope only errs smaller)."""
FRAME_WIDTH_SHARE = 0.9
"""...and at most this share of the frame's width."""
EXTENT_RELEASE_S = 0.1
"""Time constant at which the framed size shrinks after arms come down [s] (it grows at
once)."""
ZOOM_OUT_S = 0.05
ZOOM_IN_S = 0.2
"""Time constants of the camera distance: out at once, so nothing leaves the frame; in a
little slower [s]. Measured on three dances at 1280x720, 30 fps (a streamed and an offline
default-library dance, an offline CMU salsa dance): the pose's height 60-75 % of the frame
on 99 / 100 / 98 % of the frames, every point inside on all; with a 2 s release and 1.5 s
in, 84 / 92 / 80 %; with 0.3 s both ways 97 / 99 / 96 %, but 92 % on two offline dances
of `benchmarks/readable.py`, whose poses crouch and open within a beat. The price of the
15 % band: the zoom follows the pose's height within a fifth of a second. With 0.15 s
release and 0.25 s in, the offline default dance of ``ultimate_run`` (crouches of a fifth
of the height within a beat) was in the band on 94.7 % of its frames; with 0.1 s and 0.2 s,
97.1 %, the camera's 95th-percentile zoom speed 66 %/s of its distance against 60."""
FLOOR_RISE_M_S = 0.01
"""How fast the drawn floor may rise to the lowest point [m/s] (it sinks at once): a jump
does not lift the floor."""
ORBIT_RETURN_S = 8.0
"""After the last arrow key, the camera returns to the front view..."""
ORBIT_EASE_S = 1.5
"""...with this time constant [s]."""

PITCH_RANGE_RAD = (-0.2, 1.45)
"""Allowed pitch: a little from below up to nearly straight down (not exactly: up is y)."""

BACKGROUND = (0.055, 0.063, 0.090)
BONE_COLOR = (0.93, 0.50, 0.33)
JOINT_COLOR = (0.96, 0.90, 0.78)
GRID_COLOR = (0.36, 0.42, 0.55, 0.55)
FLASH_COLOR = (1.0, 0.86, 0.42)
AMBIENT = 0.32
"""Share of a surface's colour it keeps facing away from the light."""

BONE_RADIUS_PER_M = 0.12
BONE_RADIUS_RANGE_M = (0.008, 0.036)
"""A bone's radius is 12 % of its length, within these limits [m]."""

JOINT_RADIUS_SCALE = 1.35
JOINT_RADIUS_RANGE_M = (0.012, 0.048)
"""A joint's sphere is 1.35 times its thickest bone's radius (so it caps the cylinder ends),
within these limits [m]; a joint without bones gets the upper limit."""

SPHERE_SUBDIVISIONS = 1
"""Joint spheres of 80 triangles: at the usual distances they look as round as 320 do, and
llvmpipe, which shades vertices on the CPU, draws a 31-joint frame ~0.5 ms faster."""

GRID_SPACING_M = 0.5
GRID_RADIUS_M = 8.0
"""The grid fades out this far [m] from the camera target (it follows, snapped to lines)."""

SHADOW_RADIUS_M = 0.5
SHADOW_ALPHA = 0.6
FOOT_SHADOW_RADIUS_M = 0.13
FOOT_SHADOW_ALPHA = 0.75
FOOT_SHADOW_FADE_M = 0.25
"""A foot's contact shadow fades out as the ankle rises this high above the floor [m]."""
RIM = 0.28
"""Rim light: how bright a surface seen edge-on gets (0 for none)."""
ACCENT_COLOR = (0.12, 0.85, 0.95)
"""The visor across the face: the figure's front."""
HEAD_RADIUS_RANGE_M = (0.085, 0.13)
"""Head sphere radius: 0.6 of the neck-to-head-end distance, within these limits [m]."""
SHADOW_LIFT_M = 0.002
"""The shadow quad floats this much [m] above the grid lines, to win the depth test."""


# --------------------------------------------------------------------------------------
# Shaders: one source per program, the stage chosen by ``#define`` (see :func:`_program`).

MESH_GLSL = """
#if defined VERTEX_SHADER
in vec3 in_pos;      // unit mesh: a cylinder (radius 1, y in [0, 1]) or a sphere (radius 1)
in vec3 in_normal;
in vec3 i_a;         // per instance: bone start (parent joint), or sphere centre [m]
in vec3 i_b;         // per instance: bone end (child joint) [m]; unused for spheres
in vec2 i_radius;    // per instance: radius at i_a and at i_b [m]; spheres use x
uniform mat4 u_view_proj;
uniform bool u_stretch;  // true: stretch the cylinder from i_a to i_b (tapered)
out vec3 v_normal;
out vec3 v_world;

void main() {
    vec3 world;
    if (u_stretch) {
        vec3 axis = i_b - i_a;
        vec3 y = normalize(axis);
        vec3 helper = abs(y.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
        vec3 x = normalize(cross(helper, y));
        vec3 z = cross(x, y);  // (x, y, z) right-handed: the winding is kept
        float r = mix(i_radius.x, i_radius.y, in_pos.y);
        world = i_a + axis * in_pos.y + (x * in_pos.x + z * in_pos.z) * r;
        v_normal = x * in_normal.x + y * in_normal.y + z * in_normal.z;
    } else {
        world = i_a + in_pos * i_radius.x;
        v_normal = in_normal;
    }
    v_world = world;
    gl_Position = u_view_proj * vec4(world, 1.0);
}

#elif defined FRAGMENT_SHADER
in vec3 v_normal;
in vec3 v_world;
uniform vec3 u_color;
uniform vec3 u_light_dir;  // unit vector towards the light
uniform float u_ambient;
uniform vec3 u_eye;        // camera position [m]
uniform float u_rim;       // strength of the rim light that outlines limbs
out vec4 f_color;

void main() {
    vec3 n = normalize(v_normal);
    float lambert = max(dot(n, u_light_dir), 0.0);
    float ambient = u_ambient * (0.8 + 0.2 * n.y);  // a little more from the sky
    float facing = max(dot(n, normalize(u_eye - v_world)), 0.0);
    float rim = u_rim * pow(1.0 - facing, 3.0);  // bright edges: overlapping limbs part
    f_color = vec4(u_color * (ambient + (1.0 - u_ambient) * lambert) + vec3(rim), 1.0);
}
#endif
"""

GRID_GLSL = """
#if defined VERTEX_SHADER
in vec3 in_pos;       // grid lines on y = 0 around the origin [m]
uniform mat4 u_view_proj;
uniform vec2 u_offset;  // shift in (x, z), a whole number of grid spacings [m]
uniform float u_floor;  // height of the floor [m]
out vec2 v_xz;

void main() {
    vec3 world = in_pos + vec3(u_offset.x, u_floor, u_offset.y);
    v_xz = world.xz;
    gl_Position = u_view_proj * vec4(world, 1.0);
}

#elif defined FRAGMENT_SHADER
in vec2 v_xz;
uniform vec2 u_center;   // the fade's centre (x, z) [m]
uniform float u_radius;  // fully faded at this distance [m]
uniform vec4 u_color;
out vec4 f_color;

void main() {
    float fade = 1.0 - smoothstep(0.35 * u_radius, u_radius, distance(v_xz, u_center));
    f_color = vec4(u_color.rgb, u_color.a * fade);
}
#endif
"""

SHADOW_GLSL = """
#if defined VERTEX_SHADER
in vec2 in_uv;          // quad corners in [-1, 1]^2
uniform mat4 u_view_proj;
uniform vec3 u_center;  // on the floor [m]
uniform float u_radius; // [m]
out vec2 v_uv;

void main() {
    v_uv = in_uv;
    vec3 world = u_center + vec3(in_uv.x, 0.0, in_uv.y) * u_radius;
    gl_Position = u_view_proj * vec4(world, 1.0);
}

#elif defined FRAGMENT_SHADER
in vec2 v_uv;
uniform float u_alpha;  // opacity at the centre
out vec4 f_color;

void main() {
    float t = max(1.0 - dot(v_uv, v_uv), 0.0);  // 1 at the centre, 0 at the rim
    f_color = vec4(0.0, 0.0, 0.0, u_alpha * t * t);
}
#endif
"""


def _program(ctx: moderngl.Context, source: str) -> moderngl.Program:
    """A program from one GLSL 330 source holding both stages (moderngl-window style)."""
    head = "#version 330 core\n#define {}\n"
    return ctx.program(
        vertex_shader=head.format("VERTEX_SHADER") + source,
        fragment_shader=head.format("FRAGMENT_SHADER") + source,
    )


def _uniforms(program: moderngl.Program, names: Sequence[str]) -> dict[str, moderngl.Uniform]:
    """The named uniforms of ``program``, looked up once."""
    out = {}
    for name in names:
        member = program[name]
        if not isinstance(member, moderngl.Uniform):
            raise TypeError(f"{name!r} is not a uniform of the program")
        out[name] = member
    return out


def _mat_bytes(m: np.ndarray) -> bytes:
    """A (4, 4) row-major matrix as the column-major float32 bytes a GLSL mat4 takes."""
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()


# --------------------------------------------------------------------------------------
# Meshes (float32 vertices, int32 triangle indices, outward winding counter-clockwise).


def _orient_outward(vertices: np.ndarray, normals: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """``triangles`` with each one's vertex order flipped where its face points inward."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", face, normals[triangles].sum(axis=1)) < 0
    out = triangles.copy()
    out[inward] = out[inward][:, ::-1]
    return out


def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere from a subdivided icosahedron.

    Parameters
    ----------
    subdivisions : int >= 0
        Each one splits every triangle in four: 0 -> 20 triangles, 1 -> 80, 2 -> 320.

    Returns
    -------
    vertices : np.ndarray [shape=(V, 3)], float32
        Points on the unit sphere; each is also its own normal.
    triangles : np.ndarray [shape=(20 * 4**subdivisions, 3)], int32
        Counter-clockwise seen from outside.
    """
    g = (1.0 + math.sqrt(5.0)) / 2.0
    verts: list[tuple[float, float, float]] = [
        (-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0),
        (0, -1, g), (0, 1, g), (0, -1, -g), (0, 1, -g),
        (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    for _ in range(subdivisions):
        midpoint: dict[tuple[int, int], int] = {}  # edge -> index of its new middle vertex
        new_faces = []
        for face in faces:
            middles = []
            for i, j in ((face[0], face[1]), (face[1], face[2]), (face[2], face[0])):
                key = (min(i, j), max(i, j))
                if key not in midpoint:
                    p, q = verts[i], verts[j]
                    verts.append(((p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2))
                    midpoint[key] = len(verts) - 1
                middles.append(midpoint[key])
            (a, b, c), (ab, bc, ca) = face, middles
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    v = np.asarray(verts, dtype=np.float64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    tris = _orient_outward(v, v, np.asarray(faces, dtype=np.int32))
    return v.astype(np.float32), tris


def unit_cylinder(segments: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The side of a cylinder of radius 1 from ``y = 0`` to ``y = 1``, without caps.

    The joint spheres at both ends cover the open ends.

    Returns
    -------
    vertices, normals : np.ndarray [shape=(2 * segments, 3)], float32
    triangles : np.ndarray [shape=(2 * segments, 3)], int32
        Counter-clockwise seen from outside.
    """
    theta = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(theta), np.zeros(segments), np.sin(theta)], axis=1)
    vertices = np.concatenate([ring, ring + np.array([0.0, 1.0, 0.0])])
    normals = np.concatenate([ring, ring])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    top = k + segments
    top1 = k1 + segments
    tris = np.concatenate([np.stack([k, top, k1], 1), np.stack([k1, top, top1], 1)])
    tris = _orient_outward(vertices, normals, tris.astype(np.int32))
    return vertices.astype(np.float32), normals.astype(np.float32), tris


def grid_lines(spacing_m: float, half_size_m: float) -> np.ndarray:
    """Line segments of a square grid on ``y = 0`` centred on the origin.

    Returns
    -------
    np.ndarray [shape=(4 * n, 3)], float32 [m]
        Pairs of end points, ``n = 2 * ceil(half_size / spacing) + 1`` lines each way.
    """
    k = math.ceil(half_size_m / spacing_m)
    c = spacing_m * np.arange(-k, k + 1)
    e = spacing_m * k
    zeros = np.zeros_like(c)
    along_x = np.stack([np.stack([-e + zeros, zeros, c], 1), np.stack([e + zeros, zeros, c], 1)], 1)
    along_z = np.stack([np.stack([c, zeros, -e + zeros], 1), np.stack([c, zeros, e + zeros], 1)], 1)
    return np.concatenate([along_x, along_z]).reshape(-1, 3).astype(np.float32)


# --------------------------------------------------------------------------------------


def _vec3(value: np.ndarray | Sequence[float], name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError(f"{name}={value!r} must be 3 finite numbers (x, y, z) [m]")
    return v


class Camera:
    """A perspective camera orbiting a target point, following it smoothly.

    The eye sits ``distance_m`` from ``target``, turned ``yaw_rad`` about the vertical
    (0: on the +z side, looking towards -z, so +x is to the right on screen) and raised by
    ``pitch_rad`` (> 0: looking down).

    Attributes
    ----------
    target : np.ndarray [shape=(3,)], float64 [m]
        The point looked at (moved by :meth:`update` and :meth:`look_at`).
    yaw_rad, pitch_rad : float [rad]
    distance_m : float > 0 [m]
    fov_y_deg : float in (0, 180) [degrees]
        Vertical field of view.
    near_m, far_m : float [m]
        Clipping planes, ``0 < near_m < far_m``.
    smoothing_s : float >= 0 [s]
        Time constant of :meth:`update`; 0 jumps to the target at once.
    """

    def __init__(
        self,
        *,
        target: Sequence[float] = DEFAULT_TARGET,
        yaw_rad: float = 0.0,
        pitch_rad: float = DEFAULT_PITCH_RAD,
        distance_m: float = DEFAULT_DISTANCE_M,
        fov_y_deg: float = DEFAULT_FOV_Y_DEG,
        near_m: float = 0.1,
        far_m: float = 100.0,
        smoothing_s: float = SMOOTHING_S,
    ) -> None:
        if not distance_m > 0:
            raise ParameterError(f"distance_m={distance_m!r} must be > 0 [m]")
        if not 0 < fov_y_deg < 180:
            raise ParameterError(f"fov_y_deg={fov_y_deg!r} must be in (0, 180) [degrees]")
        if not 0 < near_m < far_m:
            raise ParameterError(f"near_m={near_m!r}, far_m={far_m!r} must be 0 < near < far")
        if not smoothing_s >= 0:
            raise ParameterError(f"smoothing_s={smoothing_s!r} must be >= 0 [s]")
        self.target = _vec3(target, "target")
        self.velocity = np.zeros(3)  # of the target [m/s], for the critically damped follow
        self.yaw_rad = float(yaw_rad)
        self.pitch_rad = float(np.clip(pitch_rad, *PITCH_RANGE_RAD))
        self.distance_m = float(distance_m)
        self.fov_y_deg = float(fov_y_deg)
        self.near_m = float(near_m)
        self.far_m = float(far_m)
        self.smoothing_s = float(smoothing_s)

    def update(self, target_xyz: np.ndarray | Sequence[float], dt_s: float) -> None:
        """Move the target ``dt_s`` seconds towards ``target_xyz``, critically damped.

        A spring with ``omega = 2 / smoothing_s`` and damping ratio 1, stepped exactly
        (stable for any ``dt_s``): no overshoot, no velocity jumps, so a jittering dancer
        gives a calm camera. After a jump of the target, 59 % of it is covered in
        ``smoothing_s`` (``1 - 3 e^-2``), 91 % in twice that.

        Parameters
        ----------
        target_xyz : np.ndarray [shape=(3,)] [m]
            Where the camera should look, e.g. ``(root_x, 0.9, root_z)``.
        dt_s : float >= 0 [s]
            Time since the previous update.
        """
        goal = _vec3(target_xyz, "target_xyz")
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ParameterError(f"dt_s={dt_s!r} must be a finite number >= 0 [s]")
        if self.smoothing_s == 0:
            self.look_at(goal)
            return
        w = 2.0 / self.smoothing_s
        # x(t) = goal + (c1 + c2 t) e^(-w t): the exact solution of x'' = -2w x' - w^2 (x - goal)
        c1 = self.target - goal
        c2 = self.velocity + w * c1
        decay = math.exp(-w * dt_s)
        self.target = goal + (c1 + c2 * dt_s) * decay
        self.velocity = (c2 - w * (c1 + c2 * dt_s)) * decay

    def look_at(self, target_xyz: np.ndarray | Sequence[float]) -> None:
        """Look at ``target_xyz`` [m] at once (no smoothing), e.g. when a session starts."""
        self.target = _vec3(target_xyz, "target_xyz")
        self.velocity = np.zeros(3)

    def orbit(self, d_yaw_rad: float, d_pitch_rad: float) -> None:
        """Turn the eye about the target by ``d_yaw_rad`` and raise it by ``d_pitch_rad``.

        The pitch stays within :data:`PITCH_RANGE_RAD`.
        """
        self.yaw_rad = float((self.yaw_rad + d_yaw_rad) % (2.0 * math.pi))
        self.pitch_rad = float(np.clip(self.pitch_rad + d_pitch_rad, *PITCH_RANGE_RAD))

    @property
    def eye(self) -> np.ndarray:
        """Position of the camera, ``(3,)`` [m]."""
        cp = math.cos(self.pitch_rad)
        offset = np.array(
            [cp * math.sin(self.yaw_rad), math.sin(self.pitch_rad), cp * math.cos(self.yaw_rad)]
        )
        return self.target + self.distance_m * offset

    def view_matrix(self) -> np.ndarray:
        """World to camera coordinates (camera looks along -z, y up), ``(4, 4)`` float64."""
        eye = self.eye
        f = self.target - eye
        f /= np.linalg.norm(f)
        s = np.cross(f, [0.0, 1.0, 0.0])
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Camera to clip coordinates (OpenGL convention), ``(4, 4)`` float64.

        Parameters
        ----------
        aspect : float > 0
            Width / height of the viewport.
        """
        if not (math.isfinite(aspect) and aspect > 0):
            raise ParameterError(f"aspect={aspect!r} must be > 0 (width / height)")
        f = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2.0)
        n, fa = self.near_m, self.far_m
        m = np.zeros((4, 4))
        m[0, 0] = f / aspect
        m[1, 1] = f
        m[2, 2] = (fa + n) / (n - fa)
        m[2, 3] = 2.0 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m

    def view_projection(self, aspect: float) -> np.ndarray:
        """``projection_matrix(aspect) @ view_matrix()``: what the shaders get, ``(4, 4)``."""
        return self.projection_matrix(aspect) @ self.view_matrix()

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates of world points, as the scene draws them.

        Parameters
        ----------
        points : np.ndarray [shape=(N, 3)] [m]
        width, height : int > 0 [pixels]
            The viewport.

        Returns
        -------
        np.ndarray [shape=(N, 2)], float64 [pixels]
            ``(x, y)``: x to the right, y down, origin at the top-left corner of the image;
            pixel ``(col, row)`` covers ``[col, col + 1) x [row, row + 1)``, so its centre is
            at ``(col + 0.5, row + 0.5)``. Points behind the camera give NaN.
        """
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ParameterError(f"points.shape={p.shape} must be (N, 3)")
        if not (width > 0 and height > 0):
            raise ParameterError(f"size=({width}, {height}) must be positive [pixels]")
        clip = (
            np.concatenate([p, np.ones((len(p), 1))], axis=1)
            @ self.view_projection(width / height).T
        )
        w = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :2] / w[:, None]
        ndc[w <= 0] = np.nan
        return np.stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height], 1)


def foot_shadow_alpha(height_m: float) -> float:
    """Opacity of a foot's contact shadow with the ankle ``height_m`` above the floor: full
    on the floor, none from :data:`FOOT_SHADOW_FADE_M` up."""
    return FOOT_SHADOW_ALPHA * min(1.0, max(0.0, 1.0 - height_m / FOOT_SHADOW_FADE_M))


class Framer:
    """Keeps a dancer framed: the camera follows, zooms and finds the floor (issue 14).

    Every frame :meth:`update` takes the drawn points. The camera looks at the root's
    ground position at the pose's middle height (through the critically damped follow of
    :meth:`Camera.update`, so the hips' sway does not shake it). The pose is projected
    with the camera as it is; its height there over :data:`FRAME_SHARE` (or its width over
    :data:`FRAME_WIDTH_SHARE`), times the distance, is the distance that frames it, with
    perspective, pitch and depth included. That size grows at once and shrinks with
    :data:`EXTENT_RELEASE_S`, and the distance follows it with :data:`ZOOM_OUT_S` /
    :data:`ZOOM_IN_S`. The floor is the lowest point seen, rising at
    most :data:`FLOOR_RISE_M_S`. An arrow-key orbit (:meth:`user_orbit`) holds for
    :data:`ORBIT_RETURN_S`, then the view eases back to the front.

    Parameters
    ----------
    camera : Camera

    Attributes
    ----------
    floor_y : float [m]
        Where to draw the floor (0 before the first update).
    """

    def __init__(self, camera: Camera) -> None:
        self.camera = camera
        self.floor_y = 0.0
        self._size: float | None = None  # the distance that frames the pose [m], enveloped
        self._idle_s = math.inf  # since the last arrow key [s]

    def user_orbit(self) -> None:
        """The user turned the camera: keep that view for :data:`ORBIT_RETURN_S`."""
        self._idle_s = 0.0

    def update(self, points: np.ndarray, dt_s: float, aspect: float) -> None:
        """Follow the pose ``points`` ``(P, 3)`` [m] ``dt_s`` [s] on, for a frame ``aspect``."""
        cam = self.camera
        lo, hi = float(points[:, 1].min()), float(points[:, 1].max())
        first = self._size is None
        self.floor_y = lo if first else min(lo, self.floor_y + FLOOR_RISE_M_S * dt_s)
        root = points[0]
        target = np.array([root[0], 0.5 * (lo + hi), root[2]])
        if first:
            cam.look_at(target)
        else:
            cam.update(target, dt_s)
        # the picture's size of the pose from here, times the distance: what the distance
        # must divide to give the wanted share (perspective, pitch and depth included)
        px = cam.project(points, round(1000 * aspect), 1000)
        size = (
            max(
                float(np.ptp(px[:, 1])) / 1000.0 / FRAME_SHARE,
                float(np.ptp(px[:, 0])) / (1000.0 * aspect) / FRAME_WIDTH_SHARE,
            )
            * cam.distance_m
        )
        if self._size is None or size > self._size:
            self._size = size  # grows at once
        else:
            self._size += (size - self._size) * (1.0 - math.exp(-dt_s / EXTENT_RELEASE_S))
        goal = max(self._size, cam.near_m * 4.0)
        if first:
            cam.distance_m = goal
        else:
            tau = ZOOM_OUT_S if goal > cam.distance_m else ZOOM_IN_S
            cam.distance_m += (goal - cam.distance_m) * (1.0 - math.exp(-dt_s / tau))
        self._idle_s += dt_s
        if self._idle_s > ORBIT_RETURN_S:
            k = 1.0 - math.exp(-dt_s / ORBIT_EASE_S)
            yaw = math.remainder(cam.yaw_rad, 2.0 * math.pi)
            cam.yaw_rad = float((yaw - k * yaw) % (2.0 * math.pi))
            cam.pitch_rad += k * (DEFAULT_PITCH_RAD - cam.pitch_rad)


def _check_pose(positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(positions float64 (J, 3), parents int64 (J,))``; raises ParameterError."""
    pos = np.asarray(positions)
    if pos.ndim != 2 or pos.shape[1] != 3 or not 1 <= pos.shape[0] <= MAX_JOINTS:
        raise ParameterError(
            f"positions.shape={pos.shape} must be (J, 3) with 1 <= J <= {MAX_JOINTS}"
        )
    if not np.issubdtype(pos.dtype, np.number) or not np.all(np.isfinite(pos)):
        raise ParameterError("positions must be finite numbers [m]")
    par = np.asarray(parents)
    n = pos.shape[0]
    if par.shape != (n,) or not np.issubdtype(par.dtype, np.integer):
        raise ParameterError(
            f"parents (shape {par.shape}, dtype {par.dtype}) must be {n} integers, one per joint"
        )
    bad = (par < -1) | (par >= n) | (par == np.arange(n))
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"parents[{j}]={int(par[j])} must be -1 (root) or another joint in [0, {n})"
        )
    if not (par == -1).any():
        raise ParameterError("parents has no root: one joint must have parent -1")
    return pos.astype(np.float64, copy=False), par.astype(np.int64, copy=False)


class SkeletonScene:
    """Draws a skeleton, a floor grid and a blob shadow into the bound framebuffer.

    Parameters
    ----------
    ctx : moderngl.Context
        An OpenGL >= 3.3 core context (a window's or a standalone one). All GPU objects
        are made here, once; :meth:`release` frees them.

    Attributes
    ----------
    background : tuple of 3 float in [0, 1]
        Clear colour (RGB), also what a pixel shows where nothing is drawn.
    bone_color, joint_color, flash_color : tuple of 3 float in [0, 1]
    grid_color : tuple of 4 float in [0, 1]
        RGBA at the grid's centre (it fades out with distance).
    bones_drawn : int
        Bones in the last :meth:`draw` (those of at least 1 mm).
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.background = BACKGROUND
        self.bone_color = BONE_COLOR
        self.joint_color = JOINT_COLOR
        self.grid_color = GRID_COLOR
        self.flash_color = FLASH_COLOR
        self.bones_drawn = 0
        self._n_spheres = 0

        self.mesh_program = _program(ctx, MESH_GLSL)
        self.grid_program = _program(ctx, GRID_GLSL)
        self.shadow_program = _program(ctx, SHADOW_GLSL)
        self._mesh_u = _uniforms(
            self.mesh_program,
            ["u_view_proj", "u_stretch", "u_color", "u_light_dir", "u_ambient", "u_eye", "u_rim"],
        )
        self._grid_u = _uniforms(
            self.grid_program,
            ["u_view_proj", "u_offset", "u_floor", "u_center", "u_radius", "u_color"],
        )
        self._shadow_u = _uniforms(
            self.shadow_program, ["u_view_proj", "u_center", "u_radius", "u_alpha"]
        )
        self._mesh_u["u_ambient"].value = AMBIENT
        self._mesh_u["u_rim"].value = RIM
        self._grid_u["u_radius"].value = GRID_RADIUS_M
        self._shadow_u["u_radius"].value = SHADOW_RADIUS_M
        self._shadow_u["u_alpha"].value = SHADOW_ALPHA

        cyl_v, cyl_n, cyl_t = unit_cylinder(12)
        sph_v, sph_t = icosphere(SPHERE_SUBDIVISIONS)
        self.cylinder_vbo = ctx.buffer(np.concatenate([cyl_v, cyl_n], axis=1).tobytes())
        self.cylinder_ibo = ctx.buffer(cyl_t.tobytes())
        self.sphere_vbo = ctx.buffer(np.concatenate([sph_v, sph_v], axis=1).tobytes())
        self.sphere_ibo = ctx.buffer(sph_t.tobytes())
        # per instance: bones (a.xyz, b.xyz, radius at a, at b), joints (centre.xyz, radius);
        # room for a body's bars and head (pose.BodyLayout), and one accent bone (the visor)
        self._bone_data = np.zeros((MAX_JOINTS + 4, 8), dtype=np.float32)
        self._joint_data = np.zeros((MAX_JOINTS, 4), dtype=np.float32)
        self._accent_data = np.zeros((1, 8), dtype=np.float32)
        self._head_data = np.zeros((1, 4), dtype=np.float32)
        self.bone_instances = ctx.buffer(reserve=self._bone_data.nbytes, dynamic=True)
        self.joint_instances = ctx.buffer(reserve=self._joint_data.nbytes, dynamic=True)
        self.accent_instances = ctx.buffer(reserve=self._accent_data.nbytes, dynamic=True)
        self.head_instances = ctx.buffer(reserve=self._head_data.nbytes, dynamic=True)
        self.grid_vbo = ctx.buffer(
            grid_lines(GRID_SPACING_M, GRID_RADIUS_M + GRID_SPACING_M).tobytes()
        )
        quad = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype=np.float32)
        self.shadow_vbo = ctx.buffer(quad.tobytes())

        def mesh_vao(
            vbo: moderngl.Buffer, ibo: moderngl.Buffer, instances: moderngl.Buffer, sphere: bool
        ) -> moderngl.VertexArray:
            """A mesh (cylinder or sphere) drawn once per instance (bone or sphere rows)."""
            layout = ("3f 1f/i", "i_a", "i_radius") if sphere else (
                "3f 3f 2f/i", "i_a", "i_b", "i_radius"
            )  # fmt: skip
            return ctx.vertex_array(
                self.mesh_program,
                [(vbo, "3f 3f", "in_pos", "in_normal"), (instances, *layout)],
                index_buffer=ibo,
                index_element_size=4,
            )

        cyl, sph = (self.cylinder_vbo, self.cylinder_ibo), (self.sphere_vbo, self.sphere_ibo)
        self.bone_vao = mesh_vao(*cyl, self.bone_instances, sphere=False)
        self.accent_vao = mesh_vao(*cyl, self.accent_instances, sphere=False)
        self.joint_vao = mesh_vao(*sph, self.joint_instances, sphere=True)
        self.head_vao = mesh_vao(*sph, self.head_instances, sphere=True)
        self.grid_vao = ctx.vertex_array(self.grid_program, [(self.grid_vbo, "3f", "in_pos")])
        self.shadow_vao = ctx.vertex_array(self.shadow_program, [(self.shadow_vbo, "2f", "in_uv")])
        self._objects: list[moderngl.Buffer | moderngl.VertexArray | moderngl.Program] = [
            self.bone_vao, self.joint_vao, self.accent_vao, self.head_vao, self.grid_vao,
            self.shadow_vao, self.head_instances,
            self.cylinder_vbo, self.cylinder_ibo, self.sphere_vbo, self.sphere_ibo,
            self.bone_instances, self.joint_instances, self.accent_instances,
            self.grid_vbo, self.shadow_vbo,
            self.mesh_program, self.grid_program, self.shadow_program,
        ]  # fmt: skip

    def draw(
        self,
        positions: np.ndarray,
        parents: np.ndarray,
        *,
        size: tuple[int, int],
        camera: Camera,
        flash: float = 0.0,
        floor_y: float = 0.0,
        layout: BodyLayout | None = None,
    ) -> None:
        """Clear the viewport of the bound framebuffer and draw one pose into it.

        The caller binds the framebuffer (``ctx.screen.use()`` or ``fbo.use()``) and sets
        ``ctx.viewport``. Afterwards depth test and alpha blending are on, culling off.

        Parameters
        ----------
        positions : np.ndarray [shape=(J, 3)], float [m]
            Joint (and end-site) positions, y up, ``1 <= J <=`` :data:`MAX_JOINTS`.
        parents : np.ndarray [shape=(J,)], int
            Parent of each point, -1 for a root (at least one). The first root places the
            shadow. A bone joins each point to its parent; bones under 1 mm are skipped.
        size : (int, int) [pixels]
            Width and height of the viewport (for the aspect ratio).
        camera : Camera
        flash : float in [0, 1]
            Beat indicator: tints bones, joints and the grid towards ``flash_color``
            (clipped to [0, 1]).
        floor_y : float [m]
            Height of the floor grid and the shadow (:attr:`Framer.floor_y`).
        layout : BodyLayout, optional
            Which points are which part of a body (:func:`~realtime_dance.render.pose.body_layout`):
            then the figure has volume (tapered limbs, a torso, a pelvis, a head with a
            visor on its front) and a contact shadow under each foot; without it, a thin
            skeleton.

        Raises
        ------
        ParameterError
            Positions or parents of the wrong shape, non-finite positions, parents out of
            range or without a root, a non-positive size, a NaN flash.
        """
        pos, par = _check_pose(positions, parents)
        width, height = size
        if not (width > 0 and height > 0):
            raise ParameterError(f"size={size!r} must be positive (width, height) [pixels]")
        if not math.isfinite(flash):
            raise ParameterError(f"flash={flash!r} must be a number in [0, 1]")
        flash = min(max(float(flash), 0.0), 1.0)
        n_bones = self.bones_drawn = self._write_instances(pos, par, layout)

        view_proj = _mat_bytes(camera.view_projection(width / height))
        eye, target = camera.eye, camera.target
        back = (eye - target) / np.linalg.norm(eye - target)
        right = np.cross([0.0, 1.0, 0.0], back)
        right /= max(float(np.linalg.norm(right)), 1e-9)
        light = -0.45 * right + 0.8 * np.array([0.0, 1.0, 0.0]) + 0.4 * back  # upper left
        light /= np.linalg.norm(light)

        ctx = self.ctx
        ctx.clear(*self.background, 1.0, depth=1.0, viewport=ctx.viewport)
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.disable(moderngl.BLEND)
        mesh = self._mesh_u
        mesh["u_view_proj"].write(view_proj)
        mesh["u_light_dir"].value = tuple(light)
        mesh["u_eye"].value = tuple(float(v) for v in eye)
        if n_bones:
            mesh["u_stretch"].value = True
            mesh["u_color"].value = self._tint(self.bone_color, 0.55 * flash)
            self.bone_vao.render(moderngl.TRIANGLES, instances=n_bones)
        if layout is not None:
            self.accent_instances.write(self._accent_data)
            mesh["u_color"].value = ACCENT_COLOR
            self.accent_vao.render(moderngl.TRIANGLES, instances=1)
        mesh["u_stretch"].value = False
        if layout is not None:  # the joints round the limbs off; the head is the pale part
            mesh["u_color"].value = self._tint(self.bone_color, 0.55 * flash)
            self.joint_vao.render(moderngl.TRIANGLES, instances=self._n_spheres)
            self.head_instances.write(self._head_data)
            mesh["u_color"].value = self._tint(self.joint_color, 0.45 * flash)
            self.head_vao.render(moderngl.TRIANGLES, instances=1)
        else:
            mesh["u_color"].value = self._tint(self.joint_color, 0.45 * flash)
            self.joint_vao.render(moderngl.TRIANGLES, instances=self._n_spheres)

        ctx.disable(moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        grid = self._grid_u
        grid["u_view_proj"].write(view_proj)
        snapped = np.round(target[[0, 2]] / GRID_SPACING_M) * GRID_SPACING_M
        grid["u_offset"].value = (float(snapped[0]), float(snapped[1]))
        grid["u_floor"].value = float(floor_y)
        grid["u_center"].value = (float(target[0]), float(target[2]))
        r, g, b, a = self.grid_color
        rgb = self._tint((r, g, b), 0.6 * flash)
        grid["u_color"].value = (*rgb, a + (1.0 - a) * 0.6 * flash)
        self.grid_vao.render(moderngl.LINES)

        root = pos[int(np.flatnonzero(par == -1)[0])]
        shadow = self._shadow_u
        shadow["u_view_proj"].write(view_proj)
        shadow["u_center"].value = (float(root[0]), float(floor_y) + SHADOW_LIFT_M, float(root[2]))
        shadow["u_radius"].value = SHADOW_RADIUS_M
        shadow["u_alpha"].value = SHADOW_ALPHA
        self.shadow_vao.render(moderngl.TRIANGLE_STRIP)
        if layout is not None:  # contact shadows: dark under a foot on the floor
            shadow["u_radius"].value = FOOT_SHADOW_RADIUS_M
            for ankle in layout.ankles:
                p = pos[ankle]
                alpha = foot_shadow_alpha(float(p[1]) - float(floor_y))
                if alpha <= 0.0:
                    continue
                shadow["u_alpha"].value = alpha
                shadow["u_center"].value = (
                    float(p[0]),
                    float(floor_y) + 2 * SHADOW_LIFT_M,
                    float(p[2]),
                )
                self.shadow_vao.render(moderngl.TRIANGLE_STRIP)

    def _tint(self, color: Sequence[float], amount: float) -> tuple[float, float, float]:
        """``color`` moved ``amount`` (0..1) of the way to ``flash_color``."""
        base = np.asarray(color[:3], dtype=np.float64)
        c = base + amount * (np.asarray(self.flash_color[:3]) - base)
        return float(c[0]), float(c[1]), float(c[2])

    def _write_instances(
        self, pos: np.ndarray, par: np.ndarray, layout: BodyLayout | None = None
    ) -> int:
        """Fill the instance buffers from a validated pose; returns the number of bones."""
        child = np.flatnonzero(par >= 0)
        start, end = pos[par[child]], pos[child]
        length = np.linalg.norm(end - start, axis=1)
        keep = length >= MIN_BONE_M
        child, start, end, length = child[keep], start[keep], end[keep], length[keep]
        thin = np.clip(BONE_RADIUS_PER_M * length, *BONE_RADIUS_RANGE_M)
        bone_r = np.stack([thin, thin], axis=1)
        scale = JOINT_RADIUS_SCALE
        if layout is not None and layout.radii_m.shape[0] == len(pos):
            body = layout.radii_m[child]
            shown = body[:, 0] >= 0  # < 0: inside the head sphere
            child, start, end, body = child[shown], start[shown], end[shown], body[shown]
            bone_r = np.where(body[:, :1] > 0, body, bone_r[shown])
            scale = 1.0  # the spheres round the capsules' ends off
        n = len(child)
        self._bone_data[:n, 0:3] = start
        self._bone_data[:n, 3:6] = end
        self._bone_data[:n, 6:8] = bone_r
        # each joint caps its thickest bone end (as parent or as child)
        thickest = np.zeros(len(pos))
        np.maximum.at(thickest, child, bone_r[:, 1])
        np.maximum.at(thickest, par[child], bone_r[:, 0])
        joint_r = np.where(thickest > 0, scale * thickest, JOINT_RADIUS_RANGE_M[1])
        joint_r = joint_r.clip(JOINT_RADIUS_RANGE_M[0], None if layout else JOINT_RADIUS_RANGE_M[1])
        if layout is not None and layout.radii_m.shape[0] == len(pos):
            joint_r = np.where(layout.radii_m[:, 0] < 0, 0.0, joint_r)  # inside the head
        j = len(pos)
        self._joint_data[:j, 0:3] = pos
        self._joint_data[:j, 3] = joint_r
        if layout is not None:
            n, j = self._write_body(pos, layout, n, j)
        self._n_spheres = j
        if n:
            self.bone_instances.write(self._bone_data[:n])
        self.joint_instances.write(self._joint_data[:j])
        return n

    def _write_body(self, pos: np.ndarray, layout: BodyLayout, n: int, j: int) -> tuple[int, int]:
        """Append a body's bars and head to the instance arrays, and set the visor."""
        for (a, b), r in zip(layout.bars, layout.bar_radii_m, strict=True):
            self._bone_data[n, 0:3], self._bone_data[n, 3:6] = pos[a], pos[b]
            self._bone_data[n, 6:8] = r
            n += 1
        neck, top = pos[layout.head[0]], pos[layout.head[1]]
        reach = float(np.linalg.norm(top - neck))
        r_head = float(np.clip(0.45 * reach, *HEAD_RADIUS_RANGE_M))
        centre = neck + 0.62 * (top - neck)
        self._head_data[0, 0:3], self._head_data[0, 3] = centre, r_head
        across = pos[layout.shoulders[1]] - pos[layout.shoulders[0]]  # to the body's right
        across[1] = 0.0
        norm = float(np.linalg.norm(across))
        right = across / norm if norm > 1e-6 else np.array([-1.0, 0.0, 0.0])
        forward = np.cross([0.0, 1.0, 0.0], right)
        mid = centre + 0.78 * r_head * forward + np.array([0.0, 0.12 * r_head, 0.0])
        self._accent_data[0, 0:3] = mid - 0.55 * r_head * right
        self._accent_data[0, 3:6] = mid + 0.55 * r_head * right
        self._accent_data[0, 6:8] = 0.32 * r_head
        return n, j

    def release(self) -> None:
        """Free the GPU objects (safe to call twice)."""
        for obj in self._objects:
            obj.release()
        self._objects = []


class OffscreenRenderer:
    """The scene drawn into an offscreen framebuffer of a standalone EGL context.

    Parameters
    ----------
    width, height : int in [1, 8192] [pixels]
    samples : int
        Multisampling: 0 (off) or 2, 4, 8, 16 (at most what the driver allows). With MSAA
        the frame is resolved into a plain framebuffer before it is read.

    Attributes
    ----------
    ctx : moderngl.Context
    scene : SkeletonScene
    camera : Camera
        Used by every :meth:`render`; call ``camera.update`` between frames to follow.
    width, height, samples : int

    Raises
    ------
    DisplayError
        No EGL / OpenGL 3.3 context can be created here (the message says what to install).
    ParameterError
        A size or sample count out of range.

    Examples
    --------
    >>> with OffscreenRenderer(320, 240) as r:           # doctest: +SKIP
    ...     image = r.render(positions, parents)          # (240, 320, 3) uint8
    """

    def __init__(self, width: int, height: int, *, samples: int = 0) -> None:
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, int | np.integer) or not 1 <= v <= 8192:
                raise ParameterError(f"{name}={v!r} must be an integer in [1, 8192] [pixels]")
        if samples not in (0, 2, 4, 8, 16):
            raise ParameterError(f"samples={samples!r} must be 0, 2, 4, 8 or 16")
        self.width, self.height, self.samples = int(width), int(height), int(samples)
        try:
            # the stub types **settings as dicts; moderngl takes backend="egl"
            self.ctx = moderngl.create_standalone_context(
                require=330,
                backend="egl",  # type: ignore[arg-type]
            )
        except Exception as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise DisplayError(
                f"cannot create an OpenGL 3.3 context through EGL ({first}); install Mesa "
                "EGL (libegl1 libegl-mesa0 libgl1-mesa-dri): scripts/setup.sh"
            ) from e
        try:
            if samples > self.ctx.max_samples:
                raise ParameterError(
                    f"samples={samples} must be <= {self.ctx.max_samples} on this driver"
                )
            size = (self.width, self.height)
            self.fbo = self.ctx.framebuffer(
                color_attachments=[self.ctx.renderbuffer(size, 4, samples=samples)],
                depth_attachment=self.ctx.depth_renderbuffer(size, samples=samples),
            )
            self._resolve = (
                self.ctx.framebuffer(color_attachments=[self.ctx.renderbuffer(size, 4)])
                if samples
                else self.fbo
            )
            self.scene = SkeletonScene(self.ctx)
        except BaseException:
            self.ctx.release()
            raise
        self.camera = Camera()
        self.framer = Framer(self.camera)
        self._overlay: Overlay | None = None
        self._released = False
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def draw(
        self,
        positions: np.ndarray,
        parents: np.ndarray,
        *,
        flash: float = 0.0,
        floor_y: float = 0.0,
        layout: BodyLayout | None = None,
    ) -> None:
        """Draw one pose into the framebuffer without reading it back (see :meth:`render`)."""
        self.fbo.use()
        self.ctx.viewport = (0, 0, self.width, self.height)
        self.scene.draw(
            positions,
            parents,
            size=(self.width, self.height),
            camera=self.camera,
            flash=flash,
            floor_y=floor_y,
            layout=layout,
        )

    def read(self) -> np.ndarray:
        """The framebuffer's pixels, ``(height, width, 3)`` uint8 RGB, top row first."""
        if self.samples:
            self.ctx.copy_framebuffer(self._resolve, self.fbo)
        self._resolve.read_into(self._pixels, components=3, alignment=1)
        return self._pixels[::-1].copy()  # GL rows run bottom-up

    def render(
        self,
        positions: np.ndarray,
        parents: np.ndarray,
        *,
        flash: float = 0.0,
        floor_y: float = 0.0,
        layout: BodyLayout | None = None,
        info: OverlayInfo | None = None,
    ) -> np.ndarray:
        """One frame of a pose.

        Parameters
        ----------
        positions : np.ndarray [shape=(J, 3)] [m]
        parents : np.ndarray [shape=(J,)], int, -1 for the root
        flash : float in [0, 1]
            Beat indicator (see :meth:`SkeletonScene.draw`).
        floor_y : float [m]
            Height of the floor (see :meth:`SkeletonScene.draw`).
        layout : BodyLayout, optional
            A body with volume and a front (see :meth:`SkeletonScene.draw`).
        info : OverlayInfo, optional
            The music on screen (:class:`~realtime_dance.render.overlay.Overlay`), drawn
            over the scene.

        Returns
        -------
        np.ndarray [shape=(height, width, 3)], uint8
            RGB, top row first (ready for a video encoder or an image file).
        """
        self.draw(positions, parents, flash=flash, floor_y=floor_y, layout=layout)
        if info is not None:
            self.overlay.draw(info, (self.width, self.height))
        return self.read()

    @property
    def overlay(self) -> Overlay:
        """The overlay of this context (made on first use: its glyph atlas takes ~50 ms)."""
        if self._overlay is None:
            from realtime_dance.render.overlay import Overlay

            self._overlay = Overlay(self.ctx)
        return self._overlay

    def release(self) -> None:
        """Free the scene, the framebuffers and the context (safe to call twice)."""
        if self._released:
            return
        self._released = True
        if self._overlay is not None:
            self._overlay.release()
        self.scene.release()
        for fbo in {self.fbo, self._resolve}:
            for rb in [*fbo.color_attachments, fbo.depth_attachment]:
                if rb is not None:
                    rb.release()
            fbo.release()
        self.ctx.release()

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()
