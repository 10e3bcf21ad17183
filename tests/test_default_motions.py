"""The default motion library as committed in ``assets/motions``.

The clips are written by ``scripts/make_motions.py``; these tests read the committed BVH
files and ``index.json`` (not the generator), so they check what a fresh checkout ships:
enough varied clips, standing on the floor, feet that do not skate, human joint limits,
smooth joints, and a body that stops on every key-pose time listed in the index
(the local minima of the weight effort, Shiratori et al. 2006 §4.3).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offline.metrics import motion_beats
from offline.motion.bvh import read_bvh
from offline.motion.skeleton import Motion

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = ROOT / "assets" / "motions"
MOVES = ROOT / "scripts" / "moves"
GENERATOR = ROOT / "scripts" / "make_motions.py"

JOINTS = (
    "hip", "abdomen", "chest", "neck", "head",
    "rCollar", "rShldr", "rForeArm", "rHand", "lCollar", "lShldr", "lForeArm", "lHand",
    "rButtock", "rThigh", "rShin", "rFoot", "lButtock", "lThigh", "lShin", "lFoot",
)  # fmt: skip
FEET = ("rFoot", "lFoot")
FLOOR_NEAR_M = 0.02
"""A toe tip this close to the floor counts as touching it (for skating)."""
SKATE_MAX_M_S = 0.25
"""Mean horizontal speed of a toe on the floor above which the foot skates."""

# Smoothness bounds [rad/s^2], derived: a minimum-jerk move of angle theta in time tau
# peaks at |alpha| = (10 / sqrt(3)) theta / tau^2 ~ 5.77 theta / tau^2. The quickest
# deliberate moves in a dance library are quarter turns done in the air in a fraction of
# a beat: pi/2 in 0.15 s peaks at ~400 rad/s^2, so nothing may exceed that (a one-frame
# glitch of 10 degrees at 60 fps already gives 0.17 * 60^2 ~ 630). Most joints move far
# slower, and even in the jumps the 95th percentile stays below ~60 % of that peak; jitter
# does not: 1 degree of frame-to-frame noise alone gives sqrt(6) * (pi/180) * 60^2
# ~ 150 rad/s^2 per axis at every frame.
ACCEL_P95_MAX = 150.0
ACCEL_MAX = 5.77 * (np.pi / 2) / 0.15**2

KEYPOSE_TOLERANCE_S = 0.05
"""A key-pose (a local minimum of the joint speed) must lie this close to its beat ..."""
KEYPOSE_TOLERANCE_KEYS = 0.04
"""... or this share of the time between keys, if more: a slow move's valley of speed is
broad, and the arms' follow-through (40 ms at most) moves its lowest point a little."""
KEYPOSE_DEPTH = 0.6
"""... and a clear slowing: at most this fraction of the fastest speed half a key away (an
accent is a local minimum of weight effort, Eq. 3-4, not a dead stop: the upper body and
the root flow through their keys, ``FLOW`` in ``scripts/make_motions.py``)."""


@dataclass
class Clip:
    entry: dict
    motion: Motion
    positions: np.ndarray  # (T, J, 3) [m]
    ends: dict[str, np.ndarray]  # joint name -> (T, 3) End Site [m]

    @property
    def name(self) -> str:
        return str(self.entry["file"])

    def joint(self, name: str) -> np.ndarray:
        return self.positions[:, self.motion.skeleton.index(name)]


@pytest.fixture(scope="module")
def index() -> dict:
    path = MOTIONS / "index.json"
    assert path.is_file(), f"{path} is missing: run scripts/make_motions.py"
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def library(index: dict) -> list[Clip]:
    clips = []
    for entry in index["clips"]:
        m = read_bvh(MOTIONS / entry["file"])
        _, pos = m.global_transforms()
        ends = {m.skeleton.names[j]: p for j, p in m.end_site_positions().items()}
        clips.append(Clip(entry, m, pos, ends))
    return clips


def joint_speed(m: Motion) -> np.ndarray:
    """(T-1,) sum over joints of the angle [rad] each local rotation turns between frames.

    A stand-in for the paper's weight effort W(f) (Eq. 3), sampled between frames f, f+1.
    """
    q = m.rotations
    dot = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0.0, 1.0)
    return (2.0 * np.arccos(dot)).sum(axis=1)


