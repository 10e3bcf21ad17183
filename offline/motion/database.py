"""The analysed motion library: every clip of a folder with its features, cached on disk.

:meth:`MotionDatabase.build` reads a folder recursively (BVH files, and CMU AMC files with
their ASF skeleton), maps each clip onto the body model, computes the features of Eq. 3-6,
and keeps the result in a cache keyed by the file's content and the analysis parameters:
a second build of an unchanged folder reads the cache and analyses nothing. A file that
cannot be used is reported by name with the reason; the others still build.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from offline.errors import DanceError, MotionError, ParameterError
from offline.fileio import atomic_output
from offline.motion.body import BodyFrames, body_frames, map_skeleton
from offline.motion.cleanup import Cleanup, clean_clip
from offline.motion.features import FeatureParams, MotionFeatures, motion_features
from offline.motion.skeleton import Motion, Skeleton

CACHE_VERSION = 4  # 2: clips cleaned (offline.motion.cleanup) before analysis; 3: skating;
# 4: the frames in which a foot slides
"""Bumped whenever the analysis or the cache layout changes: old entries are then unused."""
CACHE_ENV = "DANCE_CACHE_DIR"
"""Environment variable naming the cache folder (default: the XDG cache folder)."""


_TEMPO_SUFFIX = re.compile(r"_\d+(?:\.\d+)?bpm(?=(?:\.[A-Za-z]+)+$|$)")


def move_name(clip_name: str) -> str:
    """The move a clip shows: its name less a tempo-variant suffix ``_<BPM>bpm``.

    ``scripts/make_motions.py`` writes every procedural move at several tempi
    (``march.bvh.gz``, ``march_112bpm.bvh.gz``, ``march_175bpm.bvh.gz``): one move, three
    clips. The variety rules (``offline.synthesis.synthesize``, ``realtime_dance.picker``)
    count moves.
    """
    return _TEMPO_SUFFIX.sub("", clip_name)


def default_cache_dir() -> Path:
    """``$DANCE_CACHE_DIR``, else ``$XDG_CACHE_HOME/realtime-dance``, else ``~/.cache/...``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "realtime-dance"


@dataclass(frozen=True, eq=False)
class ClipAnalysis:
    """One analysed clip of the library.

    A clip read from the cache holds its features, skeleton and length at once, and reads
    its motion and body frames from its cache entry when they are first asked for: a
    library of thousands of clips needs the key-poses and intensities of all of them (the
    candidate search) but the motion of few (the pieces danced).

    Attributes
    ----------
    name : str
        Path relative to the library folder, with forward slashes.
    motion : Motion
        (A property: read from ``entry`` on first use where it was not given.)
    body : BodyFrames
        The body model per frame (§4.1): origin, axes, 17 link directions (a property,
        as ``motion``).
    features : MotionFeatures
        W(f), key-poses, I(f), intensity per key-pose interval (Eq. 3-6).
    key : str
        Cache key (content + parameters).
    cleanup : Cleanup
        What :func:`offline.motion.cleanup.clean_clip` changed in the file's motion
        (``motion`` is the cleaned one: glitches repaired, feet at height 0).
    foot_skating : float in [0, 1]
        :func:`offline.metrics.foot_skating_ratio` of the cleaned clip (0 for a rig without
        recognisable feet), measured once here for the report and the streaming picker.
    entry : Path or None
        The cache entry ``motion`` and ``body`` are read from when not given.
    skating_frames : np.ndarray [shape=(T,)], bool, or None
        The frames in which a foot on the floor slides (either foot; the frames
        ``foot_skating`` counts), for the candidate search's skating term
        (:func:`offline.synthesis.candidates.span_skating`); None for a rig without
        recognisable feet.
    """

    name: str
    _motion: Motion | None
    _body: BodyFrames | None
    features: MotionFeatures
    key: str
    cleanup: Cleanup = field(default_factory=Cleanup)
    foot_skating: float = 0.0
    entry: Path | None = None
    _skeleton: Skeleton | None = None
    _n_frames: int = 0
    skating_frames: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self._motion is not None:
            object.__setattr__(self, "_skeleton", self._motion.skeleton)
            object.__setattr__(self, "_n_frames", self._motion.n_frames)
        elif self.entry is None or self._skeleton is None:
            raise ValueError("a clip without its motion needs its cache entry and skeleton")

    @property
    def motion(self) -> Motion:
        """The cleaned motion (read from the cache entry on first use)."""
        if self._motion is None:
            self._read()
        assert self._motion is not None
        return self._motion

    @property
    def body(self) -> BodyFrames:
        """The body frames (read from the cache entry on first use)."""
        if self._body is None:
            self._read()
        assert self._body is not None
        return self._body

    @property
    def skeleton(self) -> Skeleton:
        """The clip's skeleton (without reading its motion)."""
        assert self._skeleton is not None
        return self._skeleton

    @property
    def fps(self) -> float:
        """Frame rate [1/s] (without reading its motion)."""
        return self.features.fps

    @property
    def n_frames(self) -> int:
        """T, the number of frames (without reading its motion)."""
        return self._n_frames

    @property
    def duration_s(self) -> float:
        """Length of the clip [s]: ``(T - 1) / fps``, as :attr:`Motion.duration_s`."""
        return (self._n_frames - 1) / self.fps

    def _read(self) -> None:
        assert self.entry is not None and self._skeleton is not None
        try:
            motion, body = _read_frames(self.entry, self.name, self._skeleton)
        except Exception as e:  # deleted or damaged since the library was built
            if self.entry.is_file():  # damaged: removed, so that the next build makes it anew
                with contextlib.suppress(OSError):
                    self.entry.unlink()
            raise MotionError(
                f"{self.name}: its analysis in the cache ({self.entry}) cannot be read any "
                f"more ({type(e).__name__}: {e}); run the command again to analyse the clip "
                "anew"
            ) from None
        object.__setattr__(self, "_motion", motion)
        object.__setattr__(self, "_body", body)


