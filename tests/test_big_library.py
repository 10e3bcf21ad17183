"""Libraries too big to search whole: the motion graph per pair, the rhythm index (issue 15)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import offline.synthesis.synthesize as synth_mod
from offline.errors import DanceError
from offline.motion.database import MotionDatabase, move_name
from offline.music import analyze_signal
from offline.synthesis.candidates import (
    INDEX_PERIODS_S,
    MAX_SLOT_BEATS,
    MIN_MOVES,
    RhythmIndex,
    find_candidates,
    make_slots,
    rhythm_index,
    rhythm_scores,
)
from offline.synthesis.ending import StanceJoints, library_standing_poses, standing_poses
from offline.synthesis.graph import build_graph
from realtime_dance.picker import Picker
from tests.cli_helpers import ROOT, run_dance
from tests.music_helpers import drums_under_chords

MOTIONS = ROOT / "assets" / "motions"
SR = 22050


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def library(cache: Path) -> MotionDatabase:
    return MotionDatabase.build(MOTIONS, cache_dir=cache, progress=False)


@pytest.fixture(scope="module")
def music():  # type: ignore[no-untyped-def]
    """24 s at 112 BPM: drums under A B A chords."""
    return analyze_signal(drums_under_chords("ABA", 112.0, seed=5, sr=SR), sr=SR, source="song")


def test_a_graph_computed_per_pair_gives_the_all_pairs_values(library, cache) -> None:  # type: ignore[no-untyped-def]
    dense = build_graph(library, cache_dir=cache)
    lazy = build_graph(library, cache_dir=cache, dense_max_nodes=0)
    assert dense.is_dense and not lazy.is_dense
    np.testing.assert_array_equal(lazy.node_clip, dense.node_clip)
    rng = np.random.default_rng(0)
    a = rng.choice(dense.node_clip.size, 40, replace=False)
    b = rng.choice(dense.node_clip.size, 30, replace=False)
    for got, want in zip(
        lazy.pairs(a, b), (dense.pose[np.ix_(a, b)], dense.move[np.ix_(a, b)]), strict=True
    ):
        assert got.shape == (40, 30) and got.dtype == np.float32
        np.testing.assert_allclose(got, want, atol=2e-6)
    for node in a[:10]:
        clip, t = int(dense.node_clip[node]), float(dense.node_time_s[node])
        assert lazy.nearest_node(clip, t + 0.01) == node
    # live dancing needs every pair: a clear error, not 25 GB of arrays
    with pytest.raises(DanceError, match=r"key-poses.*smaller --motions"):
        Picker(library, lazy)


def test_the_rhythm_index_is_eq22_on_a_steady_beat(library) -> None:  # type: ignore[no-untyped-def]
    clips = library.clips[::9]
    index = RhythmIndex.of_clips(clips)
    assert index.best.shape == (len(clips), INDEX_PERIODS_S.size, MAX_SLOT_BEATS)
    checked = 0
    for c, clip in enumerate(clips):
        keys = clip.features.keyposes_s
        for p in (30, 110, 170):
            period = float(index.periods_s[p])
            for n in (2, 4, 8):
                ok = keys + n * period <= clip.duration_s + 1e-9
                beats = period * np.arange(n)
                want = rhythm_scores(keys[ok], 1.0, beats, keys, n * period).max(initial=0.0)
                assert index.best[c, p, n - 1] == pytest.approx(want, abs=1e-6)
                checked += want > 0.5
    assert checked >= 10  # the comparison covered clips that do fit those beats


def test_a_library_above_the_limit_is_searched_among_its_best_ranked_clips(  # type: ignore[no-untyped-def]
    library, music, cache, monkeypatch
) -> None:
    whole = synth_mod.synthesize(music, library, cache_dir=str(cache))
    assert not list(cache.glob("rhythm-*.npz"))  # 68 clips: searched whole, no index
    keep = 12
    monkeypatch.setattr(synth_mod, "INDEX_MIN_CLIPS", keep)
    ranked = synth_mod.synthesize(music, library, cache_dir=str(cache))
    assert len(list(cache.glob("rhythm-*.npz"))) == 1
    index = rhythm_index(library, cache_dir=cache)  # read back from the cache
    np.testing.assert_array_equal(index.best, RhythmIndex.of_clips(library.clips).best)
    slots = make_slots(music)
    moves = [move_name(c.name) for c in library.clips]
    pools = [index.rank(s, list(range(len(library.clips))), keep, moves=moves) for s in slots]
    assert all(len(p) == keep for p in pools)
    assert all(c.clip in pool for c, pool in zip(ranked.chosen, pools, strict=True))
    # the tempo variants of one move do not fill the list: the search offers MIN_MOVES moves
    assert all(len({moves[c] for c in p}) >= MIN_MOVES for p in pools)
    # a fifth of the library gives a dance as well timed as the whole one
    got = np.mean([c.score for c in ranked.chosen])
    want = np.mean([c.score for c in whole.chosen])
    assert got >= want - 0.03, (got, want)
    assert ranked.coefficient >= whole.coefficient - 0.03


def test_the_standing_poses_come_back_from_the_cache_as_judged(library, cache, tmp_path) -> None:  # type: ignore[no-untyped-def]
    graph = build_graph(library, cache_dir=cache)
    skeleton = library.clips[0].motion.skeleton
    usable = np.array([c.motion.skeleton.names == skeleton.names for c in library.clips])
    usable = usable[graph.node_clip]
    joints = StanceJoints.of(skeleton)
    want = standing_poses(library, graph, usable, joints)
    first = library_standing_poses(library, graph, usable, joints, cache_dir=tmp_path)
    again = library_standing_poses(library, graph, usable, joints, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("stances-*.npz"))) == 1
    for a, b, c in zip(want, first, again, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    # fewer usable nodes are another question, with another answer
    fewer = usable & (graph.node_clip % 2 == 0)
    other = library_standing_poses(library, graph, fewer, joints, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("stances-*.npz"))) == 2
    assert set(other[0].tolist()) <= set(range(0, len(library.clips), 2))


def test_a_cached_clip_reads_its_frames_only_when_asked(tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    for name in ("arm_wave.bvh.gz", "bounce.bvh.gz"):
        (folder / name).write_bytes((MOTIONS / name).read_bytes())
    fresh = MotionDatabase.build(folder, cache_dir=tmp_path / "cache", progress=False, workers=1)
    cached = MotionDatabase.build(folder, cache_dir=tmp_path / "cache", progress=False)
    assert cached.cached == 2
    for a, b in zip(fresh.clips, cached.clips, strict=True):
        assert b._motion is None and b._body is None  # features, skeleton and length only
        assert (b.fps, b.n_frames, b.duration_s) == (a.fps, a.motion.n_frames, a.duration_s)
        assert b.skeleton.names == a.motion.skeleton.names
        np.testing.assert_array_equal(b.features.keyposes, a.features.keyposes)
        assert b._motion is None  # still: none of that read the frames
        # (a motion normalises its quaternions when made: the saved ones again, to rounding)
        np.testing.assert_allclose(b.motion.rotations, a.motion.rotations, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(b.body.links, a.body.links)
    # an entry removed after the build: a clear error when its frames are wanted
    late = MotionDatabase.build(folder, cache_dir=tmp_path / "cache", progress=False)
    gone, damaged = (c.entry for c in late.clips)
    assert gone is not None and damaged is not None
    gone.unlink()
    with pytest.raises(DanceError, match=r"cannot be read any more.*run the command again"):
        late.clips[0].motion  # noqa: B018
    # one damaged after the build (its frames' bytes overwritten): removed with the error,
    # so that the next build analyses the clip again instead of failing the same way
    data = bytearray(damaged.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 4096] = bytes(4096)
    damaged.write_bytes(bytes(data))
    with pytest.raises(DanceError, match=r"cannot be read any more"):
        late.clips[1].body  # noqa: B018
    assert not damaged.exists()
    rebuilt = MotionDatabase.build(folder, cache_dir=tmp_path / "cache", progress=False)
    assert rebuilt.analysed == 2 and len(rebuilt.clips) == 2


def _copies(tmp_path: Path, names: tuple[str, ...], n: int) -> Path:
    """A folder of ``n`` byte-identical copies of each of the default library's ``names``."""
    folder = tmp_path / "copies"
    folder.mkdir(parents=True)
    for name in names:
        data = (MOTIONS / name).read_bytes()
        for k in range(n):
            (folder / name.replace(".bvh.gz", f"_copy{k}.bvh.gz")).write_bytes(data)
    return folder


