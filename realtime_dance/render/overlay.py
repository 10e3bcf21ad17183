"""The music on screen (issue 14, item 4): tempo, a beat pulse, the move, the intensity.

A heads-up overlay drawn over the scene in the window and the video alike: text from a
glyph atlas (DejaVu Sans, the font matplotlib ships, rasterised once by Pillow, which
matplotlib depends on) and solid
shapes, all as instanced textured quads in pixel coordinates. Every GPU object is made in
``__init__``; a frame writes one instance buffer. ``h`` toggles it in the window.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

import moderngl
import numpy as np

from offline.errors import DanceError

GLYPH_PX = 44
"""Size the atlas is rasterised at [px]; drawn smaller (:data:`TEXT_PX`) it stays smooth."""
TEXT_PX = 22.0
"""Text height at a 720-pixel-high frame [px]; scaled with the frame."""
MAX_QUADS = 256
PULSE_COLOR = (1.0, 0.86, 0.42)
TEXT_COLOR = (0.92, 0.94, 0.98)
DIM_COLOR = (0.55, 0.60, 0.70)
BAR_COLOR = (0.30, 0.78, 0.95)

OVERLAY_GLSL = """
#if defined VERTEX_SHADER
in vec2 in_uv;        // unit quad corner in [0, 1]^2
in vec4 i_rect;       // x, y (top-left, pixels from the top-left corner), width, height
in vec4 i_tex;        // u0, v0, u1, v1 in the atlas
in vec4 i_color;      // rgba
uniform vec2 u_size;  // viewport [pixels]
out vec2 v_tex;
out vec4 v_color;

void main() {
    vec2 p = i_rect.xy + in_uv * i_rect.zw;
    gl_Position = vec4(2.0 * p.x / u_size.x - 1.0, 1.0 - 2.0 * p.y / u_size.y, 0.0, 1.0);
    v_tex = mix(i_tex.xy, i_tex.zw, in_uv);
    v_color = i_color;
}

#elif defined FRAGMENT_SHADER
in vec2 v_tex;
in vec4 v_color;
uniform sampler2D u_atlas;
out vec4 f_color;

