"""One family of exceptions for bad input.

Every message names what is wrong and what to do about it, in one line, so the CLI can
print it as it is and exit with code 2 (``realtime_dance.cli``). Code never uses ``assert``
to check input.
"""

from __future__ import annotations


class DanceError(Exception):
    """Base class: bad input or usage that the user can fix. The CLI exits with code 2."""


class AudioError(DanceError):
    """An audio file that is missing, unreadable, empty, too short, silent or corrupt."""


class ParameterError(DanceError):
    """A parameter outside its valid range (the message names it, its value and the rule)."""


class MotionError(DanceError):
    """A motion file or skeleton that cannot be read or mapped onto the body model."""


class OutputError(DanceError):
    """An output that the operating system would not let us write (a full disk, no
    permission, a folder in the way); nothing was written under its name."""
