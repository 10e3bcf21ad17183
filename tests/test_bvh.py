"""BVH reading and writing: hand-checked fixtures, bad input, round trips, Blender."""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline.errors import MotionError, ParameterError
from offline.motion import bvh
from offline.motion.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from offline.motion.skeleton import Motion, Skeleton, euler_to_quat

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
SALSA = HERE.parents[1] / "shared" / "data" / "motion" / "cmu_salsa"
SALSA_FILES = sorted(SALSA.glob("*.bvh")) if SALSA.is_dir() else []
need_salsa = pytest.mark.skipif(not SALSA_FILES, reason=f"no CMU salsa clips in {SALSA}")

TURN = (DATA / "turn.bvh").read_text()


def turn_expected() -> dict[str, np.ndarray]:
    """World positions (10, 3) [m] of turn.bvh, by hand.

    The root moves 1 cm a frame along x at height 1 m; the arm sits 1 m above it and its
    channels Zrotation=90 Xrotation=0 Yrotation=f give R = Rz(90) Ry(f), so its End Site
    (0.5, 0, 0) goes to Rz(90) (0.5 cos f, 0, -0.5 sin f) = (0, 0.5 cos f, -0.5 sin f).
    """
    f = np.arange(10.0)
    a = np.deg2rad(f)
    hips = np.stack([0.01 * f, np.ones(10), np.zeros(10)], -1)
    arm = hips + np.array([0.0, 1.0, 0.0])
    end = arm + np.stack([np.zeros(10), 0.5 * np.cos(a), -0.5 * np.sin(a)], -1)
    return {"hips": hips, "arm": arm, "end": end}


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) xyzw -> (..., 3, 3), in numpy (scipy's objects are slow on 10^5 rotations)."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def assert_same_motion(a: Motion, b: Motion, *, atol: float = 1e-6) -> None:
    """Same joints, fps, FK joint and End Site positions (to atol m), rotations as matrices."""
    assert a.skeleton.names == b.skeleton.names
    assert a.fps == b.fps
    assert a.n_frames == b.n_frames
    (qa, pa), (qb, pb) = a.global_transforms(), b.global_transforms()
    assert np.abs(pa - pb).max() <= atol
    for j, (ea, eb) in enumerate(zip(a.skeleton.end_sites, b.skeleton.end_sites, strict=True)):
        assert (ea is None) == (eb is None)
        if ea is not None and eb is not None:
            end_a = pa[:, j] + quat_to_matrix(qa[:, j]) @ ea
            end_b = pb[:, j] + quat_to_matrix(qb[:, j]) @ eb
            assert np.abs(end_a - end_b).max() <= atol
    assert np.abs(quat_to_matrix(a.rotations) - quat_to_matrix(b.rotations)).max() <= 1e-6


# --------------------------------------------------------------------------- known motion


def test_turn_fixture_positions_by_hand() -> None:
    m = read_bvh(DATA / "turn.bvh")
    exp = turn_expected()
    assert m.skeleton.names == ("hips", "arm")
    assert m.fps == 30.0
    assert m.n_frames == 10
    assert m.translations is None
    p = m.positions()
    np.testing.assert_allclose(p[:, 0], exp["hips"], atol=1e-12)
    np.testing.assert_allclose(p[:, 1], exp["arm"], atol=1e-12)
    np.testing.assert_allclose(m.end_site_positions()[1], exp["end"], atol=1e-12)
    np.testing.assert_allclose(m.skeleton.end_sites[1], [0.5, 0, 0])
    assert m.skeleton.channels[1] == ("Zrotation", "Xrotation", "Yrotation")


def test_tabs_crlf_blank_lines_and_odd_spacing_read_the_same() -> None:
    messy = (
        TURN.replace("  ", "\t")
        .replace(" 0.0", " \t 0.0")
        .replace("\nMOTION", "\n\n   \nMOTION")
        .replace("\n", "  \r\n")
    )
    messy = messy.replace("Frame Time: 0.033333", "Frame Time:\t0.033333")
    messy += "\r\n\r\n"
    assert "\t" in messy and "\r\n" in messy
    assert_same_motion(parse_bvh(messy), parse_bvh(TURN), atol=1e-12)
    # a file saved with old Mac line ends (CR only) too
    assert_same_motion(parse_bvh(TURN.replace("\n", "\r")), parse_bvh(TURN), atol=1e-12)


def test_read_bvh_and_parse_bvh_agree_and_name_the_clip() -> None:
    m = read_bvh(DATA / "turn.bvh")
    assert m.name == str(DATA / "turn.bvh")
    assert parse_bvh(TURN, name="x").name == "x"
    assert_same_motion(m, parse_bvh(TURN), atol=0)


def test_non_root_six_channel_joint_in_YXZ_order_by_hand() -> None:
    """six_channels.bvh: a root without position channels and a 6-channel child.

    Frame 1: the slider's position channels (0.2, 1.5, -0.1) replace its offset; its
    Yrotation=90 Xrotation=90 Zrotation=30 are R = Ry(90) Rx(90) Rz(30), which takes the
    End Site (0.5, 0, 0) to (0.5 sin 30, 0, -0.5 cos 30) = (0.25, 0, -0.4330).
    """
    m = read_bvh(DATA / "six_channels.bvh")
    assert m.fps == 240.0
    sk = m.skeleton
    assert sk.channels[1] == (
        "Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation"
    )  # fmt: skip
    assert m.translations is not None
    np.testing.assert_allclose(m.root_positions, [[0, 0.9, 0]] * 2)  # a root stays at OFFSET
    np.testing.assert_allclose(m.translations[:, 1], [[0, 1, 0], [0.2, 1.5, -0.1]])
    p = m.positions()
    np.testing.assert_allclose(p[:, 1], [[0, 1.9, 0], [0.2, 2.4, -0.1]], atol=1e-12)
    end = m.end_site_positions()[1]
    np.testing.assert_allclose(end[0], [0.5, 1.9, 0], atol=1e-12)
    np.testing.assert_allclose(end[1], [0.45, 2.4, -0.1 - 0.5 * np.cos(np.pi / 6)], atol=1e-12)
    # and back through the writer
    assert_same_motion(parse_bvh(format_bvh(m)), m, atol=1e-6)


def test_partial_channels_missing_axes_are_zero_as_in_blender() -> None:
    text = TURN.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 2 Yposition Yrotation"
    ).replace(" 90 0 ", " 0.25 ")
    m = parse_bvh(text)
    assert m.translations is not None
    # the arm's x and z come from nothing (0), its y from the channel, not from OFFSET
    np.testing.assert_allclose(m.translations[:, 1], [[0, 0.25, 0]] * 10)
    f = np.deg2rad(np.arange(10.0))
    end = m.end_site_positions()[1] - m.positions()[:, 1]
    np.testing.assert_allclose(end, np.stack([0.5 * np.cos(f), 0 * f, -0.5 * np.sin(f)], -1),
                               atol=1e-12)  # fmt: skip
    assert_same_motion(parse_bvh(format_bvh(m)), m)


