"""Synthetic songs shared by the dance tests."""

from __future__ import annotations

import numpy as np

from offline.signals import drum_pattern, phrase_piece


def drums_under_chords(pattern: str, bpm: float, seed: int, sr: int = 22050) -> np.ndarray:
    """A song of ``pattern``'s chord phrases (:func:`offline.signals.phrase_piece`) with rock
    drums under them at ``bpm``, equal parts, float32 mono at ``sr``."""
    rng = np.random.default_rng(seed)
    chords, _, _, _ = phrase_piece(pattern, bpm=bpm, sr=sr, rng=rng, drums=False)
    drums, _ = drum_pattern(bpm, chords.size / sr, sr=sr, style="rock", rng=rng)
    return (0.5 * chords + 0.5 * drums[: chords.size]).astype(np.float32)