@dataclass
class MotionDatabase:
    """An analysed folder of motion clips.

    Attributes
    ----------
    folder : Path
    clips : list of ClipAnalysis
        In path order.
    skipped : list of (str, str)
        Files that could not be used: (relative path, reason).
    analysed, cached : int
        How many clips were analysed now and how many came from the cache.
    seconds : float
        Wall time of the build.
    """

    folder: Path
    clips: list[ClipAnalysis] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    analysed: int = 0
    cached: int = 0
    seconds: float = 0.0

    @classmethod
    def build(
        cls,
        folder: str | os.PathLike[str],
        *,
        params: FeatureParams | None = None,
        cache_dir: str | os.PathLike[str] | None = None,
        progress: bool | None = None,
        workers: int | str | None = None,
    ) -> MotionDatabase:
        """Analyse every clip under ``folder`` (recursively), using the cache where it can.

        Clips not in the cache are analysed by ``workers`` processes (default: every core),
        this one and ``workers - 1`` spawned ones (:func:`_analyse_in_pool`), each writing
        its cache entry; the cache stays the single source, and the library is the same,
        in the same order, whatever the number of workers.

        Parameters
        ----------
        folder : path
            A folder of ``.bvh`` files and/or CMU ``.amc`` files with their ``.asf``.
        params : FeatureParams, optional
            Analysis parameters; part of the cache key.
        cache_dir : path, optional
            Where analyses are kept; :func:`default_cache_dir` if not given. An unwritable
            cache only costs speed.
        progress : bool or None
            Show a progress bar; ``None``: only on a terminal.
        workers : int >= 1, str or None
            Processes for the clips not in the cache; ``None``: ``os.cpu_count()``. One
            clip to analyse, or ``workers=1``, runs here without a pool. A Dask scheduler's
            address, ``dask://HOST:PORT``, sends the clips to its workers instead
            (:func:`_analyse_on_dask`; needs ``distributed``, the ``cluster`` extra).

        Raises
        ------
        MotionError
            ``folder`` is missing, not a folder, or holds no motion file at all.
        ParameterError
            ``workers`` is neither a count >= 1 nor a Dask scheduler, or the scheduler
            cannot be reached or has no workers (:func:`_analyse_on_dask`).
        """
        t0 = time.perf_counter()
        root = Path(folder)
        if not root.exists():
            raise MotionError(f"motion folder {str(root)!r} does not exist")
        if not root.is_dir():
            raise MotionError(f"{str(root)!r} is not a folder of motion files")
        params = params or FeatureParams()
        cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        jobs, skipped = _find_clips(root)
        if not jobs and not skipped:
            raise MotionError(
                f"no BVH or AMC files in {str(root)!r}; add some or pick another folder"
            )
        db = cls(folder=root, skipped=skipped)
        from tqdm import tqdm

        if isinstance(workers, str):
            if not workers.startswith(DASK_SCHEMES):
                raise ParameterError(
                    f"workers={workers!r}: give a number of processes or a Dask scheduler "
                    "(dask://HOST:PORT)"
                )
        elif workers is not None and workers < 1:
            raise ParameterError(f"workers={workers} must be at least 1")
        # what the cache holds is loaded here; the rest is analysed, in a pool if it pays
        results: list[ClipAnalysis | str | None] = [None] * len(jobs)
        todo: list[int] = []
        entries: dict[int, Path] = {}
        for i, (rel, path, asf) in enumerate(jobs):
            try:
                entry = _entry_path(rel, path, asf, params, cache)
            except DanceError as e:
                results[i] = str(e)
                continue
            if entry.is_file():
                try:
                    results[i] = _load_entry(entry, rel, entry.stem)
                    db.cached += 1
                    continue
                except Exception:  # a damaged cache entry is re-made, never trusted
                    pass
            todo.append(i)
            entries[i] = entry
        n_workers = min(
            len(todo), 1 if isinstance(workers, str) else workers or os.cpu_count() or 1
        )
        bar = tqdm(
            total=len(todo),
            desc="analysing motions",
            unit="clip",
            disable=_no_bar(progress, len(todo)),
        )
        with bar:
            if isinstance(workers, str) and todo:
                _analyse_on_dask(
                    [(i, (*jobs[i], params, entries[i])) for i in todo],
                    results,
                    workers,
                    bar.update,
                )
            elif n_workers <= 1:
                for i in todo:
                    results[i] = _analyse_job((*jobs[i], params, entries[i]))
                    bar.update(1)
            else:
                _analyse_in_pool(
                    [(i, (*jobs[i], params, entries[i])) for i in todo],
                    results,
                    n_workers - 1,
                    bar.update,
                )
        for (rel, _, _), res in zip(jobs, results, strict=True):
            if isinstance(res, ClipAnalysis):
                db.clips.append(res)
            else:
                db.skipped.append((rel, str(res)))
        db.analysed = sum(1 for i in todo if isinstance(results[i], ClipAnalysis))
        db.skipped.sort()
        db.seconds = time.perf_counter() - t0
        return db

    def clip(self, name: str) -> ClipAnalysis:
        """The clip called ``name`` (relative path, or a unique file stem: ``sway`` for
        ``sway.bvh`` or ``sway.bvh.gz``)."""
        for c in self.clips:
            if c.name == name:
                return c
        stems = [c for c in self.clips if _stem(c.name) == _stem(name)]
        if len(stems) == 1:
            return stems[0]
        raise MotionError(
            f"no clip {name!r} in {str(self.folder)!r}; clips: "
            + ", ".join(c.name for c in self.clips[:10])
            + (", ..." if len(self.clips) > 10 else "")
        )

    @property
    def total_duration_s(self) -> float:
        """Sum of the clip durations [s]."""
        return float(sum(c.duration_s for c in self.clips))

    def summary(self) -> dict[str, object]:
        """Numbers for ``dance db info`` (JSON-ready)."""
        rows = []
        for c in self.clips:
            f = c.features
            fi = f.interval_intensity
            rows.append(
                {
                    "name": c.name,
                    "fps": c.fps,
                    "frames": c.n_frames,
                    "duration_s": round(c.duration_s, 3),
                    "keyposes": int(f.keyposes.size),
                    "keyposes_per_s": round(f.keypose_rate(), 3),
                    "intensity_min": round(float(fi.min()), 3) if fi.size else None,
                    "intensity_max": round(float(fi.max()), 3) if fi.size else None,
                    "repaired_frames": c.cleanup.repaired_frames,
                    "floor_shift_m": round(c.cleanup.floor_shift_m, 4),
                }
            )
        return {
            "folder": str(self.folder),
            "clips": rows,
            "n_clips": len(self.clips),
            "total_duration_s": round(self.total_duration_s, 3),
            "skipped": [{"file": f, "reason": r} for f, r in self.skipped],
        }


