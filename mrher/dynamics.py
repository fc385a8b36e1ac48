"""Delta-state dynamics models (paper 4.3, eq. 3): an ensemble of MLPs on normalized data.

Each member maps normalized (s_t, a_t) to the normalized difference s_{t+1} - s_t; the next
state is s_t + m(s_t, a_t). As in MHER's code, every update trains one randomly chosen member
and predictions use the ensemble mean.

Each member keeps its own weights and Adam state: training one member must not move the
others, as a shared optimizer's momentum would. Predictions call the members one after
another rather than in one batched multiply over stacked weights: in bf16 a member's layer is
one fused oneDNN kernel (multiply + bias + ReLU), which a batched multiply cannot fuse, and the
members' calls measured faster (docs/fast-path.md); in fp32 the members' own products keep the
numbers fp32 runs were made with.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from mrher.nets import FusedAdam, mlp
from mrher.normalizer import Normalizer


class DynamicsEnsemble:
    def __init__(self, obs_dim: int, act_dim: int, members: int = 3, hidden: int = 256,
                 layers: int = 4, lr: float = 1e-3, norm_eps: float = 0.01,
                 norm_clip: float = 5.0, precision: str = "fp32") -> None:
        self.models = nn.ModuleList(
            [mlp(obs_dim + act_dim, obs_dim, hidden, layers, precision)
             for _ in range(members)])
        self.opts = [FusedAdam(m, lr) for m in self.models]
        self.s_norm = Normalizer(obs_dim, norm_eps, norm_clip)
        # deltas are small and never clipped: a clip would bound the predictable motion
        self.d_norm = Normalizer(obs_dim, 1e-6, np.inf)

    def update_normalizers(self, obs: np.ndarray, obs2: np.ndarray) -> None:
        """Add real transitions (..., obs_dim) to the input and delta statistics."""
        self.s_norm.update(obs)
        self.d_norm.update(obs2 - obs)

    def _input(self, obs: np.ndarray, actions: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.concatenate([self.s_norm(obs), actions], axis=-1))

    def loss(self, obs: np.ndarray, actions: np.ndarray, obs2: np.ndarray,
             member: int) -> torch.Tensor:
        """Eq. 3 in normalized units: mean squared error of the predicted delta."""
        target = torch.from_numpy(((obs2 - obs - self.d_norm.mean) / self.d_norm.std)
                                  .astype(np.float32))
        return (self.models[member](self._input(obs, actions)) - target).pow(2).mean()

    def train_step(self, obs: np.ndarray, actions: np.ndarray, obs2: np.ndarray,
                   rng: np.random.Generator) -> float:
        """One Adam step of one random member on real transitions (B, .). Returns its loss."""
        member = int(rng.integers(len(self.models)))
        loss = self.loss(obs, actions, obs2, member)
        self.opts[member].zero_grad()
        loss.backward()
        self.opts[member].step()
        return loss.item()

    @torch.no_grad()
    def predict(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Next states (B, obs_dim) from the ensemble-mean delta."""
        x = self._input(obs, actions)
        delta = torch.stack([m(x) for m in self.models]).mean(0).numpy()
        return (obs + delta * self.d_norm.std + self.d_norm.mean).astype(np.float32)

    def rollout_error(self, obs: np.ndarray, actions: np.ndarray, achieved: slice,
                      steps: int) -> tuple[float, float]:
        """Open-loop error on real episodes obs (E, T+1, d), actions (E, T, a): mean distance
        (in goal units, metres for Fetch) between predicted and real phi after 1 and after
        `steps` model steps along the real actions."""
        E, T = actions.shape[:2]
        steps = min(steps, T)
        s = obs[:, : T - steps + 1].reshape(-1, obs.shape[-1])
        errs = []
        for i in range(steps):
            a = actions[:, i: T - steps + 1 + i].reshape(-1, actions.shape[-1])
            s = self.predict(s, a)
            real = obs[:, i + 1: T - steps + 2 + i].reshape(-1, obs.shape[-1])
            errs.append(float(np.linalg.norm(s[:, achieved] - real[:, achieved], axis=-1).mean()))
        return errs[0], errs[-1]

    def state_dict(self) -> dict:
        return {"models": self.models.state_dict(),
                "opts": [o.state_dict() for o in self.opts],
                "s_norm": self.s_norm.state_dict(), "d_norm": self.d_norm.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.models.load_state_dict(state["models"])
        for o, s in zip(self.opts, state["opts"], strict=True):
            o.load_state_dict(s)
        self.s_norm.load_state_dict(state["s_norm"])
        self.d_norm.load_state_dict(state["d_norm"])
