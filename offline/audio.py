"""Audio input: decode a file, mix it to mono, resample it, check it is worth analysing.

Everything downstream (CQT, onsets, structure) sees one thing: a mono ``float32`` signal
at full scale 1.0 (a full-scale integer sample decodes to +-1.0; nothing is
peak-normalised) and its sample rate. Decoding is libsndfile's, through soundfile, so
WAV, FLAC, OGG Vorbis and MP3 all work. Each bad file gets a one-line
:class:`~offline.errors.AudioError` that names it; no soundfile exception escapes.

libsndfile lets two kinds of damage pass without an error, so this module checks
for them itself:

- a truncated Ogg file opens, announces as many frames as its last complete page
  holds (often 0), and decodes only those frames. The Ogg page structure is walked
  (:func:`_ogg_damage`): every stream must end with an end-of-stream page that fits in the file.
- a truncated WAV file decodes only the bytes that are there. The ``data`` chunk size in
  the RIFF header is compared with the bytes that follow it (:func:`_wav_damage`).

Every format: the frames decoded are compared with the frames the header announced.
"""

from __future__ import annotations

import math
import os
import struct
from typing import BinaryIO

import numpy as np
import soundfile as sf

from offline.dsp import resample_poly
from offline.errors import AudioError, ParameterError

__all__ = [
    "ANALYSIS_SR",
    "MAX_SR",
    "MIN_DURATION_S",
    "MIN_SR",
    "SILENCE_RMS",
    "check_analysable",
    "load_audio",
    "resample",
    "to_mono",
]

ANALYSIS_SR: int = 22050
"""Default analysis sample rate [Hz]."""

MIN_DURATION_S: float = 2.0
"""Shortest audio worth analysing [seconds]."""

SILENCE_RMS: float = 1e-4
"""Below this RMS (full scale = 1.0) a signal counts as silent (-80 dBFS)."""

MIN_SR: int = 8000
"""Lowest sample rate of a file that load_audio accepts [Hz]."""

MAX_SR: int = 192000
"""Highest sample rate of a file that load_audio accepts [Hz]."""

_BLOCK_FRAMES = 2**13
"""Frames decoded per read (0.19 s at 44100 Hz).

A decode error loses the block it happens in, so this is also how closely [frames] the
message locates it. The size hardly matters for speed: a 3-minute stereo WAV loads in
about 0.2 s with blocks of 2**13 or 2**18 frames.
"""

_MP3_SLACK_FRAMES = 2 * 1152
"""Shortfall [frames] allowed for MP3 (two MPEG-1 layer III frames) besides 1 % of the length.

Without a Xing/LAME header libsndfile estimates an MP3's length from its size and bit rate.
"""

_UNKNOWN_FRAMES = 2**62
"""At or above this, libsndfile does not know the length (it reports SF_COUNT_MAX)."""

_FIX = "re-export or re-download it"
"""What to do about a damaged file."""


def load_audio(
    path: str | os.PathLike[str], *, sr: int | None = ANALYSIS_SR
) -> tuple[np.ndarray, int]:
    """Decode an audio file to a mono signal at the analysis sample rate.

    Parameters
    ----------
    path : str or os.PathLike
        Any file soundfile decodes: WAV, FLAC, OGG Vorbis, MP3 (and the other formats
        of ``soundfile.available_formats()``), at 8000-192000 Hz, with any number of
        channels and integer or float samples.
    sr : int > 0 or None [Hz]
        Sample rate of the result. The file is resampled with
        :func:`offline.dsp.resample_poly` (:func:`resample`). ``None`` keeps the file's rate.

    Returns
    -------
    y : np.ndarray [shape=(n_samples,), dtype=float32]
        Mean of the channels, full scale 1.0 (not peak-normalised).
    sr : int > 0 [Hz]
        Sample rate of ``y``.

    Raises
    ------
    AudioError
        The file is missing, a directory, empty, not audio, truncated or corrupt, holds
        NaN or infinite samples, holds no samples, or has a sample rate outside
        8000-192000 Hz. The message is one line and names the file.
    ParameterError
        ``sr`` is not a positive integer.

    Examples
    --------
    A 3 s stereo WAV at 44100 Hz loads as ``y.shape == (66150,)``, ``sr == 22050``.
    """
    if sr is not None and (isinstance(sr, bool) or not isinstance(sr, int) or sr <= 0):
        raise ParameterError(f"sr={sr!r} must be a positive integer [Hz] or None")
    name = _quote(path)
    _check_file(path, name)
    try:
        audio = sf.SoundFile(path)
    except (RuntimeError, OSError, TypeError, ValueError) as e:
        reason = _reason(e).removeprefix(f"Error opening {os.fspath(path)!r}: ")
        if "malformed" in reason:  # libsndfile knows the format but cannot parse the file
            raise AudioError(
                f"{name} is truncated or corrupt: libsndfile cannot open it ({reason}); {_FIX}"
            ) from None
        raise AudioError(
            f"{name} is not an audio file soundfile can decode ({reason}); "
            "use WAV, FLAC, OGG or MP3"
        ) from None
    with audio:
        native_sr = int(audio.samplerate)
        if not MIN_SR <= native_sr <= MAX_SR:
            raise AudioError(
                f"{name} has a sample rate of {native_sr} Hz; supported: {MIN_SR}-{MAX_SR} Hz"
            )
        damage = _container_damage(path, audio.format)
        if damage is not None:
            raise AudioError(
                f"{name} is truncated or corrupt: decoding stopped at "
                f"{_seconds(audio.frames, native_sr)} ({damage}); {_FIX}"
            )
        y = _read_mono(audio, name)
    if y.size == 0:
        raise AudioError(f"{name} holds no samples; use a file with audio in it")
    if sr is None or sr == native_sr:
        return y, native_sr
    return resample(y, native_sr, sr), sr


