"""Goal-conditioned DDPG (openai-baselines HER settings): actor, critic, normalizers, update.

One actor and one critic serve every subtask; the subtask is part of the input
(`goal_encoding`):
- slot (RHER): concat(o, slot_1, ..., slot_M), subtask j's normalized goal in slot j; the
  other slots hold a raw zero goal, normalized like any goal of that slot. With M = 2 this is
  RHER's concat(o, ag_slot, g_slot). Zeroing before normalization matters: a slot zeroed after
  it would read "a goal at the mean position", which a real goal can be, so the subtasks'
  inputs would overlap; a normalized raw zero sits far outside the goal region (the clip).
- onehot: concat(o, g, onehot(j)).
With one subtask both reduce to concat(o, g).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from mrher.buffer import Batch
from mrher.config import Config
from mrher.nets import FusedAdam, mlp
from mrher.normalizer import Normalizer
from mrher.registry import register_learner


class Actor(nn.Module):
    def __init__(self, inp: int, act_dim: int, hidden: int, layers: int,
                 precision: str = "fp32") -> None:
        super().__init__()
        self.net = mlp(inp, act_dim, hidden, layers, precision)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, inp) -> actions in [-1, 1] (B, act_dim)."""
        return torch.tanh(self.net(x))

    def forward_rows(self, x: torch.Tensor) -> torch.Tensor:
        """`forward` of rows that stand for independent states (lockstep evaluation).

        In fp32 each row is computed on its own: a one-row product rounds differently from
        a many-row one, and one-by-one is how fp32 runs have always been evaluated, so their
        test episodes stay the same. bf16 nets, with no such history, take one batched call."""
        if self.net.low:
            return self(x)
        return torch.cat([self(x[i: i + 1]) for i in range(x.shape[0])])


class Critic(nn.Module):
    def __init__(self, inp: int, act_dim: int, hidden: int, layers: int,
                 precision: str = "fp32") -> None:
        super().__init__()
        self.net = mlp(inp + act_dim, 1, hidden, layers, precision)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """(B, inp), (B, act_dim) -> Q (B, 1)."""
        return self.net(torch.cat([x, a], dim=1))