def _no_bar(progress: bool | None, n: int) -> bool | None:
    if progress is None:
        return None if n > 1 else True  # tqdm: None = off unless stderr is a terminal
    return not progress


def _find_clips(root: Path) -> tuple[list[tuple[str, Path, Path | None]], list[tuple[str, str]]]:
    """(relative name, path, ASF or None) of every clip, and AMC files without a skeleton."""
    jobs: list[tuple[str, Path, Path | None]] = []
    skipped: list[tuple[str, str]] = []
    for path in sorted(p for p in root.rglob("*") if p.is_file() and not _hidden(p, root)):
        rel = path.relative_to(root).as_posix()
        suffix = path.suffix.lower()
        if path.name.lower().endswith(".bvh.gz"):
            suffix = ".bvh"
        if suffix == ".bvh":
            jobs.append((rel, path, None))
        elif suffix == ".amc":
            asf = _asf_for(path)
            if asf is None:
                skipped.append((rel, "no ASF skeleton beside it (expected e.g. 01.asf)"))
            else:
                jobs.append((rel, path, asf))
    return jobs, skipped


def _stem(name: str) -> str:
    """A clip's file name without its folder and extension (``.bvh``, ``.bvh.gz``, ``.amc``)."""
    base = Path(name).name
    if base.lower().endswith(".gz"):
        base = base[: -len(".gz")]
    return Path(base).stem


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts)


