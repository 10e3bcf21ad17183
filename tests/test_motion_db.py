"""The motion library (MotionDatabase, cache) and its command line, on real files."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline.errors import ParameterError
from offline.motion import database as dbm
from offline.motion.bvh import write_bvh
from offline.motion.database import MotionDatabase
from offline.motion.features import FeatureParams
from tests.cli_helpers import ROOT, run_dance
from tests.motion_helpers import cmu_like_skeleton, min_jerk, still_motion, with_joint_rotation

MOTIONS = ROOT / "assets" / "motions"

SALSA = ROOT.parent / "shared" / "data" / "motion" / "cmu_salsa"
SALSA_FILES = sorted(SALSA.glob("*.bvh")) if SALSA.is_dir() else []
need_salsa = pytest.mark.skipif(not SALSA_FILES, reason=f"no CMU salsa clips in {SALSA}")


def dance(*args: str, cwd: Path, cache: Path) -> subprocess.CompletedProcess[str]:
    return run_dance(*args, cwd=cwd, env={"DANCE_CACHE_DIR": str(cache)})


def waving_clip(seconds: float = 3.0, fps: float = 60.0, *, period_s: float = 0.5):
    """The right arm waves between two poses, stopping every ``period_s``."""
    n = int(seconds * fps)
    m = still_motion(cmu_like_skeleton(), n, fps=fps)
    per = int(period_s * fps)
    phase = np.arange(n) % per / per
    up = (np.arange(n) // per) % 2 == 0
    s = np.interp(phase, np.linspace(0, 1, per), min_jerk(per))
    angle = np.where(up, s, 1 - s) * 1.2
    return with_joint_rotation(m, "rShldr", Rotation.from_rotvec(angle[:, None] * [0, 0, 1]))


@pytest.fixture
def library(tmp_path: Path) -> Path:
    lib = tmp_path / "lib"
    (lib / "sub").mkdir(parents=True)
    write_bvh(waving_clip(), lib / "wave.bvh", on_floor=True)
    write_bvh(waving_clip(period_s=0.4), lib / "sub" / "fast_wave.bvh", on_floor=True)
    text = (lib / "wave.bvh").read_text()
    (lib / "broken.bvh").write_text(text[: len(text) // 3])  # cut inside the frames
    (lib / "notes.txt").write_text("not a motion file")
    return lib


def test_build_reports_the_bad_file_and_keeps_the_good(library: Path, tmp_path: Path) -> None:
    db = MotionDatabase.build(library, cache_dir=tmp_path / "cache", progress=False)
    assert [c.name for c in db.clips] == ["sub/fast_wave.bvh", "wave.bvh"]
    assert [name for name, _ in db.skipped] == ["broken.bvh"]
    assert "broken.bvh" in db.skipped[0][1] or "frame" in db.skipped[0][1]
    wave = db.clip("wave")
    # 3 s of waving with a stop every 0.5 s: key-poses at the stops inside the clip
    np.testing.assert_allclose(wave.features.keyposes_s, np.arange(1, 6) * 0.5, atol=0.05)


def test_second_build_does_no_analysis(
    library: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cache = tmp_path / "cache"
    first = MotionDatabase.build(library, cache_dir=cache, progress=False)
    assert first.analysed == 2 and first.cached == 0

    def no_analysis(*args: object, **kwargs: object) -> None:
        raise AssertionError("analysed a clip that was in the cache")

    monkeypatch.setattr(dbm, "analyse_motion", no_analysis)
    monkeypatch.setattr(dbm, "read_clip", no_analysis)
    second = MotionDatabase.build(library, cache_dir=cache, progress=False)
    assert second.analysed == 0 and second.cached == 2
    for a, b in zip(first.clips, second.clips, strict=True):
        np.testing.assert_array_equal(a.features.keyposes, b.features.keyposes)
        np.testing.assert_allclose(a.body.links, b.body.links)
        np.testing.assert_allclose(a.motion.positions(), b.motion.positions())
        # the frames a foot slides in, kept for the candidate search's skating term
        assert a.skating_frames is not None and b.skating_frames is not None
        assert b.skating_frames.shape == (b.n_frames,) and b.skating_frames.dtype == bool
        np.testing.assert_array_equal(a.skating_frames, b.skating_frames)
        assert float(b.skating_frames.mean()) == pytest.approx(b.foot_skating)


def test_cache_follows_content_and_parameters(library: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    MotionDatabase.build(library, cache_dir=cache, progress=False)
    other = MotionDatabase.build(
        library, cache_dir=cache, params=FeatureParams(smooth_s=0.05), progress=False
    )
    assert other.analysed == 2  # new parameters, new analysis
    write_bvh(waving_clip(seconds=2.0), library / "wave.bvh", on_floor=True)
    again = MotionDatabase.build(library, cache_dir=cache, progress=False)
    assert again.analysed == 1 and again.cached == 1  # only the changed file
    assert again.clip("wave").duration_s == pytest.approx(2.0 - 1 / 60)


def test_a_damaged_cache_entry_is_remade(library: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    MotionDatabase.build(library, cache_dir=cache, progress=False)
    for entry in cache.glob("*.npz"):
        entry.write_bytes(b"garbage")
    db = MotionDatabase.build(library, cache_dir=cache, progress=False)
    assert db.analysed == 2 and len(db.clips) == 2


@need_salsa
def test_salsa_clips_load_map_and_have_sane_keypose_rates(tmp_path: Path) -> None:
    db = MotionDatabase.build(SALSA, cache_dir=tmp_path / "cache", progress=False)
    assert len(db.clips) == 14 and not db.skipped
    for clip in db.clips:
        rate = clip.features.keypose_rate()
        assert 0.5 <= rate <= 4.0, (clip.name, rate)
        assert clip.motion.fps == pytest.approx(120.0)
        assert np.all(np.isfinite(clip.features.interval_intensity))


def test_cli_db_build_and_info(library: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    r = dance("db", "build", str(library), cwd=tmp_path, cache=cache)
    assert r.returncode == 0, r.stderr
    assert "2 clips" in r.stdout and "2 analysed" in r.stdout and "broken.bvh" in r.stdout
    r = dance("db", "info", str(library), "--json", "info.json", cwd=tmp_path, cache=cache)
    assert r.returncode == 0, r.stderr
    assert "wave.bvh" in r.stdout and "key-poses" in r.stdout and "skipped" in r.stdout
    import json

    info = json.loads((tmp_path / "info.json").read_text())
    assert info["n_clips"] == 2 and info["skipped"][0]["file"] == "broken.bvh"
    wave = next(c for c in info["clips"] if c["name"] == "wave.bvh")
    assert wave["keyposes"] == 5 and wave["fps"] == 60.0


def test_cli_motion_plot(library: Path, tmp_path: Path) -> None:
    r = dance(
        "motion-plot",
        str(library / "wave.bvh"),
        "--plot",
        "w.png",
        cwd=tmp_path,
        cache=tmp_path / "c",
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "w.png").read_bytes()[:4] == b"\x89PNG"
    assert "5 key-poses" in r.stdout


def _valid_text() -> str:
    from offline.motion.bvh import format_bvh

    return format_bvh(waving_clip(seconds=1.0))


def _frames_line_says(n: int) -> str:
    text = _valid_text()
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("Frames:"))
    lines[i] = f"Frames: {n}"
    return "\n".join(lines) + "\n"


def _replace_value(new: str) -> str:
    lines = _valid_text().splitlines()
    vals = lines[-3].split()
    vals[7] = new
    lines[-3] = " ".join(vals)
    return "\n".join(lines) + "\n"


def _legless() -> str:
    text = _valid_text()
    for a, b in (
        ("lThigh", "lKnot"),
        ("rThigh", "rKnot"),
        ("lShin", "lAa"),
        ("rShin", "rAa"),
        ("lFoot", "lBb"),
        ("rFoot", "rBb"),
    ):
        text = text.replace(f"JOINT {a}\n", f"JOINT {b}\n")
    return text


BAD = [
    ("missing", None, "does not exist"),
    ("empty", "", "empty"),
    ("truncated", "HIERARCHY\nROOT hip\n{\n  OFFSET 0 0 0\n", ""),
    ("frames larger than the data", "FRAMES+", "Frames"),
    ("non-numeric", "TEXT", "number"),
    ("NaN channel", "NAN", "NaN"),
    ("zero frame time", "ZERO", "Frame Time"),
    ("no legs", "LEGLESS", "l_thigh"),
]


@pytest.mark.parametrize(("case", "content", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_bvh_through_the_cli(
    tmp_path: Path, case: str, content: str | None, message: str
) -> None:
    path = tmp_path / "clip.bvh"
    if content == "FRAMES+":
        content = _frames_line_says(500)
    elif content == "TEXT":
        content = _replace_value("abc")
    elif content == "NAN":
        content = _replace_value("nan")
    elif content == "ZERO":
        content = _valid_text().replace("Frame Time: 0.016666667", "Frame Time: 0")
        assert "Frame Time: 0\n" in content
    elif content == "LEGLESS":
        content = _legless()
    if content is not None:
        path.write_text(content)
    r = dance("motion-plot", str(path), "--plot", "out.png", cwd=tmp_path, cache=tmp_path / "c")
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dance: error:") and "clip.bvh" in lines[0]
    assert message.lower() in lines[0].lower(), lines[0]
    assert "Traceback" not in r.stderr and not (tmp_path / "out.png").exists()


def test_cli_folder_errors(tmp_path: Path) -> None:
    r = dance("db", "build", str(tmp_path / "nowhere"), cwd=tmp_path, cache=tmp_path / "c")
    assert r.returncode == 2 and "does not exist" in r.stderr
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "x.bvh").write_text("HIERARCHY\n")
    r = dance("db", "build", str(bad), cwd=tmp_path, cache=tmp_path / "c")
    assert r.returncode == 2 and "no usable motion clip" in r.stderr and "x.bvh" in r.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    r = dance("db", "info", str(empty), cwd=tmp_path, cache=tmp_path / "c")
    assert r.returncode == 2 and "no BVH or AMC files" in r.stderr


def test_move_name_joins_the_tempo_variants_of_a_move() -> None:
    from offline.motion.database import move_name

    assert move_name("march_175bpm.bvh") == move_name("march.bvh") == "march.bvh"
    assert move_name("step_touch_clap_96bpm.bvh") == "step_touch_clap.bvh"
    assert move_name("march_112bpm.bvh.gz") == move_name("march.bvh.gz") == "march.bvh.gz"
    assert move_name("cmu_salsa/60_01.bvh") == "cmu_salsa/60_01.bvh"
    assert move_name("bpm_test.bvh") == "bpm_test.bvh"  # no number: not a variant


def test_a_pool_of_workers_builds_the_same_library(tmp_path: Path) -> None:
    """Clips not in the cache are analysed by worker processes; the library is the same."""
    import shutil

    lib = tmp_path / "lib"
    lib.mkdir()
    for name in sorted(p.name for p in MOTIONS.glob("*.bvh.gz"))[:6]:
        shutil.copy(MOTIONS / name, lib / name)
    (lib / "broken.bvh").write_text("HIERARCHY\nROOT\n")
    one = MotionDatabase.build(lib, cache_dir=tmp_path / "c1", progress=False, workers=1)
    two = MotionDatabase.build(lib, cache_dir=tmp_path / "c2", progress=False, workers=2)
    assert two.analysed == 6 and two.cached == 0
    assert [c.name for c in two.clips] == [c.name for c in one.clips]
    for a, b in zip(one.clips, two.clips, strict=True):
        np.testing.assert_array_equal(a.features.keyposes, b.features.keyposes)
        np.testing.assert_array_equal(a.motion.rotations, b.motion.rotations)
    assert [name for name, _ in two.skipped] == ["broken.bvh"] == [n for n, _ in one.skipped]
    # the workers wrote the cache: the next build loads everything from it
    again = MotionDatabase.build(lib, cache_dir=tmp_path / "c2", progress=False, workers=2)
    assert again.cached == 6 and again.analysed == 0
    with pytest.raises(ParameterError, match="workers=0"):
        MotionDatabase.build(lib, cache_dir=tmp_path / "c3", progress=False, workers=0)


def test_a_pool_that_cannot_start_leaves_the_work_to_this_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import concurrent.futures
    import shutil
    from concurrent.futures.process import BrokenProcessPool

    class Broken:
        def __init__(self, *args: object, **kwargs: object) -> None:
            raise BrokenProcessPool("no worker could start")

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", Broken)
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in sorted(p.name for p in MOTIONS.glob("*.bvh.gz"))[:3]:
        shutil.copy(MOTIONS / name, lib / name)
    db = MotionDatabase.build(lib, cache_dir=tmp_path / "c", progress=False, workers=2)
    assert len(db.clips) == 3 and db.analysed == 3 and not db.skipped
