"""TD3 (Fujimoto et al. 2018) on the goal-conditioned learner of `mrher.ddpg`: twin critics,
the smaller of their targets, target policy smoothing and delayed actor updates.

RHER's multi-object code learns with TD3; this makes it a learner choice (`--learner td3`)
for any algorithm, with DDPG's inputs, normalizers, goal encoding, action penalty and
per-trajectory Polyak averaging. What differs from DDPG:
- two critics, trained on the same target r + gamma * min(Q1', Q2')(s', a'), clamped as
  DDPG's, where a' is the target actor's action plus Gaussian noise (`target_noise`, clipped
  to +-`target_noise_clip`), clipped to the action bound;
- the actor (on Q1) every `policy_delay`-th update of a subtask. The count is per subtask: the
  subtasks are updated in turn, so one shared count would give some of them no actor steps.
The target noise comes from torch's RNG, which checkpoints restore.
"""

from __future__ import annotations

import torch
from torch import nn

from mrher.buffer import Batch
from mrher.config import Config
from mrher.ddpg import DDPG, Critic
from mrher.nets import FusedAdam
from mrher.registry import register_learner


class TD3(DDPG):
    def __init__(self, cfg: Config, obs_dim: int, goal_dim: int, act_dim: int,
                 n_subtasks: int) -> None:
        super().__init__(cfg, obs_dim, goal_dim, act_dim, n_subtasks)
        nets = (self.inp, act_dim, cfg.hidden, cfg.layers, cfg.precision)
        self.critic2, self.critic2_target = Critic(*nets), Critic(*nets)
        self.track(self.critic2, self.critic2_target)
        # one Adam over both critics: per-parameter, so the same as one optimizer each
        self.critic_opt = FusedAdam(nn.ModuleList([self.critic, self.critic2]), cfg.lr_critic)
        self.steps = [0] * n_subtasks  # updates of each subtask so far (the actor's delay)

    def learn(self, x: torch.Tensor, x2: torch.Tensor, a: torch.Tensor, r: torch.Tensor,
              batch: Batch, j: int) -> dict[str, float]:
        """One step of both critics and, every `policy_delay`-th time for subtask j, one
        actor step. `actor_loss` is only returned when the actor stepped."""
        with torch.no_grad():
            y = self.target(x2, r, self.live(batch))
        critic_loss, q = self.critic_step(x, a, y)
        info = {"critic_loss": critic_loss, "mean_q": q}
        self.steps[j] += 1
        if self.steps[j] % self.cfg.policy_delay == 0:
            info["actor_loss"] = self.actor_step(x, a, batch)
        return info

    def next_q(self, x2: torch.Tensor) -> torch.Tensor:
        """The smaller twin's value of the target actor's action plus clipped noise."""
        cfg = self.cfg
        a2 = self.actor_target(x2)
        noise = (torch.randn_like(a2) * cfg.target_noise).clamp_(-cfg.target_noise_clip,
                                                                  cfg.target_noise_clip)
        a2 = (a2 + noise).clamp_(-1.0, 1.0)
        return torch.minimum(self.critic_target(x2, a2), self.critic2_target(x2, a2))

    def critic_step(self, x: torch.Tensor, a: torch.Tensor,
                    y: torch.Tensor) -> tuple[float, float]:
        """One step on the sum of both critics' squared TD errors; returns that sum and Q1's
        mean."""
        q1, q2 = self.critic(x, a), self.critic2(x, a)
        critic_loss = (q1 - y).pow(2).mean() + (q2 - y).pow(2).mean()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        return critic_loss.item(), q1.mean().item()

    def networks(self) -> dict[str, nn.Module]:
        return {**super().networks(), "second critic": self.critic2}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "critic2": self.critic2.state_dict(),
                "critic2_target": self.critic2_target.state_dict(), "steps": list(self.steps)}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.critic2.load_state_dict(state["critic2"])
        self.critic2_target.load_state_dict(state["critic2_target"])
        self.steps = list(state["steps"])


register_learner("td3", TD3)