def _asf_for(amc: Path) -> Path | None:
    """CMU naming: ``07_05.amc`` uses ``07.asf``; else the same stem; else the only ASF."""
    folder = amc.parent
    asfs = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".asf")
    by_name = {p.stem.lower(): p for p in asfs}
    stem = amc.stem.lower()
    for cand in (stem.split("_")[0], stem):
        if cand in by_name:
            return by_name[cand]
    return asfs[0] if len(asfs) == 1 else None


def _cache_key(path: Path, asf: Path | None, params: FeatureParams) -> str:
    h = hashlib.sha256()
    h.update(f"v{CACHE_VERSION}\n".encode())
    h.update(json.dumps(params.as_dict(), sort_keys=True).encode())
    for p in (path, asf):
        if p is not None:
            h.update(b"\0")
            h.update(p.read_bytes())
    return h.hexdigest()[:40]


def read_clip(path: str | os.PathLike[str], asf: str | os.PathLike[str] | None = None) -> Motion:
    """Read one clip: a BVH file, or a CMU AMC file with its ASF (found beside it if not given).

    Raises
    ------
    MotionError
        Unreadable file, or an AMC file without an ASF skeleton.
    """
    p = Path(path)
    if p.suffix.lower() != ".amc":
        from offline.motion.bvh import read_bvh

        return check_plausible(read_bvh(p))
    from offline.motion.amc import read_amc

    if asf is None:
        if not p.is_file():
            raise MotionError(f"cannot read {str(p)!r}: no such file")
        found = _asf_for(p)
        if found is None:
            raise MotionError(f"{str(p)!r}: no ASF skeleton beside it (expected e.g. 01.asf)")
        asf = found
    return check_plausible(read_amc(p, Path(asf)))


MAX_TURN_DEG_S: float = 1500.0
"""A clip whose typical frame turns some joint faster than this is refused [degrees/s]:
the fastest human joints (a wrist flick, a spin's root) reach 1,000-2,000 degrees/s for a
moment, never for half of a clip (the shipped moves and the CMU salsa takes: at most 482
in their median frame)."""


