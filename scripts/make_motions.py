"""Write the default motion library: procedural dance moves on a CMU-like skeleton, as BVH.

Usage: ``python scripts/make_motions.py [--out assets/motions] [--fps 60] [--seed 2006]``.

The moves are data: one TOML file per move in ``scripts/moves/`` (its key poses per beat,
in sections that a 16-beat ``phrase`` strings together, mirrored and varied; the vocabulary
is in ``scripts/moves/README.md``). This file is the one engine that animates them; no
motion capture is read or copied. The skeleton is the body model of the CMU salsa clips
(same joint names without fingers and eyes, same rest offsets, same BVH channel orders:
root ``hip`` with ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``, joints
``Zrotation Xrotation Yrotation``), y up, metres, facing +z at rest (the toe end sites lie
ahead of the ankles along +z), the character's right on -x.

How a clip is made (Shiratori et al. 2006, §4: key-poses are the local minima of weight
effort, Eq. 3-4 -- a slowing of the whole body, not every joint stopping):

- A key pose is a full set of scalar parameters: root position, heading and tilt, spine and
  head bends, arm angles, and for each foot the toe position on the floor, yaw and pitch.
- Between two keys every parameter follows a minimum-jerk (quintic smoothstep) curve,
  optionally plus a bump ``64 s^3 (1 - s)^3`` (a foot lifting, a dip of the knees, an arc
  of the arms). The root and the upper body blend that with a spline through the keys
  (:data:`FLOW`), so they carry on through a key unless they turn there; the arms and the
  head arrive a little after the body (:data:`FOLLOW`, follow-through); the trunk rocks
  from side to side and circles forward and back with the beat (the groove). The body's
  speed dips on every key, so the analysis finds its key-poses on the beats, but it does
  not freeze there.
- Legs are solved by analytic two-link IK from the hip to the ankle target (knee towards
  the toes), so a planted foot stays exactly where it was put while the root bounces, shifts
  and turns; a smooth minimum keeps the root low enough for both legs to reach. A jump
  (``hop``) extends the legs to that reach and lifts the whole body, feet included, on a
  bump between two landings; feet may change place or heading only while lifted.
- Each clip is checked as it is built (feet planted, on the floor, knees, elbows); a move
  that breaks a rule stops the script with a message.

Besides the clips (``<move>.bvh.gz``, and ``<move>_<bpm>bpm.bvh.gz`` at 0.8, 1.25 and 1.5
times its tempo) it writes ``index.json`` (per clip: ``file``, ``move``, ``bpm``, ``beats_s`` = the
key-pose times, ``duration_s``, ``intensity``) and ``README.md``. Output is deterministic
for a given ``--seed`` (which only varies the spine and head amplitudes by a few per cent).
"""

from __future__ import annotations

import argparse
import functools
import gzip
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from offline.motion.skeleton import Motion, Skeleton  # noqa: E402

DEFAULT_OUT = REPO / "assets" / "motions"
DEFAULT_FPS = 60
DEFAULT_SEED = 2006
TEMPO_FACTORS = (0.8, 1.0, 1.25, 1.5)
"""Every move is written at its own tempo and at these multiples of it
(``NAME_BPMbpm.bvh.gz``), up to its ``max_bpm``: with the synthesis's stretch of +-10 % each
move then covers about 0.72-1.65 times its tempo, and 8 of the 18 moves reach 180 BPM on
the beat (2 with three tempi, when the salsa took 27 of 33 pieces of a 180 BPM song and its
joint-speed sync fell to 0.75). The moves are key poses on beats, so a variant is the same
choreography at another tempo. Not a finer spread (every 8 % from 60 to 190 BPM would be
about 7 per move): the motion graph's build grows with the square of the library, and
`dance demo` from a fresh clone takes 35 % longer with these four than before the moves
were phrases (the issue allows 50 %)."""
PRECISION = 4
"""Decimals in the BVH files: 0.1 mm and 1e-4 degree (keeps the library under 3 MB)."""

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")

# Rest offsets [m] of the CMU salsa body model (60_01_scaled.bvh); the head's tiny sideways
# offset is dropped so the skeleton is exactly left-right symmetric.
_RIGHT_ARM = [
    ("rCollar", "chest", (-0.020955, 0.150495, -0.038100)),
    ("rShldr", "rCollar", (-0.068580, -0.015240, 0.011430)),
    ("rForeArm", "rShldr", (-0.220111, -0.013371, 0.003810)),
    ("rHand", "rForeArm", (-0.176468, 0.006041, 0.055245)),
]
_RIGHT_LEG = [
    ("rButtock", "hip", (-0.068580, 0.033991, 0.009525)),
    ("rThigh", "rButtock", (0.000000, -0.013335, -0.017145)),
    ("rShin", "rThigh", (0.000000, -0.287655, 0.005715)),
    ("rFoot", "rShin", (0.005715, -0.352425, -0.040005)),
]


def _mirror_chain(chain: list[tuple[str, str, tuple[float, float, float]]]) -> list:
    out = []
    for name, parent, (x, y, z) in chain:
        par = "l" + parent[1:] if parent.startswith("r") else parent
        out.append(("l" + name[1:], par, (-x, y, z)))
    return out


JOINTS = [
    ("hip", "", (0.0, 0.0, 0.0)),
    ("abdomen", "hip", (0.0, 0.161626, -0.005715)),
    ("chest", "abdomen", (0.0, 0.091440, -0.003810)),
    ("neck", "chest", (0.0, 0.173355, -0.017145)),
    ("head", "neck", (0.0, 0.055245, 0.009525)),
    *_RIGHT_ARM,
    *_mirror_chain(_RIGHT_ARM),
    *_RIGHT_LEG,
    *_mirror_chain(_RIGHT_LEG),
]
TOE = np.array([-0.008766, -0.028903, 0.094555])
"""Right foot end site (toe tip) from the ankle, in the foot's rest frame [m] (salsa file)."""
END_SITES = {
    "head": np.array([0.0, 0.13, 0.02]),  # top of the head
    "rHand": np.array([-0.108, 0.002, 0.0415]),  # middle finger tip (sum of the salsa finger)
    "lHand": np.array([0.108, 0.002, 0.0415]),
    "rFoot": TOE,
    "lFoot": TOE * np.array([-1.0, 1.0, 1.0]),
}


def make_skeleton() -> Skeleton:
    """The 21-joint skeleton every clip uses."""
    names = tuple(j[0] for j in JOINTS)
    parents = [-1 if not p else names.index(p) for _, p, _ in JOINTS]
    offsets = np.array([o for _, _, o in JOINTS], dtype=np.float64)
    channels = tuple(ROOT_CHANNELS if i == 0 else JOINT_CHANNELS for i in range(len(names)))
    ends = tuple(END_SITES.get(n) for n in names)
    return Skeleton(names, np.array(parents), offsets, channels, ends)


