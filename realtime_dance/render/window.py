"""The glfw window: the dancer on the audio clock (DESIGN.md §4, "Renderer").

The window runs on the main thread (glfw wants it) and never waits on the analysis,
which runs in its own thread: every frame it reads the clock, asks the picker for the
planned pose at that time (the picker publishes its plan as an immutable snapshot),
draws, and swaps at the display rate. Keys: space pauses and resumes a replay, the arrow
keys orbit the camera (it returns to the front view 8 s after the last), h shows or hides
the overlay (tempo, beat pulse, move, intensity), Esc or q quits;
the window can be resized. The title shows the tempo and the clip being danced; the floor
flashes on each beat.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from realtime_dance.render import DisplayError
from realtime_dance.render.pose import BodyLayout

if TYPE_CHECKING:
    from realtime_dance.render.overlay import OverlayInfo

FLASH_S: float = 0.15
"""Decay time of the beat flash [s]."""
ORBIT_STEP_RAD: float = 0.08
"""Camera turn per arrow-key press (or repeat) [rad]."""


def display_available() -> bool:
    """Whether an X or Wayland display is named in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class SmoothClock:
    """The audio clock made steady for drawing.

    An output stream's frame count advances in bursts (PortAudio fills its 0.2 s buffer
    a few blocks at a time), so the raw clock stands still and then jumps by up to ~30 ms.
    Between updates this clock runs on at wall-clock speed from the last reading, never
    more than :data:`MAX_AHEAD_S` ahead of the audio clock, never backwards, and stops when
    the audio clock stops (a pause).
    """

    MAX_AHEAD_S = 0.04

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self._audio = -np.inf
        self._wall = 0.0
        self._shown = -np.inf

    def __call__(self) -> float:
        audio = self._clock()
        wall = time.perf_counter()
        if audio != self._audio:
            self._audio, self._wall = audio, wall
        guess = min(self._audio + (wall - self._wall), self._audio + self.MAX_AHEAD_S)
        self._shown = max(self._shown, guess)
        return float(self._shown)


def beat_flash(t_s: float, beats_s: tuple[float, ...]) -> float:
    """1 on a beat, decaying over :data:`FLASH_S` [s]; 0 before the first beat."""
    past = [b for b in beats_s if b <= t_s]
    if not past:
        return 0.0
    return float(np.exp(-(t_s - past[-1]) / FLASH_S))