class DDPG:
    """The learner: networks, target networks, optimizers and the input normalizers."""

    def __init__(self, cfg: Config, obs_dim: int, goal_dim: int, act_dim: int,
                 n_subtasks: int) -> None:
        self.cfg, self.goal_dim, self.n_subtasks = cfg, goal_dim, n_subtasks
        if cfg.goal_encoding == "slot":
            inp = obs_dim + n_subtasks * goal_dim
        elif cfg.goal_encoding == "onehot":
            inp = obs_dim + goal_dim + (n_subtasks if n_subtasks > 1 else 0)
        else:
            raise ValueError(f"unknown goal_encoding {cfg.goal_encoding!r}; valid: slot, onehot")
        self.inp = inp  # the networks' input width (the critic adds the action)
        self.o_norm = Normalizer(obs_dim, cfg.norm_eps, cfg.norm_clip)
        self.g_norms = [Normalizer(goal_dim, cfg.norm_eps, cfg.norm_clip)
                        for _ in range(n_subtasks)]
        nets = (inp, act_dim, cfg.hidden, cfg.layers, cfg.precision)
        self.actor, self.critic = Actor(*nets), Critic(*nets)
        self.actor_target, self.critic_target = Actor(*nets), Critic(*nets)
        self.tracked: list[tuple[nn.Module, nn.Module]] = []  # (net, its target), for Polyak
        self.track(self.actor, self.actor_target)
        self.track(self.critic, self.critic_target)
        self._actor_params = list(self.actor.parameters())
        self.actor_opt = FusedAdam(self.actor, cfg.lr_actor)
        self.critic_opt = FusedAdam(self.critic, cfg.lr_critic)
        self.clip_return = 1.0 / (1.0 - cfg.gamma)
        self._zero_goal = np.zeros(goal_dim, np.float32)

    # --- inputs ---------------------------------------------------------------------------
    def encode(self, obs: np.ndarray, goal: np.ndarray, j: int) -> torch.Tensor:
        """Normalized network input for subtask j: (B, obs_dim), (B, goal_dim) -> (B, inp)."""
        c = self.cfg.clip_obs
        o = self.o_norm(np.clip(obs, -c, c))
        g = self.g_norms[j](np.clip(goal, -c, c))
        B = o.shape[0]
        if self.cfg.goal_encoding == "slot":
            slots = [g if k == j else np.broadcast_to(self.g_norms[k](self._zero_goal), g.shape)
                     for k in range(self.n_subtasks)]
            x = np.concatenate([o, *slots], axis=1)
        else:
            parts = [o, g]
            if self.n_subtasks > 1:
                onehot = np.zeros((B, self.n_subtasks), np.float32)
                onehot[:, j] = 1.0
                parts.append(onehot)
            x = np.concatenate(parts, axis=1)
        return torch.from_numpy(x)

    @torch.no_grad()
    def act(self, obs: np.ndarray, goal: np.ndarray, j: int, target: bool = False) -> np.ndarray:
        """Deterministic actions (B, act_dim) of subtask j's policy, as numpy."""
        net = self.actor_target if target else self.actor
        return net(self.encode(obs, goal, j)).numpy()

    @torch.no_grad()
    def act_rows(self, obs: np.ndarray, goal: np.ndarray, j: int) -> np.ndarray:
        """`act` of many independent states at once, each row the action `act` gives it
        alone (lockstep evaluation; see `Actor.forward_rows`)."""
        return self.actor.forward_rows(self.encode(obs, goal, j)).numpy()

    def update_normalizers(self, obs: np.ndarray, goals: list[np.ndarray]) -> None:
        """Add observations and each subtask's (relabeled) goals to the running statistics."""
        c = self.cfg.clip_obs
        self.o_norm.update(np.clip(obs, -c, c))
        for norm, g in zip(self.g_norms, goals, strict=True):
            norm.update(np.clip(g, -c, c))

    # --- learning -------------------------------------------------------------------------
    def update(self, batch: Batch, j: int) -> dict[str, float]:
        """One critic and one actor step on a relabeled batch of subtask j."""
        return self.learn(*self.inputs(batch, j), batch, j)

    def update_joint(self, batches: list[tuple[Batch, int]]) -> dict[str, float]:
        """One critic and one actor step on the concatenation of several subtasks' batches,
        each (batch, j) encoded for its subtask j: RHER's multi-object learning step. Counted
        (TD3's policy delay) as a step of the last subtask given."""
        parts = [self.inputs(b, j) for b, j in batches]
        x, x2, a, r = (torch.cat(p) for p in zip(*parts, strict=True))
        return self.learn(x, x2, a, r, Batch.concat([b for b, _ in batches]), batches[-1][1])

    def learn(self, x: torch.Tensor, x2: torch.Tensor, a: torch.Tensor, r: torch.Tensor,
              batch: Batch, j: int) -> dict[str, float]:  # noqa: ARG002 - TD3 counts by j
        """The step on encoded inputs (`inputs`); `batch` holds the same transitions."""
        with torch.no_grad():
            y = self.target(x2, r, self.live(batch))
        critic_loss, q = self.critic_step(x, a, y)
        actor_loss = self.actor_step(x, a, batch)
        return {"critic_loss": critic_loss, "actor_loss": actor_loss, "mean_q": q}

    def inputs(self, batch: Batch, j: int) -> tuple[torch.Tensor, ...]:
        """The network inputs at t and t+1, the actions and the rewards (B, 1) of a batch."""
        x = self.encode(batch.obs, batch.goal, j)
        x2 = self.encode(batch.obs2, batch.goal2, j)
        return x, x2, torch.from_numpy(batch.actions), torch.from_numpy(batch.reward).unsqueeze(1)

    def live(self, batch: Batch) -> torch.Tensor | None:
        """(B, 1) 0 where the transition ends its episode, else 1; None when none can
        (`terminal_at_goal` off: Fetch episodes only truncate)."""
        if not self.cfg.terminal_at_goal or batch.at_goal is None:
            return None
        return torch.from_numpy(~batch.at_goal).float().unsqueeze(1)

    def target(self, x2: torch.Tensor, r: torch.Tensor,
               live: torch.Tensor | None = None) -> torch.Tensor:
        """The critic's regression target (B, 1); returns lie in [-1/(1-gamma), 0]."""
        q2 = self.next_q(x2)
        if live is not None:
            q2 = q2 * live
        return (r + self.cfg.gamma * q2).clamp_(-self.clip_return, 0.0)

    def next_q(self, x2: torch.Tensor) -> torch.Tensor:
        """The target networks' value (B, 1) of the next states, which the target bootstraps."""
        return self.critic_target(x2, self.actor_target(x2))

    def critic_step(self, x: torch.Tensor, a: torch.Tensor,
                    y: torch.Tensor) -> tuple[float, float]:
        """One step on the squared TD error; returns the loss and the mean Q."""
        q = self.critic(x, a)
        critic_loss = (q - y).pow(2).mean()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        return critic_loss.item(), q.mean().item()

    def actor_step(self, x: torch.Tensor, a: torch.Tensor, batch: Batch) -> float:
        """One step on -Q(s, pi(s)) + the action penalty (+ MHER's GCSL term); returns the loss."""
        cfg = self.cfg
        pi = self.actor(x)
        # the actor's loss needs no critic weight gradients: fp32 autograd skips them through
        # `backward(inputs=...)`, the bf16 backward is told here
        self.critic.net.param_grads = False
        q_pi = self.critic(x, pi)
        self.critic.net.param_grads = True
        # RHER's multi-object TD3 penalises Q(s, pi(s))^2, not the action: on returns in
        # [-1/(1-gamma), 0] that weighs each row's gradient by 1 - 2Q, the low-value rows most
        penalised = q_pi if cfg.actor_penalty == "q" else pi
        actor_loss = -q_pi.mean() + cfg.action_l2 * penalised.pow(2).mean()
        if cfg.gcsl_alpha > 0 and batch.relabeled.any():
            # MHER's supervised term: imitate the real action for the relabeled goal
            m = torch.from_numpy(batch.relabeled)
            if cfg.gcsl_norm == "mher":
                sq = (pi - a).pow(2).mean(1) * m
                gcsl = sq.mean()
            else:
                gcsl = (pi[m] - a[m]).pow(2).sum(1).mean()
            actor_loss = actor_loss + cfg.gcsl_alpha * gcsl
        self.actor_opt.zero_grad()
        # gradients for the actor only: autograd then skips the critic's weight gradients
        actor_loss.backward(inputs=self._actor_params)
        self.actor_opt.step()
        if cfg.polyak_every == "actor_step":
            self.update_targets()
        return actor_loss.item()

    def track(self, net: nn.Module, target: nn.Module) -> None:
        """Make `target` a frozen copy of `net` that `update_targets` averages towards it."""
        target.load_state_dict(net.state_dict())
        for p in target.parameters():
            p.requires_grad_(False)
        self.tracked.append((net, target))

    def end_trajectory(self) -> None:
        """After a trajectory's updates: the targets' Polyak average, unless `polyak_every`
        averages them after every actor step instead (`actor_step`)."""
        if self.cfg.polyak_every == "trajectory":
            self.update_targets()

    @torch.no_grad()
    def update_targets(self) -> None:
        """Polyak averaging of every tracked target: once per trajectory (baselines, the
        paper) or after every actor step (`polyak_every`)."""
        tau = self.cfg.polyak
        for net, tgt in self.tracked:
            torch._foreach_lerp_(list(tgt.parameters()), list(net.parameters()), 1.0 - tau)
            tgt.net.sync()

    def networks(self) -> dict[str, nn.Module]:
        """The trained networks by name (what `Run.check_finite` checks)."""
        return {"actor": self.actor, "critic": self.critic}

    # --- checkpointing --------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "o_norm": self.o_norm.state_dict(),
            "g_norms": [n.state_dict() for n in self.g_norms],
        }

    def load_state_dict(self, state: dict) -> None:
        for name in ("actor", "critic", "actor_target", "critic_target", "actor_opt",
                     "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.o_norm.load_state_dict(state["o_norm"])
        for n, s in zip(self.g_norms, state["g_norms"], strict=True):
            n.load_state_dict(s)


register_learner("ddpg", DDPG)
