"""Episode replay buffer: preallocated, episode-major float32 arrays with FIFO eviction, and
the minibatch the relabelers fill and the learner consumes.

Layout (E episodes of T steps): obs (E, T+1, obs_dim), g (E, T, goal_dim), actions
(E, T, act_dim). Transition (e, t) is (obs[e, t], actions[e, t], obs[e, t+1], g[e, t]); the
achieved goals are slices of the observations (`Subtask.achieved`), so none are stored.

For checkpoints the filled slots are cut into chunks of `chunk_episodes` episodes, each
compressed losslessly and named by a digest of its bytes. A chunk no episode was stored in
since the last `state_dict` is neither packed again nor (mrher/checkpoint.py) written again:
a checkpoint costs the disk, and a git commit of it, only the episodes that are new.
"""

from __future__ import annotations

import hashlib
import zlib
from dataclasses import dataclass, field

import numpy as np
import torch


@dataclass
class Batch:
    """A sampled, relabeled minibatch for one subtask. Shapes are (B, dim)."""

    obs: np.ndarray
    actions: np.ndarray
    obs2: np.ndarray
    goal: np.ndarray  # the subtask's goal at t (relabeled where `relabeled`)
    goal2: np.ndarray  # the goal the target networks see at t+1
    reward: np.ndarray  # (B,) recomputed on phi(s_{t+1}) against `goal`
    relabeled: np.ndarray  # (B,) bool
    stats: dict[str, float] = field(default_factory=dict)
    # (B,) bool: relabeled to exactly phi(s_{t+1}), an episode end with `terminal_at_goal`;
    # None for transitions not sampled from stored episodes (IHER's imagined ones)
    at_goal: np.ndarray | None = None

    @staticmethod
    def concat(batches: list[Batch], stats: dict[str, float] | None = None) -> Batch:
        """The batches' transitions one after another, with `stats` (default none)."""
        arrays = {f: np.concatenate([getattr(b, f) for b in batches])
                  for f in ("obs", "actions", "obs2", "goal", "goal2", "reward", "relabeled")}
        at_goal = None
        if any(b.at_goal is not None for b in batches):
            at_goal = np.concatenate([np.zeros(len(b.reward), bool) if b.at_goal is None
                                      else b.at_goal for b in batches])
        return Batch(**arrays, stats=stats or {}, at_goal=at_goal)


ARRAYS = ("obs", "g", "actions")
# Episodes per checkpoint chunk: 50K transitions at T = 50, 4-8 MB packed on the Fetch tasks,
# so a session's commit of an in-flight run adds about its own episodes, not the buffer.
CHUNK_EPISODES = 1000


