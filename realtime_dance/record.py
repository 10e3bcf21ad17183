"""The streamed dance recorded: the picker's plan sampled at a fixed frame rate as drawn.

A :class:`Recorder` is called with the session's clock after each pass of the analysis
loop and samples every frame whose time the clock has passed, exactly as the window or the
video samples them (:meth:`realtime_dance.picker.Picker.sample`). Once the clock has passed
an instant the plan for it is final (a retimed move pivots at the moment of publication),
so the recording is the motion that was shown. Frames before anything was planned hold
the first planned pose. :meth:`Recorder.save` writes a BVH atomically (temporary file,
then rename), also after Ctrl-C or SIGTERM; a recording without a single planned pose is
an error, not an empty file.
"""

from __future__ import annotations

import os

import numpy as np

from offline.errors import DanceError, ParameterError
from offline.motion.skeleton import Motion
from realtime_dance.picker import Picker

DEFAULT_FPS: float = 60.0
"""Frame rate of ``--bvh`` for ``dance play`` and ``dance live`` [frames/s]."""
_CHUNK = 4096  # frames per storage block (float32), so an hour does not copy on growth


class Recorder:
    """Samples ``picker`` at ``fps`` as the clock passes; see the module notes.

    Parameters
    ----------
    picker : Picker
    fps : float > 0 [frames/s]
    """

    def __init__(self, picker: Picker, fps: float = DEFAULT_FPS) -> None:
        if not (np.isfinite(fps) and 1.0 <= fps <= 240.0):
            raise ParameterError(f"--bvh-fps {fps:g} must be between 1 and 240 frames per second")
        self.picker = picker
        self.fps = float(fps)
        self.n_frames = 0
        self._first_planned: int | None = None
        n_j = len(picker.skeleton.names)
        self._n_j = n_j
        self._roots: list[np.ndarray] = []
        self._rots: list[np.ndarray] = []

    def _store(self, k: int, root: np.ndarray, rot: np.ndarray) -> None:
        block, i = divmod(k, _CHUNK)
        if block == len(self._roots):
            self._roots.append(np.zeros((_CHUNK, 3), dtype=np.float32))
            self._rots.append(np.zeros((_CHUNK, self._n_j, 4), dtype=np.float32))
        self._roots[block][i] = root
        self._rots[block][i] = rot

    def until(self, now_s: float, *, limit: int | None = None) -> None:
        """Sample each frame ``k`` with ``k / fps <= now_s`` not sampled yet (at most ``limit``)."""
        while (limit is None or self.n_frames < limit) and self.n_frames / self.fps <= now_s:
            pose = self.picker.sample(self.n_frames / self.fps)
            if pose is not None:
                if self._first_planned is None:
                    self._first_planned = self.n_frames
                self._store(self.n_frames, *pose)
            elif self._first_planned is not None:  # cannot happen once planned; be safe
                self._store(self.n_frames, *self._last())
            self.n_frames += 1

    @property
    def has_pose(self) -> bool:
        """Whether a planned pose has been recorded (there is something to save)."""
        return self._first_planned is not None

    def pose(self, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Frame ``k`` as recorded: root (3,) [m] and rotations (J, 4); None before the plan."""
        if self._first_planned is None or k < self._first_planned or k >= self.n_frames:
            return None
        block, i = divmod(k, _CHUNK)
        return self._roots[block][i].astype(np.float64), self._rots[block][i].astype(np.float64)

    def finish(self, duration_s: float) -> None:
        """Sample up to ``round(duration_s * fps)`` frames: the recording lasts as the audio."""
        n = max(1, round(duration_s * self.fps))
        self.until(np.inf, limit=n)

    def _last(self) -> tuple[np.ndarray, np.ndarray]:
        block, i = divmod(self.n_frames - 1, _CHUNK)
        return self._roots[block][i], self._rots[block][i]

    def motion(self) -> Motion:
        """The recording as a Motion (frames before the first plan hold its first pose).

        Raises
        ------
        DanceError
            Nothing was planned while recording (no frame to write).
        """
        if self._first_planned is None or self.n_frames == 0:
            raise DanceError("nothing was danced before the session ended: no BVH written")
        roots = np.concatenate(self._roots)[: self.n_frames].astype(np.float64)
        rots = np.concatenate(self._rots)[: self.n_frames].astype(np.float64)
        k = self._first_planned
        roots[:k] = roots[k]
        rots[:k] = rots[k]
        rots /= np.linalg.norm(rots, axis=-1, keepdims=True)
        return Motion(self.picker.skeleton, self.fps, roots, rots, name="streamed dance")

    def save(self, path: str | os.PathLike[str]) -> Motion:
        """Write the recording to ``path`` as BVH (atomically, feet on the floor at frame 0)."""
        from offline.motion.bvh import write_bvh

        motion = self.motion()
        write_bvh(motion, path, on_floor=True)
        return motion
