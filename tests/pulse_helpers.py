"""A private PulseAudio daemon with a null sink: a real, sample-exact sound device for tests.

The recipe is the one in ``shared/PLATFORM.md`` ("Audio with sounddevice"): the daemon runs
with its own ``HOME`` and ``XDG_RUNTIME_DIR`` in a temporary directory, speaks the native
protocol on a socket there (anonymous auth), and has one null sink ``vsink`` at 44100 Hz,
stereo. Its monitor ``vsink.monitor`` returns exactly what was played into the sink.
Clients find it through ``PULSE_SERVER``; PortAudio reaches it through ALSA's ``pulse``
device (libasound2-plugins).

One addition to the recipe: a null sink with no client renders in blocks of 2 s, and a new
stream waits for the current block to end before the sink takes up its 20 ms latency. A
PortAudio stream then starts 0 to 2 s late, and playback underruns and stalls for seconds
more (measured: 2 s of audio took 3.9 to 7.8 s). So the daemon gets a *keeper*: ``parec``
of the monitor with a 100 ms latency, discarding what it reads, which holds the sink at
short blocks for the daemon's lifetime. It only reads the monitor, so it changes nothing
that is played or recorded.
"""

from __future__ import annotations

import ctypes.util
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

SINK = "vsink"
"""Name of the null sink the daemon creates."""

SINK_RATE = 44100
"""The null sink's sample rate [Hz]; open devices at this rate (no resampling)."""

START_TIMEOUT_S = 10.0
"""How long to wait for ``pactl info`` to answer after starting the daemon [seconds]."""

KEEPER_LATENCY_MS = 100
"""Latency the keeper asks of the monitor [ms]: the null sink's longest block while it runs.

Streams that ask for less get less; 10 ms here made playback underrun no less often.
"""


def missing_audio_stack() -> str | None:
    """Why a PulseAudio test cannot run here (None when it can).

    Only a missing ``pulseaudio`` binary or PortAudio library counts: anything else
    that goes wrong later is a failure, not a skip.
    """
    if shutil.which("pulseaudio") is None:
        return "no pulseaudio binary (install it with scripts/setup.sh)"
    if ctypes.util.find_library("portaudio") is None:
        return "no PortAudio library (install libportaudio2 with scripts/setup.sh)"
    return None


@dataclass
class PulseServer:
    """A running private PulseAudio daemon.

    Attributes
    ----------
    dir : the temporary directory holding its socket, log and home
    server : the ``PULSE_SERVER`` value that reaches it (``unix:<dir>/run/native``)
    env : the current environment with ``PULSE_SERVER`` (and ``PULSE_COOKIE``, a file in
        ``dir``) set, for subprocesses
    sink, monitor : the null sink and its monitor source ('vsink', 'vsink.monitor')
    keeper : the ``parec`` that holds the sink at short blocks (None until started)
    """

    dir: Path
    process: subprocess.Popen[bytes]
    server: str
    env: dict[str, str] = field(repr=False)
    sink: str = SINK
    monitor: str = SINK + ".monitor"
    keeper: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    @property
    def log(self) -> str:
        """The daemon's log so far (for failure messages)."""
        path = self.dir / "pulse.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def pactl(self, *args: str, timeout: float = 5.0) -> subprocess.CompletedProcess[str]:
        """Run ``pactl ARGS`` against this daemon."""
        return subprocess.run(
            ["pactl", *args], env=self.env, capture_output=True, text=True, timeout=timeout
        )

    def parec(self, *, stdout: int) -> subprocess.Popen[bytes]:
        """Start ``parec`` of the monitor with :data:`KEEPER_LATENCY_MS` (raw s16 to ``stdout``)."""
        return subprocess.Popen(
            ["parec", f"--latency-msec={KEEPER_LATENCY_MS}", f"--device={self.monitor}"],
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=stdout,
            stderr=subprocess.DEVNULL,
        )

    def stop(self) -> None:
        """Stop the keeper and the daemon (SIGTERM, then SIGKILL after 5 s); remove the dir."""
        for process in (self.keeper, self.process):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGTERM)
                try:
                    process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait(timeout=5)
        shutil.rmtree(self.dir, ignore_errors=True)


def _keep_awake(pulse: PulseServer, timeout_s: float) -> None:
    """Start ``pulse.keeper`` and wait until a second reader of the monitor gets data.

    The keeper's own request takes effect when the idle sink's 2 s block ends; a probe
    that receives data after that has seen the sink at short blocks.
    """
    pulse.keeper = pulse.parec(stdout=subprocess.DEVNULL)
    probe = pulse.parec(stdout=subprocess.PIPE)
    try:
        assert probe.stdout is not None
        ready, _, _ = select.select([probe.stdout], [], [], timeout_s)
        if not ready or not probe.stdout.read(4):
            raise RuntimeError(f"the monitor {pulse.monitor} gave no data within {timeout_s} s")
    finally:
        probe.kill()
        probe.wait(timeout=5)