@pytest.mark.parametrize(
    ("frame_time", "fps"),
    [
        ("0.041667", 24.0),
        ("0.033333", 30.0),
        ("0.016667", 60.0),
        ("0.008333", 120.0),
        ("0.00833333", 120.0),
        ("0.004167", 240.0),
        ("0.0041667", 240.0),
        ("0.001", 1000.0),
        ("0.1", 10.0),
        ("0.03", 1 / 0.03),  # not a rounded 1/33: taken as written
        ("0.0333667", 1 / 0.0333667),  # 29.97 fps
    ],
)
def test_frame_rate_from_frame_time_and_back(frame_time: str, fps: float) -> None:
    m = parse_bvh(TURN.replace("Frame Time: 0.033333", f"Frame Time: {frame_time}"))
    assert m.fps == fps
    assert parse_bvh(format_bvh(m)).fps == fps  # the written Frame Time reads back exactly


def test_written_frame_time_has_nine_digits() -> None:
    m = parse_bvh(TURN.replace("0.033333", "0.008333"))
    assert "\nFrame Time: 0.008333333\n" in format_bvh(m)


# --------------------------------------------------------------------------- units


def test_centimetre_file_comes_in_100x_smaller() -> None:
    metres = read_bvh(DATA / "turn.bvh")
    cm = read_bvh(DATA / "turn_cm.bvh")  # auto: 100 units tall -> centimetres
    assert_same_motion(cm, metres, atol=1e-12)
    assert_same_motion(read_bvh(DATA / "turn_cm.bvh", units="cm"), metres, atol=1e-12)
    as_m = read_bvh(DATA / "turn_cm.bvh", units="m")
    np.testing.assert_allclose(as_m.positions(), 100 * metres.positions(), atol=1e-9)


