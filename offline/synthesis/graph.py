"""Connectivity of the paper's §6.2 (Eq. 23-24): the motion graph of a library, cached.

Nodes are the key-poses of every clip (pieces are cut there, and candidates start and end
on or next to them). For every ordered pair of nodes ``(a, b)`` — "the end of a piece at
``a`` followed by the start of a piece at ``b``" — the graph holds

- ``S_pose(a, b) = sum_l beta_l v_l(a) . v_l(b) / sum_l beta_l`` (Eq. 23, divided by the
  sum of the weights so that it lies in [-1, 1]: 1 is the same posture);
- ``S_move(a, b) = prod_l g[h(dv_l) . h(v_dot_l(a))] g[h(dv_l) . h(v_dot_l(b))]`` with
  ``dv_l = v_l(b) - v_l(a)`` (Eq. 24), ``h(x) = (x, 1) / |(x, 1)|``, ``g[x] = max(x, 0)``
  and the link velocities ``v_dot`` taken from the original clips [1/s];

and the edge ``a -> b`` exists when both pass their thresholds (or when ``b`` simply
continues ``a``'s own clip).

Departure from Eq. 24: the plain product of 34 clamped terms is 0 as soon as one link
moves against the transition, which on the salsa clips is the case for most pairs (the
median pair has two such links). We floor each term at :data:`MOVE_FLOOR` and take the
34th root of the product (its geometric mean): it orders pairs as the product does
wherever the product is not 0, and it keeps a scale on which a threshold means something.

The graph is built once per library and analysis parameters and kept in the library's
cache folder beside the clip analyses. Up to :data:`DENSE_MAX_NODES` key-poses it is held
as two (N, N) arrays; a bigger library (thousands of clips: 51,700 key-poses for 1,400
salsa clips, 21 GB as arrays) keeps only each node's link directions and velocities, and
the similarities of the pairs a dance asks about are computed when asked
(:meth:`MotionGraph.pairs`, the same function and the same float32 values).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from offline.errors import DanceError
from offline.fileio import cached_arrays
from offline.motion.database import MotionDatabase, default_cache_dir

POSE_MIN: float = 0.85
"""Lowest normalised posture similarity (Eq. 23) of an edge."""
MOVE_MIN: float = 0.3
"""Lowest movement similarity (Eq. 24, as a geometric mean) of an edge."""
MOVE_FLOOR: float = 0.01
"""Each clamped term of Eq. 24 counts as at least this much (see the module notes)."""
GRAPH_VERSION = 2
DENSE_MAX_NODES: int = 4000
"""Most key-poses whose all-pairs graph is held as arrays (2 x 4 bytes a pair: 128 MB at
4000, about 100 of the salsa clips or 2.5 times the default library); above it the graph is
computed per pair asked."""


@dataclass(frozen=True)
class MotionGraph:
    """Key-pose nodes of a library and the similarity of every ordered pair.

    Attributes
    ----------
    node_clip : np.ndarray [shape=(N,)], int
        Clip index of each node, in clip order.
    node_time_s : np.ndarray [shape=(N,)] [s]
        Clip time of each node (a key-pose).
    dense_pose, dense_move : np.ndarray [shape=(N, N)], float32, or None
        Normalised S_pose (Eq. 23) and S_move (Eq. 24) of every pair; None for a library
        above :data:`DENSE_MAX_NODES` (then ``links`` and ``link_rates`` are kept).
    links, link_rates : np.ndarray [shape=(N, 17, 3)] or None
        Link directions and their time derivatives [1/s] at each node.
    """

    node_clip: np.ndarray
    node_time_s: np.ndarray
    dense_pose: np.ndarray | None = None
    dense_move: np.ndarray | None = None
    links: np.ndarray | None = None
    link_rates: np.ndarray | None = None

    @property
    def is_dense(self) -> bool:
        """Every pair's similarity is held (not computed when asked)."""
        return self.dense_pose is not None

    @property
    def pose(self) -> np.ndarray:
        """S_pose of every pair, (N, N) float32 (Eq. 23).

        Raises
        ------
        DanceError
            The library is too big for its all-pairs graph to be held.
        """
        self.require_dense()
        assert self.dense_pose is not None
        return self.dense_pose

    @property
    def move(self) -> np.ndarray:
        """S_move of every pair, (N, N) float32 (Eq. 24); see :attr:`pose`."""
        self.require_dense()
        assert self.dense_move is not None
        return self.dense_move

    def require_dense(self) -> None:
        """Raise :class:`DanceError` unless every pair's similarity is held (live dancing
        reads whole rows of it)."""
        if self.dense_pose is not None and self.dense_move is not None:
            return
        n_clips = int(np.unique(self.node_clip).size)
        raise DanceError(
            f"the motion library has {self.node_clip.size} key-poses in {n_clips} clips; "
            f"live dancing holds the similarity of every pair of them and takes at most "
            f"{DENSE_MAX_NODES}: use a smaller --motions folder (offline `dance synth` takes "
            "any size)"
        )

    def pairs(self, a_nodes: np.ndarray, b_nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """S_pose and S_move (Eq. 23-24) from every node of ``a_nodes`` to every of ``b_nodes``.

        Returns
        -------
        (pose, move) : np.ndarray [shape=(len(a_nodes), len(b_nodes))], float32 each
        """
        a = np.asarray(a_nodes, dtype=np.int64)
        b = np.asarray(b_nodes, dtype=np.int64)
        if self.dense_pose is not None and self.dense_move is not None:
            return self.dense_pose[np.ix_(a, b)], self.dense_move[np.ix_(a, b)]
        assert self.links is not None and self.link_rates is not None
        pose, move = _blocked(self.links[a], self.link_rates[a], self.links[b], self.link_rates[b])
        return pose, move

    def nearest_node(self, clip: int, time_s: float) -> int:
        """The node of ``clip`` closest in time to ``time_s`` (the first of a tie)."""
        lo = int(np.searchsorted(self.node_clip, clip, side="left"))
        hi = int(np.searchsorted(self.node_clip, clip, side="right"))
        return lo + int(np.argmin(np.abs(self.node_time_s[lo:hi] - time_s)))

    def edge_ok(
        self, a: int, b: int, *, pose_min: float = POSE_MIN, move_min: float = MOVE_MIN
    ) -> bool:
        """Whether the end at node ``a`` connects to the start at node ``b``."""
        pose, move = self.pairs(np.array([a]), np.array([b]))
        return bool(pose[0, 0] >= pose_min and move[0, 0] >= move_min)


def _h(x: np.ndarray) -> np.ndarray:
    """``(x, 1) / |(x, 1)|`` over the last axis: 3-D vectors to 4-D unit vectors."""
    ones = np.ones((*x.shape[:-1], 1))
    y = np.concatenate([x, ones], axis=-1)
    return y / np.linalg.norm(y, axis=-1, keepdims=True)


def similarities(
    v_a: np.ndarray,
    vdot_a: np.ndarray,
    v_b: np.ndarray,
    vdot_b: np.ndarray,
    *,
    beta: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 23 and Eq. 24 between every end ``a`` and every start ``b``.

    Parameters
    ----------
    v_a, vdot_a : np.ndarray [shape=(Na, 17, 3)]
        Link directions and their time derivatives [1/s] at the ends.
    v_b, vdot_b : np.ndarray [shape=(Nb, 17, 3)]
        The same at the starts.
    beta : np.ndarray [shape=(17,)], optional
        beta_l of Eq. 23 (default all 1).

    Returns
    -------
    (pose, move) : np.ndarray [shape=(Na, Nb)] each
    """
    n_links = v_a.shape[1]
    beta = np.ones(n_links) if beta is None else np.asarray(beta, dtype=np.float64)
    pose = np.einsum("l,ali,bli->ab", beta, v_a, v_b) / beta.sum()
    diff = _h(v_b[None, :, :, :] - v_a[:, None, :, :])  # (Na, Nb, 17, 4)
    ha = _h(vdot_a)[:, None]  # (Na, 1, 17, 4)
    hb = _h(vdot_b)[None, :]  # (1, Nb, 17, 4)
    term_a = np.maximum(np.sum(diff * ha, axis=-1), MOVE_FLOOR)
    term_b = np.maximum(np.sum(diff * hb, axis=-1), MOVE_FLOOR)
    # the 34th root of the product: the same order, a usable scale (see the module notes)
    move = np.exp(np.mean(np.log(term_a) + np.log(term_b), axis=-1) / 2.0)
    return pose, move


def link_rates_at(links: np.ndarray, frames: np.ndarray, fps: float) -> np.ndarray:
    """Time derivative [1/s] of the link directions at ``frames`` only: the values of
    ``np.gradient(links, 1 / fps, axis=0)[frames]`` (central differences, one-sided at the
    ends) without the derivative of every frame.

    Parameters
    ----------
    links : np.ndarray [shape=(T, L, 3)]
    frames : np.ndarray [shape=(K,)], int in [0, T)
    """
    n = links.shape[0]
    k = np.asarray(frames, dtype=np.int64)
    if n < 2:
        return np.zeros((k.size, *links.shape[1:]))
    dt = 1.0 / fps
    lo = np.maximum(k - 1, 0)
    hi = np.minimum(k + 1, n - 1)
    out = np.empty((k.size, *links.shape[1:]))
    inner = (k > 0) & (k < n - 1)
    out[inner] = (links[hi[inner]] - links[lo[inner]]) / (2.0 * dt)
    edge = ~inner
    out[edge] = (links[hi[edge]] - links[lo[edge]]) / dt
    return out


def _node_features(db: MotionDatabase) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    clips, times, v, vdot = [], [], [], []
    for c_idx, clip in enumerate(db.clips):
        keys = clip.features.keyposes
        fps = clip.fps
        clips.append(np.full(keys.size, c_idx, dtype=np.int64))
        times.append(keys / fps)
        v.append(clip.body.links[keys])
        vdot.append(link_rates_at(clip.body.links, keys, fps))
    n_links = db.clips[0].body.links.shape[1] if db.clips else 17
    if not clips:
        empty = np.zeros((0, n_links, 3))
        return np.zeros(0, dtype=np.int64), np.zeros(0), empty, empty
    return np.concatenate(clips), np.concatenate(times), np.concatenate(v), np.concatenate(vdot)


def _graph_key(db: MotionDatabase) -> str:
    h = hashlib.sha256(f"graph v{GRAPH_VERSION}\n".encode())
    h.update(json.dumps([c.key for c in db.clips]).encode())
    return h.hexdigest()[:40]


def _blocked(
    v_a: np.ndarray, vdot_a: np.ndarray, v_b: np.ndarray, vdot_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`similarities` in blocks of rows (memory near ``block * Nb * 17 * 4`` floats),
    as float32."""
    na, nb = v_a.shape[0], v_b.shape[0]
    pose = np.zeros((na, nb), dtype=np.float32)
    move = np.zeros((na, nb), dtype=np.float32)
    block = max(1, 2_000_000 // max(1, nb * 17 * 4))
    for a in range(0, na, block):
        b = min(na, a + block)
        pose[a:b], move[a:b] = similarities(v_a[a:b], vdot_a[a:b], v_b, vdot_b)
    return pose, move


def build_graph(
    db: MotionDatabase,
    *,
    cache_dir: str | Path | None = None,
    dense_max_nodes: int = DENSE_MAX_NODES,
) -> MotionGraph:
    """The motion graph of a library: from the cache if it is there, else computed and saved.

    Up to ``dense_max_nodes`` key-poses every pair is computed (rows in blocks) and kept;
    above, the nodes' link features only (module notes).
    """
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    if sum(c.features.keyposes.size for c in db.clips) > dense_max_nodes:
        # the nodes' link features in the cache too: computing them reads every clip's body

        def features() -> dict[str, np.ndarray]:
            node_clip, node_time, v, vdot = _node_features(db)
            return {"node_clip": node_clip, "node_time_s": node_time, "links": v, "rates": vdot}

        z = cached_arrays(cache / f"nodes-{_graph_key(db)}.npz", features, what="graph cache")
        return MotionGraph(
            z["node_clip"], z["node_time_s"], links=z["links"], link_rates=z["rates"]
        )
    entry = cache / f"graph-{_graph_key(db)}.npz"

    def compute() -> dict[str, np.ndarray]:
        node_clip, node_time, v, vdot = _node_features(db)
        pose, move = _blocked(v, vdot, v, vdot)
        return {"node_clip": node_clip, "node_time_s": node_time, "pose": pose, "move": move}

    z = cached_arrays(entry, compute, what="graph cache")
    return MotionGraph(z["node_clip"], z["node_time_s"], z["pose"], z["move"])
