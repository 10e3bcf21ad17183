"""Live audio in and out, and two stand-ins without a device, all feeding one ring buffer.

Four sources put audio frames into a :class:`~realtime_dance.stream.ring.RingBuffer`
for the analysis thread, and each keeps an audio clock that the renderer follows:

- :class:`CaptureStream`: a sound card input (microphone, line in, a monitor source);
- :class:`PlaybackStream`: plays a file and writes exactly the samples it plays;
- :class:`PacedFeeder`: the file in real time without a device (``--no-audio-out``);
- :class:`SimulatedFeeder`: the file as fast as the caller asks (``--fast``).

The clock is counted in frames (``clock_s() = frames / samplerate``, less the output
latency for playback), never taken from PortAudio's timestamps, which through PulseAudio
are off by 0.1-0.8 s and vary from run to run (``shared/PLATFORM.md``).

The PortAudio callbacks do only what DESIGN.md §4 allows: copy the block (into the ring,
and for playback out of the preallocated signal), add to preallocated counters, and
nothing else: no allocation of sample buffers, no lock, no print.

sounddevice is imported on first use (:func:`import_sounddevice`), so the offline
commands work where PortAudio is not installed. Every failure to load PortAudio or open
a device is a one-line :class:`~offline.errors.AudioError`.
"""

from __future__ import annotations

import threading
import time
from types import ModuleType, TracebackType
from typing import Any, Self

import numpy as np

from offline.errors import AudioError, ParameterError
from realtime_dance.stream.ring import RingBuffer

__all__ = [
    "BLOCK_S",
    "CAPTURE_LATENCY",
    "CAPTURE_SR",
    "PLAYBACK_LATENCY_S",
    "STALL_S",
    "START_S",
    "AudioSource",
    "CaptureStream",
    "PacedFeeder",
    "PlaybackStream",
    "SimulatedFeeder",
    "block_frames",
    "format_devices",
    "import_sounddevice",
    "input_devices",
    "resolve_input_device",
]

BLOCK_S: float = 0.01
"""Duration of one audio block [seconds]: 441 frames at 44100 Hz.

With ``latency='low'`` PulseAudio then reports 20 ms and calls back every 10 ms on
average; block size 0 or 256 underran or drifted on our machines (PLATFORM.md).
"""

CAPTURE_SR: int = 44100
"""Default capture rate [Hz]: the usual native rate (the tests' null sink runs at it)."""

CAPTURE_LATENCY: float | str = "low"
"""Input latency asked of PortAudio: 'low' is 20 ms through PulseAudio, and input is
where latency matters (the analysis is that much behind the music)."""

PLAYBACK_LATENCY_S: float | str = 0.2
"""Output latency asked of PortAudio [seconds] (PortAudio reports 0.18 s through PulseAudio).

The clock subtracts it, so for playing a file a long latency costs little, and short ones
underran: 2 s of audio through the PulseAudio null sink underran 1-6 times with 'low'
(20 ms) in almost every run, now and then with 0.05 or 0.1 s, and in none of 28 runs with
0.2 s. Each underrun is an audible gap. The cost: PortAudio then asks for blocks in bursts,
so the frame-count clock strays from wall time by up to 29 ms (95th percentile; 10 ms
with 'low', 14 ms with 0.1 s); a renderer may smooth it.
"""

STALL_S: float = 1.0
"""A started capture with no new frames for this long has lost its device [seconds]."""

START_S: float = 3.0
"""How long a capture may take to deliver its first frames [seconds].

The monitor of an idle PulseAudio null sink starts 0 to 2 s after ``start()`` (the idle
sink renders in 2 s blocks and only then takes up the new stream's 20 ms latency).
"""

_LIST_DEVICES = "list the input devices with `dance devices`"
"""What to do when a device cannot be found or opened."""


def block_frames(samplerate: float) -> int:
    """Frames in one :data:`BLOCK_S` block at ``samplerate`` [Hz] (441 at 44100 Hz)."""
    return max(1, round(samplerate * BLOCK_S))


