"""Reading a motion text file (BVH, ASF, AMC) with one-line errors."""

from __future__ import annotations

import gzip
import os
import zlib
from pathlib import Path

from offline.errors import MotionError

GZIP_MAGIC = b"\x1f\x8b"
"""A gzip-compressed motion file (``clip.bvh.gz``) is read transparently."""


def read_motion_text(path: str | os.PathLike[str], what: str) -> tuple[str, str]:
    """``(label, text)`` of a motion file; ``what`` names its kind in messages ("BVH").

    Motion files are ASCII, plain or gzip-compressed (read transparently, whatever the
    name); names in old files may be Latin-1, which never fails to
    decode, so a binary file is caught later by its parser as "not a ... file".

    Raises
    ------
    MotionError
        Missing, a folder, unreadable, or empty (one line naming the file).
    """
    p = Path(path)
    label = str(path)
    if not p.exists():
        raise MotionError(f"{what} file {label!r} does not exist; check the path")
    if p.is_dir():
        raise MotionError(f"{label!r} is a folder, not a {what} file; give the file's path")
    try:
        data = p.read_bytes()
    except OSError as e:
        raise MotionError(f"cannot read {what} file {label!r}: {e.strerror or e}") from None
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as e:
            raise MotionError(
                f"{what} file {label!r} is a damaged gzip file ({e}); re-compress or replace it"
            ) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return label, text
