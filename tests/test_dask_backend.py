"""`--workers dask://HOST:PORT`: the library analysed on a Dask cluster's workers (issue 15)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from offline.motion.database import MotionDatabase
from tests.cli_helpers import ROOT, run_dance

distributed = pytest.importorskip(
    "distributed", reason="the Dask backend's package is not installed (the 'cluster' extra)"
)

MOTIONS = ROOT / "assets" / "motions"


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """A real Dask cluster on this machine: a scheduler and two worker processes."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        yield cluster.scheduler_address.replace("tcp://", "dask://")


@pytest.fixture()
def folder(tmp_path: Path) -> Path:
    out = tmp_path / "clips"
    out.mkdir()
    for name in ("arm_wave.bvh.gz", "bounce.bvh.gz", "arm_pump_101bpm.bvh.gz"):
        shutil.copy(MOTIONS / name, out / name)
    (out / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")  # a file that cannot be read
    return out


def test_a_library_analysed_on_dask_workers_is_the_one_analysed_here(  # type: ignore[no-untyped-def]
    scheduler, folder, tmp_path
) -> None:
    remote, local = tmp_path / "remote-cache", tmp_path / "local-cache"
    r = run_dance(
        "db", "build", str(folder), "--cache", str(remote), "--workers", scheduler, cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    assert "3 clips" in r.stdout and "3 analysed" in r.stdout
    assert "skipped broken.bvh" in r.stdout
    # the entries were written here, from what the workers sent back
    assert len(list(remote.glob("*.npz"))) == 3
    again = MotionDatabase.build(folder, cache_dir=remote, progress=False)
    assert again.cached == 3 and again.analysed == 0
    here = MotionDatabase.build(folder, cache_dir=local, progress=False, workers=1)
    assert [c.name for c in again.clips] == [c.name for c in here.clips]
    assert [c.key for c in again.clips] == [c.key for c in here.clips]
    # equal to rounding (Dask runs its workers' BLAS on one thread, which sums in another
    # order), the key-poses exactly
    for a, b in zip(again.clips, here.clips, strict=True):
        np.testing.assert_allclose(a.motion.rotations, b.motion.rotations, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.features.keyposes, b.features.keyposes)
        np.testing.assert_allclose(
            a.features.instant_intensity, b.features.instant_intensity, rtol=1e-9, atol=1e-12
        )
        assert a.foot_skating == pytest.approx(b.foot_skating, abs=1e-9)


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    cache = tmp_path / "cache"
    r = run_dance(
        "db",
        "build",
        str(folder),
        "--cache",
        str(cache),
        "--workers",
        "dask://127.0.0.1:9",
        cwd=tmp_path,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the Dask scheduler at dask://127.0.0.1:9" in lines[0]
    assert "Traceback" not in r.stderr
    assert not list(cache.glob("*.npz"))


@pytest.mark.parametrize("value", ["ftp://host:1", "dask://", "many"])
def test_workers_must_be_a_number_or_a_scheduler(folder, tmp_path, value: str) -> None:  # type: ignore[no-untyped-def]
    r = run_dance(
        "db", "build", str(folder), "--cache", str(tmp_path), "--workers", value, cwd=tmp_path
    )
    assert r.returncode == 2
    assert "--workers" in r.stderr and "Traceback" not in r.stderr
