"""Exploration: Gaussian action noise, random actions and SGES policy mixing (paper 4.2).

SGES as RHER implements it, decided independently at every training step: while the gripper
has not reached the object, act with the (already learned) reach policy with probability
`sges_reach_prob`, otherwise with the main-task policy, whose actions are replaced by uniform
random ones at the random-action rate. Once reached, always the main-task policy. Noise on
both. At test time: the main-task policy, no noise.

With several objects the stage says which object is worked on; SGES guides with that object's
reach policy, and otherwise the manipulate subtask of that object acts (`Config.sges_actor`).
"""

from __future__ import annotations

import numpy as np

from mrher.ddpg import DDPG
from mrher.tasks import Decomposition


def recent_success(success: list[list[float]], window: int) -> list[float | None]:
    """Each subtask's test success averaged over its last `window` epochs (None before its
    first test). `success[j]` holds subtask j's test success, one entry per epoch."""
    return [float(np.mean(s[-window:])) if s else None for s in success]


def start_stage(success: list[list[float]], window: int, threshold: float) -> int:
    """RHER's start stage (its multi-object code): the last subtask whose `recent_success`
    reaches `threshold`; 0 while none does."""
    solved = [j for j, m in enumerate(recent_success(success, window))
              if m is not None and m >= threshold]
    return max(solved, default=0)


def choose_subtask(dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                   reach_prob: float, rng: np.random.Generator, actor: str = "subtask",
                   start: int = 0) -> int:
    """SGES: index of the subtask whose policy acts at this training step.

    `actor="subtask"` or `"task"`: in the reach stage of an object, that object's reach
    policy with probability `reach_prob`; otherwise the manipulate subtask of the object being
    worked on ("subtask") or the task's policy ("task"). With one object both are the task's.
    `actor="curriculum"` (RHER's multi-object code): from s = max(stage, `start`), subtask s
    with probability `reach_prob`, else subtask s + 1; the task alone once s is the task. With
    `start` 0 it differs from "subtask" only once an object is reached, where it acts half of
    the time with the next object's reach policy."""
    main = dec.n_subtasks - 1
    if not dec.objects:
        return main
    stage = int(dec.stage(obs, desired_goal))
    if actor == "curriculum":
        s = max(stage, start)
        if s == main:
            return main
        return s if rng.random() < reach_prob else s + 1
    if dec.is_reach(stage) and rng.random() < reach_prob:
        return stage  # the reach subtask of object stage // 2
    return stage | 1 if actor == "subtask" else main


def explore_action(agent: DDPG, dec: Decomposition, obs: np.ndarray, desired_goal: np.ndarray,
                   rng: np.random.Generator, noise_eps: float, random_eps: float,
                   reach_prob: float, actor: str = "subtask", start: int = 0,
                   scale: np.ndarray | None = None,
                   random_guides: bool = False) -> tuple[np.ndarray, int]:
    """A training action (act_dim,) for one observation, and the subtask that chose it.

    `scale[j]` multiplies the noise and the random-action rate when subtask j acts
    (`Config.explore_decay`); `random_guides` lets random actions replace a reach guide's."""
    j = choose_subtask(dec, obs, desired_goal, reach_prob, rng, actor, start)
    if scale is not None:
        noise_eps, random_eps = noise_eps * scale[j], random_eps * scale[j]
    goal = dec.subtasks[j].goal(obs, desired_goal)
    a = agent.act(obs[None], goal[None], j)[0]
    a = np.clip(a + noise_eps * rng.standard_normal(a.shape), -1.0, 1.0)
    # the reach branch is a guide, not replaced by random actions in RHER's one-object code
    if (random_guides or not dec.is_reach(j)) and rng.random() < random_eps:
        a = rng.uniform(-1.0, 1.0, a.shape)
    return a.astype(np.float32), j


def explore_scale(success: list[list[float]], window: int) -> np.ndarray:
    """RHER's multi-object exploration decay: 1 - each subtask's `recent_success` (1 before
    its first test)."""
    return np.array([1.0 if m is None else 1.0 - m for m in recent_success(success, window)])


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


def relay_actions(agent: DDPG, dec: Decomposition, obs: np.ndarray,
                  desired_goal: np.ndarray, guided: bool = False) -> np.ndarray:
    """The relay's deterministic actions for a batch of states (B, .): each row acted by the
    manipulate subtask of the object it is working on (the first one not yet placed) or, with
    `guided`, by the subtask of its stage (that object's reach subtask until it is reached)."""
    stage = dec.stage(obs, desired_goal)
    acting = stage if guided else stage | 1
    out = None
    for j in np.unique(acting):  # one batched call per subtask, not per row
        rows = acting == j
        a = test_actions(agent, dec, obs[rows], desired_goal[rows], int(j))
        if out is None:
            out = np.empty((len(obs), a.shape[1]), a.dtype)
        out[rows] = a
    return out