class DanceWindow:
    """A resizable window with the skeleton scene.

    Parameters
    ----------
    title : str
    size : (int, int) [pixels]

    Raises
    ------
    DisplayError
        No display, or no OpenGL 3.3 context on it.
    """

    def __init__(self, title: str = "dance", size: tuple[int, int] = (960, 540)) -> None:
        if not display_available():
            raise DisplayError(
                "no display to open a window on (DISPLAY is not set); use --headless, or "
                "`dance render` for a video"
            )
        import glfw
        import moderngl

        from realtime_dance.render.overlay import Overlay
        from realtime_dance.render.scene import Camera, Framer, SkeletonScene

        self._glfw = glfw
        if not glfw.init():
            raise DisplayError(
                f"cannot open a window on display {os.environ.get('DISPLAY')!r} "
                "(glfw could not initialise); use --headless"
            )
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        self.window = glfw.create_window(size[0], size[1], title, None, None)
        if not self.window:
            glfw.terminate()
            raise DisplayError(
                "the display gives no OpenGL 3.3 context (install Mesa: scripts/setup.sh); "
                "use --headless"
            )
        glfw.make_context_current(self.window)
        glfw.swap_interval(1)
        self.ctx = moderngl.create_context(require=330)
        self.scene = SkeletonScene(self.ctx)
        self.camera = Camera()
        self.framer = Framer(self.camera)
        self.overlay = Overlay(self.ctx)
        self.paused = False
        self.on_pause: Callable[[bool], None] | None = None
        self._title = title
        glfw.set_key_callback(self.window, self._on_key)
        self.frames = 0

    def _on_key(self, window: object, key: int, scancode: int, action: int, mods: int) -> None:
        glfw = self._glfw
        if action not in (glfw.PRESS, glfw.REPEAT):
            return
        if key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(self.window, True)
        elif key == glfw.KEY_SPACE and action == glfw.PRESS and self.on_pause is not None:
            self.paused = not self.paused
            self.on_pause(self.paused)
        elif key == glfw.KEY_H and action == glfw.PRESS:
            self.overlay.visible = not self.overlay.visible
        elif key == glfw.KEY_LEFT:
            self.camera.orbit(-ORBIT_STEP_RAD, 0.0)
            self.framer.user_orbit()
        elif key == glfw.KEY_RIGHT:
            self.camera.orbit(ORBIT_STEP_RAD, 0.0)
            self.framer.user_orbit()
        elif key == glfw.KEY_UP:
            self.camera.orbit(0.0, ORBIT_STEP_RAD)
            self.framer.user_orbit()
        elif key == glfw.KEY_DOWN:
            self.camera.orbit(0.0, -ORBIT_STEP_RAD)
            self.framer.user_orbit()

    def show_status(self, text: str) -> None:
        """Draw one frame with only ``text`` on it (while the library loads), and swap."""
        from realtime_dance.render.overlay import OverlayInfo

        glfw = self._glfw
        width, height = glfw.get_framebuffer_size(self.window)
        if width > 0 and height > 0:
            self.ctx.screen.use()
            self.ctx.viewport = (0, 0, width, height)
            self.ctx.clear(*self.scene.background)
            self.overlay.draw(OverlayInfo(status=text), (width, height))
            glfw.swap_buffers(self.window)
            self.frames += 1
        glfw.set_window_title(self.window, f"dance - {text}")
        glfw.poll_events()

    @property
    def should_close(self) -> bool:
        """The user asked to quit."""
        return bool(self._glfw.window_should_close(self.window))

    def run(
        self,
        clock: Callable[[], float],
        points_at: Callable[[float], np.ndarray | None],
        parents: np.ndarray,
        *,
        layout: BodyLayout | None = None,
        beats: Callable[[], tuple[float, ...]],
        title: Callable[[], str],
        done: Callable[[], bool],
        info: Callable[[float], OverlayInfo] | None = None,
    ) -> None:
        """Draw until the user quits or ``done()``: the pose at ``clock()`` every frame.

        Parameters
        ----------
        clock : callable -> float [s]
            The audio clock (what is being heard).
        points_at : callable(t_s) -> np.ndarray [shape=(P, 3)] or None
            Joint and end-site positions [m] planned for time ``t_s``.
        parents : np.ndarray [shape=(P,)], int
        layout : BodyLayout, optional
            The body the points make (:func:`~realtime_dance.render.pose.body_layout`).
        beats, title, done : callables
            Recent beat times [s], the window title, and whether the session has ended.
        info : callable(pulse) -> OverlayInfo, optional
            What the overlay shows, given the beat pulse now (``h`` toggles it).
        """
        glfw = self._glfw
        last_title = 0.0
        last = time.perf_counter()
        points: np.ndarray | None = None
        while not self.should_close and not done():
            now = time.perf_counter()
            dt, last = now - last, now
            t = clock()
            new = points_at(t)
            if new is not None:
                points = new
            width, height = glfw.get_framebuffer_size(self.window)
            if width > 0 and height > 0:
                self.ctx.screen.use()
                self.ctx.viewport = (0, 0, width, height)
                flash = beat_flash(t, beats())
                if points is not None:
                    self.framer.update(points, dt, width / height)
                    self.scene.draw(
                        points,
                        parents,
                        size=(width, height),
                        camera=self.camera,
                        flash=flash,
                        floor_y=self.framer.floor_y,
                        layout=layout,
                    )
                else:
                    self.ctx.clear(*self.scene.background)
                if info is not None:
                    self.overlay.draw(info(flash), (width, height))
                glfw.swap_buffers(self.window)
                self.frames += 1
            if now - last_title > 0.25:
                glfw.set_window_title(self.window, title())
                last_title = now
            glfw.poll_events()

    def close(self) -> None:
        """Release the GL objects and the window."""
        self.overlay.release()
        self.scene.release()
        self._glfw.destroy_window(self.window)
        self._glfw.terminate()
