"""Episode replay buffer: preallocated, episode-major float32 arrays with FIFO eviction, and
the minibatch the relabelers fill and the learner consumes.

Layout (E episodes of T steps): obs (E, T+1, obs_dim), g (E, T, goal_dim), actions
(E, T, act_dim). Transition (e, t) is (obs[e, t], actions[e, t], obs[e, t+1], g[e, t]); the
achieved goals are slices of the observations (`Subtask.achieved`), so none are stored.
"""

from __future__ import annotations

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


class EpisodeBuffer:
    def __init__(self, capacity: int, T: int, obs_dim: int, goal_dim: int, act_dim: int) -> None:
        self.T = T
        self.max_episodes = max(1, capacity // T)
        E = self.max_episodes
        self.obs = np.zeros((E, T + 1, obs_dim), np.float32)
        self.g = np.zeros((E, T, goal_dim), np.float32)
        self.actions = np.zeros((E, T, act_dim), np.float32)
        self.n_stored = 0  # episodes ever stored; slot of episode i is i % max_episodes

    @property
    def size(self) -> int:
        """Episodes currently held."""
        return min(self.n_stored, self.max_episodes)

    def store(self, obs: np.ndarray, g: np.ndarray, actions: np.ndarray) -> int:
        """Store one episode, evicting the oldest when full. Returns its slot."""
        slot = self.n_stored % self.max_episodes
        self.obs[slot], self.g[slot], self.actions[slot] = obs, g, actions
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

    # --- checkpointing: the filled slots, losslessly compressed ---------------------------
    def state_dict(self) -> dict:
        n = self.size
        return {**{k: _pack(getattr(self, k)[:n]) for k in ARRAYS}, "n_stored": self.n_stored,
                "episodes": n}

    def load_state_dict(self, state: dict) -> None:
        """A state of either checkpoint format: packed arrays, or (format 1) raw tensors with
        the achieved goals, which are dropped."""
        n = state.get("episodes", state["obs"].shape[0])
        arrays = {k: (state[k].numpy() if "episodes" not in state
                      else _unpack(state[k], (n, *getattr(self, k).shape[1:])))
                  for k in ARRAYS}
        if arrays["obs"].shape[1:] != self.obs.shape[1:] or n > self.max_episodes:
            raise ValueError(f"replay buffer shape {arrays['obs'].shape}, expected "
                             f"(<= {self.max_episodes}, {self.obs.shape[1:]})")
        for k, a in arrays.items():
            getattr(self, k)[:n] = a
        self.n_stored = int(state["n_stored"])


def _pack(a: np.ndarray) -> torch.Tensor:
    """float32 array -> zlib of its byte planes (the four bytes of every float side by side:
    exponents and high mantissa bytes repeat, so they compress), as a uint8 tensor."""
    planes = np.ascontiguousarray(np.ascontiguousarray(a).view(np.uint8).reshape(-1, 4).T)
    return torch.frombuffer(bytearray(zlib.compress(planes.tobytes(), 1)), dtype=torch.uint8)


def _unpack(t: torch.Tensor, shape: tuple[int, ...]) -> np.ndarray:
    planes = np.frombuffer(zlib.decompress(t.numpy().tobytes()), np.uint8).reshape(4, -1)
    return np.ascontiguousarray(planes.T).view(np.float32).reshape(shape)
