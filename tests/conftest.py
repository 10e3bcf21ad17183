"""Fixtures shared by the tests."""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
import pytest

from tests.pulse_helpers import PulseServer, missing_audio_stack, start_pulse_server


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every run draws the same "random" signals."""
    return np.random.default_rng(20060904)


@pytest.fixture(scope="session")
def pulse_server() -> Iterator[PulseServer]:
    """A private PulseAudio daemon with the null sink 'vsink', for the whole session.

    While it runs, ``PULSE_SERVER`` (and ``PULSE_COOKIE``) in ``os.environ`` point at it,
    its sink and monitor are the defaults, and sounddevice has re-scanned the devices, so
    PortAudio's 'pulse' device plays into ``vsink`` and captures ``vsink.monitor``. Pass
    ``.env`` to subprocesses. Skipped only where pulseaudio or PortAudio is not installed.
    """
    reason = missing_audio_stack()
    if reason:
        pytest.skip(reason)
    import sounddevice as sd

    pulse = start_pulse_server()
    saved = {k: os.environ.get(k) for k in ("PULSE_SERVER", "PULSE_COOKIE")}
    for k in saved:
        os.environ[k] = pulse.env[k]
    sd._terminate()  # PortAudio lists devices once, when it initialises
    sd._initialize()
    try:
        yield pulse
    finally:
        sd._terminate()  # close PortAudio before its server goes
        pulse.stop()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def xvfb() -> Iterator[str]:
    """A virtual X display (Xvfb, 1280x720x24) for window tests; yields its name, e.g. ':3'.

    Xvfb picks a free display number itself (``-displayfd``). Skipped only where Xvfb is not
    installed (scripts/setup.sh installs it).
    """
    import shutil
    import subprocess

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (scripts/setup.sh installs it)")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
        pass_fds=(write_fd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_fd)
    with os.fdopen(read_fd) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        pytest.fail("Xvfb did not report a display number")
    try:
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
