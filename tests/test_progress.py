"""offline.progress: one bar through the stages of a long job, on a terminal only."""

from __future__ import annotations

import pytest

from offline.music import ANALYSIS_STAGES, analyze_music
from tests.cli_helpers import ROOT


def test_the_bar_names_each_stage_and_fills(capsys: pytest.CaptureFixture[str]) -> None:
    from offline.progress import Stages

    with Stages("analysing demo.ogg", ANALYSIS_STAGES, enabled=True) as bar:
        analyze_music(ROOT / "assets" / "music" / "demo.ogg", progress=bar)
        shown = bar._done
    err = capsys.readouterr().err
    seen = [s for s in ANALYSIS_STAGES if f"analysing demo.ogg ({s})" in err]
    assert seen == list(ANALYSIS_STAGES)  # every stage, in order of the dict
    assert shown >= 90.0  # the last stage started: most of the bar is full


def test_no_bar_off_a_terminal(capsys: pytest.CaptureFixture[str]) -> None:
    from offline.progress import Stages

    with Stages("analysing", ANALYSIS_STAGES) as bar:  # stderr is captured: not a terminal
        bar.start("CQT")
        bar.within(0.5)
    assert capsys.readouterr().err == ""