void main() {
    f_color = vec4(v_color.rgb, v_color.a * texture(u_atlas, v_tex).r);
}
#endif
"""


@dataclass(frozen=True)
class OverlayInfo:
    """What the overlay shows.

    Attributes
    ----------
    tempo_bpm : float or None
        None before the first beat.
    move : str
        The move being danced ("" for none).
    intensity : float in [0, 1] or None
        The music's intensity (its quantile among the library's moves).
    pulse : float in [0, 1]
        1 on a beat, decaying (:func:`~realtime_dance.render.window.beat_flash`).
    status : str
        A line while nothing dances yet ("loading 32 clips...", "listening..."), else "".
    """

    tempo_bpm: float | None = None
    move: str = ""
    intensity: float | None = None
    pulse: float = 0.0
    status: str = ""


def _font_file() -> Path:
    """DejaVu Sans as matplotlib ships it, found without importing matplotlib (its font
    manager takes 0.4 s, a quarter of the window's first frame)."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or not spec.submodule_search_locations:
        raise DanceError("matplotlib is not installed; reinstall the package: scripts/setup.sh")
    path = Path(next(iter(spec.submodule_search_locations))) / "mpl-data/fonts/ttf/DejaVuSans.ttf"
    if not path.is_file():
        raise DanceError(f"no font at {path}; reinstall matplotlib: scripts/setup.sh")
    return path


def _atlas() -> tuple[np.ndarray, dict[str, tuple[float, float, float, float, float]]]:
    """Glyphs of printable ASCII, a disc and a solid block: ``(image (H, W) uint8, table)``.

    The table maps a character (or ``"disc"``, ``"solid"``) to ``(u0, v0, u1, v1, advance)``,
    advance in units of the glyph height.
    """
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.truetype(str(_font_file()), GLYPH_PX)
    ascent, descent = font.getmetrics()
    cell_h = ascent + descent
    chars = [chr(c) for c in range(32, 127)]
    widths = [max(1, round(font.getlength(c))) + 2 for c in chars]
    width = 1024
    rows, x, y = [], 0, 0
    for w in widths:
        if x + w > width:
            x, y = 0, y + cell_h + 2
        rows.append((x, y))
        x += w
    disc_y = y + cell_h + 2
    height = disc_y + cell_h + 2
    img = Image.new("L", (width, height), 0)
    draw = ImageDraw.Draw(img)
    table: dict[str, tuple[float, float, float, float, float]] = {}
    for c, w, (cx, cy) in zip(chars, widths, rows, strict=True):
        draw.text((cx + 1, cy), c, font=font, fill=255)
        table[c] = (cx / width, cy / height, (cx + w) / width, (cy + cell_h) / height, w / cell_h)
    draw.ellipse((2, disc_y + 2, cell_h - 2, disc_y + cell_h - 2), fill=255)
    table["disc"] = (0.0, disc_y / height, cell_h / width, (disc_y + cell_h) / height, 1.0)
    draw.rectangle((cell_h + 8, disc_y + 8, cell_h + 24, disc_y + 24), fill=255)
    mid_u, mid_v = (cell_h + 16) / width, (disc_y + 16) / height
    table["solid"] = (mid_u, mid_v, mid_u, mid_v, 1.0)
    return np.asarray(img, dtype=np.uint8), table


class Overlay:
    """The heads-up overlay (module notes) for one OpenGL context.

    Parameters
    ----------
    ctx : moderngl.Context

    Attributes
    ----------
    visible : bool
        Whether :meth:`draw` draws (``h`` toggles it in the window).
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        from realtime_dance.render.scene import _program, _uniforms

        self.ctx = ctx
        self.visible = True
        image, self._glyphs = _atlas()
        self.texture = ctx.texture((image.shape[1], image.shape[0]), 1, image.tobytes())
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.program = _program(ctx, OVERLAY_GLSL)
        self._u = _uniforms(self.program, ["u_size", "u_atlas"])
        self._u["u_atlas"].value = 0
        quad = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.float32)
        self.quad_vbo = ctx.buffer(quad.tobytes())
        self._data = np.zeros((MAX_QUADS, 12), dtype=np.float32)
        self.instances = ctx.buffer(reserve=self._data.nbytes, dynamic=True)
        self.vao = ctx.vertex_array(
            self.program,
            [
                (self.quad_vbo, "2f", "in_uv"),
                (self.instances, "4f 4f 4f/i", "i_rect", "i_tex", "i_color"),
            ],
        )
        self._n = 0

    # ---------------------------------------------------------------- building quads
    def _quad(
        self,
        x: float,
        y: float,
        w: float,
        h: float,
        tex: tuple[float, float, float, float, float],
        color: tuple[float, float, float],
        alpha: float = 1.0,
    ) -> None:
        if self._n >= MAX_QUADS:
            return
        self._data[self._n] = (x, y, w, h, *tex[:4], *color, alpha)
        self._n += 1

    def _text(
        self, x: float, y: float, size: float, text: str, color: tuple[float, float, float]
    ) -> float:
        """Lay out ``text`` from ``(x, y)`` (top-left) ``size`` px high; returns its width."""
        x0 = x
        for c in text:
            g = self._glyphs.get(c) or self._glyphs["?"]
            w = g[4] * size
            if c != " ":
                self._quad(x, y, w, size, g, color)
            x += w
        return x - x0

    def text_width(self, text: str, size: float) -> float:
        """Width of ``text`` drawn ``size`` px high [px]."""
        return sum((self._glyphs.get(c) or self._glyphs["?"])[4] * size for c in text)

    # ---------------------------------------------------------------- drawing
    def draw(self, info: OverlayInfo, size: tuple[int, int]) -> None:
        """Draw the overlay over whatever the bound framebuffer holds (``size`` [px])."""
        if not self.visible:
            return
        width, height = size
        s = height / 720.0
        px = TEXT_PX * s
        self._n = 0
        margin = 24.0 * s
        y = 20.0 * s
        tempo = f"{info.tempo_bpm:.0f} BPM" if info.tempo_bpm else "- BPM"
        self._text(margin, y, 1.4 * px, tempo, TEXT_COLOR)
        y += 1.6 * px
        if info.move:
            self._text(margin, y, px, info.move, TEXT_COLOR)
            y += 1.3 * px
        if info.intensity is not None:
            w = self._text(margin, y, 0.8 * px, "intensity ", DIM_COLOR)
            bar_w, bar_h = 140.0 * s, 0.45 * px
            top = y + 0.3 * px
            solid = self._glyphs["solid"]
            self._quad(margin + w, top, bar_w, bar_h, solid, DIM_COLOR, 0.35)
            fill = float(np.clip(info.intensity, 0.0, 1.0)) * bar_w
            self._quad(margin + w, top, fill, bar_h, solid, BAR_COLOR, 1.0)
        # the beat pulse: a disc in the top-right corner, bright on the beat, decaying
        d = 56.0 * s
        pulse = float(np.clip(info.pulse, 0.0, 1.0))
        grow = d * (1.0 + 0.25 * pulse)
        cx, cy = width - margin - d / 2, 20.0 * s + d / 2
        self._quad(cx - grow / 2, cy - grow / 2, grow, grow, self._glyphs["disc"],
                   PULSE_COLOR, 0.12 + 0.88 * pulse)  # fmt: skip
        if info.status:
            w = self.text_width(info.status, 1.2 * px)
            self._text((width - w) / 2, height * 0.45, 1.2 * px, info.status, TEXT_COLOR)
        if not self._n:
            return
        self.instances.write(self._data[: self._n])
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self._u["u_size"].value = (float(width), float(height))
        self.texture.use(0)
        self.vao.render(moderngl.TRIANGLE_STRIP, instances=self._n)

    def release(self) -> None:
        """Free the GPU objects."""
        for obj in (self.vao, self.instances, self.quad_vbo, self.program, self.texture):
            obj.release()


def move_label(clip_name: str) -> str:
    """A clip's file name as a move's name: ``step_turn_96bpm.bvh.gz`` -> ``step turn``."""
    from offline.motion.database import move_name

    return move_name(clip_name).split(".")[0].replace("_", " ")
