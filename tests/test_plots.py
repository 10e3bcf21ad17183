"""The analysis figure (offline.plots): a real PNG of a real analysis, written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.image import imread

from offline import plots
from offline.errors import ParameterError
from offline.music import MusicAnalysis, analyze_signal
from offline.plots import plot_music_analysis
from offline.signals import phrase_piece

SR = 22050


@pytest.fixture(scope="module")
def analysis() -> MusicAnalysis:
    """The whole analysis of a 32 s piece A B A B at 120 BPM, computed once."""
    y, _beats_s, _bounds_s, _labels = phrase_piece("ABAB", bpm=120, rng=np.random.default_rng(0))
    return analyze_signal(y, sr=SR)


@pytest.fixture(scope="module")
def png(analysis: MusicAnalysis, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The figure of that analysis, drawn once."""
    path = tmp_path_factory.mktemp("plot") / "analysis.png"
    plot_music_analysis(analysis, path)
    return path


def test_writes_a_png_of_sensible_size(png: Path) -> None:
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(png)
    height, width = image.shape[:2]
    assert width >= 1000
    assert 0.4 * width <= height <= width  # one landscape figure, not a strip
    assert image.ndim == 3 and image.shape[2] in (3, 4)


def test_leaves_only_the_png_and_gives_it_ordinary_permissions(png: Path) -> None:
    assert os.listdir(png.parent) == [png.name]  # no temporary file left behind
    umask = os.umask(0)
    os.umask(umask)
    assert png.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0600


def test_figure_is_not_blank_in_either_row(png: Path) -> None:
    rgb = imread(png)[..., :3]
    height, width = rgb.shape[:2]
    assert rgb.std() > 0.15
    # the similarity matrix (top left) is a full coloured picture
    assert rgb[: height // 2, : width // 4].std() > 0.2
    # the time line (bottom) holds coloured segment spans and the envelope
    bottom = rgb[height // 2 :]
    assert bottom.std() > 0.1
    saturation = bottom.max(axis=-1) - bottom.min(axis=-1)
    assert (saturation > 0.05).mean() > 0.3


def test_heading_names_tempo_beats_and_labels(analysis: MusicAnalysis) -> None:
    assert [s.label for s in analysis.segments] == ["A", "B", "A", "B"]
    heading = plots._heading(analysis, "my piece")
    assert heading.splitlines()[0] == "my piece"
    assert "120.0 BPM" in heading
    assert f"{analysis.beats_s.size} beats" in heading
    assert "A B A B" in heading


def test_replaces_an_existing_file(analysis: MusicAnalysis, tmp_path: Path) -> None:
    target = tmp_path / "old.png"
    target.write_bytes(b"not a png")
    plot_music_analysis(analysis, target, dpi=60)
    assert imread(target).shape[1] == 16 * 60
    assert os.listdir(tmp_path) == ["old.png"]


def test_missing_folder_raises_before_drawing(
    analysis: MusicAnalysis, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def must_not_draw(*args: object, **kwargs: object) -> None:
        raise AssertionError("drew the figure before checking the folder")

    monkeypatch.setattr(plots, "_build_figure", must_not_draw)
    target = tmp_path / "missing" / "plot.png"
    with pytest.raises(ParameterError, match="does not exist; create it first") as info:
        plot_music_analysis(analysis, target)
    message = str(info.value)
    assert str(target) in message and "\n" not in message
    assert not target.parent.exists()
    assert os.listdir(tmp_path) == []


def test_failure_while_rendering_leaves_no_file(
    analysis: MusicAnalysis, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []

    def broken_print_png(self: FigureCanvasAgg, *args: object, **kwargs: object) -> None:
        calls.append(args)
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(FigureCanvasAgg, "print_png", broken_print_png)
    with pytest.raises(RuntimeError, match="disk on fire"):
        plot_music_analysis(analysis, tmp_path / "plot.png")
    assert calls, "the PNG was not rendered through FigureCanvasAgg.print_png"
    assert os.listdir(tmp_path) == []


def test_failure_while_rendering_keeps_the_old_file(
    analysis: MusicAnalysis, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "plot.png"
    target.write_bytes(b"the old figure")

    def broken_print_png(self: FigureCanvasAgg, *args: object, **kwargs: object) -> None:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(FigureCanvasAgg, "print_png", broken_print_png)
    with pytest.raises(RuntimeError):
        plot_music_analysis(analysis, target)
    assert target.read_bytes() == b"the old figure"
    assert os.listdir(tmp_path) == ["plot.png"]


@pytest.mark.parametrize("dpi", [0, -5, 1.5, True])
def test_rejects_a_bad_dpi(analysis: MusicAnalysis, tmp_path: Path, dpi: object) -> None:
    with pytest.raises(ParameterError, match="dpi"):
        plot_music_analysis(analysis, tmp_path / "plot.png", dpi=dpi)  # type: ignore[arg-type]
    assert os.listdir(tmp_path) == []


def test_a_long_piece_gets_its_time_line_in_rows(tmp_path: Path) -> None:
    """Three minutes in one 16-inch strip were an unreadable band: one row per minute."""
    from offline.signals import drum_pattern

    rng = np.random.default_rng(3)
    y, _ = drum_pattern(120.0, 150.0, sr=22050, style="rock", rng=rng)
    long = analyze_signal(y.astype(np.float32), sr=22050)
    fig = plots._build_figure(long, None)
    rows = [ax for ax in fig.axes if ax.get_ylabel() == "onset envelope D(t)"]
    assert len(rows) == 3
    spans = sorted(ax.get_xlim() for ax in rows)
    assert spans[0][0] == 0.0 and spans[-1][1] == pytest.approx(long.duration_s)
    assert all(hi - lo <= plots.TIME_ROW_S + 1e-6 for lo, hi in spans)
    for fmt in ("pdf", "svg"):
        plot_music_analysis(long, tmp_path / f"a.{fmt}")
    assert (tmp_path / "a.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (tmp_path / "a.svg").read_bytes()[:500]
    with pytest.raises(ParameterError, match="the format follows the name"):
        plot_music_analysis(long, tmp_path / "a.jpg")
