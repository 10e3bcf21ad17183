"""Drawing the dancer with OpenGL 3.3 (moderngl): the 3D scene, windows and video files.

:mod:`realtime_dance.render.scene` draws a skeleton into whatever framebuffer is bound, so
one scene serves a glfw window and an offscreen (EGL) framebuffer alike.
"""

from __future__ import annotations

from offline.errors import DanceError


class DisplayError(DanceError):
    """No OpenGL context could be made (no EGL/GL library, no display): the message says
    what is missing and what to install. The CLI exits with code 2."""
