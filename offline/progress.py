"""Progress of a long piece of work, as one tqdm bar through named stages.

``dance analyze`` of a 30-minute file takes a minute or more and ``dance synth`` longer;
both used to be silent all the way. A :class:`Stages` bar shows the stage running and how
far the whole is, on standard error and only on a terminal (a pipe or a test sees nothing).
The library functions take it as an optional argument and call :meth:`Stages.start` and
:meth:`Stages.within`; with ``None`` they do nothing extra.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping

BAR_FORMAT = "{desc} {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]"


class Stages:
    """One bar for work in stages whose shares of the time are known roughly.

    Parameters
    ----------
    desc : str
        What the bar is for ("analysing song.ogg").
    weights : mapping of stage name -> float > 0
        Stages in order, with their rough share of the time (any scale).
    enabled : bool or None
        Show the bar; ``None``: only when standard error is a terminal.
    """

    def __init__(self, desc: str, weights: Mapping[str, float], *, enabled: bool | None = None):
        from tqdm import tqdm

        total = float(sum(weights.values()))
        self._starts: dict[str, float] = {}
        self._weights: dict[str, float] = {}
        at = 0.0
        for name, w in weights.items():
            self._starts[name] = 100.0 * at / total
            self._weights[name] = 100.0 * w / total
            at += w
        show = sys.stderr.isatty() if enabled is None else enabled
        self._bar = tqdm(
            total=100.0,
            desc=desc,
            bar_format=BAR_FORMAT,
            disable=not show,
            leave=False,
            file=sys.stderr,
        )
        self._stage: str | None = None
        self._desc = desc
        self._done = 0.0

    def start(self, name: str) -> None:
        """Stage ``name`` begins (the stages before it are done)."""
        self._stage = name
        self._bar.set_description_str(f"{self._desc} ({name})", refresh=True)
        self._to(self._starts.get(name, self._done))

    def within(self, fraction: float) -> None:
        """The running stage is ``fraction`` (0 to 1) done."""
        if self._stage is None:
            return
        f = min(1.0, max(0.0, float(fraction)))
        self._to(self._starts.get(self._stage, 0.0) + f * self._weights.get(self._stage, 0.0))

    def _to(self, percent: float) -> None:
        if percent > self._done:
            self._bar.update(percent - self._done)
            self._done = percent

    def close(self) -> None:
        """Remove the bar (the work is done, or failed)."""
        self._bar.close()

    def __enter__(self) -> Stages:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