class EpisodeBuffer:
    def __init__(self, capacity: int, T: int, obs_dim: int, goal_dim: int, act_dim: int,
                 chunk_episodes: int | None = None) -> None:
        self.T = T
        self.max_episodes = max(1, capacity // T)
        E = self.max_episodes
        self.obs = np.zeros((E, T + 1, obs_dim), np.float32)
        self.g = np.zeros((E, T, goal_dim), np.float32)
        self.actions = np.zeros((E, T, act_dim), np.float32)
        self.n_stored = 0  # episodes ever stored; slot of episode i is i % max_episodes
        self.chunk_episodes = chunk_episodes or CHUNK_EPISODES
        # stores into each chunk so far, and each chunk's packed state with the count it was
        # packed at: the arrays change through `store` only
        self._writes = np.zeros(-(-E // self.chunk_episodes), np.int64)
        self._packed: dict[int, tuple[int, dict]] = {}

    @property
    def size(self) -> int:
        """Episodes currently held."""
        return min(self.n_stored, self.max_episodes)

    def store(self, obs: np.ndarray, g: np.ndarray, actions: np.ndarray) -> int:
        """Store one episode, evicting the oldest when full. Returns its slot."""
        slot = self.n_stored % self.max_episodes
        self.obs[slot], self.g[slot], self.actions[slot] = obs, g, actions
        self._writes[slot // self.chunk_episodes] += 1
        self.n_stored += 1
        return slot

    def sample_index(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Uniform transitions: episode slots (n,) and steps t in [0, T-1] (n,)."""
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer: store an episode first")
        ep = rng.integers(0, self.size, size=n)
        t = rng.integers(0, self.T, size=n)
        return ep, t

    def transitions(self, ep: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """(s_t, a_t, s_t+1) of the transitions (ep, t), each (n, dim)."""
        return self.obs[ep, t], self.actions[ep, t], self.obs[ep, t + 1]

    # --- checkpointing: the filled slots in chunks, losslessly compressed ----------------
    def state_dict(self) -> dict:
        """`chunks`: for each run of `chunk_episodes` filled slots, its packed arrays, its
        episode count and the `digest` of its packed bytes (what its checkpoint file is named
        by). Only chunks stored into since the last call are packed again."""
        chunks = []
        for c, lo in enumerate(range(0, self.size, self.chunk_episodes)):
            cached = self._packed.get(c)
            if cached is None or cached[0] != self._writes[c]:
                hi = min(lo + self.chunk_episodes, self.size)
                cached = (int(self._writes[c]), _pack_chunk(
                    {k: getattr(self, k)[lo:hi] for k in ARRAYS}))
                self._packed[c] = cached
            chunks.append(cached[1])
        return {"n_stored": self.n_stored, "episodes": self.size,
                "chunk_episodes": self.chunk_episodes, "chunks": chunks}

    def load_state_dict(self, state: dict) -> None:
        """A state of any checkpoint format: chunks (3), the whole buffer packed (2), or raw
        tensors with the achieved goals, which are dropped (1). A chunked state must have
        this buffer's chunk size."""
        n = state["episodes"] if "episodes" in state else state["obs"].shape[0]  # format 1
        shapes = {k: getattr(self, k).shape[1:] for k in ARRAYS}
        if "chunks" in state:
            if state["chunk_episodes"] != self.chunk_episodes:
                raise ValueError(f"replay buffer chunks of {state['chunk_episodes']} episodes, "
                                 f"expected {self.chunk_episodes}")
            parts = [{k: _unpack(c[k], (c["episodes"], *shapes[k])) for k in ARRAYS}
                     for c in state["chunks"]]
            arrays = {k: np.concatenate([p[k] for p in parts]) if parts
                      else np.zeros((0, *shapes[k]), np.float32) for k in ARRAYS}
        elif "episodes" in state:
            arrays = {k: _unpack(state[k], (n, *shapes[k])) for k in ARRAYS}
        else:
            arrays = {k: state[k].numpy() for k in ARRAYS}
        if arrays["obs"].shape[1:] != self.obs.shape[1:] or len(arrays["obs"]) != n \
                or n > self.max_episodes:
            raise ValueError(f"replay buffer shape {arrays['obs'].shape}, expected "
                             f"(<= {self.max_episodes}, {self.obs.shape[1:]})")
        for k, a in arrays.items():
            getattr(self, k)[:n] = a
        self.n_stored = int(state["n_stored"])
        self._writes[:] = 0
        # the loaded chunks are this buffer's packed state until a store changes them
        self._packed = ({c: (0, chunk) for c, chunk in enumerate(state["chunks"])}
                        if "chunks" in state else {})


def _pack_chunk(arrays: dict[str, np.ndarray]) -> dict:
    chunk = {**{k: _pack(a) for k, a in arrays.items()}, "episodes": len(arrays["obs"])}
    chunk["digest"] = chunk_digest(chunk)
    return chunk


def chunk_digest(chunk: dict) -> str:
    """The digest of a packed chunk's bytes, as `state_dict` names it (a check on load)."""
    h = hashlib.sha256()
    for k in ARRAYS:
        h.update(chunk[k].numpy())
    return h.hexdigest()[:20]


def _pack(a: np.ndarray) -> torch.Tensor:
    """float32 array -> zlib of its byte planes (the four bytes of every float side by side:
    exponents and high mantissa bytes repeat, so they compress), as a uint8 tensor."""
    planes = np.ascontiguousarray(np.ascontiguousarray(a).view(np.uint8).reshape(-1, 4).T)
    return torch.frombuffer(bytearray(zlib.compress(planes.tobytes(), 1)), dtype=torch.uint8)


def _unpack(t: torch.Tensor, shape: tuple[int, ...]) -> np.ndarray:
    planes = np.frombuffer(zlib.decompress(t.numpy().tobytes()), np.uint8).reshape(4, -1)
    return np.ascontiguousarray(planes.T).view(np.float32).reshape(shape)