def to_mono(y: np.ndarray) -> np.ndarray:
    """Mix a signal down to one channel: the mean of its channels.

    Parameters
    ----------
    y : np.ndarray [shape=(n,) or (n, channels)]
        Samples, frames first (soundfile's layout). A 1-D signal is already mono.

    Returns
    -------
    y_mono : np.ndarray [shape=(n,), dtype=float32]
        A new array; ``y`` is not modified.

    Raises
    ------
    ParameterError
        ``y`` has neither 1 nor 2 dimensions, or no channels.
    """
    y = np.asarray(y)
    if y.ndim == 1:
        return y.astype(np.float32)  # astype copies
    if y.ndim != 2 or y.shape[1] == 0:
        raise ParameterError(f"y.shape={y.shape} must be (n,) or (n, channels) with channels >= 1")
    # Sum in float64 so that many channels of float32 lose nothing, then store float32.
    return y.mean(axis=1, dtype=np.float64).astype(np.float32)


def resample(y: np.ndarray, sr_in: int, sr_out: int) -> np.ndarray:
    """Change the sample rate of a mono signal by rational polyphase filtering.

    With ``g = gcd(sr_in, sr_out)`` this is ``resample_poly(y, sr_out // g, sr_in // g)``
    (:func:`offline.dsp.resample_poly`):
    44100 -> 22050 Hz is up 1, down 2; 48000 -> 22050 Hz is up 147, down 320. Its
    anti-aliasing filter (Kaiser window, beta 5) keeps amplitude within 1 % below
    0.9 x the lower Nyquist frequency.

    Parameters
    ----------
    y : np.ndarray [shape=(n,)]
        Mono signal at ``sr_in``.
    sr_in : int > 0 [Hz]
        Sample rate of ``y``.
    sr_out : int > 0 [Hz]
        Sample rate of the result.

    Returns
    -------
    y_out : np.ndarray [shape=(ceil(n * sr_out / sr_in),), dtype=float32]
        A new array, also when ``sr_in == sr_out``.

    Raises
    ------
    ParameterError
        ``y`` is not 1-D, or a sample rate is not a positive integer.
    """
    for label, rate in (("sr_in", sr_in), ("sr_out", sr_out)):
        if isinstance(rate, bool) or not isinstance(rate, int | np.integer) or rate <= 0:
            raise ParameterError(f"{label}={rate!r} must be a positive integer [Hz]")
    y = np.asarray(y)
    if y.ndim != 1:
        raise ParameterError(f"y.shape={y.shape} must be (n,); mix it with to_mono first")
    if sr_in == sr_out or y.size == 0:
        return y.astype(np.float32)  # astype copies
    g = math.gcd(int(sr_in), int(sr_out))
    return resample_poly(y, int(sr_out) // g, int(sr_in) // g, dtype=np.float32)


def check_analysable(
    y: np.ndarray, sr: int, *, what: str = "audio", min_duration_s: float = MIN_DURATION_S
) -> None:
    """Raise unless a signal is long and loud enough to analyse.

    Parameters
    ----------
    y : np.ndarray [shape=(n,)]
        Mono signal, full scale 1.0 (as :func:`load_audio` returns it).
    sr : int > 0 [Hz]
        Sample rate of ``y``.
    what : str
        How the message names the signal, e.g. the quoted file name ``"'song.wav'"``.
    min_duration_s : float >= 0 [seconds]
        Shortest signal accepted.

    Raises
    ------
    AudioError
        ``y`` is shorter than ``min_duration_s`` (the message gives both durations), holds
        NaN or infinite samples, or is silent: its RMS is below :data:`SILENCE_RMS`.
    ParameterError
        ``sr`` or ``min_duration_s`` is out of range, or ``y`` is not 1-D.
    """
    if isinstance(sr, bool) or not isinstance(sr, int | np.integer) or sr <= 0:
        raise ParameterError(f"sr={sr!r} must be a positive integer [Hz]")
    if not min_duration_s >= 0:
        raise ParameterError(f"min_duration_s={min_duration_s!r} must be >= 0 [seconds]")
    y = np.asarray(y)
    if y.ndim != 1:
        raise ParameterError(f"y.shape={y.shape} must be (n,); mix it with to_mono first")
    duration_s = y.size / sr  # [samples] / [samples / sec] = [sec]
    if duration_s < min_duration_s:
        raise AudioError(
            f"{what} is too short to analyse: {duration_s:.2f} s, need at least "
            f"{min_duration_s:g} s; use a longer recording"
        )
    if not np.isfinite(y).all():
        raise AudioError(f"{what} contains NaN or infinite samples")
    rms = float(np.sqrt(np.mean(np.square(y, dtype=np.float64))))
    if rms < SILENCE_RMS:
        raise AudioError(
            f"{what} is silent: RMS {rms:.1e} is below {SILENCE_RMS:g} (full scale 1.0); "
            "check the recording level or the file"
        )


# --- helpers -------------------------------------------------------------------------


def _quote(path: str | os.PathLike[str]) -> str:
    """The file name as messages print it: quoted, with any newline escaped (one line)."""
    return repr(os.fsdecode(path))


def _reason(e: BaseException) -> str:
    """An exception's message on one line, for the parentheses of an AudioError."""
    text = " ".join(str(e).split()) or type(e).__name__
    # libsndfile says this of any file that exists but holds no stream it can sync to.
    if "does not exist or is not a regular file" in text:
        return "libsndfile found no audio stream in it"
    return text.removeprefix("Error : ").rstrip(".")


def _seconds(frames: int, sr: int) -> str:
    return f"{frames / sr:.1f} s"


def _check_file(path: str | os.PathLike[str], name: str) -> None:
    """Raise AudioError unless ``path`` is a readable, non-empty regular file."""
    try:
        if os.path.isdir(path):
            raise AudioError(f"{name} is a directory, not an audio file")
        size = os.path.getsize(path)
        with open(path, "rb"):
            pass
    except FileNotFoundError:
        raise AudioError(f"cannot read {name}: no such file") from None
    except PermissionError:
        raise AudioError(f"cannot read {name}: permission denied") from None
    except (OSError, TypeError, ValueError) as e:
        raise AudioError(f"cannot read {name}: {_reason(e)}") from None
    if size == 0:
        raise AudioError(f"{name} is empty (0 bytes); use a file with audio in it")


def _read_mono(audio: sf.SoundFile, name: str) -> np.ndarray:
    """Decode an open file block by block to mono float32, locating any decode error."""
    announced = int(audio.frames)
    sr = int(audio.samplerate)
    # soundfile seeks to the new position after every read. libsndfile seeks in an MP3 by
    # mpg123's Xing table of contents, which can be off by hundreds of samples in VBR files,
    # so reading an MP3 in blocks drops or repeats audio at block edges: decode it in one
    # read (mpg123 reports damage as a short read, not an error, so nothing is lost).
    block_frames = -1 if audio.format == "MP3" else _BLOCK_FRAMES
    blocks: list[np.ndarray] = []
    # the announced length, filled in place: a list of blocks and then their concatenation
    # would hold the signal twice (a 30-minute file: 320 MB more)
    whole = np.empty(announced, np.float32) if 0 < announced < _UNKNOWN_FRAMES else None
    n_read = 0
    while True:
        try:
            block = audio.read(block_frames, dtype="float32", always_2d=True)
        except (RuntimeError, OSError, TypeError, ValueError, MemoryError) as e:
            raise AudioError(
                f"{name} is truncated or corrupt: decoding stopped at "
                f"{_seconds(n_read, sr)} ({_reason(e)}); {_FIX}"
            ) from None
        if block.shape[0] == 0:
            break
        if not np.isfinite(block).all():
            raise AudioError(f"{name} contains NaN or infinite samples; {_FIX} with finite ones")
        mono = to_mono(block)
        if whole is not None and n_read + mono.size <= whole.size:
            whole[n_read : n_read + mono.size] = mono
        else:
            if whole is not None:  # more than announced: keep what came, as blocks
                blocks.append(whole[:n_read].copy())
                whole = None
            blocks.append(mono)
        n_read += block.shape[0]
    if 0 < announced < _UNKNOWN_FRAMES:
        slack = 0
        if audio.format == "MP3":
            slack = max(_MP3_SLACK_FRAMES, announced // 100)
        if n_read < announced - slack:
            raise AudioError(
                f"{name} is truncated or corrupt: decoding stopped at {_seconds(n_read, sr)} "
                f"of the {_seconds(announced, sr)} its header announces; {_FIX}"
            )
    if whole is not None:
        return whole[:n_read]
    if not blocks:
        return np.zeros(0, np.float32)
    return np.concatenate(blocks)


def _container_damage(path: str | os.PathLike[str], container: str) -> str | None:
    """What is wrong with the container structure that libsndfile lets pass, or None."""
    try:
        with open(path, "rb") as f:
            if container == "OGG":
                return _ogg_damage(f, os.fstat(f.fileno()).st_size)
            if container == "WAV":
                return _wav_damage(f, os.fstat(f.fileno()).st_size)
    except OSError as e:
        return _reason(e)
    return None


def _ogg_damage(f: BinaryIO, size: int) -> str | None:
    """Walk the pages of an Ogg file; say where it is cut short or broken, or None.

    A page is a 27-byte header (``OggS``, version, flags, granule position, serial
    number, sequence number, CRC, segment count), a segment table and a body the size
    of the sum of the table (RFC 3533, section 6). Each logical stream starts with a
    page flagged beginning-of-stream (0x02) and ends with one flagged end-of-stream
    (0x04). Page CRCs are not checked.
    """
    open_streams: set[int] = set()
    pos = 0
    while pos < size:
        f.seek(pos)
        header = f.read(27)
        if len(header) < 27 or header[:4] != b"OggS":
            what = "is cut short" if header[:4] == b"OggS"[: len(header)] else "is not an Ogg page"
            return f"data at byte {pos} of {size} {what}"
        flags, serial, n_segments = header[5], struct.unpack_from("<I", header, 14)[0], header[26]
        table = f.read(n_segments)
        end = pos + 27 + n_segments + sum(table)
        if len(table) < n_segments or end > size:
            return f"the Ogg page at byte {pos} ends past the end of the file ({size} bytes)"
        if flags & 0x02:
            open_streams.add(serial)
        if flags & 0x04:
            open_streams.discard(serial)
        pos = end
    if open_streams:
        return "the file ends without an Ogg end-of-stream page"
    return None


def _wav_damage(f: BinaryIO, size: int) -> str | None:
    """Compare the RIFF ``data`` chunk size with the bytes present; say what is missing, or None.

    A size of 0 or 0xFFFFFFFF (written by recorders that never finished the header) is
    not an announcement and passes. RF64 and WAVEX-in-RF64 are not checked.
    """
    head = f.read(12)
    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        return None
    pos = 12
    byte_rate = 0
    while pos + 8 <= size:
        f.seek(pos)
        chunk_id, chunk_size = struct.unpack("<4sI", f.read(8))
        if chunk_id == b"fmt ":
            fmt = f.read(16)
            if len(fmt) == 16:
                byte_rate = struct.unpack_from("<I", fmt, 8)[0]
        elif chunk_id == b"data":
            available = size - pos - 8
            if chunk_size in (0, 0xFFFFFFFF) or chunk_size <= available:
                return None
            announced = f"{chunk_size / byte_rate:.1f} s" if byte_rate else f"{chunk_size} bytes"
            return (
                f"its data chunk announces {announced} but holds {available} of {chunk_size} bytes"
            )
        pos += 8 + chunk_size + (chunk_size & 1)
    return None
