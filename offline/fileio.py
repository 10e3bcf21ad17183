"""Output files that are either complete or absent: checked before work, replaced atomically.

- :func:`check_outputs` runs before any work: every output can be written, none of them is
  an input (the audio, a motion file, the motion folder, the cache) or another output, and
  only text outputs may be ``-``, standard output.
- :func:`atomic_output` writes beside the target and moves the finished file into place;
  the temporary file goes on any failure (also Ctrl-C and SIGTERM, which the command line
  turns into exceptions), and an operating-system failure (a full disk, no permission, a
  folder in the way) becomes one :class:`~offline.errors.OutputError` line.
- :func:`machine_output`: while a command writes a machine format to standard output,
  every human message (``print``) goes to standard error, so the output is exactly the
  format (``dance analyze song.ogg --json - | jq``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from offline.errors import OutputError, ParameterError

STDOUT: str = "-"
"""The output name that means standard output."""

PLOT_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")
"""The formats a plot is written in, chosen by the file name's extension (here, not in
``offline.plots``, so that the command line checks a name without importing matplotlib)."""


def plot_format(path: str | os.PathLike[str]) -> str:
    """The format of a plot file from its extension.

    Raises
    ------
    ParameterError
        An extension that is not one of :data:`PLOT_FORMATS`.
    """
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in PLOT_FORMATS:
        raise ParameterError(
            f"plot {str(path)!r}: the format follows the name; end it in "
            + ", ".join(f".{f}" for f in PLOT_FORMATS)
        )
    return ext


_machine_stdout: IO[str] | None = None


def machine_stdout() -> IO[str]:
    """Where a machine format written to ``-`` goes: the real standard output."""
    return _machine_stdout if _machine_stdout is not None else sys.stdout


@contextlib.contextmanager
def machine_output(enabled: bool = True) -> Iterator[None]:
    """While inside, ``print`` writes to standard error and :func:`machine_stdout` is the
    real standard output (``enabled=False``: nothing changes)."""
    global _machine_stdout
    if not enabled:
        yield
        return
    previous, real = _machine_stdout, sys.stdout
    _machine_stdout, sys.stdout = real, sys.stderr
    try:
        yield
    finally:
        sys.stdout.flush()
        _machine_stdout, sys.stdout = previous, real


def _resolved(path: str | os.PathLike[str]) -> Path:
    return Path(os.path.abspath(Path(path).expanduser())).resolve()


def check_outputs(
    outputs: Sequence[tuple[str, str | os.PathLike[str] | None, bool]],
    inputs: Sequence[tuple[str, str | os.PathLike[str] | None]],
) -> bool:
    """Refuse, before any work, an output that would destroy an input or another output.

    Parameters
    ----------
    outputs : sequence of (what, path or None, text)
        Each output option: what it is (for messages, e.g. ``"--json"``), its path
        (``None``: not asked for), and whether it is text (only text may be ``-``).
    inputs : sequence of (what, path or None)
        Files and folders the command reads. An output may not be an input file (the
        same file by real path, :func:`os.path.samefile`, also through a link), nor lie
        inside an input folder (the motion library, the cache).

    Returns
    -------
    bool
        Whether an output goes to standard output (then use :func:`machine_output`).

    Raises
    ------
    ParameterError
        One line naming both paths, or the output that cannot be written.
    """
    to_stdout: list[str] = []
    seen: list[tuple[str, Path]] = []
    ins = [(what, _resolved(p), p) for what, p in inputs if p is not None and str(p) != ""]
    for what, path, text in outputs:
        if path is None:
            continue
        if str(path) == STDOUT:
            if not text:
                raise ParameterError(
                    f"{what} {STDOUT}: this output is written as a file, not to standard "
                    "output; give a file name"
                )
            to_stdout.append(what)
            continue
        check_output_path(path, what=f"{what} file")
        target = _resolved(path)
        for in_what, in_path, given in ins:
            same = target == in_path
            if not same and target.exists() and in_path.exists():
                with contextlib.suppress(OSError):
                    same = os.path.samefile(target, in_path)
            if same:
                raise ParameterError(
                    f"{what} {str(path)!r} is the {in_what} {str(given)!r}: writing it would "
                    "destroy it; give another file name"
                )
            if in_path.is_dir() and target.is_relative_to(in_path):
                raise ParameterError(
                    f"{what} {str(path)!r} is inside the {in_what} {str(given)!r}; write it "
                    "somewhere else"
                )
        for other_what, other in seen:
            if other == target:
                raise ParameterError(
                    f"{what} and {other_what} both name {str(path)!r}; give two file names"
                )
        seen.append((what, target))
    if len(to_stdout) > 1:
        raise ParameterError(
            f"{' and '.join(to_stdout)} both go to standard output ({STDOUT}); send one to a file"
        )
    return bool(to_stdout)


def check_output_path(path: str | os.PathLike[str], *, what: str = "output") -> Path:
    """Fail early, before any work, where ``path`` cannot be written.

    Raises
    ------
    ParameterError
        The parent folder does not exist, or ``path`` is a folder.
    """
    p = Path(path)
    if str(path) == "":
        raise ParameterError(f"{what} path is empty; give a file name")
    if p.is_dir():
        raise ParameterError(f"{what} {str(p)!r} is a folder; give a file name")
    parent = p.parent
    if not parent.is_dir():
        raise ParameterError(
            f"cannot write {what} {str(p)!r}: folder {str(parent)!r} does not exist; "
            "create it first"
        )
    if not os.access(parent, os.W_OK):
        raise ParameterError(
            f"cannot write {what} {str(p)!r}: folder {str(parent)!r} is not writable"
        )
    return p


def _new_file_mode(target: Path) -> int:
    """Mode for the output: that of the file it replaces, else 0666 less the umask."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], *, what: str = "output") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The folder is checked first (:func:`check_output_path`). If the body raises, the
    temporary file is removed and ``path`` is left as it was, so no half-written output
    is ever seen under the final name. The result gets the mode of the file it replaces,
    or the usual mode of a new file (``mkstemp`` would leave it private, 0600).
    """
    target = check_output_path(path, what=what)
    try:
        fd, tmp = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix
        )
    except OSError as e:
        raise _output_error(what, target, e) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _new_file_mode(target))
        os.replace(tmp_path, target)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        if isinstance(e, OSError) and not isinstance(e, BrokenPipeError):
            raise _output_error(what, target, e) from None
        raise


def cached_arrays(
    entry: Path, compute: Callable[[], dict[str, np.ndarray]], *, what: str
) -> dict[str, np.ndarray]:
    """The arrays of the cache file ``entry`` (``.npz``), or those ``compute()`` returns,
    then saved there atomically.

    A damaged entry is computed again; an unwritable cache only costs time (nothing is
    raised). Used for what a library's analysis derives once: the motion graph, the rhythm
    index, the standing poses.
    """
    if entry.is_file():
        try:
            with np.load(entry) as z:
                return {k: z[k] for k in z.files}
        except Exception:  # a damaged entry is re-made
            pass
    arrays = compute()
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(entry, what=what) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
    except Exception:  # an unwritable cache only costs time
        pass
    return arrays


@contextlib.contextmanager
def to_stdout(what: str) -> Iterator[None]:
    """Writing ``what`` to standard output: a system failure there (``> /dev/full``) is one
    :class:`~offline.errors.OutputError` line; a reader that went away (``| head``) is not
    an error and passes through as :class:`BrokenPipeError`."""
    try:
        yield
    except BrokenPipeError:
        raise
    except OSError as e:
        raise OutputError(f"cannot write {what} to standard output: {e.strerror or e}") from None


def _output_error(what: str, target: Path, e: OSError) -> OutputError:
    reason = e.strerror or str(e)
    if isinstance(e, IsADirectoryError) or target.is_dir():
        reason = "a folder is in the way"
    return OutputError(f"cannot write {what} {str(target)!r}: {reason}; nothing was written")


def write_text_atomic(path: str | os.PathLike[str], text: str, *, what: str = "output") -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_output`); ``-``
    writes it to standard output (:func:`machine_stdout`)."""
    if str(path) == STDOUT:
        with to_stdout(what):
            out = machine_stdout()
            out.write(text)
            out.flush()
        return
    with atomic_output(path, what=what) as tmp:
        tmp.write_text(text, encoding="utf-8")
