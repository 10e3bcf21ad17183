"""Figures of a music analysis: the paper's Fig. 4 (§5.2) above a time line of the piece.

Figures are drawn on a bare :class:`matplotlib.figure.Figure` with the Agg canvas, never
through ``pyplot``: no global state, no window, safe beside any other backend in use.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from offline import structure
from offline.errors import ParameterError
from offline.fileio import atomic_output, check_output_path, plot_format
from offline.motion.database import ClipAnalysis, MotionDatabase
from offline.music import MusicAnalysis

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from offline.synthesis.synthesize import Dance

_LABEL_COLOURS = (
    "#4c72b0",
    "#dd8452",
    "#55a868",
    "#c44e52",
    "#8172b3",
    "#937860",
    "#da8bc3",
    "#8c8c8c",
    "#ccb974",
    "#64b5cd",
)
"""One colour per segment label, in order of first appearance (cycled past ten)."""
_CMAP = "magma"
"""Brighter is more similar, as in the paper's Fig. 4."""
_PHRASE_COLOUR = "#00b4d8"


def _lag_mesh(bounds_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell corners of the time-lag matrix in seconds: ``x = t_i``, ``y = t_(i+l) - t_i``.

    Units are beats, not equal lengths, so one lag in units is a slightly different lag in
    seconds at each time; a quadrilateral mesh draws every cell where it belongs. Corners
    past the end of the piece (only ever around cells that are NaN) continue the beat grid
    at the median unit length.
    """
    n = bounds_s.size - 1
    period = float(np.median(np.diff(bounds_s))) if n > 0 else 1.0
    ext = np.concatenate([bounds_s, bounds_s[-1] + period * np.arange(1, n + 1)])
    i = np.arange(n + 1)[:, None]
    lag = np.arange(n + 1)[None, :]
    x = np.broadcast_to(bounds_s[:, None], (n + 1, n + 1))
    y = ext[i + lag] - ext[i]
    return x, y


def _heading(analysis: MusicAnalysis, title: str | None) -> str:
    name = title if title is not None else os.path.basename(analysis.source) or analysis.source
    labels = " ".join(s.label for s in analysis.segments) or "none"
    n_phrases = len(analysis.structure.phrases)
    facts = (
        f"{analysis.tempo_bpm:.1f} BPM, {analysis.beats_s.size} beats, "
        f"{n_phrases} repeated phrase{'' if n_phrases == 1 else 's'}, segments: {labels}"
    )
    return "\n".join([name, *textwrap.wrap(facts, width=150)])


def _build_figure(analysis: MusicAnalysis, title: str | None) -> Figure:
    st = structure.with_matrices(
        analysis.structure,
        analysis.cqt,
        analysis.beats_s,
        fps=analysis.sample_rate / analysis.hop_length,
        duration_s=analysis.duration_s,
    )
    assert st.similarity is not None and st.time_lag is not None
    assert st.time_lag_clean is not None and st.line_mask is not None
    bounds = np.asarray(st.unit_bounds_s, dtype=np.float64)
    duration = float(analysis.duration_s)

    n_rows = max(1, min(MAX_TIME_ROWS, int(np.ceil(duration / TIME_ROW_S - 1e-9))))
    fig = Figure(figsize=(16.0, 8.5 + 2.6 * (n_rows - 1)), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1 + n_rows, 4, height_ratios=[1.1 * min(n_rows, 2)] + [1.0] * n_rows)
    axes = [fig.add_subplot(grid[0, k]) for k in range(4)]
    ax_sim, ax_lag, ax_clean, ax_phr = axes
    rows = [fig.add_subplot(grid[1 + r, :]) for r in range(n_rows)]

    # -- Fig. 4 (a)-(c): one logarithmic colour scale for all three similarity pictures
    S = np.asarray(st.similarity, dtype=np.float64)
    positive = S[np.isfinite(S) & (S > 0)]
    vmin = float(positive.min()) if positive.size else 1e-3
    vmax = float(positive.max()) if positive.size else 1.0
    if vmax <= vmin:
        vmax = vmin * 10.0
    norm = LogNorm(vmin=vmin, vmax=vmax)

    mesh = ax_sim.pcolormesh(bounds, bounds, S.T, cmap=_CMAP, norm=norm, rasterized=True)
    ax_sim.set_title("(a) similarity matrix 1/D")
    ax_sim.set_xlabel("time i [s]")
    ax_sim.set_ylabel("time j [s]")

    lag_x, lag_y = _lag_mesh(bounds)
    past_end = np.isnan(np.asarray(st.time_lag, dtype=np.float64))
    T = np.ma.masked_invalid(np.asarray(st.time_lag, dtype=np.float64))
    # eroded-away cells are 0, which a log scale cannot show: draw them at its floor
    T_clean = np.ma.array(np.maximum(st.time_lag_clean, vmin), mask=past_end)
    for ax, values, name in (
        (ax_lag, T, "(b) time-lag matrix (Eq. 16)"),
        (ax_clean, T_clean, "(c) after erosion / dilation"),
    ):
        ax.pcolormesh(lag_x, lag_y, values, cmap=_CMAP, norm=norm, rasterized=True)
        ax.set_title(name)

    # -- Fig. 4 (d): the thresholded lines and the phrases read from them
    line_mask = np.ma.masked_where(~st.line_mask | past_end, st.line_mask.astype(float))
    ax_phr.set_facecolor("white")
    ax_phr.pcolormesh(lag_x, lag_y, line_mask, cmap="Greys", vmin=0.0, vmax=1.6, rasterized=True)
    n_units = bounds.size - 1
    for k, p in enumerate(st.phrases):
        cells = np.arange(p.start, min(p.stop, n_units - p.lag))
        if cells.size == 0:
            continue
        # the middle of the lag's cells: a horizontal line, as a phrase is one lag
        y = float(np.median(0.5 * (lag_y[cells, p.lag] + lag_y[cells, p.lag + 1])))
        ax_phr.hlines(
            y,
            bounds[p.start],
            bounds[min(p.stop, n_units)],
            color=_PHRASE_COLOUR,
            lw=1.6,
            label="repeated phrase" if k == 0 else "_nolegend_",
        )
    ax_phr.set_title(f"(d) repeated phrases ({len(st.phrases)})")
    if st.phrases:
        ax_phr.legend(loc="upper right", fontsize="small", framealpha=0.9)

    for ax in axes:
        ax.set_xlim(0.0, duration)
        ax.set_box_aspect(1.0)
        ax.tick_params(labelsize="small")
    for ax in (ax_lag, ax_clean, ax_phr):
        ax.set_ylim(0.0, duration)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("lag [s]")
        ax.set_facecolor("white")
    ax_sim.set_ylim(0.0, duration)
    fig.colorbar(
        mesh, ax=axes, location="right", shrink=0.8, pad=0.01, aspect=25, label="similarity (log)"
    )

    # -- time line: D(t), beats, segments and their intensity, in rows for a long piece
    D = np.asarray(analysis.onset_envelope, dtype=np.float64)
    t = np.arange(D.size) / analysis.fps
    colours: dict[str, str] = {}
    for seg in analysis.segments:
        colours.setdefault(seg.label, _LABEL_COLOURS[len(colours) % len(_LABEL_COLOURS)])
    span = duration / n_rows
    for r, ax_time in enumerate(rows):
        _time_row(ax_time, analysis, D, t, colours, r * span, (r + 1) * span, last=r == n_rows - 1)

    fig.suptitle(_heading(analysis, title), fontsize="large")
    return fig


TIME_ROW_S: float = 60.0
"""The time line of :func:`plot_music_analysis` shows at most this much per row [s] ..."""
MAX_TIME_ROWS: int = 6
"""... in at most this many rows (a longer piece gets longer rows)."""


def _time_row(
    ax_time: Axes,
    analysis: MusicAnalysis,
    D: np.ndarray,
    t: np.ndarray,
    colours: dict[str, str],
    lo: float,
    hi: float,
    *,
    last: bool,
) -> None:
    """One row of the time line, ``lo`` to ``hi`` seconds; the last row has the legend."""
    for seg in analysis.segments:
        if seg.end_s < lo or seg.start_s > hi:
            continue
        colour = colours[seg.label]
        ax_time.axvspan(seg.start_s, seg.end_s, color=colour, alpha=0.22, lw=0)
        ax_time.axvline(seg.start_s, color=colour, lw=1.0, alpha=0.8)
        if seg.duration_s >= 0.008 * (hi - lo):
            ax_time.text(
                0.5 * (max(seg.start_s, lo) + min(seg.end_s, hi)),
                0.97,
                seg.label,
                transform=ax_time.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize="large",
                fontweight="bold",
                color=colour,
            )
    ax_time.vlines(
        analysis.beats_s,
        0.0,
        1.0,
        transform=ax_time.get_xaxis_transform(),
        color="0.35",
        lw=0.5,
        alpha=0.6,
        label="beats",
    )
    ax_time.fill_between(t, 0.0, D, color="0.15", alpha=0.25, lw=0)
    ax_time.plot(t, D, color="0.1", lw=0.6, label="onset envelope D(t)")
    top = float(np.max(D)) if D.size and np.max(D) > 0 else 1.0
    ax_time.set_ylim(0.0, top * 1.15)  # headroom for the segment letters
    ax_time.set_xlim(lo, hi)
    if last:
        ax_time.set_xlabel("time [s]")
    ax_time.set_ylabel("onset envelope D(t)")

    ax_int = ax_time.twinx()
    if analysis.segments:
        edges = [analysis.segments[0].start_s, *(s.end_s for s in analysis.segments)]
        levels = [s.intensity for s in analysis.segments]
        ax_int.stairs(
            levels, edges, color="#b2182b", lw=2.0, baseline=None, label="segment intensity"
        )
        lo, hi = min(levels), max(levels)
        pad = 0.15 * (hi - lo) if hi > lo else 0.5
        ax_int.set_ylim(lo - pad, hi + 2 * pad)
    ax_int.set_ylabel("intensity (Eq. 21)", color="#b2182b")
    ax_int.tick_params(axis="y", colors="#b2182b")
    if not last:
        return
    handles, names = ax_time.get_legend_handles_labels()
    more_handles, more_names = ax_int.get_legend_handles_labels()
    ax_time.legend(
        handles + more_handles,
        names + more_names,
        loc="upper left",
        bbox_to_anchor=(0.0, -0.14),
        ncol=3,
        fontsize="small",
        frameon=False,
    )


def plot_music_analysis(
    analysis: MusicAnalysis,
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    dpi: int = 110,
) -> None:
    """Draw a music analysis as a PNG: the paper's Fig. 4 above a time line of the piece.

    Top row, four square panels with time in seconds on every axis: (a) the similarity
    matrix ``1 / D`` (log colour scale), (b) the time-lag matrix of Eq. 16 (lag in seconds
    up; blank past the end of the piece), (c) the time-lag matrix after erosion and
    dilation, (d) the thresholded lines with every repeated phrase drawn on it. Units are
    beats, which are not evenly spaced, so the matrices are drawn cell by cell on the
    unit boundaries. Bottom, full width: the onset envelope D(t), the beats as thin lines,
    the music segments as coloured spans with their labels, and the intensity of each
    segment (Eq. 21) as a step line on its own axis.

    Parameters
    ----------
    analysis : MusicAnalysis
        What :func:`offline.music.analyze_music` returned.
    path : str or path-like
        The PNG to write; its folder must exist. An existing file is replaced.
    title : str, optional
        First line of the heading; default the name of the file analysed. The second
        line always gives the tempo, the number of beats and the segment labels in order.
    dpi : int > 0
        Pixels per inch; the figure is 16 x 8.5 inches (1760 x 935 pixels at 110).

    Raises
    ------
    ParameterError
        The folder of ``path`` does not exist (checked before any drawing), ``path`` is a
        folder, or ``dpi`` is not a positive integer.

    Notes
    -----
    The PNG is written atomically: drawn into a temporary file beside ``path`` and moved
    onto it, so ``path`` is never seen half-written; on any error the temporary file is
    removed and ``path`` is left as it was. A new file gets the usual mode (0666 less the
    umask), a replaced one keeps the mode of the old.
    """
    _check_plot_args(path, dpi)
    _save(_build_figure(analysis, title), path, dpi)


def _check_plot_args(path: str | os.PathLike[str], dpi: int) -> None:
    check_output_path(path, what="plot")
    plot_format(path)
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer) or dpi <= 0:
        raise ParameterError(f"dpi must be a positive integer, got {dpi!r}")


def _save(fig: Figure, path: str | os.PathLike[str], dpi: int) -> None:
    fmt = plot_format(path)
    with atomic_output(path, what="plot") as tmp:
        fig.savefig(tmp, format=fmt, dpi=int(dpi))


def plot_motion_features(
    clip: ClipAnalysis, path: str | os.PathLike[str], *, dpi: int = 110
) -> None:
    """Draw a clip's motion features as a PNG, like the paper's Fig. 2.

    Top: the weight effort W(f) (Eq. 3) with each key-pose (Eq. 4) as a dashed line.
    Bottom: the instant intensity I(f) (Eq. 5) and, as a step line, the intensity of
    each key-pose interval (Eq. 6). Time in seconds. Written atomically, like
    :func:`plot_music_analysis`.
    """
    _check_plot_args(path, dpi)
    f = clip.features
    t = np.arange(f.weight_effort.size) / f.fps
    fig = Figure(figsize=(14.0, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_w, ax_i = fig.subplots(2, 1, sharex=True)
    ax_w.plot(t, f.weight_effort, color="#333333", lw=0.8, label="weight effort W(f)")
    for k, ks in enumerate(f.keyposes_s):
        ax_w.axvline(ks, color="#c44e52", ls="--", lw=0.9, label="key-pose" if k == 0 else None)
    ax_w.set_ylabel("W(f) [rad/s] (Eq. 3)")
    # a glitch in a capture's first frames must not flatten the rest of the curve
    for ax, y in ((ax_w, f.weight_effort), (ax_i, f.instant_intensity)):
        if y.size:
            ax.set_ylim(0, 1.15 * float(np.percentile(y, 99.5)) or 1.0)
    ax_w.legend(loc="upper right")
    ax_i.plot(t, f.instant_intensity, color="#8c8c8c", lw=0.6, label="instant intensity I(f)")
    if f.keyposes.size >= 2:
        edges = f.keyposes_s
        steps = np.append(f.interval_intensity, f.interval_intensity[-1])
        ax_i.step(
            edges,
            steps,
            where="post",
            color="#4c72b0",
            lw=2.0,
            label="intensity between key-poses (Eq. 6)",
        )
    for ks in f.keyposes_s:
        ax_i.axvline(ks, color="#c44e52", ls="--", lw=0.5)
    ax_i.set_ylabel("intensity [rad/s] (Eq. 5-6)")
    ax_i.set_xlabel("time [s]")
    ax_i.legend(loc="upper right")
    ax_i.set_xlim(0, t[-1] if t.size > 1 else 1.0)
    fig.suptitle(
        f"{clip.name}: {clip.motion.fps:g} fps, {clip.duration_s:.1f} s, "
        f"{f.keyposes.size} key-poses ({f.keypose_rate():.2f} per second)"
    )
    _save(fig, path, dpi)


def plot_dance(
    dance: Dance,
    music: MusicAnalysis,
    db: MotionDatabase,
    path: str | os.PathLike[str],
    *,
    dpi: int = 110,
) -> None:
    """The paper's Fig. 10 for a synthesized dance, as a PNG.

    Top: music rhythm (the beats) and motion rhythm (the key-poses of the finished dance)
    along time, with the seams between pieces. Bottom: the two intensity histograms of
    Eq. 25 per slot, music (red) and motion (blue), each normalised to sum 1.
    """
    from offline.motion.body import body_frames
    from offline.motion.features import motion_features
    from offline.synthesis.synthesize import music_histogram

    _check_plot_args(path, dpi)
    feats = motion_features(body_frames(dance.motion))
    fig = Figure(figsize=(14.0, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_r, ax_i = fig.subplots(2, 1, sharex=True, height_ratios=[1.0, 1.3])
    for k, b in enumerate(music.beats_s):
        ax_r.plot(
            [b, b], [0.5, 1.0], color="#64b5cd", lw=1.2, label="music beat" if k == 0 else None
        )
    for k, t in enumerate(feats.keyposes_s):
        ax_r.plot(
            [t, t], [0.0, 0.5], color="#e6b800", lw=1.6, label="motion key-pose" if k == 0 else None
        )
    for k, f in enumerate(dance.seam_frames):
        ax_r.axvline(
            f / dance.motion.fps,
            color="#555555",
            ls=":",
            lw=0.8,
            label="seam between pieces" if k == 0 else None,
        )
    ax_r.set_yticks([0.25, 0.75], ["motion", "music"])
    ax_r.set_ylim(0, 1)
    ax_r.set_title("rhythm: music beats (Eq. 19) and motion key-poses (Eq. 4)")
    ax_r.legend(loc="upper right", ncols=3)

    seg_hist = music_histogram(np.array([s.intensity for s in music.segments]))
    p = np.array([seg_hist[s.segment] for s in dance.slots])
    q = np.array([c.intensity for c in dance.chosen])
    p, q = p / p.sum(), q / q.sum()
    edges = np.array([s.start_s for s in dance.slots] + [dance.slots[-1].end_s])
    ax_i.stairs(p, edges, color="#c44e52", lw=2.0, label="music intensity (Eq. 21)")
    ax_i.stairs(q, edges, color="#4c72b0", lw=2.0, label="motion intensity of the chosen pieces")
    for s, c in zip(dance.slots, dance.chosen, strict=True):
        name = Path(db.clips[c.clip].name).stem
        ax_i.text(
            0.5 * (s.start_s + s.end_s),
            0.02 * max(p.max(), q.max()),
            name,
            rotation=90,
            ha="center",
            va="bottom",
            fontsize=7,
            color="#333333",
        )
    ax_i.set_ylabel("share of the whole (histogram)")
    ax_i.set_xlabel("time [s]")
    ax_i.set_xlim(0, music.duration_s)
    ax_i.legend(loc="upper right")
    ax_i.set_title(
        f"intensity histograms: Bhattacharyya coefficient {dance.coefficient:.3f} (Eq. 25)"
    )
    fig.suptitle(
        f"{Path(music.source).name}: {len(dance.chosen)} pieces, "
        f"{dance.motion.n_frames} frames at {dance.motion.fps:g} fps"
    )
    _save(fig, path, dpi)