@pytest.mark.parametrize(("units", "scale"), [("mm", 0.001), ("in", 0.0254), ("m", 1.0)])
def test_explicit_units(units: str, scale: float) -> None:
    m = parse_bvh(TURN, units=units)
    np.testing.assert_allclose(m.positions(), scale * parse_bvh(TURN).positions(), atol=1e-12)
    np.testing.assert_allclose(m.skeleton.end_sites[1], [0.5 * scale, 0, 0])


@pytest.mark.parametrize("factor", [0.01, 10.0, 1000.0])
def test_absurd_scale_asks_for_units(factor: float) -> None:
    text = TURN.replace("OFFSET 0.0 1.0 0.0", f"OFFSET 0.0 {factor} 0.0").replace(
        "OFFSET 0.5 0.0 0.0", "OFFSET 0.0 0.0 0.0"
    )
    with pytest.raises(MotionError, match=r"absurd.*pass units="):
        parse_bvh(text, name="tiny.bvh")
    parse_bvh(text, units="m")  # an explicit unit is always taken


def test_bad_units_value() -> None:
    with pytest.raises(ParameterError, match="units='feet'"):
        parse_bvh(TURN, units="feet")
    with pytest.raises(ParameterError, match="units="):
        read_bvh(DATA / "turn.bvh", units="M")


# --------------------------------------------------------------------------- bad input


def _frames(n: int, values: str = "0 1 0 0 0 0 90 0 0") -> str:
    return "\n".join([values] * n)


