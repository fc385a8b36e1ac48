"""Task decomposition (paper section 4.2): stages, subtasks of increasing complexity, stage check.

A task with N objects has M = 2N stages (reach object i, then manipulate it). The stages are
recombined into subtasks of increasing complexity: subtask 1 reaches the object, subtask 2
reaches and manipulates it (the task itself). Each subtask says what it achieves, what its
goal is and when it is solved, all as vectorised functions of the flat observation.

Declaring a decomposition for your own GoalEnv takes a few lines (see `object_decomposition`
and the README): name the observation slices of the gripper and of the object.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

RewardFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def sparse_reward(threshold: float) -> RewardFn:
    """The Fetch reward (paper eq. 1): 0 within `threshold` of the goal, else -1. Vectorised."""

    def reward(achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(achieved - goal, axis=-1)
        return -(d > threshold).astype(np.float32)

    return reward


@dataclass(frozen=True)
class Subtask:
    """One subtask: phi (what the agent achieves), its goal and its sparse reward.

    `achieved(obs)` maps observations (..., obs_dim) to achieved goals (..., goal_dim).
    `goal(obs, desired_goal)` is the subtask's goal at that step: the reach subtask chases the
    object's current position, the main task keeps the episode's desired goal.
    `reward(next_achieved, goal)` is computed on phi(s_{t+1}), as in HER.
    """

    name: str
    achieved: Callable[[np.ndarray], np.ndarray]
    goal: Callable[[np.ndarray, np.ndarray], np.ndarray]
    reward: RewardFn
    threshold: float


@dataclass(frozen=True)
class Decomposition:
    """Ordered subtasks (the last one is the task itself) and the stage check of eq. 4.2.

    `gripper` and `objects` are observation slices; with no objects the task is not decomposed
    (one subtask, one stage). The stage check is written for one object, like every task of
    the paper; a task with N objects needs to know which objects are already placed, which
    distances alone cannot tell.
    """

    subtasks: tuple[Subtask, ...]
    gripper: slice | None = None
    objects: tuple[slice, ...] = ()
    stage_threshold: float = 0.03

    def __post_init__(self) -> None:
        if len(self.objects) > 1:
            raise ValueError(f"stage check supports one object, got {len(self.objects)}")

    @property
    def n_subtasks(self) -> int:
        return len(self.subtasks)

    @property
    def n_stages(self) -> int:
        return max(1, 2 * len(self.objects))

    def stage(self, obs: np.ndarray) -> np.ndarray:
        """Stage index per observation (eq. 4.2), 0-based: 0 while the gripper is d or farther
        from the object (reach it), 1 once it is within d (manipulate it).
        obs: (..., obs_dim) -> (...,) int64.
        """
        obs = np.asarray(obs)
        if not self.objects:
            return np.zeros(obs.shape[:-1], dtype=np.int64)
        dist = np.linalg.norm(obs[..., self.gripper] - obs[..., self.objects[0]], axis=-1)
        return (dist < self.stage_threshold).astype(np.int64)

    def reached(self, obs: np.ndarray) -> np.ndarray:
        """True where the gripper has reached the object: the SGES switch."""
        return self.stage(obs) % 2 == 1


def main_task(achieved: slice, reward: RewardFn, threshold: float) -> Subtask:
    """The task itself: phi reads `achieved` from the observation, the goal is the episode's."""
    return Subtask(name="task", achieved=lambda obs: obs[..., achieved],
                   goal=lambda obs, g: g, reward=reward, threshold=threshold)


def single_task(achieved: slice, reward: RewardFn, threshold: float) -> Decomposition:
    """No decomposition: the task's own goal only (HER, DDPG, MHER)."""
    return Decomposition(subtasks=(main_task(achieved, reward, threshold),))


def object_decomposition(
    gripper: slice,
    obj: slice,
    task_reward: RewardFn,
    task_threshold: float,
    reach_threshold: float = 0.05,
    stage_threshold: float = 0.03,
    achieved: slice | None = None,
) -> Decomposition:
    """Reach the object, then manipulate it to the goal (one object, M = 2 stages).

    The reach subtask's achieved goal is the gripper position and its goal the object's current
    position; it is solved within `reach_threshold` (RHER uses the env's 0.05). The main task's
    achieved goal is `achieved` (default: the object slice).
    """
    ag = obj if achieved is None else achieved
    reach = Subtask(
        name="reach",
        achieved=lambda obs: obs[..., gripper],
        goal=lambda obs, g: obs[..., obj],
        reward=sparse_reward(reach_threshold),
        threshold=reach_threshold,
    )
    return Decomposition(subtasks=(reach, main_task(ag, task_reward, task_threshold)),
                         gripper=gripper, objects=(obj,), stage_threshold=stage_threshold)
