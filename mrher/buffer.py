"""Episode replay buffer: preallocated, episode-major float32 arrays with FIFO eviction.

Layout (E episodes of T steps): obs (E, T+1, obs_dim), ag (E, T+1, goal_dim),
g (E, T, goal_dim), actions (E, T, act_dim). Transition (e, t) is
(obs[e, t], actions[e, t], obs[e, t+1], g[e, t]) and its reward uses ag[e, t+1].
"""

from __future__ import annotations

import numpy as np
import torch


class EpisodeBuffer:
    def __init__(self, capacity: int, T: int, obs_dim: int, goal_dim: int, act_dim: int) -> None:
        self.T = T
        self.max_episodes = max(1, capacity // T)
        E = self.max_episodes
        self.obs = np.zeros((E, T + 1, obs_dim), np.float32)
        self.ag = np.zeros((E, T + 1, goal_dim), np.float32)
        self.g = np.zeros((E, T, goal_dim), np.float32)
        self.actions = np.zeros((E, T, act_dim), np.float32)
        self.n_stored = 0  # episodes ever stored; slot of episode i is i % max_episodes

    @property
    def size(self) -> int:
        """Episodes currently held."""
        return min(self.n_stored, self.max_episodes)

    def store(self, obs: np.ndarray, ag: np.ndarray, g: np.ndarray, actions: np.ndarray) -> int:
        """Store one episode, evicting the oldest when full. Returns its slot."""
        slot = self.n_stored % self.max_episodes
        self.obs[slot], self.ag[slot], self.g[slot], self.actions[slot] = obs, ag, g, actions
        self.n_stored += 1
        return slot

    def sample_index(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Uniform transitions: episode slots (n,) and steps t in [0, T-1] (n,)."""
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer: store an episode first")
        ep = rng.integers(0, self.size, size=n)
        t = rng.integers(0, self.T, size=n)
        return ep, t

    # --- checkpointing: only the filled slots are kept ------------------------------------
    def state_dict(self) -> dict:
        n = self.size
        return {"obs": torch.from_numpy(self.obs[:n]), "ag": torch.from_numpy(self.ag[:n]),
                "g": torch.from_numpy(self.g[:n]), "actions": torch.from_numpy(self.actions[:n]),
                "n_stored": self.n_stored}

    def load_state_dict(self, state: dict) -> None:
        n = state["obs"].shape[0]
        if tuple(state["obs"].shape[1:]) != self.obs.shape[1:] or n > self.max_episodes:
            raise ValueError(f"replay buffer shape {tuple(state['obs'].shape)}, expected "
                             f"(<= {self.max_episodes}, {self.obs.shape[1:]})")
        for k in ("obs", "ag", "g", "actions"):
            getattr(self, k)[:n] = state[k].numpy()
        self.n_stored = int(state["n_stored"])