_HEAD = TURN.split("MOTION")[0]
_CASES = [
    ("not_bvh", "hello world\n1 2 3\n", "not a BVH file"),
    ("binary", "\x00\x01\x02RIFF\xff", "not a BVH file"),
    ("no_root", "HIERARCHY\nJOINT a\n{\n}\n", "expected ROOT"),
    ("ends_in_hierarchy", "\n".join(_HEAD.splitlines()[:11]), "file ends while expecting OFFSET"),
    ("unbalanced", _HEAD.rstrip()[:-1] + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + _frames(1),
     "MOTION before joint 'hips'"),
    ("no_motion", _HEAD, "file ends while expecting MOTION"),
    ("two_roots", _HEAD + _HEAD.replace("HIERARCHY", ""), "second ROOT"),
    ("frames_missing", _HEAD + "MOTION\nFrames: 5\nFrame Time: 0.01\n" + _frames(3),
     "Frames: 5 .*only 3 frame lines"),
    ("frames_extra", _HEAD + "MOTION\nFrames: 2\nFrame Time: 0.01\n" + _frames(3),
     "3 frame lines follow"),
    ("wrong_count", _HEAD + "MOTION\nFrames: 2\nFrame Time: 0.01\n" + _frames(1) + "\n1 2 3",
     "line 20: a frame has 3 values but the CHANNELS lines declare 9"),
    ("non_numeric", _HEAD + "MOTION\nFrames: 2\nFrame Time: 0.01\n" + _frames(1)
     + "\n0 1 0 0 zero 0 90 0 0", r"line 20: value 5 \('zero'\) is not a number"),
    ("nan", _HEAD + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + _frames(1, "0 1 0 0 0 0 nan 0 0"),
     "line 19: channel arm.Zrotation is 'nan'"),
    ("inf", _HEAD + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + _frames(1, "0 -inf 0 0 0 0 0 0 0"),
     "channel hips.Yposition is '-inf'"),
    ("zero_frame_time", _HEAD + "MOTION\nFrames: 1\nFrame Time: 0\n" + _frames(1),
     "Frame Time: 0 must be a positive number"),
    ("negative_frame_time", _HEAD + "MOTION\nFrames: 1\nFrame Time: -0.01\n" + _frames(1),
     "Frame Time: -0.01 must be a positive"),
    ("bad_frame_time", _HEAD + "MOTION\nFrames: 1\nFrame Time: fast\n" + _frames(1),
     "'fast' is not a number of seconds"),
    ("no_frames", _HEAD + "MOTION\nFrames: 0\nFrame Time: 0.01\n", "no frames"),
    ("bad_frames", _HEAD + "MOTION\nFrames: many\nFrame Time: 0.01\n", "'many' is not a whole"),
    ("no_frames_line", _HEAD + "MOTION\nFrame Time: 0.01\n", "expected 'Frames:'"),
    ("duplicate", TURN.replace("JOINT arm", "JOINT hips"),
     "line 6: joint name 'hips' is used twice .first at line 2."),
    ("unknown_channel", TURN.replace("Yrotation\n    End", "Wrotation\n    End"),
     "line 9: joint 'arm' has unknown channel 'Wrotation'"),
    ("repeated_channel", TURN.replace("Zrotation Xrotation Yrotation\n    End",
                                      "Zrotation Xrotation Zrotation\n    End"),
     "lists channel Zrotation twice"),
    ("channel_count", TURN.replace("CHANNELS 3", "CHANNELS three"), "'three' is not a count"),
    ("too_few_channels", TURN.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                      "CHANNELS 4 Zrotation Xrotation Yrotation"),
     "unknown channel 'End'"),
    ("bad_offset", TURN.replace("OFFSET 0.0 1.0 0.0", "OFFSET 0.0 one 0.0"),
     "line 8: OFFSET of joint 'arm': 'one' is not a number"),
    ("nan_offset", TURN.replace("OFFSET 0.0 1.0 0.0", "OFFSET 0.0 nan 0.0"), "not a finite"),
    ("no_offset", TURN.replace("    OFFSET 0.0 1.0 0.0\n", ""), "joint 'arm' has no OFFSET"),
    ("no_name", TURN.replace("JOINT arm", "JOINT"), "JOINT needs a joint name"),
    ("stray_word", TURN.replace("    End Site", "    Bone\n    End Site"), "unexpected 'Bone'"),
    ("two_end_sites", TURN.replace("    End Site", "End Site\n{\nOFFSET 0 0 0\n}\nEnd Site"),
     "second End Site"),
    ("frame_time_1000_s", _HEAD + "MOTION\nFrames: 1\nFrame Time: 1000\n" + _frames(1),
     "Frame Time 1000 s is over 0.5 s"),
    ("a_million_degrees", _HEAD + "MOTION\nFrames: 2\nFrame Time: 0.01\n"
     + _frames(2, "0 1 0 0 0 0 1000000 0 0"), "'arm' Zrotation reaches 1e\\+06 degrees"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "match"), [c[1:] for c in _CASES], ids=[c[0] for c in _CASES])
def test_bad_bvh_text_gives_one_line_motion_error(text: str, match: str) -> None:
    with pytest.raises(MotionError, match=match) as err:
        parse_bvh(text, name="bad.bvh")
    msg = str(err.value)
    assert "\n" not in msg
    assert "bad.bvh" in msg


def test_bad_paths(tmp_path: Path) -> None:
    cases = {
        tmp_path / "missing.bvh": "does not exist",
        tmp_path: "is a folder",
    }
    (tmp_path / "empty.bvh").write_text("")
    cases[tmp_path / "empty.bvh"] = "is empty"
    (tmp_path / "blank.bvh").write_text(" \n\t\r\n")
    cases[tmp_path / "blank.bvh"] = "is empty"
    (tmp_path / "latin1.bvh").write_bytes("HIERARCHY\nROOT h\xe9\n".encode("latin-1"))
    cases[tmp_path / "latin1.bvh"] = "file ends"
    for path, match in cases.items():
        with pytest.raises(MotionError, match=match) as err:
            read_bvh(path)
        assert str(path) in str(err.value)
        assert "\n" not in str(err.value)