def test_a_slot_offers_a_piece_once_however_many_copies_hold_it(music, tmp_path) -> None:  # type: ignore[no-untyped-def]
    names = ("arm_wave.bvh.gz", "bounce.bvh.gz", "sway.bvh.gz")
    db = MotionDatabase.build(_copies(tmp_path, names, 3), cache_dir=tmp_path, progress=False)
    assert len(db.clips) == 9
    for slot in make_slots(music):
        shown = [
            (c.clip // 3, round(c.start_s, 4), c.stretch, c.half_time, c.phase)
            for c in find_candidates(slot, db.clips)
        ]
        assert shown and len(shown) == len(set(shown))  # no copy offers what another does


def test_the_ranked_clips_spread_over_the_copies_of_different_takes(music, tmp_path) -> None:  # type: ignore[no-untyped-def]
    names = ("arm_wave.bvh.gz", "bounce.bvh.gz", "sway.bvh.gz", "march.bvh.gz")
    db = MotionDatabase.build(_copies(tmp_path, names, 6), cache_dir=tmp_path, progress=False)
    index = RhythmIndex.of_clips(db.clips)
    family = index.families
    assert len(set(family.tolist())) == len(names)  # copies share a family, takes do not
    assert all(len(set(family[k : k + 6].tolist())) == 1 for k in range(0, 24, 6))
    moves = [move_name(c.name) for c in db.clips]
    for slot in make_slots(music):
        top = index.rank(slot, list(range(len(db.clips))), MIN_MOVES, moves=moves)
        # one place per family before any family has a second (keep // MIN_MOVES = 1)
        assert len({int(family[c]) for c in top[: len(names)]}) == len(names)


def test_db_build_of_a_big_library_makes_its_rhythm_index_too(tmp_path: Path) -> None:
    from offline.synthesis.candidates import INDEX_MIN_CLIPS

    folder = _copies(tmp_path, ("arm_wave.bvh.gz",), INDEX_MIN_CLIPS + 1)
    cache = tmp_path / "cache"
    r = run_dance("db", "build", str(folder), "--cache", str(cache), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"rhythm index of the {INDEX_MIN_CLIPS + 1} clips ready" in r.stdout
    assert len(list(cache.glob("rhythm-*.npz"))) == 1
    small = _copies(tmp_path / "small", ("arm_wave.bvh.gz",), 3)
    r = run_dance("db", "build", str(small), "--cache", str(cache), cwd=tmp_path)
    assert r.returncode == 0 and "rhythm index" not in r.stdout
