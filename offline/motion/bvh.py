"""BVH (Biovision Hierarchy) files: read any of them, write our own.

Units and axes
--------------
Everything in memory is in **metres**, in the file's own axes (y up for BVH, as the CMU
data, Blender and most tools use it). BVH has **no units field**: a file's numbers are
in whatever unit its exporter used. :func:`read_bvh` therefore takes ``units`` and, by
default, guesses it from the size of the rest skeleton (see :data:`AUTO_METRES`).
:func:`write_bvh` always writes metres, y up; that is stated here and by the command
line, not in the file. (Blender 3.4's importer, ``io_anim_bvh/import_bvh.py``, insists
that the first non-blank line is ``HIERARCHY`` and reads every line after ``Frame Time:``
as a frame, so a comment line is safe in only one place, between the hierarchy and
``MOTION``; other readers are less forgiving. We write none.) Import our files into
Blender with ``global_scale=1.0, axis_up='Y', axis_forward='-Z'``.

Conventions (shared with :mod:`offline.motion.skeleton`)
--------------------------------------------------------
- A joint's rotation channels, read left to right, compose as ``R = R1 R2 R3`` on column
  vectors: ``Zrotation Xrotation Yrotation`` is ``R = Rz Rx Ry``, scipy's intrinsic
  ``"ZXY"``. Any order, and 0-3 rotation channels, are accepted; missing axes are 0.
- Position channels (on any joint) *replace* the joint's OFFSET for that frame; an axis
  with no position channel is 0, exactly as Blender's importer does it. They are stored in
  :attr:`Motion.translations` (non-root joints) and :attr:`Motion.root_positions`.
- A root without position channels stays at its OFFSET.
- ``fps = 1 / Frame Time``, except that a Frame Time that is a rounded or truncated
  ``1/n`` for a whole ``n`` (``0.008333`` for 120, ``0.041667`` for 24) gives exactly ``n``:
  the file's last printed digit cannot tell the two apart, and whole rates are what
  capture systems run at.

Example
-------
>>> m = read_bvh("60_01_scaled.bvh")                # doctest: +SKIP
>>> m.fps, m.n_frames, m.skeleton.n_joints           # doctest: +SKIP
(120.0, 2242, 43)
>>> write_bvh(m.cut(0, 120), "one_second.bvh", on_floor=True)   # doctest: +SKIP
"""

from __future__ import annotations

import itertools
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation

import numpy as np

from offline.errors import MotionError, ParameterError
from offline.fileio import STDOUT, atomic_output, machine_stdout, to_stdout
from offline.motion.skeleton import (
    POSITION_CHANNELS,
    ROTATION_CHANNELS,
    Motion,
    Skeleton,
    quat_mul,
    quat_to_euler,
)
from offline.motion.textfile import read_motion_text

#: Metres per file unit for each accepted ``units`` value.
UNIT_SCALES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

#: ``units="auto"``: a rest skeleton whose largest extent [file units] lies in this range
#: is taken to be in metres (a person is ~1.7 m; a child, a crouch or a partial rig less).
AUTO_METRES = (0.3, 3.0)

#: ``units="auto"``: ... and in this range, centimetres.
AUTO_CENTIMETRES = (30.0, 300.0)

#: Digits written after the decimal point by default (1 um, 1e-6 degree).
DEFAULT_PRECISION = 6

_CANONICAL = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
_AXES = "XYZ"


# --------------------------------------------------------------------------- reading


def read_bvh(path: str | os.PathLike[str], *, units: str = "auto") -> Motion:
    """Read a BVH file into a :class:`Motion` in metres.

    Parameters
    ----------
    path : str or PathLike
        The ``.bvh`` file.
    units : {"auto", "m", "cm", "mm", "in"}
        Unit of the file's numbers. ``"auto"`` decides from the rest skeleton's largest
        extent: within :data:`AUTO_METRES` -> metres, within :data:`AUTO_CENTIMETRES` ->
        centimetres (x 0.01), anything else is an error asking for ``units``.

    Returns
    -------
    Motion
        ``root_positions`` (T, 3) [m], ``rotations`` (T, J, 4) local xyzw quaternions,
        ``translations`` (T, J, 3) [m] when a non-root joint has position channels, else
        ``None``; ``fps`` [frames / s]; ``name`` is ``path`` as given.

    Raises
    ------
    MotionError
        The file is missing, a folder, empty, unreadable, or not a valid BVH (the message
        names the file, the line and what to do).
    ParameterError
        ``units`` is not one of the accepted values.
    """
    _check_units(units)
    label, text = read_motion_text(path, "BVH")
    return _parse(text, label, units)