def start_pulse_server(timeout_s: float = START_TIMEOUT_S) -> PulseServer:
    """Start a private PulseAudio daemon with the null sink ``vsink`` and wait for it.

    The sink and its monitor are made the default sink and source, so PortAudio's
    ``pulse`` and ``default`` devices play into the sink and capture its monitor. The
    keeper (see the module docstring) is running when this returns.

    Raises
    ------
    RuntimeError
        if ``pactl info`` does not answer within ``timeout_s`` seconds (the message holds
        the daemon's log).
    """
    d = Path(tempfile.mkdtemp(prefix="dance-pulse-"))
    run = d / "run"
    run.mkdir(mode=0o700)
    socket = run / "native"
    daemon_env = {k: v for k, v in os.environ.items() if k != "PULSE_SERVER"}
    daemon_env.update(HOME=str(d), XDG_RUNTIME_DIR=str(run))
    with open(d / "pulse.out", "wb") as out:
        process = subprocess.Popen(
            [
                "pulseaudio",
                "--daemonize=no",
                "-n",
                "--exit-idle-time=-1",
                "--use-pid-file=no",
                f"--log-target=file:{d}/pulse.log",
                f"--load=module-native-protocol-unix auth-anonymous=1 socket={socket}",
                f"--load=module-null-sink sink_name={SINK} rate={SINK_RATE} channels=2",
            ],
            env=daemon_env,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    server = f"unix:{socket}"
    # PULSE_COOKIE: clients would otherwise create ~/.config/pulse/cookie in the real home
    env = dict(os.environ, PULSE_SERVER=server, PULSE_COOKIE=str(d / "cookie"))
    pulse = PulseServer(d, process, server, env)
    deadline = time.monotonic() + timeout_s
    while True:
        if process.poll() is not None:
            log = pulse.log + (d / "pulse.out").read_text(errors="replace")
            pulse.stop()
            raise RuntimeError(f"pulseaudio exited with code {process.returncode}:\n{log}")
        try:
            if pulse.pactl("info", timeout=2).returncode == 0:
                break
        except subprocess.TimeoutExpired:
            pass
        if time.monotonic() > deadline:
            log = pulse.log
            pulse.stop()
            raise RuntimeError(f"pulseaudio did not answer within {timeout_s} s:\n{log}")
        time.sleep(0.05)
    try:
        for args in (("set-default-sink", pulse.sink), ("set-default-source", pulse.monitor)):
            result = pulse.pactl(*args)
            if result.returncode != 0:
                raise RuntimeError(f"pactl {' '.join(args)} failed: {result.stderr.strip()}")
        _keep_awake(pulse, timeout_s)
    except BaseException:
        pulse.stop()
        raise
    return pulse


def play_wav(pulse: PulseServer, path: Path) -> subprocess.Popen[bytes]:
    """Start ``paplay --device=vsink PATH`` (returns at once; ``.wait()`` for the end)."""
    return subprocess.Popen(
        ["paplay", f"--device={pulse.sink}", str(path)],
        env=pulse.env,
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def start_recording(
    pulse: PulseServer, path: Path, *, channels: int = 2, rate: int = SINK_RATE
) -> subprocess.Popen[bytes]:
    """Start ``parecord`` of the sink's monitor into the WAV file ``path`` (float32).

    Stop it with :func:`stop_recording`, which lets it finish the file.
    """
    return subprocess.Popen(
        [
            "parecord",
            f"--device={pulse.monitor}",
            "--file-format=wav",
            "--format=float32le",
            f"--rate={rate}",
            f"--channels={channels}",
            str(path),
        ],
        env=pulse.env,
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def stop_recording(recorder: subprocess.Popen[bytes]) -> None:
    """Stop a :func:`start_recording` process cleanly (SIGINT: it closes the file)."""
    recorder.send_signal(signal.SIGINT)
    try:
        recorder.wait(timeout=5)
    except subprocess.TimeoutExpired:
        recorder.kill()
        recorder.wait(timeout=5)


def record_wav(pulse: PulseServer, path: Path, duration_s: float, *, channels: int = 2) -> Path:
    """Record the sink's monitor for ``duration_s`` seconds into the WAV file ``path``."""
    recorder = start_recording(pulse, path, channels=channels)
    time.sleep(duration_s)
    stop_recording(recorder)
    return path