def import_sounddevice() -> ModuleType:
    """The ``sounddevice`` module, or an AudioError if PortAudio cannot be loaded.

    Raises
    ------
    AudioError
        when the PortAudio shared library is missing (``import sounddevice`` raises
        ``OSError: PortAudio library not found``).
    """
    try:
        import sounddevice
    except OSError as e:
        raise AudioError(
            "sounddevice cannot load PortAudio: install libportaudio2 (scripts/setup.sh)"
        ) from e
    return sounddevice


def _devices(kind: str) -> list[dict[str, Any]]:
    """PortAudio's devices with at least one ``kind`` ('input' or 'output') channel."""
    sd = import_sounddevice()
    key = f"max_{kind}_channels"
    return [
        {
            "index": int(d["index"]),
            "name": str(d["name"]),
            key: int(d[key]),
            "default_samplerate": float(d["default_samplerate"]),
        }
        for d in sd.query_devices()
        if d[key] > 0
    ]


def input_devices() -> list[dict[str, Any]]:
    """The devices that can capture.

    Returns
    -------
    list of dict with keys ``index`` (int, PortAudio's device index), ``name`` (str),
    ``max_input_channels`` (int) and ``default_samplerate`` (float) [Hz]; empty when
    there is no sound server or card.
    """
    return _devices("input")


def _format_choices(devices: list[dict[str, Any]]) -> str:
    """``0 'pulse', 1 'default'``, or ``none`` (for one-line messages)."""
    if not devices:
        return "none (no sound server or card found)"
    return ", ".join(f"{d['index']} {d['name']!r}" for d in devices)


def format_devices() -> str:
    """The input devices as a table for ``dance devices`` (the default marked ``*``)."""
    sd = import_sounddevice()
    devices = input_devices()
    if not devices:
        return "no input devices: no sound server (PulseAudio, JACK) or sound card was found"
    try:
        default = int(sd.default.device[0])
    except (TypeError, ValueError):
        default = -1
    lines = ["input devices (use the index or part of the name with --device):"]
    for d in devices:
        mark = "*" if d["index"] == default else " "
        lines.append(
            f"{mark} {d['index']:3d}  {d['name']}  "
            f"({d['max_input_channels']} ch, {d['default_samplerate']:.0f} Hz)"
        )
    return "\n".join(lines)


def _resolve_device(spec: str | int | None, kind: str) -> int | None:
    """PortAudio's index of the ``kind`` device ``spec`` names (None: the default)."""
    if spec is None:
        return None
    devices = _devices(kind)
    if isinstance(spec, int) or spec.strip().isdigit():
        index = int(spec)
        if any(d["index"] == index for d in devices):
            return index
        raise AudioError(
            f"no {kind} device with index {index}; the choices are {_format_choices(devices)}"
        )
    wanted = spec.strip().lower()
    exact = [d for d in devices if d["name"].lower() == wanted]
    matches = exact or [d for d in devices if wanted in d["name"].lower()]
    if len(matches) == 1:
        return int(matches[0]["index"])
    if not matches:
        raise AudioError(
            f"no {kind} device matches {spec!r}; the choices are {_format_choices(devices)}"
        )
    raise AudioError(
        f"{spec!r} matches several {kind} devices ({_format_choices(matches)}); "
        "give the index or more of the name"
    )


def resolve_input_device(spec: str | int | None) -> int | None:
    """PortAudio's index of the input device that ``spec`` names.

    Parameters
    ----------
    spec : an index (int or a string of digits), a name or part of one (case does not
        matter; an exact name wins over partial matches), or None for the default device.

    Returns
    -------
    int, or None for PortAudio's default input device.

    Raises
    ------
    AudioError
        if no input device (or more than one) matches; the message lists the choices.
    """
    return _resolve_device(spec, "input")


def _one_line(error: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(error).split())


def _as_signal(y: np.ndarray, ring: RingBuffer) -> np.ndarray:
    """``y`` as C-contiguous float32 of shape ``(n, ring.channels)``; 1-D counts as mono."""
    y = np.ascontiguousarray(y, dtype=np.float32)
    if y.ndim == 1:
        y = y.reshape(-1, 1)
    if y.ndim != 2 or y.shape[1] != ring.channels:
        raise ParameterError(
            f"y has shape {y.shape}; it must be (frames, {ring.channels}) to match the ring's "
            f"{ring.channels} channel(s)"
        )
    return y