def check_plausible(motion: Motion) -> Motion:
    """``motion`` if a body could have made it.

    Raises
    ------
    MotionError
        In the median frame some joint turns faster than :data:`MAX_TURN_DEG_S` (the
        angles are not degrees, or the frames are not in order).
    """
    from offline.motion.skeleton import quat_mul

    if motion.n_frames < 3:
        return motion
    q = motion.rotations
    conj = q[:-1] * np.array([-1.0, -1.0, -1.0, 1.0])
    rel = quat_mul(conj, q[1:])
    angle = 2.0 * np.degrees(np.arccos(np.clip(np.abs(rel[..., 3]), 0.0, 1.0)))  # (T-1, J)
    typical = float(np.median(angle.max(axis=1))) * motion.fps
    if typical > MAX_TURN_DEG_S:
        j = int(np.argmax(np.median(angle, axis=0)))
        raise MotionError(
            f"{motion.name or 'clip'}: joint {motion.skeleton.names[j]!r} turns about "
            f"{typical:.0f} degrees/s in a typical frame, more than a body can "
            f"({MAX_TURN_DEG_S:g}); are the angles in degrees and the frame time right?"
        )
    return motion


def analyse_motion(
    motion: Motion, params: FeatureParams | None = None
) -> tuple[BodyFrames, MotionFeatures]:
    """The body model and features of one clip (no cache)."""
    if motion.n_frames < 3:
        raise MotionError(f"{motion.name}: {motion.n_frames} frames is too short to analyse")
    body = body_frames(motion, map_skeleton(motion.skeleton, name=motion.name))
    return body, motion_features(body, params)