def segment_angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(T,) angle [deg] between segments a->b and b->c: 0 when straight."""
    u, v = b - a, c - b
    cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


# ---------------------------------------------------------------- the library


def test_library_is_big_and_varied(index: dict, library: list[Clip]) -> None:
    moves = {c.entry["move"] for c in library}
    assert len(moves) >= 15
    total = sum(c.motion.duration_s for c in library)
    assert total >= 60.0, f"{total:.1f} s of motion"
    for c in library:
        # a phrase of 16 beats (8 or 16 keys) and the step home
        beats = c.motion.duration_s * c.entry["bpm"] / 60.0
        assert 15.9 <= beats <= 18.1, f"{c.name}: {beats:.1f} beats"
        assert c.motion.fps == pytest.approx(60.0)
        assert c.motion.duration_s == pytest.approx(c.entry["duration_s"], abs=1e-3), c.name
        assert 65 <= c.entry["bpm"] <= 200, c.name
    assert len({c.entry["bpm"] for c in library}) >= 20, "too few distinct tempi"
    assert {c.entry["intensity"] for c in library} == {"low", "medium", "high"}
    # every move at 0.8, 1, 1.25 and 1.5 times its own tempo (the last left out above a
    # move's quickest), one choreography
    for move in moves:
        bpms = sorted(c.entry["bpm"] for c in library if c.entry["move"] == move)
        assert len(bpms) in (3, 4), move
        assert bpms[2] / bpms[0] == pytest.approx(1.25 / 0.8, rel=0.03), move
        assert len(bpms) == 3 or bpms[3] / bpms[0] == pytest.approx(1.5 / 0.8, rel=0.03), move
    assert sum(c.entry["bpm"] >= 150 for c in library) >= 15, "too few fast clips"
    on_disk = {p.name for p in MOTIONS.glob("*.bvh*")}
    assert on_disk == {c.name for c in library}, "index.json and the BVH files disagree"
    size = sum(p.stat().st_size for p in MOTIONS.iterdir() if p.is_file())
    assert size < 8_000_000, f"the procedural moves take {size / 1e6:.2f} MB"


def test_every_move_file_is_in_the_library(index: dict) -> None:
    files = {p.stem for p in MOVES.glob("*.toml")}
    assert files, f"no move files in {MOVES}"
    assert {e["move"] for e in index["clips"]} == files


def test_regenerating_the_library_gives_the_same_files(index: dict, tmp_path: Path) -> None:
    """The committed clips are what the move files and the engine make (deterministic)."""
    out = tmp_path / "motions"
    run = subprocess.run(
        [
            sys.executable,
            str(GENERATOR),
            "--out",
            str(out),
            "--quiet",
            "--seed",
            str(index["seed"]),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    for e in index["clips"]:
        assert (out / e["file"]).read_bytes() == (MOTIONS / e["file"]).read_bytes(), e["file"]
    assert (out / "index.json").read_text() == (MOTIONS / "index.json").read_text()


def test_phrases_vary_their_key_poses(library: list[Clip]) -> None:
    """A phrase, not a loop: the arms' key poses take at least four different shapes."""
    for c in library:
        frames = np.round(np.asarray(c.entry["beats_s"]) * c.motion.fps).astype(int)
        frames = frames[(frames > 0) & (frames < c.motion.n_frames - 1)]
        hands = np.concatenate(
            [c.ends[n][frames] - c.joint("hip")[frames] for n in ("rHand", "lHand")], axis=1
        )  # (keys, 6): both finger tips from the root [m]
        shapes: list[np.ndarray] = []
        for h in hands:
            if all(np.linalg.norm(h - o) > 0.10 for o in shapes):
                shapes.append(h)
        assert len(shapes) >= 4, f"{c.name}: {len(shapes)} different key poses"


def test_skeleton_is_the_cmu_body_model(library: list[Clip]) -> None:
    for c in library:
        sk = c.motion.skeleton
        assert sk.names == JOINTS, c.name
        assert sk.channels[0] == (
            "Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation",
        )  # fmt: skip
        assert all(ch == ("Zrotation", "Xrotation", "Yrotation") for ch in sk.channels[1:])
        for name in ("head", "rHand", "lHand", "rFoot", "lFoot"):
            assert sk.end_sites[sk.index(name)] is not None, f"{c.name}: {name} End Site"
        for side in "rl":
            assert np.linalg.norm(sk.offsets[sk.index(side + "Shin")]) == pytest.approx(
                0.29, abs=0.01
            )
            assert np.linalg.norm(sk.offsets[sk.index(side + "Foot")]) == pytest.approx(
                0.35, abs=0.01
            )
            # facing +z at rest, like the CMU clips: the toes lie ahead of the ankles
            assert sk.end_sites[sk.index(side + "Foot")][2] > 0.05


