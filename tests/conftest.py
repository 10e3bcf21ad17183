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