SKELETON = make_skeleton()
_OFF = {n: np.array(o) for n, _, o in JOINTS}
HIP_JOINT = _OFF["rButtock"] + _OFF["rThigh"]
"""Right hip joint (top of the thigh) from the root, in the root frame [m]."""
THIGH = float(np.linalg.norm(_OFF["rShin"]))
SHIN = float(np.linalg.norm(_OFF["rFoot"]))
LEG_SOFT = 0.634
"""Hip-ankle distance [m] where the smooth leg-length limit starts (knee about 19 deg)."""
LEG_MAX = 0.640
"""Longest hip-ankle distance the IK allows [m] (knee about 11 deg): never straight."""
STAND_Y = 0.635
"""Root height of the relaxed standing pose [m] (soft knees, about 25 deg)."""
FOOT_Z = 0.06
"""Toe tips ahead of the root at rest [m], so the weight sits over the mid-foot."""
FOOT_X = 0.10
"""Toe tips either side of the midline at rest [m]."""
TURN_OUT = 8.0
"""Feet turned out at rest [deg]."""


# ------------------------------------------------------------------ curves


def ease(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk step 0 -> 1 on [0, 1]: zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def bump(s: np.ndarray) -> np.ndarray:
    """Smooth bump 0 -> 1 -> 0 on [0, 1], peak at 1/2; C2 where it meets zero."""
    s = np.clip(s, 0.0, 1.0)
    return 64.0 * (s * (1.0 - s)) ** 3


def wide_bump(s: np.ndarray) -> np.ndarray:
    """A flatter-topped bump (``2b - b^2`` of :func:`bump`): the root rising between steps."""
    b = bump(s)
    return 2.0 * b - b * b


# ------------------------------------------------------------------ choreography

SIDES = ("r", "l")
ARM_PARAMS = ("collar_up", "collar_fwd", "elev", "swing", "twist", "elbow", "wrist")
SPINE_JOINTS = ("abd", "chest", "neck", "head")
PARAMS = (
    "x", "y", "z", "yaw", "pitch", "roll",
    *(f"{j}_{a}" for j in SPINE_JOINTS for a in ("fwd", "side", "twist")),
    *(f"{s}_{p}" for s in SIDES for p in ARM_PARAMS),
    *(f"{s}_{p}" for s in SIDES for p in ("tx", "ty", "tz", "fyaw", "fpitch")),
)  # fmt: skip
"""Every scalar of a key pose.

Root: ``x y z`` [m], ``yaw`` (turn to the left), ``pitch`` (tip forward), ``roll`` (tilt
to the right: right hip down, left hip up) [deg]. Spine ``abd chest neck head``: ``fwd`` (bend
forward), ``side`` (bend to the right), ``twist`` (turn to the left) [deg]. Arms, per side,
in that side's own sense (mirror-symmetric): ``collar_up`` (shrug), ``collar_fwd``,
``elev`` (0 hanging, 90 horizontal, 180 overhead), ``swing`` (azimuth of the elevation: 0 to
the side, 90 forward), ``twist`` (about the upper arm; -90 turns the elbow's bend upwards
when the arm is raised), ``elbow`` (flexion), ``wrist`` (flexion) [deg]. Feet, per side, in
world axes: toe tip ``tx ty tz`` [m] (``ty`` 0 on the floor), ``fyaw`` [deg] (heading of the
foot, + to the left), ``fpitch`` [deg] (toe down / heel up about the toe tip).
"""


def neutral() -> dict[str, float]:
    """The relaxed standing pose every clip starts and ends in."""
    p = dict.fromkeys(PARAMS, 0.0)
    p["y"] = STAND_Y
    for s, sign in (("r", -1.0), ("l", 1.0)):
        p.update({f"{s}_elev": 10.0, f"{s}_swing": 20.0, f"{s}_elbow": 5.0, f"{s}_twist": 0.0})
        p.update({f"{s}_tx": sign * FOOT_X, f"{s}_tz": FOOT_Z, f"{s}_fyaw": sign * TURN_OUT})
    return p


@dataclass
class Key:
    """One key pose at ``beat``; ``bump``/``window`` shape the interval that ends here."""

    beat: float
    pose: dict[str, float]
    bump: dict[str, float] = field(default_factory=dict)
    window: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass
class Choreo:
    """A move under construction: key poses on beats, from the neutral pose."""

    move: str
    bpm: float
    intensity: str
    description: str
    beats_per_key: int = 1
    max_bpm: float = 200.0
    """Fastest tempo variant written (:data:`TEMPO_FACTORS`): a quick jump or crossing step
    beyond it turns the joints faster than a dancer can."""
    groove: float = 1.0
    """Scale of the groove (:data:`GROOVE_DEG`); -1 circles the other way round, for a move
    whose own side bends would otherwise work against it."""
    keys: list[Key] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.keys.append(Key(0.0, neutral()))

    @property
    def pose(self) -> dict[str, float]:
        """The latest key pose (a copy to edit)."""
        return dict(self.keys[-1].pose)

    def key(
        self,
        beat: float | None = None,
        *,
        bump: dict[str, float] | None = None,
        window: dict[str, tuple[float, float]] | None = None,
        **changes: float,
    ) -> None:
        """Add a key pose: the previous one with ``changes`` (``beat`` default: next)."""
        if beat is None:
            beat = self.keys[-1].beat + self.beats_per_key
        unknown = sorted(set(changes) - set(PARAMS))
        unknown += sorted(set(bump or {}) - set(PARAMS) - {"hop"})
        unknown += sorted(set(window or {}) - set(PARAMS))
        if unknown:
            raise ValueError(f"{self.move}: unknown pose parameter(s) {unknown}")
        pose = self.pose
        pose.update(changes)
        self.keys.append(Key(float(beat), pose, dict(bump or {}), dict(window or {})))

    def home(self, anchor: str = "", **extra: object) -> None:
        """Return to the neutral pose over the feet: root centred, facing where they face.

        With ``anchor`` (``"r"`` or ``"l"``) that foot stays and the other steps (lifts)
        into the neutral stance beside it; without, both feet must already be in it, or
        :func:`build` refuses the move as sliding. ``extra`` overrides pose parameters and
        may hold ``bump`` and ``window`` dicts.
        """
        last = self.keys[-1].pose
        out = {"r": -TURN_OUT, "l": TURN_OUT}
        if anchor:
            heading = last[f"{anchor}_fyaw"] - out[anchor]
        else:
            heading = (last["r_fyaw"] - out["r"] + last["l_fyaw"] - out["l"]) / 2.0
        c, s_ = np.cos(np.radians(heading)), np.sin(np.radians(heading))
        if anchor:
            at = _stance_foot(0.0, 0.0, anchor, heading)
            cx, cz = (
                last[f"{anchor}_tx"] - at[f"{anchor}_tx"],
                last[f"{anchor}_tz"] - at[f"{anchor}_tz"],
            )
        else:
            mx, mz = (last["r_tx"] + last["l_tx"]) / 2.0, (last["r_tz"] + last["l_tz"]) / 2.0
            cx, cz = mx - s_ * FOOT_Z, mz - c * FOOT_Z
        p = neutral()
        p["x"], p["z"], p["yaw"] = cx, cz, heading
        for side in SIDES:
            p.update(_stance_foot(cx, cz, side, heading))
        bump_ = dict(extra.pop("bump", {}) or {})  # type: ignore[call-overload]
        window = dict(extra.pop("window", {}) or {})  # type: ignore[call-overload]
        if anchor:
            step = swing("l" if anchor == "r" else "r", 0.04)
            bump_ = {**step["bump"], **bump_}
            window = {**step["window"], **window}
        p.update(extra)  # type: ignore[arg-type]
        self.key(bump=bump_, window=window, **p)

    @property
    def beat_s(self) -> float:
        return 60.0 / self.bpm

    def key_times_s(self) -> np.ndarray:
        return np.array([k.beat for k in self.keys]) * self.beat_s


def swing(side: str, lift: float = 0.06, pitch: float = 14.0, delay: float = 0.18) -> dict:
    """Bumps and windows for a stepping foot: it lifts first, travels, and lands on the key."""
    b = {f"{side}_ty": lift, f"{side}_fpitch": pitch}
    w = {f"{side}_{p}": (delay, 0.9) for p in ("tx", "tz", "fyaw")}
    return {"bump": b, "window": w}


def foot(side: str, x: float, z: float, yaw: float | None = None, pitch: float = 0.0) -> dict:
    """Pose parameters placing ``side``'s toe at (x, z) on the floor [m], heading ``yaw``."""
    if yaw is None:
        yaw = TURN_OUT if side == "l" else -TURN_OUT
    return {
        f"{side}_tx": x,
        f"{side}_ty": 0.0,
        f"{side}_tz": z,
        f"{side}_fyaw": yaw,
        f"{side}_fpitch": pitch,
    }


def arms(**kw: float) -> dict[str, float]:
    """Both arms alike: ``arms(elev=60)`` -> ``{"r_elev": 60, "l_elev": 60}``."""
    return {f"{s}_{k}": v for s in SIDES for k, v in kw.items()}


@functools.cache
def clap(elev: float = 40.0, height: float = 0.12, forward: float = 0.35) -> dict[str, float]:
    """Both arms' parameters for a clap: finger tips meet on the midline in front.

    ``height`` and ``forward`` place the finger tips in the chest's frame [m]; the upper
    arms are raised by ``elev`` [deg] and swing, twist, elbow and wrist are solved (least
    squares on the arm's forward kinematics) so the right finger tip lands 1.5 cm right
    of the midline with the wrist 4 cm right of it, palms facing; the left mirrors it.
    """
    target = np.array([-0.015, height, forward])

    def residual(v: np.ndarray) -> np.ndarray:
        g = {
            f"r_{k}": np.array([x])
            for k, x in zip(("swing", "twist", "elbow", "wrist"), v, strict=True)
        }
        g.update(
            {"r_elev": np.array([elev]), "r_collar_up": np.zeros(1), "r_collar_fwd": np.zeros(1)}
        )
        q = {k: Rotation.from_quat(x) for k, x in _arm_rotations(g, "r").items()}
        sh = q["rCollar"]
        el = sh * q["rShldr"]
        wr = el * q["rForeArm"]
        tip_r = wr * q["rHand"]
        shoulder = _OFF["rCollar"] + sh.apply(_OFF["rShldr"])
        elbow = shoulder + el.apply(_OFF["rForeArm"])
        wrist = elbow + wr.apply(_OFF["rHand"])
        tip = wrist + tip_r.apply(END_SITES["rHand"])
        return np.concatenate([tip[0] - target, [wrist[0, 0] + 0.04]])

    sol = least_squares(
        residual,
        x0=[80.0, -30.0, 90.0, 0.0],
        bounds=([0.0, -90.0, 10.0, -40.0], [150.0, 60.0, 140.0, 40.0]),
    )
    if np.max(np.abs(sol.fun)) > 0.005:
        raise ValueError(f"no clap pose reaches {target} with the arms raised {elev} deg")
    names = ("swing", "twist", "elbow", "wrist")
    return {**arms(elev=elev), **arms(**dict(zip(names, map(float, sol.x), strict=True)))}


# ------------------------------------------------------------------ evaluation


FLIGHT = (0.2, 0.8)
"""Part of a jump's beat interval in which the feet are off the floor (a bump in it)."""
PUSH = 0.3
"""Part of a jump's interval over which the legs extend (and, at the end, absorb)."""
AIR = (0.32, 0.68)
"""Window for what may only change in the air (feet spreading or turning): toes > 2 cm up."""


def plateau(s: np.ndarray, edge: float) -> np.ndarray:
    """0 -> 1 over ``[0, edge]``, 1, then 1 -> 0 over ``[1 - edge, 1]``; C2 throughout."""
    return ease(s / edge) * ease((1.0 - s) / edge)


FLOWING = tuple(p for p in PARAMS if not p.endswith(("_tx", "_ty", "_tz", "_fyaw", "_fpitch")))
"""Parameters that flow through their keys instead of stopping on them: the root and the
upper body. The feet keep their stops (a planted foot may not drift)."""
FLOW = 0.7
"""Share of the flowing parameters' path that passes through the keys (a Catmull-Rom
spline, :func:`_through`) rather than easing into them: the body slows into each accent
and carries on, the accent staying the minimum of joint speed (an accent is a local
minimum of weight effort, Eq. 3-4, not zero speed)."""
FLOW_KEY_S = 0.7
"""Keys further apart than this [s] flow less (in proportion): a slow move's accent would
otherwise melt into the flow."""
GROOVE_DEG = 10.0
"""The groove: how far the chest circles [deg] (60 % of it in the abdomen, 40 % in the
chest), to the right and the left on alternate keys, forward and back between them;
before it the trunk bent less than 4 degrees in 10 of the 18 moves."""
GROOVE_EASE_KEY_S = 0.5
"""Keys closer than this [s] (above 120 BPM, a key per beat) slow the groove into them too,
in proportion (at 180 BPM by a third of the way to a full minimum-jerk ease; the circle
keeps its size). At an even speed the groove grows with the tempo while the body's slowing
into its keys does not, and at fast tempi it filled the accents in: the independent
joint-speed detector (:func:`offline.metrics.motion_beats`) found a stop at 0.12 of
``shoulder_shimmy_192bpm``'s keys and at 0.83 of all the library's, 0.89 with this (and
the bounce no longer written at 150 BPM). Eased all the way at every tempo it found 0.98,
but the body then all but stopped on its keys (joint speed at the accents 0.08 of its
peak, where the library aims at 0.25-0.6); this keeps the median in that range (0.27)."""


FOLLOW = (
    (tuple(f"{s}_{a}" for s in SIDES for a in ARM_PARAMS), 0.10),
    (("neck_", "head_"), 0.10),
)
FOLLOW_MAX_S = 0.04
"""... and at most this late [s]: a slow move's arms are its accent."""
"""Follow-through: (parameters, how late they arrive [keys]). Faded to none over the first
and last key, so a clip still starts and ends in its keyed pose."""


def _through(v: np.ndarray, tk: np.ndarray, i: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Cubic Hermite through the key values ``v`` with Catmull-Rom tangents (0 on the
    first two and last two keys): C1, and moving through a key unless the values turn
    there."""
    n = v.size
    prev = np.clip(np.arange(n) - 1, 0, n - 1)
    nxt = np.clip(np.arange(n) + 1, 0, n - 1)
    dt = np.maximum(tk[nxt] - tk[prev], 1e-9)
    # the first and last two keys stop (a clip starts from and settles into its pose)
    m = np.where((np.arange(n) > 1) & (np.arange(n) < n - 2), (v[nxt] - v[prev]) / dt, 0.0)
    h = tk[i + 1] - tk[i]
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * v[i]
        + (s3 - 2 * s2 + s) * h * m[i]
        + (-2 * s3 + 3 * s2) * v[i + 1]
        + (s3 - s2) * h * m[i + 1]
    )


def evaluate(ch: Choreo, times_s: np.ndarray) -> dict[str, np.ndarray]:
    """Every parameter of ``ch`` at ``times_s``: quintic easing plus bumps between keys.

    ``window`` squeezes a parameter's easing (and its bump) into part of the interval.
    The pseudo-parameter ``hop`` (a bump amplitude [m] only) yields ``hop_lift``, the
    height of the feet in a jump, and ``hop_ext`` (0..1), how far the legs are extended.
    """
    tk = ch.key_times_s()
    if np.any(np.diff(tk) <= 0):
        raise ValueError(f"{ch.move}: key beats must increase")
    t = np.clip(times_s, tk[0], tk[-1])
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    s = (t - tk[i]) / (tk[i + 1] - tk[i])
    out = {}
    for name in PARAMS:
        v = np.array([k.pose[name] for k in ch.keys])
        amp = np.array([k.bump.get(name, 0.0) for k in ch.keys])
        lo = np.array([k.window.get(name, (0.0, 1.0))[0] for k in ch.keys])
        hi = np.array([k.window.get(name, (0.0, 1.0))[1] for k in ch.keys])
        lo_i, hi_i = lo[i + 1], hi[i + 1]
        u = np.clip((s - lo_i) / (hi_i - lo_i), 0.0, 1.0)
        val = v[i] + (v[i + 1] - v[i]) * ease(u)
        if name in FLOWING:
            flow = FLOW * min(1.0, FLOW_KEY_S / float(np.median(np.diff(tk))))
            val = (1.0 - flow) * val + flow * _through(v, tk, i, s)
        if np.any(amp):
            shape = wide_bump if name == "y" else bump
            val = val + amp[i + 1] * np.where(amp[i + 1] > 0, shape(u), bump(u))
        out[name] = val
    hop = np.array([k.bump.get("hop", 0.0) for k in ch.keys])[i + 1]
    out["hop_lift"] = hop * bump((s - FLIGHT[0]) / (FLIGHT[1] - FLIGHT[0]))
    out["hop_ext"] = np.where(hop > 0, plateau(s, PUSH), 0.0)
    return out


def _axis_rot(axis: str, deg: np.ndarray) -> Rotation:
    return Rotation.from_euler(axis, np.asarray(deg, dtype=np.float64)[:, None], degrees=True)


def _mirror(q: np.ndarray) -> np.ndarray:
    """Reflect rotations through the x = 0 plane (right side -> left side), xyzw."""
    return q * np.array([1.0, -1.0, -1.0, 1.0])


def _arm_rotations(p: dict[str, np.ndarray], side: str) -> dict[str, np.ndarray]:
    """Local quaternions of one arm's collar, shoulder, forearm and hand."""
    g = {k: p[f"{side}_{k}"] for k in ARM_PARAMS}
    collar = _axis_rot("y", g["collar_fwd"]) * _axis_rot("z", -g["collar_up"])
    # hang the arm down from the T-pose, twist it about itself, then raise it by ``elev``
    # towards the azimuth ``swing`` about the horizontal axis normal to that direction (no
    # twist of its own): the elbow's bend keeps its natural plane, forwards or upwards
    phi, elev = np.radians(g["swing"]), np.radians(g["elev"])
    axis = np.stack([-np.sin(phi), np.zeros_like(phi), -np.cos(phi)], axis=-1)
    shoulder = (
        Rotation.from_rotvec(axis * elev[:, None])
        * _axis_rot("z", np.full_like(elev, 90.0))
        * _axis_rot("x", g["twist"])
    )
    q = {
        "Collar": collar.as_quat(),
        "Shldr": shoulder.as_quat(),
        "ForeArm": _axis_rot("y", g["elbow"]).as_quat(),
        "Hand": _axis_rot("y", g["wrist"]).as_quat(),
    }
    if side == "l":
        q = {k: _mirror(v) for k, v in q.items()}
    return {side + k: v for k, v in q.items()}


def _rest_frame(bone: np.ndarray) -> np.ndarray:
    """Columns (bone, lateral, bone x lateral) of a leg bone's rest frame."""
    b = bone / np.linalg.norm(bone)
    m = np.array([1.0, 0.0, 0.0]) - b[0] * b
    m /= np.linalg.norm(m)
    return np.stack([b, m, np.cross(b, m)], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def soft_leg_length(d: np.ndarray) -> np.ndarray:
    """Hip-ankle distance the IK uses: ``d`` below :data:`LEG_SOFT`, smoothly capped (C2)."""
    span = LEG_MAX - LEG_SOFT
    return np.where(d < LEG_SOFT, d, LEG_SOFT + span * np.tanh((d - LEG_SOFT) / span))


def solve_leg(
    hip: np.ndarray,
    root_rot: Rotation,
    toe: np.ndarray,
    foot_rot: Rotation,
    side: str,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Two-link IK: local thigh/shin/foot quaternions putting the toe tip at ``toe``.

    ``hip`` (T, 3) is the hip joint in the world, ``toe`` (T, 3) the toe tip target and
    ``foot_rot`` the foot's world orientation. The knee bends towards the mean of the foot's
    and the pelvis' forward directions. If the ankle is out of reach the leg length is
    capped (:func:`soft_leg_length`) and the foot hangs straight below, lifted off its
    target: returns the rotations and how far (T,) each foot was lifted [m].
    """
    sgn = np.array([-1.0, 1.0, 1.0]) if side == "l" else np.ones(3)
    ankle = toe - foot_rot.apply(TOE * sgn)
    d = ankle - hip
    dist = np.linalg.norm(d, axis=-1)
    length = soft_leg_length(dist)
    horiz2 = d[:, 0] ** 2 + d[:, 2] ** 2
    new_dy = -np.sqrt(np.maximum(length**2 - horiz2, 1e-8))
    lifted = np.maximum(new_dy - d[:, 1], 0.0)
    d = np.stack([d[:, 0], new_dy, d[:, 2]], axis=-1)
    ankle = hip + d
    dist = np.linalg.norm(d, axis=-1)
    dh = d / dist[:, None]
    fwd = foot_rot.apply([0.0, 0.0, 1.0]) + root_rot.apply([0.0, 0.0, 1.0])
    fwd[:, 1] = 0.0
    e = _unit(fwd - np.sum(fwd * dh, axis=-1, keepdims=True) * dh)
    cos_a = np.clip((THIGH**2 + dist**2 - SHIN**2) / (2 * THIGH * dist), -1.0, 1.0)
    knee = hip + THIGH * (cos_a[:, None] * dh + np.sqrt(1 - cos_a**2)[:, None] * e)
    lateral = _unit(np.cross(e, dh))
    name = "l" if side == "l" else "r"
    off_shin, off_foot = _OFF[name + "Shin"], _OFF[name + "Foot"]

    def world(bone_rest: np.ndarray, bone_now: np.ndarray) -> Rotation:
        b = _unit(bone_now)
        frame = np.stack([b, lateral, np.cross(b, lateral)], axis=-1)
        return Rotation.from_matrix(frame @ _rest_frame(bone_rest).T)

    thigh_w = world(off_shin, knee - hip)
    shin_w = world(off_foot, ankle - knee)
    q = {
        name + "Thigh": (root_rot.inv() * thigh_w).as_quat(),
        name + "Shin": (thigh_w.inv() * shin_w).as_quat(),
        name + "Foot": (shin_w.inv() * foot_rot).as_quat(),
    }
    return q, lifted


def _ankle_target(p: dict[str, np.ndarray], side: str) -> np.ndarray:
    sgn = np.array([-1.0, 1.0, 1.0]) if side == "l" else np.ones(3)
    toe = np.stack([p[f"{side}_tx"], p[f"{side}_ty"], p[f"{side}_tz"]], axis=-1)
    foot_rot = _axis_rot("y", p[f"{side}_fyaw"]) * _axis_rot("x", p[f"{side}_fpitch"])
    return toe - foot_rot.apply(TOE * sgn)


REACH = LEG_SOFT - 0.003
"""Longest hip-ankle distance a move on the ground may ask for [m] (below the IK's cap)."""
REACH_SOFTNESS = 0.006
"""Width of the smooth minimum that keeps the root within reach of both feet [m]."""


def _reach_limits(root: np.ndarray, root_rot: Rotation, p: dict[str, np.ndarray]) -> np.ndarray:
    """(2, T): per foot, the highest root that still reaches its ankle target [m]."""
    out = []
    for side in SIDES:
        sgn = np.array([-1.0, 1.0, 1.0]) if side == "l" else np.ones(3)
        h = root_rot.apply(HIP_JOINT * sgn)
        ankle = _ankle_target(p, side)
        d = ankle - (root + h)
        horiz2 = d[:, 0] ** 2 + d[:, 2] ** 2
        out.append(ankle[:, 1] + np.sqrt(np.maximum(REACH**2 - horiz2, 0.0)) - h[:, 1])
    return np.stack(out)


def _soft_min(ys: np.ndarray, width: float = REACH_SOFTNESS) -> np.ndarray:
    """``-w log sum exp(-y / w)`` over axis 0: a smooth minimum, at most ``min``."""
    lo = ys.min(axis=0)
    return lo - width * np.log(np.exp(-(ys - lo) / width).sum(axis=0))


def root_height(root: np.ndarray, root_rot: Rotation, p: dict[str, np.ndarray]) -> np.ndarray:
    """The root's height: keyed, lowered where needed to reach the feet, raised by jumps.

    A smooth minimum of the keyed height and, per foot, the highest root that still
    reaches the ankle target keeps the legs below :data:`REACH`: a planted foot never
    leaves its spot. It is a smooth function of inputs that stop on the keys, so it stops
    there too. In a jump the legs extend to that reach (``hop_ext``) and the whole body,
    feet included, rises by ``hop_lift`` on top.
    """
    limits = _reach_limits(root, root_rot, p)
    y = _soft_min(np.vstack([root[None, :, 1], limits]))
    y_ext = _soft_min(limits)
    return y + (y_ext - y) * p["hop_ext"] + p["hop_lift"]


def _refuse_sliding(ch: Choreo) -> None:
    """A foot that moves on the floor between two keys must lift (a step or a jump)."""
    for a, b in zip(ch.keys[:-1], ch.keys[1:], strict=True):
        lifted = b.bump.get("hop", 0.0) > 0
        for side in SIDES:
            moved = max(abs(b.pose[f"{side}_{k}"] - a.pose[f"{side}_{k}"]) for k in ("tx", "tz"))
            turned = abs(b.pose[f"{side}_fyaw"] - a.pose[f"{side}_fyaw"])
            grounded = a.pose[f"{side}_ty"] == 0.0 and b.pose[f"{side}_ty"] == 0.0
            lifted_too = lifted or b.bump.get(f"{side}_ty", 0.0) > 0
            if grounded and (moved > 1e-6 or turned > 1e-6) and not lifted_too:
                raise ValueError(
                    f"{ch.move}: the {side} foot slides on the floor into beat {b.beat:g}; "
                    "give it a lift (swing) or keep it in place"
                )


@dataclass
class Built:
    """A generated clip with what the checks need."""

    choreo: Choreo
    motion: Motion
    key_times_s: np.ndarray
    lifted: dict[str, np.ndarray]
    planted: dict[str, np.ndarray]


def build(ch: Choreo, fps: float, rng: np.random.Generator) -> Built:
    """Sample ``ch`` at ``fps`` into a :class:`Motion` (root on the move's floor, y = 0)."""
    tk = ch.key_times_s()
    _refuse_sliding(ch)
    n = round(tk[-1] * fps) + 1
    times = np.arange(n) / fps
    p = evaluate(ch, times)
    key_s = float(np.median(np.diff(tk)))
    fade = ease(times / key_s) * ease((tk[-1] - times) / key_s)
    # follow-through: the arms and the head arrive a little after the body's key, so the
    # body's accent is a slowing, not every joint stopping at once (all of an arm's
    # parameters lag alike, both arms alike, so that claps still meet)
    for prefixes, lag in FOLLOW:
        late = evaluate(ch, times - min(lag * key_s, FOLLOW_MAX_S) * fade)
        for k in PARAMS:
            if k.startswith(prefixes):
                p[k] = late[k]
    # a few per cent of deterministic variety in the spine and head, per clip (the arms are
    # left exact so that claps meet)
    for k in PARAMS:
        if k.startswith(SPINE_JOINTS):
            p[k] = p[k] * (1.0 + 0.05 * rng.uniform(-1.0, 1.0))
    # the groove: the chest circles, to the right on one key and to the left on the next,
    # forward and back in between, faded in and out over the first and last key. Bent
    # alike both ways it turns at an even speed up to 120 BPM (a body roll, eased into the
    # keys above it, :data:`GROOVE_EASE_KEY_S`): the trunk is still moving
    # through each accent while the legs and arms slow into it, and it adds no stop of
    # its own off the beat (a rock forward and back alone would stop between the keys)
    u = times / key_s
    ease_share = 1.0 - min(1.0, key_s / GROOVE_EASE_KEY_S)
    whole = np.floor(u)
    phase = np.pi * (whole + (1.0 - ease_share) * (u - whole) + ease_share * ease(u - whole))
    for joint, share in (("abd", 0.6), ("chest", 0.4)):
        amp = share * GROOVE_DEG * ch.groove * fade
        p[f"{joint}_side"] = p[f"{joint}_side"] + amp * np.cos(phase)
        p[f"{joint}_fwd"] = p[f"{joint}_fwd"] + amp * np.sin(phase)
    sk = SKELETON
    rot = np.zeros((n, sk.n_joints, 4))
    rot[..., 3] = 1.0
    root_rot = _axis_rot("y", p["yaw"]) * _axis_rot("x", p["pitch"]) * _axis_rot("z", p["roll"])
    rot[:, 0] = root_rot.as_quat()
    for j, name in (("abd", "abdomen"), ("chest", "chest"), ("neck", "neck"), ("head", "head")):
        r = (
            _axis_rot("y", p[f"{j}_twist"])
            * _axis_rot("x", p[f"{j}_fwd"])
            * _axis_rot("z", p[f"{j}_side"])
        )
        rot[:, sk.index(name)] = r.as_quat()
    for side in SIDES:
        for name, q in _arm_rotations(p, side).items():
            rot[:, sk.index(name)] = q
    root = np.stack([p["x"], p["y"], p["z"]], axis=-1)
    root[:, 1] = root_height(root, root_rot, p)
    for side in SIDES:
        p[f"{side}_ty"] = p[f"{side}_ty"] + p["hop_lift"]
    lifted, planted = {}, {}
    for side in SIDES:
        sgn = np.array([-1.0, 1.0, 1.0]) if side == "l" else np.ones(3)
        hip = root + root_rot.apply(HIP_JOINT * sgn)
        toe = np.stack([p[f"{side}_tx"], p[f"{side}_ty"], p[f"{side}_tz"]], axis=-1)
        foot_rot = _axis_rot("y", p[f"{side}_fyaw"]) * _axis_rot("x", p[f"{side}_fpitch"])
        q, lift = solve_leg(hip, root_rot, toe, foot_rot, side)
        for name, v in q.items():
            rot[:, sk.index(name)] = v
        lifted[side] = lift
        planted[side] = p[f"{side}_ty"] < 1e-9
    motion = Motion(sk, fps, root, rot, name=ch.move)
    return Built(ch, motion, tk, lifted, planted)


# ------------------------------------------------------------------ the moves, as data

MOVES_DIR = Path(__file__).resolve().parent / "moves"
"""One TOML file per move (``scripts/moves/*.toml``): its key poses per beat, in sections
that a ``phrase`` strings together; see ``scripts/moves/README.md`` for the vocabulary."""

_SPINE_SIGNED = tuple(f"{j}_{a}" for j in SPINE_JOINTS for a in ("side", "twist"))
MIRRORED = {"x", "dx", "yaw", "roll", "turn", *_SPINE_SIGNED}
"""Scalars that change sign in a mirrored section (besides the feet's ``tx`` and ``fyaw``,
and the swap of ``r_`` and ``l_``)."""
_RIGHT_LEFT = {"r": "l", "l": "r"}
_REST_ARMS = {"elev": 10.0, "swing": 20.0, "elbow": 5.0, "twist": 0.0, "wrist": 0.0}


def _swap(name: str) -> str:
    side, _, rest = name.partition("_")
    return f"{_RIGHT_LEFT[side]}_{rest}" if side in _RIGHT_LEFT and rest else name


def _mirror_scalar(name: str, v: object) -> object:
    negate = name in MIRRORED or name.endswith(("_tx", "_fyaw"))
    return -v if negate and isinstance(v, (int, float)) else v  # type: ignore[operator]


def mirror_key(entry: dict) -> dict:
    """The same key pose for the other side: right <-> left, across the body's midline."""
    out: dict = {}
    for k, v in entry.items():
        if k in ("r", "l"):
            out[_RIGHT_LEFT[k]] = v  # arm angles are in each side's own sense
        elif k == "step":
            out[k] = _RIGHT_LEFT[v] if isinstance(v, str) else {**v, "side": _RIGHT_LEFT[v["side"]]}
        elif k == "foot":
            out[k] = {}
            for side, f in v.items():
                if isinstance(f, list):
                    g = [-f[0], f[1]] + ([-f[2]] if len(f) > 2 else []) + f[3:]
                else:
                    g = {a: (-b if a in ("x", "dx", "yaw") else b) for a, b in f.items()}
                out[k][_RIGHT_LEFT[side]] = g
        elif k in SPINE_JOINTS:
            out[k] = {a: (-b if a in ("side", "twist") else b) for a, b in v.items()}
        elif k in ("bump", "window"):
            out[k] = {
                _swap(a): _mirror_scalar(_swap(a), b) if k == "bump" else b for a, b in v.items()
            }
        else:
            out[_swap(k)] = _mirror_scalar(_swap(k), v)
    return out


def _flat(entry: dict, pose: dict[str, float]) -> dict[str, float]:
    """The pose parameters an entry sets, sugar expanded (``r``, ``arms``, ``abd``, ``foot``...)."""
    out: dict[str, float] = {}
    for k, v in entry.items():
        if k in ("r", "l"):
            out.update({f"{k}_{a}": float(b) for a, b in v.items()})
        elif k == "arms":
            vals = _REST_ARMS if v == "rest" else v
            out.update({f"{s}_{a}": float(b) for s in SIDES for a, b in vals.items()})
        elif k in SPINE_JOINTS:
            out.update({f"{k}_{a}": float(b) for a, b in v.items()})
        elif k == "foot":
            for side, f in v.items():
                if isinstance(f, list):
                    x, z, *rest = f
                    yaw = rest[0] if rest else None
                    out.update(foot(side, x, z, yaw, rest[1] if len(rest) > 1 else 0.0))
                else:
                    x = f.get("x", pose[f"{side}_tx"] + f.get("dx", 0.0))
                    z = f.get("z", pose[f"{side}_tz"] + f.get("dz", 0.0))
                    out.update(foot(side, x, z, f.get("yaw"), f.get("pitch", 0.0)))
        elif k == "clap":
            out.update(clap(**({} if v is True else v)))
        elif k == "y":
            out["y"] = STAND_Y + float(v)
        elif k in ("dx", "dz"):
            out[k[1]] = pose[k[1]] + float(v)
        elif k in PARAMS:
            out[k] = float(v)
    return out


_CONTROL = {"step", "turn", "hop", "bump", "window", "beats"}


def add_key(c: Choreo, entry: dict) -> None:
    """One key pose of a move file onto ``c`` (see ``scripts/moves/README.md``)."""
    unknown = sorted(
        set(entry) - _CONTROL - set(PARAMS)
        - {"r", "l", "arms", "foot", "clap", "dx", "dz", *SPINE_JOINTS}
    )  # fmt: skip
    if unknown:
        raise ValueError(f"{c.move}: unknown key(s) {unknown} in a key pose")
    pose = c.pose
    changes = _flat(entry, pose)
    bump = dict(entry.get("bump", {}))
    window = {k: tuple(v) for k, v in entry.get("window", {}).items()}
    hop = entry.get("hop")
    step = entry.get("step")
    if isinstance(step, str):
        step = {"side": step}
    turn = float(entry.get("turn", 0.0))
    if step:
        side = step["side"]
        s = swing(side, step.get("lift", 0.06), step.get("pitch", 14.0), step.get("delay", 0.18))
        bump = {**s["bump"], "y": 0.015, **bump}
        window = {**s["window"], **window}
        if turn:
            changes.update(_turned_step(pose, side, turn))
    if hop:
        bump = {"hop": float(hop), "r_fpitch": 25.0, "l_fpitch": 25.0, **bump}
        fly = ["r_tx", "l_tx", "r_tz", "l_tz", "r_fyaw", "l_fyaw"] + (["yaw"] if turn else [])
        window = {**{p: AIR for p in fly}, "r_fpitch": FLIGHT, "l_fpitch": FLIGHT, **window}
        if turn:
            heading = pose["yaw"] + turn
            changes["yaw"] = heading
            for side in SIDES:
                changes.update(_stance_foot(pose["x"], pose["z"], side, heading))
    beat = c.keys[-1].beat + float(entry.get("beats", c.beats_per_key))
    c.key(beat, bump=bump, window=window, **changes)


def _stance_foot(x: float, z: float, side: str, heading: float) -> dict[str, float]:
    """``side``'s toe where the neutral stance puts it for a body at (x, z) facing ``heading``."""
    out = TURN_OUT if side == "l" else -TURN_OUT
    off = FOOT_X if side == "l" else -FOOT_X
    rad = np.radians(heading)
    return foot(
        side,
        x + off * np.cos(rad) + FOOT_Z * np.sin(rad),
        z - off * np.sin(rad) + FOOT_Z * np.cos(rad),
        yaw=heading + out,
    )


def _turned_step(pose: dict[str, float], side: str, turn: float) -> dict[str, float]:
    """A turning step: ``side`` opens (or closes) ``turn`` degrees more, placed in the
    neutral stance around the root, and the root faces between the two feet."""
    other = _RIGHT_LEFT[side]
    out = TURN_OUT if side == "l" else -TURN_OUT
    head = pose[f"{side}_fyaw"] - out + turn
    other_head = pose[f"{other}_fyaw"] + (TURN_OUT if other == "r" else -TURN_OUT)
    return {**_stance_foot(pose["x"], pose["z"], side, head), "yaw": (head + other_head) / 2.0}


def _merge(base: dict, change: dict) -> dict:
    """``base`` with ``change``: sub-tables (``r``, ``abd``, ``foot``...) merged one level,
    ``bump`` and ``window`` replaced whole."""
    out = dict(base)
    for k, v in change.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k not in ("bump", "window"):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def section(d: dict, name: str, where: str = "") -> list[dict]:
    """The key poses of section ``name``: a list of tables, or a variation of another
    section (``like = "A"``) with ``set`` = one change per key (missing: unchanged)."""
    s = d.get(name)
    if isinstance(s, list):
        return s
    if isinstance(s, dict) and "like" in s:
        base = section(d, s["like"], where)
        changes = list(s.get("set", []))
        if len(changes) > len(base):
            raise ValueError(f"{where}: section {name!r} changes more keys than {s['like']!r} has")
        changes += [{}] * (len(base) - len(changes))
        return [_merge(b, c) for b, c in zip(base, changes, strict=True)]
    raise ValueError(f"{where}: the phrase names {name!r}, which is not a section")


def load_move(path: Path) -> Choreo:
    """A :class:`Choreo` from one move file: its ``phrase`` of sections, each a list of key
    poses (``"~A"`` is section ``A`` mirrored), then home to the neutral stance."""
    import tomllib

    try:
        d = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ValueError(f"{path.name}: {err}") from None
    missing = [k for k in ("move", "bpm", "intensity", "description", "phrase") if k not in d]
    if missing:
        raise ValueError(f"{path.name}: no {', '.join(missing)} (see scripts/moves/README.md)")
    c = Choreo(
        d["move"], float(d["bpm"]), d["intensity"], d["description"],
        beats_per_key=int(d.get("beats_per_key", 1)), groove=float(d.get("groove", 1.0)),
        max_bpm=float(d.get("max_bpm", 200.0)),
    )  # fmt: skip
    for name in " ".join(d["phrase"]).split():
        for entry in section(d, name.lstrip("~"), path.name):
            add_key(c, mirror_key(entry) if name.startswith("~") else entry)
    home = d.get("home", {})
    if home is not False:
        home = dict(home)
        c.home(home.pop("anchor", ""), **home)
    return c


def move_files(folder: Path = MOVES_DIR) -> list[Path]:
    """Every move file of ``folder``, in name order."""
    files = sorted(folder.glob("*.toml"))
    if not files:
        raise ValueError(f"no move files (*.toml) in {folder}")
    return files


# ------------------------------------------------------------------ checks


def joint_speed(motion: Motion) -> np.ndarray:
    """(T-1,) sum over joints of the angle each local rotation turns between frames [rad]."""
    q = motion.rotations
    dot = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0.0, 1.0)
    return (2.0 * np.arccos(dot)).sum(axis=1)


def check(b: Built) -> dict[str, float]:
    """Facts about a generated clip (printed by ``main``; the tests re-measure the files)."""
    m = b.motion
    sk = m.skeleton
    pos = m.positions()
    ends = m.end_site_positions()
    feet = [sk.index(n) for n in ("rFoot", "lFoot")]
    low = np.min(
        np.concatenate([pos[:, feet, 1], np.stack([ends[j][:, 1] for j in feet], 1)], axis=1),
        axis=1,
    )
    slide = 0.0
    for j in feet:
        toe = ends[j]
        on = (toe[:, 1] < 0.02)[1:] & (toe[:, 1] < 0.02)[:-1]
        v = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=1) * m.fps
        if on.any():
            slide = max(slide, float(v[on].mean()))
    w = joint_speed(m)
    frames = b.key_times_s * m.fps - 0.5
    hits = 0
    for f in frames:
        lo, hi = max(0, int(np.floor(f)) - 3), min(len(w), int(np.ceil(f)) + 4)
        g = lo + int(np.argmin(w[lo:hi]))
        if (g == 0 or w[g] <= w[g - 1]) and (g == len(w) - 1 or w[g] <= w[g + 1]):
            hits += 1
    planted_lift = max(float(b.lifted[s][b.planted[s]].max(initial=0.0)) for s in SIDES)

    def angle(a: str, bb: str, c: str) -> np.ndarray:
        u = pos[:, sk.index(bb)] - pos[:, sk.index(a)]
        v = pos[:, sk.index(c)] - pos[:, sk.index(bb)]
        cos = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1)))

    knees = np.concatenate([angle(f"{s}Thigh", f"{s}Shin", f"{s}Foot") for s in SIDES])
    elbows = np.concatenate([angle(f"{s}Shldr", f"{s}ForeArm", f"{s}Hand") for s in SIDES])
    return {
        "low0": float(low[0]),
        "low_min": float(low.min()),
        "slide": slide,
        "planted_lift": planted_lift,
        "knee_min": float(knees.min()),
        "knee_max": float(knees.max()),
        "elbow_max": float(elbows.max()),
        "key_hits": hits / len(frames),
    }


