"""A preallocated single-producer / single-consumer ring buffer of audio frames.

The audio callback (sounddevice's thread) calls :meth:`RingBuffer.write`; the analysis
thread calls :meth:`RingBuffer.read_into`. Neither allocates a numpy buffer, takes a lock
or blocks: the producer only advances ``_written`` and the consumer only ``_read``, each a
Python int that the other reads (a single store under the GIL, so a reader sees either
the old or the new count, never half of one). The frames between the two counts are
owned by the consumer until it advances ``_read``.

If the consumer falls so far behind that the producer would overwrite unread frames,
the oldest unread frames are dropped: the consumer notices on its next read (the frames
are counted in :attr:`RingBuffer.dropped_frames`) and resumes at the oldest frame that is
still intact. The analysis is then out of step with the clock by the dropped span,
which it learns from the returned start position.
"""

from __future__ import annotations

import numpy as np

from offline.errors import ParameterError


class RingBuffer:
    """``capacity`` frames of ``channels`` float32 samples, preallocated.

    Parameters
    ----------
    capacity : int > 0 [frames]
    channels : int > 0

    Examples
    --------
    >>> ring = RingBuffer(8, channels=1)
    >>> ring.write(np.arange(5, dtype=np.float32).reshape(5, 1))
    >>> out = np.zeros((4, 1), dtype=np.float32)
    >>> ring.read_into(out)
    (0, 4)
    >>> ring.available
    1
    """

    def __init__(self, capacity: int, *, channels: int = 1) -> None:
        if capacity <= 0 or channels <= 0:
            raise ParameterError(
                f"capacity={capacity} and channels={channels} must be positive frame counts"
            )
        self._data = np.zeros((capacity, channels), dtype=np.float32)
        self.capacity = int(capacity)
        self.channels = int(channels)
        self._written = 0
        self._read = 0
        self.dropped_frames = 0
        self.overflows = 0

    def reset(self) -> None:
        """Forget everything written (the storage is kept)."""
        self._written = 0
        self._read = 0
        self.dropped_frames = 0
        self.overflows = 0

    @property
    def written(self) -> int:
        """Frames written since :meth:`reset` [frames]; the producer's clock."""
        return self._written

    @property
    def available(self) -> int:
        """Frames written and not yet read (at most ``capacity``)."""
        return min(self._written - self._read, self.capacity)

    def write(self, block: np.ndarray) -> None:
        """Copy ``block`` of shape ``(n, channels)`` in; safe to call from an audio callback.

        At most two slice copies into the preallocated storage; no allocation. A block
        longer than the capacity keeps only its last ``capacity`` frames.
        """
        n = block.shape[0]
        cap = self.capacity
        skip = 0
        if n > cap:
            skip = n - cap
            n = cap
        start = (self._written + skip) % cap
        first = min(n, cap - start)
        self._data[start : start + first] = block[skip : skip + first]
        if first < n:
            self._data[: n - first] = block[skip + first : skip + n]
        self._written += skip + n

    def read_into(self, out: np.ndarray) -> tuple[int, int]:
        """Copy up to ``len(out)`` unread frames into ``out`` (shape ``(m, channels)``).

        Returns
        -------
        (start, n) : the stream position [frames since reset] of the first frame copied,
            and how many were copied (0 when nothing is pending). ``start`` jumps ahead
            when frames were overwritten before they could be read.
        """
        written = self._written  # one snapshot: the producer may move on meanwhile
        if written - self._read > self.capacity:
            lost = written - self._read - self.capacity
            self.dropped_frames += lost
            self.overflows += 1
            self._read += lost
        n = min(out.shape[0], written - self._read)
        if n <= 0:
            return self._read, 0
        cap = self.capacity
        start = self._read % cap
        first = min(n, cap - start)
        out[:first] = self._data[start : start + first]
        if first < n:
            out[first:n] = self._data[: n - first]
        # the producer may have lapped us while we copied: re-check and discard if so
        if self._written - self._read > cap:
            lost = self._written - self._read - cap
            self.dropped_frames += lost
            self.overflows += 1
            self._read += lost
            return self.read_into(out)
        pos = self._read
        self._read += n
        return pos, n