def parse_bvh(text: str, *, name: str = "<text>", units: str = "auto") -> Motion:
    """Parse the text of a BVH file (see :func:`read_bvh`); ``name`` labels messages."""
    _check_units(units)
    return _parse(text, name, units)


def _check_units(units: str) -> None:
    if units != "auto" and units not in UNIT_SCALES:
        raise ParameterError(
            f"units={units!r} must be one of 'auto', {', '.join(map(repr, UNIT_SCALES))}"
        )


@dataclass
class _Hierarchy:
    """What the HIERARCHY block says, in file units, joints in file (depth-first) order."""

    names: list[str] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[tuple[float, float, float]] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    columns: list[list[int]] = field(default_factory=list)
    end_sites: list[tuple[float, float, float] | None] = field(default_factory=list)
    n_columns: int = 0


class _Lexer:
    """Whitespace tokens of a list of lines, with 1-based line numbers."""

    def __init__(self, lines: list[str], label: str) -> None:
        self.lines = lines
        self.label = label
        self.row = 0  # index of the next line to read
        self.toks: list[str] = []
        self.k = 0

    @property
    def line(self) -> int:
        """1-based number of the line the last token came from."""
        return self.row

    def next(self, expecting: str) -> str:
        """The next token; at the end of the text, a MotionError about truncation."""
        while self.k >= len(self.toks):
            if self.row >= len(self.lines):
                raise MotionError(
                    f"{self.label}: the file ends while expecting {expecting}; "
                    "it is truncated or not a complete BVH file"
                )
            self.toks = self.lines[self.row].split()
            self.k = 0
            self.row += 1
        tok = self.toks[self.k]
        self.k += 1
        return tok

    def rest_of_line(self) -> list[str]:
        """The remaining tokens of the current line (consumed)."""
        rest = self.toks[self.k :]
        self.k = len(self.toks)
        return rest

    def fail(self, message: str) -> MotionError:
        return MotionError(f"{self.label}: line {self.line}: {message}")


def _parse(text: str, label: str, units: str) -> Motion:
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise MotionError(f"BVH file {label!r} is empty; it needs a HIERARCHY and a MOTION block")
    lex = _Lexer(lines, label)
    first = lex.next("HIERARCHY")
    if first.upper() != "HIERARCHY":
        raise MotionError(
            f"{label} is not a BVH file: line {lex.line} starts with {first[:20]!r}, not "
            "HIERARCHY; give a .bvh motion file"
        )
    hier = _Hierarchy()
    tok = lex.next("ROOT")
    if tok.upper() != "ROOT":
        raise lex.fail(f"expected ROOT after HIERARCHY, found {tok[:20]!r}")
    try:
        _parse_joint(lex, hier, -1, "ROOT")
    except RecursionError:
        raise lex.fail("the hierarchy is nested too deeply to be a skeleton") from None
    tok = lex.next("MOTION after the hierarchy")
    if tok.upper() != "MOTION":
        what = "a second ROOT is not supported" if tok.upper() == "ROOT" else "expected MOTION"
        raise lex.fail(f"found {tok[:20]!r} after the hierarchy closed; {what}")
    n_frames, frames_line, frame_time_s, token = _parse_motion_header(lex)
    if frame_time_s > MAX_FRAME_TIME_S:
        raise MotionError(
            f"{label}: Frame Time {token} s is over {MAX_FRAME_TIME_S:g} s: motion capture "
            "is sampled 24 to 240 times a second; is it in milliseconds?"
        )
    fps = _fps_from_frame_time(frame_time_s, token)
    if lex.rest_of_line():
        raise lex.fail("unexpected text after the Frame Time value")
    data = _parse_frames(lines, lex.row, hier, n_frames, frames_line, label)
    scale = _unit_scale(hier, units, label)
    _check_angles(hier, data, label)
    return _to_motion(hier, data, fps, scale, label)