LIMITS = {
    "low0": (-0.001, 0.001),  # frame 0 stands on the floor [m]
    "low_min": (-0.001, 1.0),  # never below it [m]
    "slide": (0.0, 0.05),  # mean toe speed while within 2 cm of the floor [m/s]
    "planted_lift": (0.0, 0.001),  # a planted foot lifted by an over-stretched leg [m]
    "knee_min": (5.0, 140.0),  # [deg]: never straight ...
    "knee_max": (5.0, 140.0),  # ... nor folded beyond human range
    "elbow_max": (0.0, 150.0),  # [deg]
    "key_hits": (1.0, 1.0),  # share of key times with a joint-speed minimum within 3 frames (50 ms)
}
"""What :func:`write_library` accepts of :func:`check`'s facts (the tests ask less)."""


def problems(facts: dict[str, float]) -> list[str]:
    """The facts of :func:`check` outside :data:`LIMITS`, as readable phrases."""
    return [
        f"{k} = {v:.3f} outside [{LIMITS[k][0]:g}, {LIMITS[k][1]:g}]"
        for k, v in facts.items()
        if not LIMITS[k][0] <= v <= LIMITS[k][1]
    ]


# ------------------------------------------------------------------ output

README = """# Default motion library

These clips (gzip-compressed BVH, which every command reads as it is) are the procedural
dance moves the dancer draws from by default, beside the CMU salsa takes in `cmu_salsa/`.
They are **generated by `scripts/make_motions.py`** from the move files in `scripts/moves/`
(key poses per beat, one TOML file per move; procedural animation written for this project,
no motion capture is read or copied) and committed so a fresh checkout runs the demo
without regenerating them. Licence: the project's (MIT, see `pyproject.toml`).

Regenerate (deterministic; the tests in `tests/test_default_motions.py` check the result):

    python scripts/make_motions.py --out assets/motions --fps 60 --seed {seed}

Skeleton: the CMU salsa body model without fingers and eyes (21 joints, `hip` root with
`Xposition Yposition Zposition Zrotation Yrotation Xrotation`, joints `Zrotation Xrotation
Yrotation`), y up, metres, facing +z, {fps} fps. Each clip is a phrase of 16 beats (a move
and its variations, right and left) and a step home. The body slows into a key pose on each
beat (or every two beats for slow moves) without every joint stopping: the upper body flows
through its keys, the arms and head follow a little late, the chest circles with the groove;
the legs are solved by IK so planted feet do not slide; frame 0 stands on the floor (y = 0).

`index.json` lists per clip: `file`, `move`, `bpm`, `beats_s` (the key-pose times),
`beats_per_key`, `duration_s`, `n_frames`, `intensity` (low / medium / high) and a
`description`.

| file | bpm | duration [s] | intensity | move |
|---|---|---|---|---|
{table}
"""