def test_index_lists_key_poses_on_the_beat_grid(library: list[Clip]) -> None:
    for c in library:
        beats = np.asarray(c.entry["beats_s"])
        assert beats[0] == 0.0 and beats[-1] <= c.motion.duration_s + 1.0 / c.motion.fps
        step = 60.0 / c.entry["bpm"] * c.entry["beats_per_key"]
        np.testing.assert_allclose(np.diff(beats), step, atol=1e-3, err_msg=c.name)
        assert len(beats) >= 5, c.name


# ---------------------------------------------------------------- feet


def foot_points(c: Clip) -> np.ndarray:
    """(T, 4, 3): both foot joints (ankles) and both toe tips."""
    return np.stack([c.joint(n) for n in FEET] + [c.ends[n] for n in FEET], axis=1)


def test_clips_stand_on_the_floor(library: list[Clip]) -> None:
    for c in library:
        low = foot_points(c)[:, :, 1].min(axis=1)
        assert abs(low[0]) <= 0.01, f"{c.name}: lowest foot point at {low[0]:.3f} m at frame 0"
        assert low.min() >= -0.01, f"{c.name}: a foot goes {-low.min():.3f} m under the floor"


def test_stance_feet_do_not_skate(library: list[Clip]) -> None:
    worst = 0.0
    for c in library:
        for foot in FEET:
            toe = c.ends[foot]
            near = (toe[1:, 1] < FLOOR_NEAR_M) & (toe[:-1, 1] < FLOOR_NEAR_M)
            assert near.mean() > 0.3, f"{c.name}: the {foot} is hardly ever on the floor"
            v = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=1) * c.motion.fps
            mean = float(v[near].mean())
            worst = max(worst, mean)
            assert mean < SKATE_MAX_M_S, f"{c.name}: {foot} skates at {mean:.2f} m/s"
    assert worst < SKATE_MAX_M_S


def test_feet_are_planted_or_lifted_never_hovering(library: list[Clip]) -> None:
    """A toe that stands still is on the floor or clearly lifted, not a few mm above it.

    An over-stretched leg (the root too high for a planted foot) lifts the foot a little
    and holds it there; a real step passes the 0.5-3 cm band quickly.
    """
    for c in library:
        for foot in FEET:
            toe = c.ends[foot]
            speed = np.linalg.norm(np.diff(toe, axis=0), axis=1) * c.motion.fps
            height = (toe[1:, 1] + toe[:-1, 1]) / 2.0
            hover = ((height > 0.005) & (height < 0.03) & (speed < 0.05)).astype(int)
            runs = np.convolve(hover, np.ones(3, dtype=int), mode="valid")
            assert runs.max(initial=0) < 3, f"{c.name}: the {foot} hovers above the floor"


# ---------------------------------------------------------------- joints


def test_knees_and_elbows_stay_within_human_limits(library: list[Clip]) -> None:
    for c in library:
        for s in "rl":
            hip, knee, ankle = c.joint(s + "Thigh"), c.joint(s + "Shin"), c.joint(s + "Foot")
            bend = segment_angle(hip, knee, ankle)
            assert bend.max() <= 140.0, f"{c.name}: {s} knee bends {bend.max():.0f} deg"
            # the knee bends forwards: it lies ahead of the hip-ankle line, towards the toes
            line = ankle - hip
            t = np.sum((knee - hip) * line, -1) / np.sum(line * line, -1)
            out = knee - (hip + t[:, None] * line)
            toes = c.ends[s + "Foot"] - ankle
            toes[:, 1] = 0.0
            bent = bend > 10.0
            assert np.all(np.sum(out * toes, -1)[bent] > 0), f"{c.name}: {s} knee bends back"
            elbow = segment_angle(c.joint(s + "Shldr"), c.joint(s + "ForeArm"), c.joint(s + "Hand"))
            assert elbow.max() <= 150.0, f"{c.name}: {s} elbow bends {elbow.max():.0f} deg"


