"""Exploration: Gaussian action noise, random actions and SGES policy mixing (paper 4.2).

SGES as RHER implements it, decided independently at every training step: while the gripper
has not reached the object, act with the (already learned) reach policy with probability
`sges_reach_prob`, otherwise with the main-task policy, whose actions are replaced by uniform
random ones at the random-action rate. Once reached, always the main-task policy. Noise on
both. At test time: the main-task policy, no noise.
"""

from __future__ import annotations

import numpy as np

from mrher.ddpg import DDPG
from mrher.tasks import Decomposition


def choose_subtask(dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                   reach_prob: float, rng: np.random.Generator) -> int:
    """SGES: index of the subtask whose policy acts at this training step. In the reach stage
    of an object, that object's reach policy with probability `reach_prob`, else the task's."""
    main = dec.n_subtasks - 1
    if main > 0:
        guide = dec.guide(obs, desired_goal)
        if guide is not None and rng.random() < reach_prob:
            return guide
    return main


def explore_action(agent: DDPG, dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                   rng: np.random.Generator, noise_eps: float, random_eps: float,
                   reach_prob: float) -> tuple[np.ndarray, int]:
    """A training action (act_dim,) for one observation, and the subtask that chose it."""
    j = choose_subtask(dec, obs, desired_goal, reach_prob, rng)
    goal = dec.subtasks[j].goal(obs, desired_goal)
    a = agent.act(obs[None], goal[None], j)[0]
    a = np.clip(a + noise_eps * rng.standard_normal(a.shape), -1.0, 1.0)
    # the reach branch is a guide, never replaced by random actions (RHER)
    if j == dec.n_subtasks - 1 and rng.random() < random_eps:
        a = rng.uniform(-1.0, 1.0, a.shape)
    return a.astype(np.float32), j


def test_action(agent: DDPG, dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                j: int | None = None) -> np.ndarray:
    """The deterministic action of subtask j's policy (default: the main task)."""
    j = dec.n_subtasks - 1 if j is None else j
    goal = dec.subtasks[j].goal(obs, desired_goal)
    return agent.act(obs[None], goal[None], j)[0]


def test_actions(agent: DDPG, dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                 j: int | None = None) -> np.ndarray:
    """`test_action` for a batch of independent states (B, .): row b is the action
    `test_action` gives state b alone."""
    j = dec.n_subtasks - 1 if j is None else j
    return agent.act_rows(obs, dec.subtasks[j].goal(obs, desired_goal), j)