def write_library(out: Path, fps: float, seed: int, *, quiet: bool = False) -> list[dict]:
    """Build every move, write BVH + ``index.json`` + ``README.md`` into ``out``."""
    from offline.motion.bvh import write_bvh

    out.mkdir(parents=True, exist_ok=True)
    files = move_files()
    for path in files:  # every clip of these moves from an earlier run, plain or compressed
        for old in (*out.glob(f"{path.stem}.bvh*"), *out.glob(f"{path.stem}_*bpm.bvh*")):
            old.unlink()
    entries = []
    for k, (path, factor) in enumerate((p, f) for p in files for f in TEMPO_FACTORS):
        ch = load_move(path)
        base_bpm = ch.bpm
        ch.bpm = float(round(base_bpm * factor))
        if ch.bpm > ch.max_bpm:
            continue
        built = build(ch, fps, np.random.default_rng([seed, k]))
        facts = check(built)
        bad = problems(facts)
        if bad:
            raise ValueError(f"{ch.move} at {ch.bpm:g} BPM: " + "; ".join(bad))
        name = f"{ch.move}.bvh" if factor == 1.0 else f"{ch.move}_{ch.bpm:.0f}bpm.bvh"
        # gzip-compressed (read transparently; a third of the size), with no time stamp
        # so that regenerating gives the same bytes
        plain = out / name
        write_bvh(built.motion, plain, on_floor=True, precision=PRECISION)
        name += ".gz"
        (out / name).write_bytes(gzip.compress(plain.read_bytes(), 9, mtime=0))
        plain.unlink()
        entries.append(
            {
                "file": name,
                "move": ch.move,
                "bpm": ch.bpm,
                "beats_per_key": ch.beats_per_key,
                "beats_s": [round(float(t), 4) for t in built.key_times_s],
                "duration_s": round(built.motion.duration_s, 4),
                "n_frames": built.motion.n_frames,
                "intensity": ch.intensity,
                "description": ch.description,
            }
        )
        if not quiet:
            print(
                f"{name:24s} {ch.bpm:5.0f} bpm {built.motion.duration_s:5.2f} s  "
                + "  ".join(f"{k} {v:.3f}" for k, v in facts.items())
            )
    index = {
        "generator": "scripts/make_motions.py",
        "fps": float(fps),
        "seed": seed,
        "clips": entries,
    }
    # one line per clip keeps the file short and its diffs readable
    clips = ",\n".join("  " + json.dumps(e) for e in entries)
    head = json.dumps({k: v for k, v in index.items() if k != "clips"})[:-1]
    (out / "index.json").write_text(f'{head}, "clips": [\n{clips}\n]}}\n')
    table = "\n".join(
        f"| {e['file']} | {e['bpm']:g} | {e['duration_s']:.2f} | {e['intensity']} | "
        f"{e['description']} |"
        for e in entries
    )
    (out / "README.md").write_text(README.format(seed=seed, fps=f"{fps:g}", table=table))
    return entries


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder to write")
    parser.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frames per second")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="variation seed")
    parser.add_argument("--quiet", action="store_true", help="no per-clip summary")
    args = parser.parse_args(argv)
    if not args.fps > 0:
        parser.error(f"--fps {args.fps} must be positive")
    try:
        entries = write_library(args.out, args.fps, args.seed, quiet=args.quiet)
    except ValueError as err:
        print(f"make_motions: {err}", file=sys.stderr)
        return 2
    total = sum(e["duration_s"] for e in entries)
    if not args.quiet:
        print(f"{len(entries)} clips, {total:.1f} s in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