def test_gzip_compressed_bvh_reads_the_same(tmp_path: Path) -> None:
    plain = read_bvh(DATA / "turn.bvh")
    packed = tmp_path / "turn.bvh.gz"
    packed.write_bytes(gzip.compress(TURN.encode()))
    assert_same_motion(read_bvh(packed), plain)
    # whatever the name: the content says it is gzip
    (tmp_path / "named_plain.bvh").write_bytes(packed.read_bytes())
    assert_same_motion(read_bvh(tmp_path / "named_plain.bvh"), plain)


def test_damaged_gzip_is_one_line_motion_error(tmp_path: Path) -> None:
    packed = gzip.compress(TURN.encode())
    for name, data in (("cut.bvh.gz", packed[: len(packed) // 2]), ("bad.bvh.gz", packed[:10])):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(MotionError, match="damaged gzip file") as err:
            read_bvh(tmp_path / name)
        assert name in str(err.value) and "\n" not in str(err.value)


def test_every_truncation_is_a_motion_error_or_a_motion() -> None:
    """Cut the file anywhere: never a ValueError, IndexError or other crash."""
    text = (DATA / "six_channels.bvh").read_text()
    for k in range(len(text)):
        try:
            parse_bvh(text[:k], name="cut.bvh")
        except MotionError as e:
            assert "\n" not in str(e)


# --------------------------------------------------------------------------- writing


def test_write_then_read_is_the_same_motion(tmp_path: Path) -> None:
    m = read_bvh(DATA / "turn.bvh")
    out = tmp_path / "turn_out.bvh"
    write_bvh(m, out)
    back = read_bvh(out)
    assert_same_motion(back, m)
    assert back.skeleton.same_as(m.skeleton)
    text = out.read_text()
    assert text.startswith("HIERARCHY\nROOT hips\n{\n\tOFFSET 0.000000 0.000000 0.000000\n")
    assert "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n" in text
    assert "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0.500000 0.000000 0.000000\n\t\t}\n" in text
    assert "\nMOTION\nFrames: 10\nFrame Time: 0.033333333\n" in text
    assert "-0.000000" not in text
    # the arm's channels hold the file's own angles (Z=90, X=0, Y=f)
    last = text.strip().splitlines()[-1].split()
    np.testing.assert_allclose([float(v) for v in last], [0.09, 1, 0, 0, 0, 0, 90, 0, 9])


def test_precision_sets_the_digits() -> None:
    m = read_bvh(DATA / "turn.bvh")
    assert "\tOFFSET 0.000 1.000 0.000\n" in format_bvh(m, precision=3)
    for bad in (0, 13, 2.5, True):
        with pytest.raises(ParameterError, match="precision"):
            format_bvh(m, precision=bad)  # type: ignore[arg-type]


def test_on_floor_puts_the_lowest_point_of_frame_0_at_y_0() -> None:
    m = read_bvh(DATA / "turn.bvh")  # lowest at frame 0: the hips at y = 1
    moved = parse_bvh(format_bvh(m, on_floor=True))
    np.testing.assert_allclose(moved.positions(), m.positions() - [0, 1, 0], atol=1e-6)
    six = read_bvh(DATA / "six_channels.bvh")  # root without position channels: into OFFSET
    six_floor = parse_bvh(format_bvh(six, on_floor=True))
    lowest = min(six_floor.positions()[0, :, 1].min(), six_floor.end_site_positions()[1][0, 1])
    assert abs(lowest) < 1e-6
    np.testing.assert_allclose(six_floor.positions(), six.positions() - [0, 0.9, 0], atol=1e-6)


def test_on_floor_counts_end_sites() -> None:
    # an End Site below every joint decides the floor
    m = parse_bvh(TURN.replace("OFFSET 0.5 0.0 0.0", "OFFSET -1.5 0.0 0.0"))  # Rz(90): y -1.5
    moved = parse_bvh(format_bvh(m, on_floor=True))
    assert abs(moved.end_site_positions()[1][0, 1]) < 1e-6
    assert moved.positions()[0, 0, 1] == pytest.approx(0.5, abs=1e-6)


def test_a_long_motion_is_written_in_pieces_as_one_text(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    """Frames go to the file block by block, and the floor is found block by block: the
    file is still exactly ``format_bvh``'s text, and the floor the lowest point of all."""
    m = read_bvh(DATA / "turn.bvh")
    n = 2 * bvh.ROWS_PER_PIECE + 37
    root = np.c_[np.zeros(n), 1.0 + 0.3 * np.sin(np.arange(n) / 50.0), np.zeros(n)]
    rot = np.tile(m.rotations[:1], (n, 1, 1))
    rot[:, 1] = Rotation.from_euler("z", rng.uniform(-180, 180, (n, 1)), degrees=True).as_quat()
    long = Motion(m.skeleton, 60.0, root, rot, name="long")
    write_bvh(long, tmp_path / "long.bvh", on_floor=True)
    text = (tmp_path / "long.bvh").read_text()
    assert text == format_bvh(long, on_floor=True)
    back = read_bvh(tmp_path / "long.bvh")
    assert back.n_frames == n
    pos, ends = back.positions(), back.end_site_positions()
    lowest = min(pos[..., 1].min(), *(p[:, 1].min() for p in ends.values()))
    assert abs(lowest) < 1e-6
    whole = min(
        long.positions()[..., 1].min(), *(p[:, 1].min() for p in long.end_site_positions().values())
    )
    assert bvh.lowest_point_y(long, frames_per_block=100) == pytest.approx(whole, abs=1e-12)
    np.testing.assert_allclose(back.positions(), long.positions() - [0, whole, 0], atol=1e-5)


def test_joint_without_children_or_end_site_and_zero_channels(tmp_path: Path) -> None:
    text = TURN.replace(
        "    End Site\n    {\n      OFFSET 0.5 0.0 0.0\n    }\n",
        "    JOINT tip\n    {\n      OFFSET 0.5 0.0 0.0\n      CHANNELS 0\n    }\n",
    )
    m = parse_bvh(text)
    assert m.skeleton.channels[2] == ()
    assert m.skeleton.end_sites[2] is None
    write_bvh(m, tmp_path / "tip.bvh")
    back = read_bvh(tmp_path / "tip.bvh")
    assert_same_motion(back, m)
    assert (
        "JOINT tip\n\t\t{\n\t\t\tOFFSET 0.500000 0.000000 0.000000\n\t\t\tCHANNELS 0\n\t\t}"
        in (tmp_path / "tip.bvh").read_text()
    )
    np.testing.assert_allclose(back.positions()[:, 2], turn_expected()["end"], atol=1e-6)


def test_a_skeleton_without_any_channels_round_trips() -> None:
    head = _HEAD.replace("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
                         "CHANNELS 0").replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                               "CHANNELS 0")  # fmt: skip
    m = parse_bvh(head + "MOTION\nFrames: 3\nFrame Time: 0.01\n\n\n\n")
    assert m.n_frames == 3
    np.testing.assert_allclose(m.positions()[:, 1], [[0, 1, 0]] * 3)
    assert_same_motion(parse_bvh(format_bvh(m)), m)


def test_angles_are_unwrapped_over_time() -> None:
    # the arm spins 20 degrees a frame through +-180: written angles must not jump by 360
    rows = [f"0 1 0 0 0 0 0 0 {(20 * f + 180) % 360 - 180}" for f in range(30)]
    text = _HEAD + "MOTION\nFrames: 30\nFrame Time: 0.01\n" + "\n".join(rows)
    m = parse_bvh(text)
    written = parse_bvh(format_bvh(m))
    assert_same_motion(written, m)
    y = np.array([float(r.split()[-1]) for r in format_bvh(m).strip().splitlines()[-30:]])
    assert np.all(np.abs(np.diff(y) - 20) < 1e-6)


def _motion(skeleton: Skeleton, root: np.ndarray, rot: np.ndarray) -> Motion:
    return Motion(skeleton, 30.0, root, rot, name="made")


def test_writer_refuses_what_the_channels_cannot_say() -> None:
    m = read_bvh(DATA / "turn.bvh")
    sk = m.skeleton
    three = Skeleton(sk.names, sk.parents, sk.offsets, (("Zrotation", "Xrotation", "Yrotation"),
                     sk.channels[1]), sk.end_sites)  # fmt: skip
    with pytest.raises(MotionError, match="joint 'hips' moves but has no position channels"):
        format_bvh(_motion(three, m.root_positions, m.rotations))
    # a still root without position channels is fine: it becomes the OFFSET
    still = np.tile([0.0, 1.0, 0.0], (10, 1))
    out = parse_bvh(format_bvh(_motion(three, still, m.rotations)))
    np.testing.assert_allclose(out.root_positions, still)
    x_only = Skeleton(sk.names, sk.parents, sk.offsets, (sk.channels[0], ("Xrotation",)),
                      sk.end_sites)  # fmt: skip
    with pytest.raises(MotionError, match=r"'arm' rotates about axes .*Yrotation, Zrotation"):
        format_bvh(_motion(x_only, m.root_positions, m.rotations))
    rot = m.rotations.copy()
    rot[:, 1] = Rotation.from_euler("x", np.arange(10)[:, None] * 7.0, degrees=True).as_quat()
    assert_same_motion(parse_bvh(format_bvh(_motion(x_only, m.root_positions, rot))),
                       _motion(x_only, m.root_positions, rot))  # fmt: skip
    bad_name = Skeleton(("hips", "my {arm}"), sk.parents, sk.offsets, sk.channels, sk.end_sites)
    with pytest.raises(MotionError, match="cannot be written to BVH"):
        format_bvh(_motion(bad_name, m.root_positions, m.rotations))


def test_write_is_atomic_and_checks_the_folder(tmp_path: Path) -> None:
    m = read_bvh(DATA / "turn.bvh")
    with pytest.raises(ParameterError, match="does not exist"):
        write_bvh(m, tmp_path / "no" / "x.bvh")
    target = tmp_path / "keep.bvh"
    target.write_text("old")
    sk = m.skeleton
    bad = Skeleton(sk.names, sk.parents, sk.offsets, (("Zrotation",), sk.channels[1]),
                   sk.end_sites)  # fmt: skip
    with pytest.raises(MotionError):
        write_bvh(_motion(bad, m.root_positions, m.rotations), target)
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XY", "Z"])
def test_fast_euler_matches_skeleton_euler_to_quat(order: str, rng: np.random.Generator) -> None:
    full = bvh._full_order(tuple(f"{a}rotation" for a in order))
    angles = rng.uniform(-360, 360, (50, 4, 3))
    q_fast = bvh._euler_to_quat(angles, full)
    q_ref = euler_to_quat(angles, full)
    same = np.minimum(np.abs(q_fast - q_ref).max(-1), np.abs(q_fast + q_ref).max(-1))
    assert same.max() < 1e-12


# --------------------------------------------------------------------------- CMU salsa


def _round_trip(path: Path, tmp_path: Path, n_frames: int | None = None) -> None:
    m = read_bvh(path)
    assert (m.skeleton.n_joints, m.fps) == (43, 120.0)
    if n_frames is not None:
        m = m.cut(0, n_frames)
    out = tmp_path / path.name
    write_bvh(m, out)
    back = read_bvh(out)
    assert back.skeleton.same_as(m.skeleton, atol=1e-9)
    assert_same_motion(back, m, atol=1e-6)


@need_salsa
@pytest.mark.parametrize("index", [0, 6, 13])
def test_salsa_round_trip(index: int, tmp_path: Path) -> None:
    """Three whole clips read; their first 400 frames written and read back."""
    _round_trip(SALSA_FILES[index % len(SALSA_FILES)], tmp_path, 400)


@need_salsa
@pytest.mark.slow
@pytest.mark.parametrize("path", SALSA_FILES, ids=[p.stem for p in SALSA_FILES])
def test_salsa_round_trip_all(path: Path, tmp_path: Path) -> None:
    """Every clip, every frame."""
    _round_trip(path, tmp_path)


@need_salsa
def test_salsa_clip_is_metres_y_up() -> None:
    m = read_bvh(SALSA_FILES[0])
    p = m.positions()[0]
    height = p[:, 1].max() - p[:, 1].min()
    assert 1.0 < height < 2.0  # an upright adult, in metres
    assert m.translations is None
    assert sum(e is not None for e in m.skeleton.end_sites) == 14


# --------------------------------------------------------------------------- Blender


BLENDER = shutil.which("blender")


@need_salsa
@pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (apt-get install blender)")
def test_blender_imports_our_file_upright_on_the_floor_in_metres(tmp_path: Path) -> None:
    assert BLENDER is not None
    clip = read_bvh(SALSA_FILES[0]).cut(0, 120)
    bvh_path, json_path = tmp_path / "salsa.bvh", tmp_path / "salsa.json"
    write_bvh(clip, bvh_path, on_floor=True)
    script = str(HERE / "blender_check.py")
    cmd = [BLENDER, "-b", "--factory-startup", "--python-exit-code", "3",
           "--python", script, "--", str(bvh_path), str(json_path)]  # fmt: skip
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0 and json_path.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads(json_path.read_text())
    assert got["bones"] == 43
    assert got["fps"] == pytest.approx(120.0, abs=1e-3)
    assert got["frame_range"] == [1, 120]
    first = got["per_frame"]["1"]
    assert abs(first["min_z_m"]) < 0.05
    assert 1.0 <= first["max_z_m"] - first["min_z_m"] <= 2.0
    # Blender's bone heads are our forward kinematics, turned z up: (x, -z, y)
    ours = read_bvh(bvh_path).positions()
    names = read_bvh(bvh_path).skeleton.names
    for frame in got["frames"]:
        heads = got["per_frame"][str(frame)]["heads_m"]
        theirs = np.array([heads[n] for n in names])
        expected = ours[frame - 1][:, [0, 2, 1]] * [1, -1, 1]
        np.testing.assert_allclose(theirs, expected, atol=1e-4)


DEFAULT_CLIPS = sorted((HERE.parent / "assets" / "motions").glob("*.bvh*"))


@pytest.mark.parametrize("path", DEFAULT_CLIPS, ids=[p.stem for p in DEFAULT_CLIPS])
def test_default_clip_round_trip(path: Path, tmp_path: Path) -> None:
    """Every clip of the default library, every frame: read, write, read."""
    m = read_bvh(path)
    out = tmp_path / path.name
    write_bvh(m, out)
    back = read_bvh(out)
    assert back.skeleton.same_as(m.skeleton, atol=1e-9)
    assert_same_motion(back, m, atol=1e-6)


def test_a_clip_no_body_could_dance_is_refused(tmp_path: Path, rng: np.random.Generator) -> None:
    """Angles within range but random from frame to frame (radians read as degrees, a
    shuffled file): every frame turns the arm hundreds of degrees. The library refuses it;
    the shipped and CMU clips all pass (tests/test_default_motions.py builds them)."""
    from offline.motion.database import MAX_TURN_DEG_S, check_plausible, read_clip

    rows = [f"0 1 0 0 0 0 {a:.3f} 0 0" for a in rng.uniform(-180, 180, 60)]
    text = _HEAD + "MOTION\nFrames: 60\nFrame Time: 0.01\n" + "\n".join(rows) + "\n"
    (tmp_path / "shuffled.bvh").write_text(text)
    assert read_bvh(tmp_path / "shuffled.bvh").n_frames == 60  # a file, well formed
    with pytest.raises(MotionError, match="more than a body can"):
        read_clip(tmp_path / "shuffled.bvh")
    smooth = read_bvh(DATA / "turn.bvh")
    assert check_plausible(smooth) is smooth
    assert MAX_TURN_DEG_S >= 1000
