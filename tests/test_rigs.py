"""Rigs as exporters write them: Bandai Namco and Mixamo layouts, helper bones, zero-length
End Sites, through the body model and through ``db build``, ``synth`` and ``play``.

The two fixtures (``tests/data/make_rig_fixtures.py``) carry one of our default clips on
the exporters' joint layouts, with positions equal to the source clip's to 1e-15 m, so
the body model of a rig can be compared with the source's link by link.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import ROOT, run_dance

from offline.errors import MotionError
from offline.motion import body as B
from offline.motion.bvh import read_bvh
from offline.motion.skeleton import Motion, Skeleton

DATA = Path(__file__).parent / "data"
SOURCE = DATA / "rig_source.bvh"
MUSIC = ROOT / "assets" / "music" / "demo.ogg"
RIGS = ["bandai_rig.bvh", "mixamo_rig.bvh"]
HANDS = {B.LINK_NAMES.index("l_hand"), B.LINK_NAMES.index("r_hand")}
FEET = {B.LINK_NAMES.index("l_foot"), B.LINK_NAMES.index("r_foot")}
SPINE = {B.LINK_NAMES.index("spine"), B.LINK_NAMES.index("neck")}


def _source() -> Motion:
    return read_bvh(SOURCE)


def test_bandai_rig_maps_hips_not_its_floor_root_and_extends_the_bare_hands() -> None:
    m = read_bvh(DATA / "bandai_rig.bvh")
    assert m.fps == 30.0
    bm = B.map_skeleton(m.skeleton)
    names = m.skeleton.names
    assert names[bm.joints["pelvis"]] == "Hips" and names[0] == "joint_Root"
    # Hand_L's End Site is at its origin and it has no finger: the hand continues the forearm
    assert bm.extended["l_hand_end"] == (names.index("Hand_L"), names.index("LowerArm_L"))
    got, ref = B.body_frames(m), B.body_frames(_source())
    same = [i for i in range(len(B.LINKS)) if i not in HANDS]
    np.testing.assert_allclose(got.links[:, same], ref.links[:, same], atol=1e-9)
    np.testing.assert_allclose(got.origin, ref.origin, atol=1e-9)
    forearm = [B.LINK_NAMES.index("l_forearm"), B.LINK_NAMES.index("r_forearm")]
    np.testing.assert_allclose(got.links[:, sorted(HANDS)], got.links[:, forearm], atol=1e-9)


def test_mixamo_rig_maps_the_middle_finger_and_the_top_spine_joint() -> None:
    m = read_bvh(DATA / "mixamo_rig.bvh")
    bm = B.map_skeleton(m.skeleton)
    names = m.skeleton.names
    assert names[bm.joints["chest"]] == "mixamorig:Spine2"
    assert names[bm.joints["l_hand_end"]] == "mixamorig:LeftHandMiddle1"
    assert names[bm.joints["r_toe"]] == "mixamorig:RightToeBase"
    got, ref = B.body_frames(m), B.body_frames(_source())
    # arms, legs, neck and head are the source's links; the spine ends one joint higher
    same = [i for i in range(len(B.LINKS)) if i not in HANDS | FEET | SPINE]
    np.testing.assert_allclose(got.links[:, same], ref.links[:, same], atol=1e-9)


def _with(sk: Skeleton, *, offsets: dict[str, np.ndarray], ends: dict[str, np.ndarray]) -> Skeleton:
    off = sk.offsets.copy()
    for name, v in offsets.items():
        off[sk.index(name)] = v
    end = list(sk.end_sites)
    for name, v in ends.items():
        end[sk.index(name)] = v
    return Skeleton(sk.names, sk.parents.copy(), off, sk.channels, tuple(end))


def test_a_collar_on_top_of_the_shoulder_starts_the_clavicle_at_the_chest() -> None:
    sk = read_bvh(DATA / "bandai_rig.bvh").skeleton
    # UpperArm_L at Shoulder_L's origin: the clavicle would have no length
    bad = _with(sk, offsets={"UpperArm_L": np.zeros(3)}, ends={})
    bm = B.map_skeleton(bad)
    assert bad.names[bm.joints["l_collar"]] == "Chest"
    assert bad.names[B.map_skeleton(sk).joints["l_collar"]] == "Shoulder_L"


def test_a_tip_on_top_of_its_joint_moves_down_to_a_child_that_has_length() -> None:
    sk = read_bvh(DATA / "mixamo_rig.bvh").skeleton
    # a helper toe joint at the foot's origin: the foot link takes the next joint down
    bad = _with(sk, offsets={"mixamorig:LeftToeBase": np.zeros(3)}, ends={})
    bm = B.map_skeleton(bad)
    assert bad.names[bm.joints["l_toe"]] == "mixamorig:LeftToe_End"


def test_a_foot_that_cannot_be_given_a_length_is_named() -> None:
    sk = read_bvh(DATA / "bandai_rig.bvh").skeleton
    bad = _with(sk, offsets={"Toes_L": np.zeros(3)}, ends={})
    with pytest.raises(MotionError, match=r"l_foot \(l_ankle -> l_toe, joint Foot_L\)") as info:
        B.map_skeleton(bad, name="flat.bvh")
    assert "flat.bvh" in str(info.value) and "\n" not in str(info.value)


def test_a_missing_link_names_the_names_tried() -> None:
    sk = read_bvh(DATA / "bandai_rig.bvh").skeleton
    names = tuple("Knee_L" if n == "LowerLeg_L" else n for n in sk.names)
    renamed = Skeleton(names, sk.parents.copy(), sk.offsets, sk.channels, sk.end_sites)
    with pytest.raises(MotionError) as info:
        B.map_skeleton(renamed, name="odd.bvh")
    msg = str(info.value)
    assert "no joint for l_thigh, l_shin" in msg
    assert "l_knee: lShin/LeftLeg/LowerLeg_L/LeftLowerLeg/..." in msg
    assert "\n" not in msg


@pytest.mark.parametrize("rig", RIGS)
def test_an_exported_rig_goes_through_db_synth_and_play(rig: str, tmp_path: Path) -> None:
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / rig).write_bytes((DATA / rig).read_bytes())
    cache = tmp_path / "cache"
    r = run_dance("db", "build", str(lib), "--cache", str(cache), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "1 clips" in r.stdout
    out = tmp_path / "dance.bvh"
    r = run_dance(
        "synth", str(MUSIC), "--motions", str(lib), "--cache", str(cache), "-o", str(out),
        cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    dance = read_bvh(out)
    src = read_bvh(DATA / rig)
    assert dance.skeleton.names == src.skeleton.names
    music_s = 34.0
    assert abs(dance.duration_s - music_s) < 1.0
    ev = tmp_path / "ev.jsonl"
    r = run_dance(
        "play", str(MUSIC), "--motions", str(lib), "--cache", str(cache), "--headless",
        "--fast", "--no-audio-out", "--events", str(ev), cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in ev.read_text().splitlines()]
    beats = [e for e in events if e["type"] == "beat"]
    keys = [e for e in events if e["type"] == "keypose"]
    assert len(beats) > 50 and len(keys) > 40


def test_a_rig_that_cannot_be_mapped_is_one_line_and_exit_2(tmp_path: Path) -> None:
    from offline.motion.bvh import write_bvh

    m = read_bvh(DATA / "mixamo_rig.bvh")
    flat = {"mixamorig:LeftToeBase": np.zeros(3), "mixamorig:LeftToe_End": np.zeros(3)}
    sk = _with(m.skeleton, offsets=flat, ends={})
    lib = tmp_path / "lib"
    lib.mkdir()
    write_bvh(Motion(sk, m.fps, m.root_positions, m.rotations), lib / "flat_foot.bvh")
    r = run_dance("db", "build", str(lib), "--cache", str(tmp_path / "c"), cwd=tmp_path)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "no usable motion clip" in r.stderr
    skipped = [line for line in r.stdout.splitlines() if "skipped flat_foot.bvh" in line]
    assert len(skipped) == 1 and "the body link l_foot" in skipped[0], r.stdout
    assert skipped[0].count("flat_foot.bvh") == 1, skipped[0]  # the file named once
    assert "Traceback" not in r.stderr + r.stdout
