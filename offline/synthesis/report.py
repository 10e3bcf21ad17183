"""What ``dance synth --report`` says about a dance: the chosen pieces, timings, metrics.

Also the baseline the benchmark compares with: random library pieces joined with the same
transitions, with no rhythm or intensity matching.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from offline import metrics
from offline.motion.body import body_frames
from offline.motion.database import MotionDatabase
from offline.motion.features import motion_features
from offline.music import MusicAnalysis
from offline.synthesis.candidates import Candidate, make_slots
from offline.synthesis.graph import build_graph
from offline.synthesis.synthesize import (
    Dance,
    closing,
    library_fps,
    music_histogram,
    render,
)


def dance_metrics(dance: Dance, music: MusicAnalysis, db: MotionDatabase) -> dict[str, float]:
    """The metrics of ``offline.metrics`` for a dance (DESIGN.md / issue 4, item 7).

    - ``beat_alignment_music_to_motion``, ``beat_alignment_motion_to_music``: sigma 50 ms,
      motion beats from the independent detector (minima of mean joint speed);
    - ``keypose_hit_f``, ``keypose_hit_precision``, ``keypose_hit_recall``: our key-poses of
      the finished dance against the music beats, +-70 ms;
    - ``foot_skating_ratio`` and ``source_foot_skating_ratio`` (the clips used, as they are);
    - ``seam_jerk_ratio``: largest jerk near a seam over the 95th percentile inside the
      source clips;
    - ``intensity_correlation``: music and motion intensity per slot (Pearson).
    """
    motion = dance.motion
    beats = np.asarray(music.beats_s)
    mb = metrics.motion_beats(motion)
    feats = motion_features(body_frames(motion))
    f, p, r = metrics.hit_f_measure(beats, feats.keyposes_s)
    used = sorted({c.clip for c in dance.chosen})
    sources = [db.clips[i].motion for i in used]
    skating_src = float(np.mean([db.clips[i].foot_skating for i in used]))
    seg_music = np.array([s.intensity for s in music.segments])
    slot_music = np.array([seg_music[s.segment] for s in dance.slots])
    fps = motion.fps
    slot_motion = []
    for s in dance.slots:
        a, b = round(s.start_s * fps), round(s.end_s * fps)
        vals = feats.instant_intensity[a : max(a + 1, b)]
        slot_motion.append(float(vals.mean()) if vals.size else 0.0)
    return {
        "beat_alignment_music_to_motion": metrics.beat_alignment(beats, mb),
        "beat_alignment_motion_to_music": metrics.beat_alignment(mb, beats),
        "keypose_hit_f": f,
        "keypose_hit_precision": p,
        "keypose_hit_recall": r,
        "foot_skating_ratio": metrics.foot_skating_ratio(motion),
        "source_foot_skating_ratio": skating_src,
        "seam_jerk_ratio": metrics.seam_jerk_ratio(motion, dance.seam_frames, sources),
        "intensity_correlation": metrics.intensity_correlation(slot_music, np.array(slot_motion)),
    }


def dance_report(dance: Dance, music: MusicAnalysis, db: MotionDatabase) -> dict[str, Any]:
    """The JSON of ``dance synth --report``: pieces per slot, scores, timings, metrics."""
    seg_hist = music_histogram(np.array([s.intensity for s in music.segments]))
    pieces = []
    for slot, cand in zip(dance.slots, dance.chosen, strict=True):
        seg = music.segments[slot.segment]
        pieces.append(
            {
                "slot": slot.index,
                "segment": slot.segment,
                "label": seg.label,
                "start_s": round(slot.start_s, 4),
                "end_s": round(slot.end_s, 4),
                "clip": db.clips[cand.clip].name,
                "clip_start_s": round(cand.start_s, 4),
                "stretch": cand.stretch,
                "half_time": cand.half_time,
                "rhythm_score": round(cand.score, 4),
                "motion_intensity": round(cand.intensity, 4),
                "music_intensity": round(seg.intensity, 4),
                "music_histogram_bin": round(float(seg_hist[slot.segment]), 4),
            }
        )
    m = dance.motion
    return {
        "music": {
            "source": music.source,
            "duration_s": round(music.duration_s, 4),
            "tempo_bpm": round(music.tempo_bpm, 3),
            "beats": int(music.beats_s.size),
            "segments": len(music.segments),
        },
        "motions": {"folder": str(db.folder), "clips": len(db.clips)},
        "dance": {
            "frames": m.n_frames,
            "fps": m.fps,
            "duration_s": round(m.duration_s, 4),
            "seams_s": [round(float(f) / m.fps, 4) for f in dance.seam_frames],
        },
        "pieces": pieces,
        "bhattacharyya_coefficient": round(dance.coefficient, 6),
        "connectivity_thresholds": {"pose": dance.relaxed[0], "move": dance.relaxed[1]},
        "timings_s": {k: round(v, 4) for k, v in dance.timings_s.items()},
        "metrics": {k: round(float(v), 4) for k, v in dance_metrics(dance, music, db).items()},
    }


def random_dance(
    music: MusicAnalysis, db: MotionDatabase, *, seed: int = 0, cache_dir: str | None = None
) -> Dance:
    """The baseline: a random piece of a random clip for each slot, at stretch 1, joined
    with the same transitions as :func:`~offline.synthesis.synthesize.synthesize` (and
    ending after the last beat the same way)."""
    rng = np.random.default_rng(seed)
    fps = library_fps(db)
    clips = [i for i, c in enumerate(db.clips) if abs(c.fps - fps) < 1e-6]
    slots = make_slots(music)
    chosen = []
    for slot in slots:
        fitting = [i for i in clips if db.clips[i].duration_s >= slot.duration_s]
        i = int(rng.choice(fitting if fitting else clips))
        room = max(0.0, db.clips[i].duration_s - slot.duration_s)
        start = float(rng.uniform(0.0, room))
        chosen.append(Candidate(slot.index, i, start, 1.0, False, 0.0, 1.0))
    graph = build_graph(db, cache_dir=cache_dir)  # for the ending's stance
    motion, seams = render(
        chosen,
        slots,
        db,
        fps=fps,
        duration_s=music.duration_s,
        snap=False,
        ending=closing(music, db, graph, chosen, slots, cache_dir=cache_dir),
    )
    return Dance(motion, slots, chosen, seams, float("nan"), (np.nan, np.nan))