def _analyse_in_pool(
    jobs: list[tuple[int, tuple[str, Path, Path | None, FeatureParams, Path]]],
    results: list[ClipAnalysis | str | None],
    helpers: int,
    done: Callable[[int], object],
) -> None:
    """Run ``jobs`` on this process and ``helpers`` worker processes at once.

    The jobs are ordered biggest file first. This process takes them from the end while
    the workers start (a spawned worker spends 0.2-0.3 s importing numpy and ``offline``
    before its first clip) and take them from the front; each worker has at most two
    waiting, one near the end, so that the last jobs are short and nobody holds one that an
    idle process could run. Results go into ``results[i]``; ``done(1)`` is called per
    finished job. Workers are spawned, not
    forked: the caller may hold a window, an audio stream, threads. If no worker can start
    (a main module that spawn cannot import, no processes allowed), this process does it
    all.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # the biggest files first: the workers take from the front, this process from the back,
    # and the last jobs, whoever runs them, are the shortest
    queue = collections.deque(sorted(jobs, key=lambda j: -_file_size(j[1][1])))
    inflight: dict[Future[ClipAnalysis | str], int] = {}
    by_index = dict(jobs)

    def collect(futures: set[Future[ClipAnalysis | str]]) -> None:
        for fut in futures:
            results[inflight.pop(fut)] = fut.result()
            done(1)

    try:
        with ProcessPoolExecutor(helpers, mp_context=multiprocessing.get_context("spawn")) as pool:
            while queue or inflight:
                # two jobs a worker while there are plenty, so that none waits for this
                # process to hand out the next; one near the end, so that none is left
                # holding a job that this process, idle, could have run
                room = 2 * helpers if len(queue) > 2 * helpers else helpers
                while queue and len(inflight) < room:
                    i, job = queue.popleft()
                    inflight[pool.submit(_analyse_job, job)] = i
                if queue:
                    i, job = queue.pop()
                    results[i] = _analyse_job(job)
                    done(1)
                    collect({f for f in inflight if f.done()})
                else:
                    finished, _ = wait(set(inflight), return_when=FIRST_COMPLETED)
                    collect(finished)
    except (BrokenProcessPool, OSError):
        for i, job in by_index.items():
            if results[i] is None:
                results[i] = _analyse_job(job)
                done(1)


def _file_size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _entry_path(rel: str, path: Path, asf: Path | None, params: FeatureParams, cache: Path) -> Path:
    try:
        key = _cache_key(path, asf, params)
    except OSError as e:
        raise MotionError(f"{rel}: cannot read it ({e.strerror or e})") from None
    return cache / f"{key}.npz"


def _analyse_job(job: tuple[str, Path, Path | None, FeatureParams, Path]) -> ClipAnalysis | str:
    """One clip read, cleaned, analysed and saved to its cache ``entry`` (in a worker
    process, or here): the analysis, or why the clip is skipped."""
    rel, path, asf, params, entry = job
    clip = _analyse(rel, path, asf, params, entry.stem)
    if isinstance(clip, ClipAnalysis):
        _save_entry(entry, clip)
    return clip


def _analyse(
    rel: str, path: Path, asf: Path | None, params: FeatureParams, key: str
) -> ClipAnalysis | str:
    """One clip read, cleaned and analysed: the analysis, or why the clip is skipped."""
    try:
        motion = read_clip(path, asf)
        motion = Motion(
            motion.skeleton,
            motion.fps,
            motion.root_positions,
            motion.rotations,
            motion.translations,
            name=rel,
        )
        motion, cleanup = clean_clip(motion)
        body, feats = analyse_motion(motion, params)
        ratio, frames = _skating(motion)
        return ClipAnalysis(rel, motion, body, feats, key, cleanup, ratio, skating_frames=frames)
    except DanceError as e:
        return str(e)
    except Exception as e:  # a bug in one file's analysis must not stop the library
        return f"internal error: {type(e).__name__}: {e}"


DASK_SCHEMES = ("dask://", "tcp://")
"""``--workers`` values that name a Dask scheduler (``dask://`` is read as ``tcp://``)."""


def _analyse_sent(
    rel: str,
    files: list[tuple[str, bytes]],
    params: FeatureParams,
    key: str,
) -> ClipAnalysis | str:
    """:func:`_analyse` on a Dask worker, from the bytes of the clip's file (and its ASF)
    written to a temporary folder there: a worker need not see this machine's folders."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="dance-clip-") as tmp:
        paths = []
        for name, data in files:
            paths.append(Path(tmp) / name)
            paths[-1].write_bytes(data)
        return _analyse(rel, paths[0], paths[1] if len(paths) > 1 else None, params, key)


def _analyse_on_dask(
    jobs: list[tuple[int, tuple[str, Path, Path | None, FeatureParams, Path]]],
    results: list[ClipAnalysis | str | None],
    address: str,
    done: Callable[[int], object],
) -> None:
    """Run ``jobs`` on the workers of the Dask cluster whose scheduler is at ``address``.

    Each job carries its files' bytes; the analysis comes back here, and its cache entry is
    written here, so that the cache stays the single source whatever the cluster. At most
    two jobs per worker thread are in flight (a 100x library's files are 3 GB). A job whose
    worker dies is a skipped clip with the reason.

    Raises
    ------
    ParameterError
        ``distributed`` is not installed, the scheduler cannot be reached, or it has no
        workers.
    """
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ParameterError(
            f"--workers {address}: the Dask backend needs the 'distributed' package "
            "(pip install 'realtime-dance[cluster]')"
        ) from None
    url = "tcp://" + address.removeprefix("dask://").removeprefix("tcp://")
    try:
        client = Client(url, timeout=5, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise ParameterError(
            f"cannot reach the Dask scheduler at {address} ({e}); start one (`dask scheduler`, "
            f"then `dask worker {url}` on each machine) or give --workers a number of processes"
        ) from None
    with client:
        threads = sum(client.nthreads().values())
        if threads == 0:
            raise ParameterError(
                f"the Dask scheduler at {address} has no workers; start some "
                f"(`dask worker {url}`) or give --workers a number of processes"
            )
        queue = collections.deque(jobs)
        inflight: dict[object, tuple[int, Path]] = {}
        finished = as_completed(loop=client.loop)

        def submit() -> None:
            i, (rel, path, asf, params, entry) = queue.popleft()
            files = [(p.name, p.read_bytes()) for p in (path, asf) if p is not None]
            fut = client.submit(_analyse_sent, rel, files, params, entry.stem, pure=False)
            inflight[fut] = (i, entry)
            finished.add(fut)

        while queue and len(inflight) < 2 * threads:
            submit()
        for fut in finished:
            i, entry = inflight.pop(fut)
            try:
                res = fut.result()
            except Exception as e:  # the worker died (a KilledWorker) or was lost
                res = f"the Dask worker analysing it failed: {type(e).__name__}: {e}"
            if isinstance(res, ClipAnalysis):
                _save_entry(entry, res)
            results[i] = res
            done(1)
            if queue:
                submit()


def _skating(motion: Motion) -> tuple[float, np.ndarray | None]:
    """:func:`offline.metrics.foot_skating_ratio` of a clip and the frames it counts
    (shape (T,), bool); 0 and None for a rig without recognisable feet."""
    from offline.metrics import foot_skating

    if motion.n_frames <= 2:
        return 0.0, np.zeros(motion.n_frames, dtype=bool)
    try:
        frames = np.asarray(foot_skating(motion).skating.any(axis=0), dtype=bool)
    except DanceError:  # a skeleton without recognisable feet
        return 0.0, None
    return float(frames.mean()), frames


def _save_entry(entry: Path, clip: ClipAnalysis) -> None:
    """Write a cache entry; a cache that cannot be written is silently skipped."""
    m, b, f = clip.motion, clip.body, clip.features
    sk = m.skeleton
    meta = {
        "names": list(sk.names),
        "channels": [list(c) for c in sk.channels],
        "end_sites": [None if e is None else list(map(float, e)) for e in sk.end_sites],
        "fps": m.fps,
        "params": f.params,
        "repaired_frames": clip.cleanup.repaired_frames,
        "floor_shift_m": clip.cleanup.floor_shift_m,
        "foot_skating": clip.foot_skating,
    }
    arrays = {
        "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
        "parents": sk.parents,
        "offsets": sk.offsets,
        "root_positions": m.root_positions,
        "rotations": m.rotations,
        "origin": b.origin,
        "axes": b.axes,
        "links": b.links,
        "lengths": b.lengths,
        "weight_effort": f.weight_effort,
        "keyposes": f.keyposes,
        "instant_intensity": f.instant_intensity,
        "interval_intensity": f.interval_intensity,
    }
    if m.translations is not None:
        arrays["translations"] = m.translations
    if clip.skating_frames is not None:
        arrays["skating_frames"] = clip.skating_frames.astype(np.uint8)
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(entry, what="cache entry") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)  # type: ignore[arg-type]
    except (OSError, DanceError):
        pass


_FRAME_ARRAYS = frozenset({"root_positions", "rotations", "origin", "axes", "links", "lengths"})


def _load_entry(entry: Path, rel: str, key: str) -> ClipAnalysis:
    """A clip from its cache entry: its features, skeleton and length now, its motion and
    body frames when first asked for (:class:`ClipAnalysis`)."""
    with np.load(entry, allow_pickle=False) as z:
        missing = _FRAME_ARRAYS - set(z.files)
        if missing:  # an entry that could not give its motion later is made again now
            raise ValueError(f"cache entry {entry} lacks {sorted(missing)}")
        meta = json.loads(bytes(z["meta"]).decode())
        sk = Skeleton(
            tuple(meta["names"]),
            z["parents"],
            z["offsets"],
            tuple(tuple(c) for c in meta["channels"]),
            tuple(None if e is None else np.array(e) for e in meta["end_sites"]),
        )
        fps = float(meta["fps"])
        n_frames = int(z["root_positions"].shape[0])
        feats = MotionFeatures(
            z["weight_effort"],
            z["keyposes"],
            z["instant_intensity"],
            z["interval_intensity"],
            fps,
            dict(meta["params"]),
        )
        cleanup = Cleanup(int(meta["repaired_frames"]), float(meta["floor_shift_m"]))
        skating = z["skating_frames"].astype(bool) if "skating_frames" in z.files else None
    return ClipAnalysis(
        rel,
        None,
        None,
        feats,
        key,
        cleanup,
        float(meta["foot_skating"]),
        entry=entry,
        _skeleton=sk,
        _n_frames=n_frames,
        skating_frames=skating,
    )


def _read_frames(entry: Path, rel: str, sk: Skeleton) -> tuple[Motion, BodyFrames]:
    """The motion and body frames of a cache entry (:func:`_save_entry`)."""
    with np.load(entry, allow_pickle=False) as z:
        fps = float(json.loads(bytes(z["meta"]).decode())["fps"])
        motion = Motion(
            sk,
            fps,
            z["root_positions"],
            z["rotations"],
            z["translations"] if "translations" in z.files else None,
            name=rel,
        )
        body = BodyFrames(z["origin"], z["axes"], z["links"], z["lengths"], fps)
    return motion, body