def test_no_joint_turns_beyond_human_range(library: list[Clip]) -> None:
    for c in library:
        sk = c.motion.skeleton
        q = c.motion.rotations[:, 1:].reshape(-1, 4)
        ang = np.degrees(Rotation.from_quat(q).magnitude()).reshape(c.motion.n_frames, -1)
        worst = int(np.argmax(ang.max(axis=0)))
        assert ang.max() <= 150.0, f"{c.name}: {sk.names[worst + 1]} at {ang.max():.0f} deg"
        neck = ang[:, [sk.index("neck") - 1, sk.index("head") - 1]]
        assert neck.max() <= 45.0, f"{c.name}: neck/head turned {neck.max():.0f} deg"


def test_joints_move_smoothly(library: list[Clip]) -> None:
    for c in library:
        m = c.motion
        q = m.rotations
        n_t, n_j, _ = q.shape
        step = Rotation.from_quat(q[:-1].reshape(-1, 4)).inv() * Rotation.from_quat(
            q[1:].reshape(-1, 4)
        )
        omega = step.as_rotvec().reshape(n_t - 1, n_j, 3) * m.fps  # [rad/s], local axes
        alpha = np.linalg.norm(np.diff(omega, axis=0), axis=-1) * m.fps  # [rad/s^2]
        p95 = float(np.percentile(alpha, 95))
        assert p95 < ACCEL_P95_MAX, f"{c.name}: 95th percentile {p95:.0f} rad/s^2"
        assert alpha.max() < ACCEL_MAX, f"{c.name}: peak {alpha.max():.0f} rad/s^2"


# ---------------------------------------------------------------- rhythm


def test_the_body_slows_into_every_key_pose(library: list[Clip]) -> None:
    for c in library:
        m = c.motion
        w = joint_speed(m)
        t_w = (np.arange(w.size) + 0.5) / m.fps  # W[i] lies between frames i and i + 1
        half = 30.0 / c.entry["bpm"] * c.entry["beats_per_key"]
        tol = max(KEYPOSE_TOLERANCE_S, KEYPOSE_TOLERANCE_KEYS * 2.0 * half)
        for b in c.entry["beats_s"]:
            near = np.flatnonzero(np.abs(t_w - b) <= tol + 0.5 / m.fps)
            minima = [
                i for i in near
                if (i == 0 or w[i] <= w[i - 1]) and (i == w.size - 1 or w[i] <= w[i + 1])
            ]  # fmt: skip
            assert minima, f"{c.name}: no joint-speed minimum within {tol:.3f} s of {b:.3f} s"
            around = w[np.abs(t_w - b) <= half]
            best = min(w[i] for i in minima)
            assert best <= KEYPOSE_DEPTH * around.max(), (
                f"{c.name}: at {b:.3f} s the body does not slow down "
                f"({best * m.fps:.2f} vs {around.max() * m.fps:.2f} rad/s)"
            )


VISIBLE_MIN = 0.5
"""Share of a clip's inner key-poses (all but its first and last) at which the independent
joint-speed detector (:func:`offline.metrics.motion_beats`) finds a stop ..."""
VISIBLE_MEAN_MIN = 0.88
"""... and of all the library's inner key-poses. Before the groove eased into the keys at
fast tempi (``GROOVE_EASE_KEY_S`` in ``scripts/make_motions.py``): 0.83 of all, 0.06 of
``bounce_150bpm``'s and 0.12 of ``shoulder_shimmy_192bpm``'s, so that the body as drawn
was not on the beat where the analysis said; now 0.89, and 0.56 at the least."""


def test_the_key_poses_are_stops_a_viewer_sees(library: list[Clip]) -> None:
    hits = []
    for c in library:
        keys = np.asarray(c.entry["beats_s"], dtype=float)[1:-1]
        stops = motion_beats(c.motion)
        assert stops.size, c.name
        near = np.min(np.abs(keys[:, None] - stops[None, :]), axis=1) <= 0.05
        assert near.mean() >= VISIBLE_MIN, f"{c.name}: stops at {near.mean():.2f} of its keys"
        hits.append(near)
    share = float(np.concatenate(hits).mean())
    assert share >= VISIBLE_MEAN_MIN, f"stops at {share:.3f} of the key-poses"


def test_intensity_labels_follow_the_motion(library: list[Clip]) -> None:
    speed = {"low": [], "medium": [], "high": []}
    for c in library:
        speed[c.entry["intensity"]].append(float(joint_speed(c.motion).mean() * c.motion.fps))
    mean = {k: np.mean(v) for k, v in speed.items()}
    assert mean["low"] < mean["medium"] < mean["high"], mean
    assert max(speed["low"]) < min(speed["high"]), speed