MAX_FRAME_TIME_S: float = 0.5
"""A BVH file with frames further apart than this is refused [s]."""
MAX_ANGLE_DEG: float = 36000.0
"""Rotation channels beyond +-this (a hundred turns) are refused [degrees]: such numbers
are radians scaled wrong, or not angles at all, and would load as noise."""


def _check_angles(hier: _Hierarchy, data: np.ndarray, label: str) -> None:
    for j, (chans, cols) in enumerate(zip(hier.channels, hier.columns, strict=True)):
        for c, col in zip(chans, cols, strict=True):
            if c in ROTATION_CHANNELS and data.shape[0]:
                worst = float(np.max(np.abs(data[:, col])))
                if worst > MAX_ANGLE_DEG:
                    raise MotionError(
                        f"{label}: joint {hier.names[j]!r} {c} reaches {worst:.3g} degrees, "
                        f"beyond +-{MAX_ANGLE_DEG:g} (a hundred turns): these are not angles "
                        "in degrees"
                    )


def _parse_joint(lex: _Lexer, hier: _Hierarchy, parent: int, keyword: str) -> None:
    """Parse one ROOT/JOINT block; the keyword has just been read."""
    line = lex.line
    words = lex.rest_of_line()
    opened = bool(words) and words[-1] == "{"
    if opened:
        words = words[:-1]
    name = " ".join(words)
    if not name or "{" in name or "}" in name:
        raise lex.fail(f"{keyword} needs a joint name on the same line")
    if name in hier.names:
        first = hier.lines[hier.names.index(name)]
        raise lex.fail(
            f"joint name {name!r} is used twice (first at line {first}); "
            "joint names must be unique, rename one"
        )
    j = len(hier.names)
    hier.names.append(name)
    hier.lines.append(line)
    hier.parents.append(parent)
    hier.offsets.append((0.0, 0.0, 0.0))
    hier.channels.append(())
    hier.columns.append([])
    hier.end_sites.append(None)
    closing = f"'}}' closing joint {name!r} (opened at line {line})"
    if not opened:
        tok = lex.next(f"'{{' after {keyword} {name}")
        if tok != "{":
            raise lex.fail(f"expected '{{' after {keyword} {name}, found {tok[:20]!r}")
    has_offset = has_channels = False
    while True:
        tok = lex.next(closing)
        key = tok.upper()
        if tok == "}":
            break
        if key == "OFFSET":
            hier.offsets[j] = _read_vector(lex, f"OFFSET of joint {name!r}")
            has_offset = True
        elif key == "CHANNELS":
            if has_channels:
                raise lex.fail(f"joint {name!r} has a second CHANNELS line")
            _read_channels(lex, hier, j)
            has_channels = True
        elif key == "JOINT":
            _parse_joint(lex, hier, j, "JOINT")
        elif key == "END":
            if hier.end_sites[j] is not None:
                raise lex.fail(f"joint {name!r} has a second End Site; only one is supported")
            lex.rest_of_line()  # "Site", sometimes a name after it: ignored, as Blender does
            hier.end_sites[j] = _read_end_site(lex, name)
        elif key == "MOTION":
            raise lex.fail(
                f"MOTION before joint {name!r} (line {line}) is closed; the hierarchy's "
                "braces do not balance"
            )
        else:
            raise lex.fail(
                f"unexpected {tok[:20]!r} in joint {name!r}; expected OFFSET, CHANNELS, JOINT, "
                "End Site or '}'"
            )
    if not has_offset:
        raise MotionError(f"{lex.label}: line {line}: joint {name!r} has no OFFSET")


def _read_vector(lex: _Lexer, what: str) -> tuple[float, float, float]:
    vals = []
    for _ in range(3):
        tok = lex.next(f"three numbers for the {what}")
        vals.append(_number(lex, tok, what))
    return vals[0], vals[1], vals[2]


