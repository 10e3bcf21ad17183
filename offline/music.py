"""The whole music analysis of the paper's §5: ``analyze_music(path) -> MusicAnalysis``.

audio (:mod:`offline.audio`) -> CQT (:mod:`offline.cqt`, Eq. 7-10) -> onsets, tempo and
beats (:mod:`offline.rhythm`, Eq. 17-19) -> repeated phrases and segments
(:mod:`offline.structure`, Eq. 11-16) -> intensity per segment
(:mod:`offline.intensity`, Eq. 20-21).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from offline import audio, cqt, intensity, rhythm, structure
from offline.errors import AudioError, DanceError, ParameterError
from offline.progress import Stages


@dataclass(frozen=True)
class MusicSegment:
    """One music segment: a stretch of the piece and the repeated phrase it belongs to.

    Attributes
    ----------
    start_s, end_s : float [s]
    label : str
        Segments with one label repeat one phrase (A, B, A, ...).
    intensity : float
        F_I^Music of Eq. 21 [log10 units].
    """

    start_s: float
    end_s: float
    label: str
    intensity: float

    @property
    def duration_s(self) -> float:
        """Length of the segment [s]."""
        return self.end_s - self.start_s


@dataclass(frozen=True)
class MusicAnalysis:
    """Everything §5 extracts from a piece of music.

    Attributes
    ----------
    sample_rate : int [Hz]
        Analysis rate (the file is resampled to it).
    hop_length : int [samples]
        CQT hop; ``fps = sample_rate / hop_length`` frames per second.
    duration_s : float [s]
    cqt : np.ndarray [shape=(T, 37)], float32
        X(t, k), C3..C6 magnitudes.
    onset_envelope : np.ndarray [shape=(T,)], float32
        D(t) as the tracker saw it (tonal Eq. 17-18 plus percussive flux).
    tempo_bpm : float [beats / min]
    beats_s : np.ndarray [shape=(n_beats,)] [s]
    segments : list of MusicSegment
        Cover the piece from 0 to ``duration_s`` without gaps.
    structure : offline.structure.Structure
        The matrices of Fig. 4 and the repeated phrases.
    timings_s : dict of str -> float [s]
        Wall time per stage.
    source : str
        Path of the file analysed, or ``"<array>"``.
    beat_confidence : float in [0, 1]
        How beat-like the audio is (:func:`offline.rhythm.beat_confidence`); below
        :data:`offline.rhythm.BEAT_CONFIDENCE_MIN` the beats are not to be danced to.
    """

    sample_rate: int
    hop_length: int
    duration_s: float
    cqt: np.ndarray
    onset_envelope: np.ndarray
    tempo_bpm: float
    beats_s: np.ndarray
    segments: list[MusicSegment]
    structure: structure.Structure
    timings_s: dict[str, float] = field(default_factory=dict)
    source: str = "<array>"
    beat_confidence: float = 1.0

    @property
    def has_beat(self) -> bool:
        """Whether there is a steady beat to dance to (``beat_confidence`` at least
        :data:`offline.rhythm.BEAT_CONFIDENCE_MIN`)."""
        return self.beat_confidence >= rhythm.BEAT_CONFIDENCE_MIN

    @property
    def fps(self) -> float:
        """CQT frames per second."""
        return self.sample_rate / self.hop_length

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (DESIGN.md §5): snake_case keys with units in the name."""
        bounds = self.structure.unit_bounds_s
        return {
            "source": self.source,
            "duration_s": round(self.duration_s, 4),
            "sample_rate": self.sample_rate,
            "hop_length": self.hop_length,
            "tempo_bpm": round(self.tempo_bpm, 3),
            "beat_confidence": round(self.beat_confidence, 4),
            "beats_s": [round(float(b), 4) for b in self.beats_s],
            "segments": [
                {
                    "start_s": round(s.start_s, 4),
                    "end_s": round(s.end_s, 4),
                    "label": s.label,
                    "intensity": round(s.intensity, 4),
                }
                for s in self.segments
            ],
            "sections": [
                {"start_s": round(a, 4), "end_s": round(b, 4), "label": lab}
                for a, b, lab in self.structure.sections
            ],
            "repeated_phrases": [
                {
                    "start_s": round(float(bounds[p.start]), 4),
                    "end_s": round(float(bounds[min(p.stop, bounds.size - 1)]), 4),
                    "repeat_start_s": round(
                        float(bounds[min(p.start + p.lag, bounds.size - 1)]), 4
                    ),
                }
                for p in self.structure.phrases
            ],
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
        }


