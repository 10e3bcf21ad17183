"""The cleaned CMU salsa clips of the default library (``assets/motions/cmu_salsa``).

They are checked as shipped (what a fresh checkout dances with), and, where the shared data
is present, against a fresh run of ``scripts/clean_cmu_salsa.py``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from offline.metrics import foot_points
from offline.motion.bvh import read_bvh
from offline.motion.skeleton import Motion

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = ROOT / "assets" / "motions"
MOCAP = MOTIONS / "cmu_salsa"
SRC = ROOT.parent / "shared" / "data" / "motion" / "cmu_salsa"


@pytest.fixture(scope="module")
def clips() -> dict[str, Motion]:
    paths = sorted(MOCAP.glob("*.bvh"))
    return {p.name: read_bvh(p) for p in paths}


def test_all_fourteen_takes_on_the_procedural_skeleton(clips: dict[str, Motion]) -> None:
    names = {f"{s}_{t:02d}.bvh" for s in (60, 61) for t in range(1, 8)}
    assert set(clips) == names
    like = read_bvh(MOTIONS / "step_touch.bvh.gz").skeleton
    for name, m in clips.items():
        assert m.skeleton.same_as(like), name
        assert m.fps == pytest.approx(60.0), name
        assert 13.0 <= m.duration_s <= 19.0, name


def test_no_capture_glitch_left(clips: dict[str, Motion]) -> None:
    for name, m in clips.items():
        p = m.positions()
        speed = np.linalg.norm(np.diff(p, axis=0), axis=2).max(axis=1) * m.fps  # [m/s]
        assert speed[:6].max() < 6.0, f"{name} starts with a jump of {speed[:6].max():.1f} m/s"
        assert speed.max() < 10.0, f"{name}: a joint at {speed.max():.1f} m/s"
        q = m.rotations  # a flip about a bone moves no joint: the turn per frame
        turn = 2 * np.degrees(np.arccos(np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0, 1)))
        assert turn.max() <= 32.0 * 60.0 / m.fps, f"{name}: a joint turns {turn.max():.0f} deg"


def test_every_clip_stands_on_one_floor_and_never_through_it(clips: dict[str, Motion]) -> None:
    for name, m in clips.items():
        feet = foot_points(m)  # (2 feet, 2 points, T, 3)
        low = feet[..., 1].min(axis=1)  # (2, T)
        toe_speed = np.linalg.norm(np.gradient(feet[:, 1], axis=1), axis=-1) * m.fps
        stance = toe_speed < 0.15
        assert stance.mean() > 0.05, name
        assert abs(np.median(low[stance])) < 0.01, f"{name}: stance at {np.median(low[stance])}"
        assert low.min() > -1e-3, f"{name}: a foot {-low.min():.3f} m below the floor"


def test_the_library_fits_and_credits_cmu() -> None:
    total = sum(p.stat().st_size for p in MOTIONS.rglob("*") if p.is_file())
    assert total <= 15_000_000, f"{total / 1e6:.1f} MB"
    credit = "The data used in this project was obtained from mocap.cs.cmu.edu"
    for readme in (MOCAP / "README.md", ROOT / "README.md"):
        assert credit in " ".join(readme.read_text().split()), readme


@pytest.mark.skipif(not SRC.is_dir(), reason=f"the CMU salsa source clips are not at {SRC}")
def test_the_shipped_clips_are_what_the_script_writes(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "clean_cmu_salsa.py"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    for p in sorted(MOCAP.iterdir()):
        fresh, shipped = (tmp_path / p.name).read_text(), p.read_text()
        if not p.name.endswith(".bvh"):
            assert fresh == shipped, p.name
            continue
        # the hierarchy, frame count and rate exactly; the channel values to the last digit
        # written (numpy releases round an Euler angle's last digit differently now and then)
        head_f, _, body_f = fresh.partition("Frame Time:")
        head_s, _, body_s = shipped.partition("Frame Time:")
        assert head_f == head_s, p.name
        a, b = (np.array(t.split(), dtype=np.float64) for t in (body_f, body_s))
        assert a.shape == b.shape, p.name
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1.5e-4, err_msg=p.name)