def _number(lex: _Lexer, tok: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise lex.fail(f"{what}: {tok[:20]!r} is not a number") from None
    if not np.isfinite(v):
        raise lex.fail(f"{what}: {tok!r} is not a finite number")
    return v


def _read_channels(lex: _Lexer, hier: _Hierarchy, j: int) -> None:
    name = hier.names[j]
    tok = lex.next(f"the channel count of joint {name!r}")
    try:
        n = int(tok)
    except ValueError:
        raise lex.fail(f"CHANNELS of joint {name!r}: {tok[:20]!r} is not a count") from None
    if not 0 <= n <= 6:
        raise lex.fail(f"CHANNELS of joint {name!r}: {n} channels; a joint has 0 to 6")
    chans = []
    for _ in range(n):
        tok = lex.next(f"{n} channel names for joint {name!r}")
        canon = _CANONICAL.get(tok.lower())
        if canon is None:
            raise lex.fail(
                f"joint {name!r} has unknown channel {tok[:20]!r}; channels are "
                "Xposition Yposition Zposition Xrotation Yrotation Zrotation"
            )
        if canon in chans:
            raise lex.fail(f"joint {name!r} lists channel {canon} twice")
        chans.append(canon)
    hier.channels[j] = tuple(chans)
    hier.columns[j] = list(range(hier.n_columns, hier.n_columns + n))
    hier.n_columns += n


def _read_end_site(lex: _Lexer, joint: str) -> tuple[float, float, float]:
    what = f"End Site of joint {joint!r}"
    tok = lex.next(f"'{{' after the {what}")
    if tok != "{":
        raise lex.fail(f"expected '{{' after the {what}, found {tok[:20]!r}")
    tok = lex.next(f"OFFSET in the {what}")
    if tok.upper() != "OFFSET":
        raise lex.fail(f"expected OFFSET in the {what}, found {tok[:20]!r}")
    vec = _read_vector(lex, f"OFFSET of the {what}")
    tok = lex.next(f"'}}' closing the {what}")
    if tok != "}":
        raise lex.fail(f"expected '}}' closing the {what}, found {tok[:20]!r}")
    return vec


def _parse_motion_header(lex: _Lexer) -> tuple[int, int, float, str]:
    """``Frames: N`` and ``Frame Time: dt``: (N, line of Frames:, dt [s], dt as written)."""
    tok = lex.next("'Frames:' after MOTION")
    if tok.rstrip(":").upper() != "FRAMES":
        raise lex.fail(f"expected 'Frames:' after MOTION, found {tok[:20]!r}")
    frames_line = lex.line
    tok = lex.next("the frame count")
    if tok == ":":
        tok = lex.next("the frame count")
    try:
        n_frames = int(tok)
    except ValueError:
        raise lex.fail(f"Frames: {tok[:20]!r} is not a whole number of frames") from None
    if n_frames <= 0:
        raise lex.fail(f"Frames: {n_frames}; the file has no frames, a motion needs at least one")
    tok = lex.next("'Frame Time:'")
    tok2 = lex.next("'Frame Time:'") if tok.upper() == "FRAME" else ""
    if tok.upper() != "FRAME" or tok2.rstrip(":").upper() != "TIME":
        raise lex.fail(f"expected 'Frame Time:' after Frames:, found {tok[:20]!r}")
    tok = lex.next("the frame time")
    if tok == ":":
        tok = lex.next("the frame time")
    try:
        frame_time = float(tok)
    except ValueError:
        raise lex.fail(f"Frame Time: {tok[:20]!r} is not a number of seconds") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise lex.fail(
            f"Frame Time: {tok} must be a positive number of seconds per frame "
            "(e.g. 0.008333 for 120 fps)"
        )
    return n_frames, frames_line, frame_time, tok


def _fps_from_frame_time(frame_time_s: float, token: str) -> float:
    """Frame rate [frames / s] from the Frame Time token, snapped to a whole rate if printed so.

    ``0.008333`` -> 120.0: ``1/120 = 0.0083333...`` printed to the token's last digit
    (rounded or truncated) gives the token, and ``120 * 0.008333`` is within 2e-4 of 1.
    ``0.03`` -> 33.33: ``1/33`` differs from it in the 4th digit, so no snapping.
    """
    fps = 1.0 / frame_time_s
    n = round(fps)
    if n < 1:
        return fps
    try:
        exponent = Decimal(token).as_tuple().exponent
    except InvalidOperation:
        return fps
    if not isinstance(exponent, int):
        return fps
    last_digit = 10.0**exponent  # value of one unit in the token's last printed digit
    if abs(1.0 / n - frame_time_s) <= last_digit * (1 + 1e-9) and abs(n * frame_time_s - 1) < 2e-4:
        return float(n)
    return fps


def _parse_frames(
    lines: list[str], start: int, hier: _Hierarchy, n_frames: int, frames_line: int, label: str
) -> np.ndarray:
    """The frame lines as a (T, C) float64 array in file units (vectorised)."""
    n_cols = hier.n_columns
    if n_cols == 0:  # no joint has channels: the frame lines are empty, nothing to count
        return np.zeros((n_frames, 0))
    rows = [(i, r.split()) for i, r in enumerate(lines[start:], start + 1)]
    rows = [(i, t) for i, t in rows if t]
    bad = next(((i, t) for i, t in rows[:n_frames] if len(t) != n_cols), None)
    if bad is not None:
        line, toks = bad
        raise MotionError(
            f"{label}: line {line}: a frame has {len(toks)} values but the CHANNELS lines "
            f"declare {n_cols}; the file is damaged or truncated"
        )
    if len(rows) < n_frames:
        raise MotionError(
            f"{label}: Frames: {n_frames} (line {frames_line}) but only {len(rows)} frame lines "
            "follow; the file is truncated: re-export it or set Frames: to the lines present"
        )
    if len(rows) > n_frames:
        raise MotionError(
            f"{label}: Frames: {n_frames} (line {frames_line}) but {len(rows)} frame lines follow "
            f"(line {rows[n_frames][0]} is extra); fix the Frames: line"
        )
    flat = list(itertools.chain.from_iterable(t for _, t in rows))
    try:
        data = np.array(flat, dtype=np.float64).reshape(n_frames, n_cols)
    except ValueError:
        data = _first_non_numeric(rows, label)
    finite = np.isfinite(data)
    if not finite.all():
        f, c = np.argwhere(~finite)[0]
        raise MotionError(
            f"{label}: line {rows[f][0]}: channel {_column_name(hier, int(c))} is "
            f"{rows[f][1][c]!r}; NaN and infinite values are not motion, fix or drop the frame"
        )
    return data


def _first_non_numeric(rows: list[tuple[int, list[str]]], label: str) -> np.ndarray:
    for line, toks in rows:
        for k, tok in enumerate(toks):
            try:
                float(tok)
            except ValueError:
                raise MotionError(
                    f"{label}: line {line}: value {k + 1} ({tok[:20]!r}) is not a number; "
                    "frame lines hold numbers only"
                ) from None
    raise MotionError(f"{label}: the frame lines could not be read as numbers")  # unreachable


def _column_name(hier: _Hierarchy, col: int) -> str:
    for j, cols in enumerate(hier.columns):
        if col in cols:
            return f"{hier.names[j]}.{hier.channels[j][cols.index(col)]}"
    return f"#{col + 1}"


def _rest_positions(parents: list[int] | np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(J, 3) rest positions relative to the root (the root's own offset ignored)."""
    pos = np.zeros_like(offsets)
    for j in range(1, len(parents)):
        pos[j] = pos[parents[j]] + offsets[j]
    return pos


def _unit_scale(hier: _Hierarchy, units: str, label: str) -> float:
    """Metres per file unit, given or guessed from the rest skeleton's extent."""
    if units != "auto":
        return UNIT_SCALES[units]
    offsets = np.array(hier.offsets)
    pos = _rest_positions(hier.parents, offsets)
    points = [pos] + [
        (pos[j] + np.array(e))[None] for j, e in enumerate(hier.end_sites) if e is not None
    ]
    allp = np.concatenate(points)
    extent = float(np.max(allp.max(axis=0) - allp.min(axis=0)))
    if AUTO_METRES[0] <= extent <= AUTO_METRES[1]:
        return 1.0
    if AUTO_CENTIMETRES[0] <= extent <= AUTO_CENTIMETRES[1]:
        return 0.01
    raise MotionError(
        f"{label}: the rest skeleton is {extent:.4g} units across, an absurd size in metres "
        f"({AUTO_METRES[0]:g}-{AUTO_METRES[1]:g}) or centimetres ({AUTO_CENTIMETRES[0]:g}-"
        f"{AUTO_CENTIMETRES[1]:g}); pass units='m', 'cm', 'mm' or 'in'"
    )


def _full_order(rot_channels: tuple[str, ...]) -> str:
    """'ZX' (from Zrotation Xrotation) -> 'ZXY': the listed axes first, the missing ones after."""
    letters = "".join(c[0] for c in rot_channels)
    return letters + "".join(a for a in _AXES if a not in letters)


def _euler_to_quat(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """:func:`~offline.motion.skeleton.euler_to_quat` in plain numpy, ~6x faster.

    Intrinsic ``order`` (``"ZXY"``: ``R = Rz Rx Ry``) is the product of the three axis
    quaternions in that order. (..., 3) [degrees] -> (..., 4) xyzw.
    """
    half = np.deg2rad(angles_deg) * 0.5
    sin, cos = np.sin(half), np.cos(half)
    q = np.zeros((*angles_deg.shape[:-1], 4))
    for k, axis in enumerate(order):
        qk = np.zeros_like(q)
        qk[..., _AXES.index(axis)] = sin[..., k]
        qk[..., 3] = cos[..., k]
        q = qk if k == 0 else quat_mul(q, qk)
    return q


def _to_motion(hier: _Hierarchy, data: np.ndarray, fps: float, scale: float, label: str) -> Motion:
    n_t, n_j = data.shape[0], len(hier.names)
    offsets = np.array(hier.offsets) * scale
    end_sites = tuple(None if e is None else np.array(e) * scale for e in hier.end_sites)
    skeleton = Skeleton(
        tuple(hier.names), np.array(hier.parents), offsets, tuple(hier.channels), end_sites
    )
    rotations = np.zeros((n_t, n_j, 4))
    rotations[..., 3] = 1.0
    groups: dict[str, list[int]] = {}
    trans: dict[int, np.ndarray] = {}
    for j, (chans, cols) in enumerate(zip(hier.channels, hier.columns, strict=True)):
        rot = tuple(c for c in chans if c in ROTATION_CHANNELS)
        if rot:
            groups.setdefault(_full_order(rot), []).append(j)
        if any(c in POSITION_CHANNELS for c in chans):
            t = np.zeros((n_t, 3))
            for c, col in zip(chans, cols, strict=True):
                if c in POSITION_CHANNELS:
                    t[:, _AXES.index(c[0])] = data[:, col] * scale
            trans[j] = t
    for order, joints in groups.items():
        angles = np.zeros((n_t, len(joints), 3))
        for g, j in enumerate(joints):
            for c, col in zip(hier.channels[j], hier.columns[j], strict=True):
                if c in ROTATION_CHANNELS:
                    angles[:, g, order.index(c[0])] = data[:, col]
        rotations[:, joints] = _euler_to_quat(angles, order)
    root = trans[0] if 0 in trans else np.broadcast_to(offsets[0], (n_t, 3)).copy()
    translations = None
    if any(j > 0 for j in trans):
        translations = np.broadcast_to(offsets, (n_t, n_j, 3)).copy()
        for j, t in trans.items():
            translations[:, j] = t
    return Motion(skeleton, fps, root, rotations, translations, name=label)


# --------------------------------------------------------------------------- writing


def write_bvh(
    motion: Motion,
    path: str | os.PathLike[str],
    *,
    on_floor: bool = False,
    precision: int = DEFAULT_PRECISION,
) -> None:
    """Write ``motion`` as a BVH file in metres, y up, atomically.

    Each joint gets the skeleton's own channels in their order (Euler angles recomputed
    from the quaternions, unwrapped over time so curves do not jump by 360 degrees), its
    offset and End Site; ``Frame Time`` has enough digits that reading it back gives the
    same fps. Joints are written depth first, children in index order (the order
    :func:`read_bvh` gives back).

    Parameters
    ----------
    motion : Motion
    path : str or PathLike
        The output file; replaced only when the whole file is written. ``-``: standard
        output (:func:`offline.fileio.machine_stdout`).
    on_floor : bool
        Shift the root vertically (y) so that the lowest any joint or End Site goes, over
        all frames, is at y = 0: nothing is ever under the floor, and every frame moves
        with the same shift (a jump stays a jump). (Before, frame 0 decided; a dance that
        opened on its toes, or a clip that crouched lower later, went through the floor.)
    precision : int in [1, 12]
        Digits after the decimal point for positions [m] and angles [degrees]; the
        default 6 is 1 um and 1e-6 degree.

    Raises
    ------
    MotionError
        The motion cannot be said with its skeleton's channels: a joint without position
        channels that moves, or a rotation about an axis that has no channel.
    ParameterError
        ``precision`` out of range, or the output folder missing or not writable.
    """
    pieces = _bvh_text(motion, on_floor=on_floor, precision=precision)
    first = next(pieces)  # the motion is checked before the file is opened
    if str(path) == STDOUT:
        with to_stdout("BVH file"):
            out = machine_stdout()
            out.write(first)
            for piece in pieces:
                out.write(piece)
            out.flush()
        return
    with (
        atomic_output(path, what="BVH file") as tmp,
        open(tmp, "w", encoding="utf-8", newline="\n") as f,
    ):
        f.write(first)
        for piece in pieces:
            f.write(piece)


def format_bvh(
    motion: Motion, *, on_floor: bool = False, precision: int = DEFAULT_PRECISION
) -> str:
    """The text :func:`write_bvh` writes (same arguments)."""
    return "".join(_bvh_text(motion, on_floor=on_floor, precision=precision))


ROWS_PER_PIECE: int = 2048
"""Frames formatted at a time: a long dance is written without its whole text in memory."""


def lowest_point_y(motion: Motion, *, frames_per_block: int = 8192) -> float:
    """The lowest height any joint or End Site reaches over the whole motion [m].

    Forward kinematics runs on blocks of frames, so a long dance needs little memory.
    """
    lowest = np.inf
    for start in range(0, motion.n_frames, frames_per_block):
        block = motion.cut(start, min(motion.n_frames, start + frames_per_block))
        transforms = block.global_transforms()
        lowest = min(lowest, float(transforms[1][..., 1].min()))
        for p in block.end_site_positions(transforms).values():
            lowest = min(lowest, float(p[:, 1].min()))
    return float(lowest)


def _bvh_text(motion: Motion, *, on_floor: bool, precision: int) -> Iterator[str]:
    """The BVH text in pieces: the hierarchy and header first, then blocks of frames.

    Everything that can fail is checked before the first piece is given out.
    """
    if isinstance(precision, bool) or not isinstance(precision, int) or not 1 <= precision <= 12:
        raise ParameterError(f"precision={precision!r} must be a whole number of digits in [1, 12]")
    sk = motion.skeleton
    label = f"{motion.name}: " if motion.name else ""
    for name in sk.names:
        if not name or name != " ".join(name.split()) or "{" in name or "}" in name:
            raise MotionError(
                f"{label}joint name {name!r} cannot be written to BVH (empty, braces, or "
                "leading/trailing/repeated spaces); rename it"
            )
    local = motion.local_translations()
    if on_floor:
        local[:, 0, 1] -= lowest_point_y(motion)
    tol = max(1e-9, 0.5 * 10.0**-precision)
    columns: dict[int, np.ndarray] = {}
    written_offsets = sk.offsets.copy()
    for j, chans in enumerate(sk.channels):
        pos_axes = [_AXES.index(c[0]) for c in chans if c in POSITION_CHANNELS]
        t = local[:, j]
        if pos_axes:
            others = [a for a in range(3) if a not in pos_axes]
            if others and np.max(np.abs(t[:, others])) > tol:
                raise MotionError(
                    f"{label}joint {sk.names[j]!r} moves along an axis it has no position "
                    "channel for; give it all three position channels"
                )
        else:
            if np.max(np.abs(t - t[0])) > tol:
                raise MotionError(
                    f"{label}joint {sk.names[j]!r} moves but has no position channels; "
                    "give it Xposition Yposition Zposition channels"
                )
            written_offsets[j] = t[0]
        cols = np.zeros((motion.n_frames, len(chans)))
        for k, c in enumerate(chans):
            if c in POSITION_CHANNELS:
                cols[:, k] = t[:, _AXES.index(c[0])]
        columns[j] = cols
    _fill_angles(motion, columns, label)
    out: list[str] = ["HIERARCHY"]
    order: list[int] = []
    f = f"{{:.{precision}f}}"

    def vec(v: np.ndarray) -> str:
        return " ".join(f.format(_clean(float(x), precision)) for x in v)

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        out.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {sk.names[j]}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {vec(written_offsets[j])}")
        out.append(f"{pad}\tCHANNELS {len(sk.channels[j])} {' '.join(sk.channels[j])}".rstrip())
        order.append(j)
        for child in sk.children(j):
            emit(child, depth + 1)
        end = sk.end_sites[j]
        if end is not None:
            out.extend(
                [f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {vec(end)}", f"{pad}\t}}"]
            )
        out.append(pad + "}")

    emit(0, 0)
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {_format_frame_time(motion.fps)}"]
    del local
    data = np.concatenate([columns[j] for j in order], axis=1)
    del columns
    data[np.abs(data) < 0.5 * 10.0**-precision] = 0.0  # no "-0.000000"
    yield "\n".join(out) + "\n"
    row_fmt = " ".join([f"%.{precision}f"] * data.shape[1])
    for start in range(0, motion.n_frames, ROWS_PER_PIECE):
        rows = data[start : start + ROWS_PER_PIECE].tolist()
        yield "".join(row_fmt % tuple(row) + "\n" for row in rows)


def _clean(x: float, precision: int) -> float:
    return 0.0 if abs(x) < 0.5 * 10.0**-precision else x


def _fill_angles(motion: Motion, columns: dict[int, np.ndarray], label: str) -> None:
    """Write each joint's Euler angles [degrees] into its rotation columns."""
    sk = motion.skeleton
    groups: dict[str, list[int]] = {}
    for j, chans in enumerate(sk.channels):
        rot = tuple(c for c in chans if c in ROTATION_CHANNELS)
        groups.setdefault(_full_order(rot), []).append(j)
    for order, joints in groups.items():
        with warnings.catch_warnings():
            # scipy warns at gimbal lock; it then sets the third angle to 0 and the
            # angles still give the same rotation, which is all a BVH needs.
            warnings.simplefilter("ignore", UserWarning)
            euler = np.empty((motion.n_frames, len(joints), 3))  # (T, Jg, 3)
            for start in range(0, motion.n_frames, 8192):  # frame by frame: in blocks
                stop = min(motion.n_frames, start + 8192)
                euler[start:stop] = quat_to_euler(motion.rotations[start:stop, joints], order)
        euler = np.unwrap(euler, period=360.0, axis=0)
        for g, j in enumerate(joints):
            chans = sk.channels[j]
            n_rot = sum(c in ROTATION_CHANNELS for c in chans)
            dropped = euler[:, g, n_rot:]
            if dropped.size and np.max(np.abs((dropped + 180.0) % 360.0 - 180.0)) > 1e-6:
                missing = ", ".join(f"{a}rotation" for a in order[n_rot:])
                raise MotionError(
                    f"{label}joint {sk.names[j]!r} rotates about axes it has no channel for "
                    f"({missing}); give it three rotation channels"
                )
            for k, c in enumerate(chans):
                if c in ROTATION_CHANNELS:
                    columns[j][:, k] = euler[:, g, order.index(c[0])]


def _format_frame_time(fps: float) -> str:
    """Seconds per frame with the fewest digits (at least 9) that read back as ``fps``."""
    frame_time = 1.0 / fps
    for digits in range(9, 19):
        s = f"{frame_time:.{digits}f}"
        if float(s) > 0 and _fps_from_frame_time(float(s), s) == fps:
            return s
    return repr(frame_time)