ANALYSIS_STAGES: dict[str, float] = {
    "decode": 6.0,
    "CQT": 55.0,
    "rhythm": 12.0,
    "structure": 22.0,
    "intensity": 5.0,
}
"""Stages of the analysis and their rough shares of its time (a progress bar's)."""


def analyze_signal(
    y: np.ndarray,
    *,
    sr: int,
    source: str = "<array>",
    timings: dict[str, float] | None = None,
    progress: Stages | None = None,
    keep_matrices: bool = False,
) -> MusicAnalysis:
    """Analyse a mono signal already at the analysis rate (see :func:`analyze_music`).

    ``progress`` (:class:`offline.progress.Stages` over :data:`ANALYSIS_STAGES`) is told
    each stage as it starts, and how far the CQT is. ``keep_matrices`` keeps the
    structure's (U, U) matrices in ``structure`` (see
    :func:`offline.structure.analyze_structure`); without them a long piece is analysed
    in far less memory, and a plot computes them again.

    Raises
    ------
    AudioError
        Too short, silent, or without any onset to find a beat in.
    """
    timings = {} if timings is None else dict(timings)
    audio.check_analysable(y, sr, what=source)
    hop = cqt.hop_length_for(sr)
    fps = sr / hop
    duration_s = y.shape[0] / sr

    t0 = time.perf_counter()
    if progress is not None:
        progress.start("CQT")
    kernels = cqt.cqt_kernels(sr)
    X = cqt.cqt(
        y,
        sr=sr,
        hop_length=hop,
        kernels=kernels,
        on_progress=None if progress is None else progress.within,
    )
    t1 = time.perf_counter()
    timings["cqt"] = t1 - t0

    if progress is not None:
        progress.start("rhythm")
    perc = rhythm.percussive_flux(y, sr=sr, hop_length=hop)
    tonal = rhythm.tonal_onset(X)
    D = rhythm.onset_envelope(X, perc, tonal=tonal)
    onsets = rhythm.has_onsets(float(np.mean(tonal)), float(np.mean(perc)))
    try:
        tempo_bpm, beats_s = rhythm.track_beats(D, fps=fps)
    except ParameterError as e:
        raise AudioError(f"{source}: no beat found ({e}); is it music with a pulse?") from None
    t2 = time.perf_counter()
    timings["rhythm"] = t2 - t1

    if progress is not None:
        progress.start("structure")
    st = structure.analyze_structure(
        X, beats_s, fps=fps, duration_s=duration_s, keep_matrices=keep_matrices
    )
    t3 = time.perf_counter()
    if progress is not None:
        progress.start("intensity")
    timings["structure"] = t3 - t2

    spans = [(a, b) for a, b, _ in st.segments]
    values = intensity.intensities(X, spans, fps=fps, freqs_hz=kernels.freqs_hz)
    segments = [
        MusicSegment(a, b, label, float(v))
        for (a, b, label), v in zip(st.segments, values, strict=True)
    ]
    timings["intensity"] = time.perf_counter() - t3
    return MusicAnalysis(
        sample_rate=sr,
        hop_length=hop,
        duration_s=duration_s,
        cqt=X,
        onset_envelope=D,
        tempo_bpm=float(tempo_bpm),
        beats_s=beats_s,
        segments=segments,
        structure=st,
        timings_s=timings,
        source=source,
        beat_confidence=rhythm.beat_confidence(D, fps) if onsets else 0.0,
    )


def analyze_music(
    path: str | os.PathLike[str],
    *,
    sr: int = audio.ANALYSIS_SR,
    progress: Stages | None = None,
) -> MusicAnalysis:
    """Decode a file and run the paper's whole music analysis (§5) on it.

    Parameters
    ----------
    path : str or path-like
        WAV, FLAC, OGG or MP3; any rate from 8 to 192 kHz, any number of channels.
    sr : int [Hz]
        Analysis rate; the file is mixed to mono and resampled to it.

    Returns
    -------
    MusicAnalysis

    Raises
    ------
    DanceError
        (an :class:`~offline.errors.AudioError`) for a missing, unreadable, empty,
        corrupt, too short or silent file, with a one-line message naming it.
    """
    t0 = time.perf_counter()
    if progress is not None:
        progress.start("decode")
    y, sr = audio.load_audio(path, sr=sr)
    timings = {"decode": time.perf_counter() - t0}
    name = os.fspath(path)
    try:
        return analyze_signal(y, sr=sr, source=name, timings=timings, progress=progress)
    except DanceError:
        raise
    except (ValueError, FloatingPointError) as e:  # pragma: no cover - a bug, reported as such
        raise RuntimeError(f"analysis of {name!r} failed: {e}") from e
