"""Minibatch sampling and goal relabeling: none, future (HER), mbr (MHER), foresight (FR).

A relabeler takes the transitions chosen for relabeling, (episode slot, t) index arrays, and
returns their new goals (B, goal_dim). Everything is index arithmetic and batched model calls
over the whole batch: there is no Python loop over transitions.

Only the goal is ever virtual: the states, actions and next states that train the critic are
the real ones, and the reward is recomputed on the real phi(s_{t+1}).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mrher.buffer import Batch, EpisodeBuffer
from mrher.registry import register_relabeler
from mrher.tasks import Decomposition

# policy(obs (B, obs_dim), goal (B, goal_dim), subtask j, use_target) -> actions (B, act_dim)
PolicyFn = Callable[[np.ndarray, np.ndarray, int, bool], np.ndarray]
# model(obs (B, obs_dim), actions (B, act_dim)) -> predicted next obs (B, obs_dim)
ModelFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


class Relabeler(Protocol):
    def __call__(
        self, buf: EpisodeBuffer, ep: np.ndarray, t: np.ndarray, goal: np.ndarray, j: int,
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, dict[str, float]]:
        """New goals (len(ep), goal_dim) for transitions (ep, t), whose current goals are
        `goal`, of subtask j; plus diagnostics to log."""
        ...


def future_index(t: np.ndarray, T: int, rng: np.random.Generator) -> np.ndarray:
    """A uniform later step k with t+1 <= k <= T (HER future; the k-th obs is s_k)."""
    return t + 1 + (rng.random(t.shape) * (T - t)).astype(np.int64)


@dataclass
class Future:
    """HER `future`: the goal becomes phi(s_k) of a uniformly chosen later step of the episode."""

    dec: Decomposition

    def __call__(self, buf, ep, t, goal, j, rng):
        k = future_index(t, buf.T, rng)
        return self.dec.subtasks[j].achieved(buf.obs[ep, k]), {}


def virtual_goals(start: np.ndarray, goal: np.ndarray, j: int, pick: np.ndarray,
                  achieved: Callable[[np.ndarray], np.ndarray], policy: PolicyFn,
                  model: ModelFn, noise: float, rng: np.random.Generator,
                  use_target: bool) -> np.ndarray:
    """phi along model rollouts from `start` (B, obs_dim), driven by subtask j's policy with
    goal `goal` and Gaussian action noise. Returns (max(pick)+1, B, goal_dim): row b holds
    phi(s'_0..s'_pick[b]) and NaN after.

    The relabelers choose the state `pick` (uniform over the n+1) before rolling out, so each
    row is rolled only as far as its chosen state: the same distribution as rolling all n
    steps and choosing afterwards, at about half the model calls.
    """
    steps = int(pick.max()) if len(pick) else 0
    g0 = achieved(start)
    out = np.full((steps + 1, *g0.shape), np.nan, np.float32)
    out[0] = g0
    s, rows = start.copy(), np.arange(len(start))
    for step in range(1, steps + 1):
        rows = rows[pick[rows] >= step]  # the rows whose chosen state lies this far out
        a = policy(s[rows], goal[rows], j, use_target)
        a = np.clip(a + noise * rng.standard_normal(a.shape).astype(np.float32), -1.0, 1.0)
        s[rows] = model(s[rows], a)
        out[step, rows] = achieved(s[rows])
    return out


def reset_goals(goals: np.ndarray, threshold: float,
                block: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The goal-reset rule of eq. 4.3/4.4 on virtual achieved goals (n+1, B, goal_dim).

    A predicted goal phi(s'_{k+l+1}) within `threshold` of its predecessor phi(s'_{k+l}) is
    reset to phi(s'_k): near-duplicate goals add no diversity and dilute positive rewards.
    Distances are between the model's predictions, before any reset; entries left NaN (past
    a row's chosen state, never rolled out) are never reset. We compare the L2
    distance with the reward threshold (the paper writes ||.||^2; against a 0.05 m threshold
    that would reset every step, which is FR with no foresight at all). A goal of several
    objects (goal_dim a multiple of `block`, more than one block) is reset block by block:
    an object that did not move is reset, one that moved keeps its prediction.
    Returns the reset goals and the reset mask, (n, B) or, with several blocks, (n, B, blocks).
    """
    n1, B, D = goals.shape
    blocks = D // block if D % block == 0 and D > block else 1
    g = goals.reshape(n1, B, blocks, D // blocks)
    dist = np.linalg.norm(g[1:] - g[:-1], axis=-1)  # (n, B, blocks)
    reset = dist < threshold
    out = g.copy()
    out[1:][reset] = np.broadcast_to(g[0], g[1:].shape)[reset]
    return out.reshape(goals.shape), (reset[..., 0] if blocks == 1 else reset)


@dataclass
class Foresight:
    """Foresight Relabeling (paper Algorithm "Foresight relabeling", eq. 4.4).

    1. start at s_k, k uniform in [t+1, T] on the same trajectory;
    2. roll out n steps in the model with the newest policy + noise, conditioned on the
       transition's subtask and goal (or, with `next_subtask`, on the next subtask's policy);
    3. reset near-duplicate goals to phi(s_k);
    4. take one of the n+1 virtual states uniformly; its phi is the new goal (the choice is
       drawn first, so each rollout stops at its chosen state: `virtual_goals`).
    """

    dec: Decomposition
    policy: PolicyFn
    model: ModelFn
    steps: int = 3
    noise: float = 0.2
    next_subtask: bool = False
    reset_threshold: float = 0.0  # 0: subtask j's reward threshold; < 0: never reset

    def threshold(self, j: int) -> float:
        """Eq. 4.4's reset distance for subtask j."""
        return self.reset_threshold or self.dec.subtasks[j].threshold

    def __call__(self, buf, ep, t, goal, j, rng):
        k = future_index(t, buf.T, rng)
        start = buf.obs[ep, k]
        pj, pgoal = j, goal
        if self.next_subtask and j + 1 < self.dec.n_subtasks:
            pj = j + 1
            pgoal = self.dec.subtasks[pj].goal(start, buf.g[ep, t])
        pick = rng.integers(0, self.steps + 1, size=len(ep))
        # phi of the trained subtask j, whichever policy drove the rollout
        sub = self.dec.subtasks[j]
        traj = virtual_goals(start, pgoal, pj, pick, sub.achieved, self.policy, self.model,
                             self.noise, rng, use_target=False)
        goals, reset = reset_goals(traj, self.threshold(j))
        rolled = ~np.isnan(traj[1:, :, 0])  # the predicted goals that were computed
        new = goals[pick, np.arange(len(ep))]
        return new, {"fr_reset_frac": float(reset[rolled].mean()) if rolled.any() else 0.0}


@dataclass
class ModelBased:
    """MHER's model-based relabeling (MBR): roll out from s_{t+1} with the target policy +
    noise for `steps` steps, no reset, and take phi of a uniformly chosen state of the n+1."""

    dec: Decomposition
    policy: PolicyFn
    model: ModelFn
    steps: int = 5
    noise: float = 0.2

    def __call__(self, buf, ep, t, goal, j, rng):
        start = buf.obs[ep, t + 1]
        pick = rng.integers(0, self.steps + 1, size=len(ep))
        traj = virtual_goals(start, goal, j, pick, self.dec.subtasks[j].achieved, self.policy,
                             self.model, self.noise, rng, use_target=True)
        return traj[pick, np.arange(len(ep))], {}


def sample_batch(buf: EpisodeBuffer, dec: Decomposition, j: int, relabeler: Relabeler | None,
                 ratio: float, rng: np.random.Generator, ep: np.ndarray, t: np.ndarray) -> Batch:
    """The transitions (ep, t) for subtask j, a `ratio` fraction of them relabeled.

    Draw (ep, t) with `buf.sample_index`; the split lets MRHER fit its models on the batch
    before Foresight Relabeling uses them (paper Algorithm 1).
    """
    sub = dec.subtasks[j]
    obs, actions, obs2 = buf.transitions(ep, t)
    g = buf.g[ep, t]
    goal = sub.goal(obs, g).copy()
    # the reach goal moves with the object: the target networks see the goal at t+1
    goal2 = sub.goal(obs2, g).copy()
    relabeled = np.zeros(len(ep), bool)
    stats: dict[str, float] = {}
    if relabeler is not None and ratio > 0:
        relabeled = rng.random(len(ep)) < ratio
        if relabeled.any():
            new, stats = relabeler(buf, ep[relabeled], t[relabeled], goal[relabeled], j, rng)
            goal[relabeled] = new
            goal2[relabeled] = new
    achieved2 = sub.achieved(obs2)
    reward = sub.reward(achieved2, goal)
    if relabeled.any():
        stats["relabel_pos_frac"] = float((reward[relabeled] == 0).mean())
    at_goal = relabeled & (goal == achieved2).all(-1)
    return Batch(obs, actions, obs2, goal, goal2, reward, relabeled, stats, at_goal)


def episode_goals(obs: np.ndarray, g: np.ndarray, dec: Decomposition, j: int, ratio: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Goals of subtask j for every step of one new episode, HER-future relabeled at `ratio`:
    what the goal normalizer sees (baselines updates its stats the same way).
    obs (T+1, obs_dim), g (T, goal_dim) -> (T, goal_dim)."""
    T = g.shape[0]
    sub = dec.subtasks[j]
    t = np.arange(T)
    goals = sub.goal(obs[:T], g).copy()
    mask = rng.random(T) < ratio
    goals[mask] = sub.achieved(obs[future_index(t[mask], T, rng)])
    return goals


register_relabeler("none", lambda cfg, dec, policy, model: None)
register_relabeler("future", lambda cfg, dec, policy, model: Future(dec))
register_relabeler(
    "mbr", lambda cfg, dec, policy, model: ModelBased(dec, policy, model, cfg.mbr_steps,
                                                      cfg.rollout_noise), uses_model=True)
register_relabeler(
    "foresight", lambda cfg, dec, policy, model: Foresight(
        dec, policy, model, cfg.rollout_steps, cfg.rollout_noise, cfg.fr_next_subtask,
        cfg.fr_reset_threshold), uses_model=True, stats=("fr_reset_frac",))