class AudioSource:
    """What every source offers: a frame-counted clock, ``finished``, start/stop.

    Attributes
    ----------
    samplerate : int [Hz]
    ring : the RingBuffer the source writes into
    finished : threading.Event, set when the source delivers no more frames: the file
        has been played or fed to the end, or the source was stopped
    """

    def __init__(self, ring: RingBuffer, samplerate: int) -> None:
        if samplerate <= 0:
            raise ParameterError(f"samplerate={samplerate} must be a positive rate in Hz")
        self.ring = ring
        self.samplerate = int(samplerate)
        self.finished = threading.Event()
        self._frames = 0  # advanced only by the producer (callback or feeder thread)

    @property
    def frames(self) -> int:
        """Frames delivered so far [frames]."""
        return self._frames

    def clock_s(self) -> float:
        """The audio clock: frames delivered / sample rate [seconds]."""
        return self._frames / self.samplerate

    def start(self) -> None:
        """Start delivering frames."""

    def stop(self) -> None:
        """Stop delivering frames (safe to call twice)."""

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


class _PortAudioSource(AudioSource):
    """Shared by the two PortAudio streams: opening, start/stop, error messages."""

    _kind = "input"
    _advice = _LIST_DEVICES
    _stream: Any = None

    def _open(self, stream_class: str, device: str | int | None, latency: float | str) -> None:
        sd = import_sounddevice()
        self._sd = sd
        index = _resolve_device(device, self._kind)
        if index is None:
            self.device_name = f"the default {self._kind} device"
        else:
            self.device_name = f"{index} {sd.query_devices(index)['name']!r}"
        try:
            self._stream = getattr(sd, stream_class)(
                device=index,
                samplerate=self.samplerate,
                channels=self.ring.channels,
                blocksize=block_frames(self.samplerate),
                dtype="float32",
                latency=latency,
                callback=self._callback,
                finished_callback=self.finished.set,
            )
        except (sd.PortAudioError, ValueError) as e:
            none = not _devices(self._kind)
            why = (
                f"there is no {self._kind} device (no sound card or sound server)"
                if none
                else (
                    f"cannot open {self._kind} device {self.device_name} at {self.samplerate} Hz "
                    f"with {self.ring.channels} channel(s): {_one_line(e)}"
                )
            )
            raise AudioError(f"{why}; {self._advice}") from e
        self._started = False
        self._stopped = False

    def _callback(self, data: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        raise NotImplementedError

    @property
    def latency_s(self) -> float:
        """The latency PortAudio reports for the open stream [seconds]."""
        return float(self._stream.latency)

    def start(self) -> None:
        """Start the stream (its callback runs on PortAudio's thread from now on)."""
        try:
            self._stream.start()
        except self._sd.PortAudioError as e:
            raise AudioError(
                f"cannot start {self._kind} device {self.device_name}: {_one_line(e)}; "
                f"{self._advice}"
            ) from e
        self._started = True

    def stop(self) -> None:
        """Stop and close the stream; it cannot be started again."""
        if self._stopped:
            return
        self._stopped = True
        try:
            self._stream.stop()
        finally:
            self._stream.close()
        self.finished.set()


class CaptureStream(_PortAudioSource):
    """Record an input device into ``ring`` in 10 ms blocks.

    Parameters
    ----------
    ring : RingBuffer; its ``channels`` is the number of channels captured
    device : index, name or part of a name (see :func:`resolve_input_device`); None for
        PortAudio's default input
    samplerate : int > 0 [Hz]; open at the device's native rate (the PulseAudio null
        sink in the tests runs at 44100 Hz)
    latency : seconds, or 'low' / 'high', asked of PortAudio (see :data:`CAPTURE_LATENCY`)

    Attributes
    ----------
    overflows : int, callbacks that PortAudio flagged with an input overflow (frames lost
        before they reached us)
    status_flags : int, callbacks with any status flag set

    Raises
    ------
    AudioError
        if PortAudio is missing or the device cannot be found or opened.

    Examples
    --------
    >>> ring = RingBuffer(44100 * 4, channels=2)           # doctest: +SKIP
    >>> with CaptureStream(ring, device="pulse") as cap:   # doctest: +SKIP
    ...     time.sleep(1.0); cap.check()
    """

    def __init__(
        self,
        ring: RingBuffer,
        *,
        device: str | int | None = None,
        samplerate: int = CAPTURE_SR,
        latency: float | str = CAPTURE_LATENCY,
    ) -> None:
        super().__init__(ring, samplerate)
        self.overflows = 0
        self.status_flags = 0
        self._checked_frames = 0
        self._checked_at = 0.0
        self._open("InputStream", device, latency)

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        # PortAudio's thread: copy and count, nothing else (DESIGN.md §4)
        self.ring.write(indata)
        self._frames += frames
        if status:
            self.status_flags += 1
            if status.input_overflow:
                self.overflows += 1

    def start(self) -> None:
        """Start capturing (frames arrive in the ring every ~10 ms)."""
        super().start()
        self._checked_frames = self._frames
        self._checked_at = time.monotonic()

    def check(self) -> None:
        """Raise if the device has gone: call it now and then from the consumer.

        Raises
        ------
        AudioError
            if the stream stopped by itself, or no frames arrived for :data:`STALL_S`
            seconds while it was started (:data:`START_S` before the first frames):
            the device or sound server disappeared or hangs.
        """
        if not self._started or self._stopped:
            return
        if not self._stream.active:
            raise AudioError(
                f"input device {self.device_name} stopped unexpectedly after "
                f"{self.clock_s():.1f} s (disconnected?); {_LIST_DEVICES}"
            )
        now = time.monotonic()
        frames = self._frames
        if frames != self._checked_frames:
            self._checked_frames = frames
            self._checked_at = now
        elif now - self._checked_at > (STALL_S if frames else START_S):
            raise AudioError(
                f"no audio from input device {self.device_name} for "
                f"{now - self._checked_at:.1f} s (disconnected?); {_LIST_DEVICES}"
            )


class PlaybackStream(_PortAudioSource):
    """Play ``y`` on an output device, writing exactly the samples played into ``ring``.

    Parameters
    ----------
    y : np.ndarray [shape=(n, channels) or (n,), float32, full scale 1.0]; converted once
        to C-contiguous float32 if it is not already
    ring : RingBuffer with ``channels == y.shape[1]``; receives ``y`` block by block as
        it is handed to the device (the silence played after it is not written)
    samplerate : int > 0 [Hz], the rate of ``y``
    device : index, name or part of a name of an output device; None for the default
    latency : seconds, or 'low' / 'high', asked of PortAudio (see :data:`PLAYBACK_LATENCY_S`)

    Attributes
    ----------
    underflows : int, callbacks that PortAudio flagged with an output underflow

    Notes
    -----
    After ``y`` the stream plays silence for the output latency and one block more before
    it stops: PortAudio (ALSA into PulseAudio) drops what is still buffered when a stream
    ends, which cut the last 0.2 s of every file. :attr:`finished` is set, and
    :meth:`clock_s` has passed the end of ``y``, once the last sample has been heard.

    Raises
    ------
    AudioError
        if PortAudio is missing or the device cannot be found or opened.
    """

    _kind = "output"
    _advice = "play without sound, paced by the clock, with --no-audio-out"

    def __init__(
        self,
        y: np.ndarray,
        ring: RingBuffer,
        *,
        samplerate: int,
        device: str | int | None = None,
        latency: float | str = PLAYBACK_LATENCY_S,
    ) -> None:
        super().__init__(ring, samplerate)
        self.y = _as_signal(y, ring)
        self._pos = 0  # next frame of y to play
        self._n = self.y.shape[0]
        self.paused = False
        """While True the device plays silence and neither ``y`` nor the clock moves on
        (the window's space bar)."""
        self.underflows = 0
        self._open("OutputStream", device, latency)
        self._stop_exception = self._sd.CallbackStop
        self._latency_s = self.latency_s
        block = block_frames(self.samplerate)
        tail = -(-round(self._latency_s * self.samplerate) // block) * block + block
        self._stop_at = self._n + tail  # frames_played at which the stream stops

    @property
    def frames_played(self) -> int:
        """Frames handed to the device so far, the silence after ``y`` included [frames]."""
        return self._frames

    def clock_s(self) -> float:
        """Time in ``y`` being heard now: frames played / sample rate - output latency [s].

        Negative until the first block has come out of the device; it goes on past the
        end of ``y`` while the silence after it plays, by one block or two at the end.
        """
        return self._frames / self.samplerate - self._latency_s

    def _callback(self, outdata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        # PortAudio's thread: copy and count, nothing else (DESIGN.md §4)
        if self.paused:
            outdata.fill(0.0)  # silence; the file and the clock wait
            return
        start = self._pos
        n = min(frames, self._n - start)
        if n > 0:
            block = self.y[start : start + n]  # a view: no samples copied or allocated
            outdata[:n] = block
            self.ring.write(block)
            self._pos = start + n
        if n < frames:
            outdata[n:] = 0.0  # after the end of y
        self._frames += frames
        if status and status.output_underflow:
            self.underflows += 1
        if self._frames >= self._stop_at:  # y has been heard (see Notes)
            raise self._stop_exception


class _FileFeeder(AudioSource):
    """A file fed into the ring without a device; the frame counter is the clock."""

    def __init__(self, y: np.ndarray, ring: RingBuffer, *, samplerate: int) -> None:
        super().__init__(ring, samplerate)
        self.y = _as_signal(y, ring)
        self.block = block_frames(self.samplerate)
        if self.y.shape[0] == 0:
            self.finished.set()

    def _feed(self, n_frames: int) -> int:
        """Write the next ``n_frames`` (fewer at the end) of ``y``; returns how many."""
        start = self._frames
        stop = min(start + max(n_frames, 0), self.y.shape[0])
        if stop > start:
            self.ring.write(self.y[start:stop])
            self._frames = stop
        if stop >= self.y.shape[0]:
            self.finished.set()
        return stop - start


class PacedFeeder(_FileFeeder):
    """Feed ``y`` into ``ring`` in 10 ms blocks at real-time speed, without a device.

    A thread writes block ``k`` once ``(k + 1) * block / samplerate`` seconds have passed
    on ``time.monotonic()`` since :meth:`start`; after a stall it writes the blocks that are
    due at once, so the clock never drifts from wall time. For ``--no-audio-out``.

    Parameters
    ----------
    y : np.ndarray [shape=(n, channels) or (n,)]
    ring : RingBuffer with ``channels == y.shape[1]``
    samplerate : int > 0 [Hz]
    """

    def __init__(self, y: np.ndarray, ring: RingBuffer, *, samplerate: int) -> None:
        super().__init__(y, ring, samplerate=samplerate)
        self.paused = False
        """While True no frames are fed and the clock holds (the window's space bar)."""
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="PacedFeeder", daemon=True)

    def _run(self) -> None:
        t0 = time.monotonic()
        sr = self.samplerate
        while not self.finished.is_set():
            if self.paused:  # the window's space bar: hold the clock, then carry on
                held = time.monotonic()
                while self.paused and not self._halt.wait(0.01):
                    pass
                t0 += time.monotonic() - held
            # the block ending at frame `due` may be written at t0 + due / sr
            due = self._frames + self.block
            wait = t0 + due / sr - time.monotonic()
            if wait > 0 and self._halt.wait(wait):
                return
            if self._halt.is_set():
                return
            self._feed(self.block)

    def start(self) -> None:
        """Start the feeding thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop feeding and wait for the thread."""
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join()
        self.finished.set()


class SimulatedFeeder(_FileFeeder):
    """Feed ``y`` into ``ring`` only when asked: a simulated clock for ``--fast``.

    No thread and no waiting: :meth:`feed` writes the next frames at once and advances
    :meth:`clock_s` by their duration, so a whole file runs as fast as the analysis can go.

    Examples
    --------
    >>> ring = RingBuffer(1000, channels=1)
    >>> feeder = SimulatedFeeder(np.ones(150, np.float32), ring, samplerate=100)
    >>> feeder.feed(100), feeder.clock_s(), feeder.finished.is_set()
    (100, 1.0, False)
    >>> feeder.feed(100), feeder.clock_s(), feeder.finished.is_set()
    (50, 1.5, True)
    """

    def feed(self, n_frames: int) -> int:
        """Write the next ``n_frames`` of ``y`` into the ring now.

        Returns
        -------
        int, the frames written (fewer than ``n_frames`` at the end of ``y``; 0 after it).
        """
        return self._feed(n_frames)
