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


# RHER's multi-object reach test: an object moved this far (m) has been touched
MOVED = 0.01


@dataclass(frozen=True)
class Decomposition:
    """Ordered subtasks (the last one is the task itself) and the stage check of eq. 4.2.

    `gripper` and `objects` are observation slices; with no objects the task is not decomposed
    (one subtask, one stage). With N objects there are 2N stages and 2N subtasks, in the same
    order (reach object 1, manipulate object 1, ..., manipulate object N = the task), so the
    stage index is the index of the subtask that works on it. Which object is worked on needs
    the desired goal: object i counts as placed within `place_threshold` of its block of the
    goal, and the stage is the first object not yet placed.
    """

    subtasks: tuple[Subtask, ...]
    gripper: slice | None = None
    objects: tuple[slice, ...] = ()
    stage_threshold: float = 0.03
    place_threshold: float = 0.05

    @property
    def n_subtasks(self) -> int:
        return len(self.subtasks)

    @property
    def n_stages(self) -> int:
        return max(1, 2 * len(self.objects))

    def stage(self, obs: np.ndarray, desired_goal: np.ndarray | None = None) -> np.ndarray:
        """Stage index per observation (eq. 4.2), 0-based. obs (..., obs_dim) -> (...) int64.

        One object: 0 while the gripper is d or farther from it (reach it), 1 once within d
        (manipulate it); the desired goal is not needed (RHER's one-object check).
        N objects: 2k while the gripper is d or farther from object k, the first object not
        within `place_threshold` of its goal, 2k+1 once within d; 2N-1 once all are placed.
        """
        obs = np.asarray(obs)
        if not self.objects:
            return np.zeros(obs.shape[:-1], dtype=np.int64)
        grip = obs[..., self.gripper]
        if len(self.objects) == 1:
            dist = np.linalg.norm(grip - obs[..., self.objects[0]], axis=-1)
            return (dist < self.stage_threshold).astype(np.int64)
        if desired_goal is None:
            raise ValueError("the stage of a task with several objects needs the desired goal")
        pos = np.stack([obs[..., o] for o in self.objects], axis=-2)  # (..., N, 3)
        goal = np.asarray(desired_goal).reshape(pos.shape)
        placed = np.linalg.norm(pos - goal, axis=-1) <= self.place_threshold  # (..., N)
        done = placed.all(-1)
        k = np.where(done, len(self.objects) - 1, np.argmin(placed, axis=-1))
        current = np.take_along_axis(pos, k[..., None, None], axis=-2)[..., 0, :]
        near = np.linalg.norm(grip - current, axis=-1) < self.stage_threshold
        return np.where(done, 2 * len(self.objects) - 1, 2 * k + near).astype(np.int64)

    def reached(self, obs: np.ndarray, desired_goal: np.ndarray | None = None) -> np.ndarray:
        """True where the gripper has reached the object being worked on: the SGES switch."""
        return self.stage(obs, desired_goal) % 2 == 1

    def test_success(self, j: int, first: np.ndarray, last: np.ndarray,
                     desired_goal: np.ndarray, reach_test: str = "reached") -> np.ndarray:
        """Whether test episodes of subtask j's policy succeeded, from each episode's first and
        last observations (E, obs_dim) and its desired goal (E, goal_dim) -> (E,) bool.

        Subtask j's own reward at the last step is 0; with `reach_test="moved"` a reach
        subtask also succeeds when its object has moved more than `MOVED` from where it
        started while the objects before it are placed (subtask j-1's reward is 0): RHER's
        multi-object test, which counts a touched object as reached."""
        def solved(k: int) -> np.ndarray:
            sub = self.subtasks[k]
            return sub.reward(sub.achieved(last), sub.goal(last, desired_goal)) == 0

        ok = solved(j)
        if reach_test == "moved" and self.is_reach(j):
            o = self.objects[j // 2]
            moved = np.linalg.norm(last[..., o] - first[..., o], axis=-1) > MOVED
            ok |= (moved & solved(j - 1)) if j > 0 else moved
        return ok

    def is_reach(self, j: int) -> bool:
        """Whether subtask j reaches an object (an SGES guide): the even indices of a
        decomposition (reach object i is subtask 2i, manipulate it 2i+1)."""
        return bool(self.objects) and j % 2 == 0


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


def blocks_reward(threshold: float, n: int) -> RewardFn:
    """The sparse reward of n objects (goal blocks of 3): 0 when every block is within
    `threshold` of its goal, else -1. Vectorised; equal to `is_success` of a multi-object
    task."""

    def reward(achieved: np.ndarray, goal: np.ndarray) -> np.ndarray:
        a = np.asarray(achieved).reshape(*np.shape(achieved)[:-1], n, 3)
        g = np.asarray(goal).reshape(*np.shape(goal)[:-1], n, 3)
        ok = (np.linalg.norm(a - g, axis=-1) <= threshold).all(-1)
        return -(~ok).astype(np.float32)

    return reward


def objects_decomposition(gripper: slice, objects: tuple[slice, ...], threshold: float,
                          stage_threshold: float = 0.03) -> Decomposition:
    """N objects moved one after another: 2N subtasks of increasing complexity (RHER's
    multi-object tasks). Every subtask's achieved and desired goals have the task's shape,
    one 3-D block per object, and its reward asks every block to hold:

    - reach object i: phi puts the gripper in object i's block and the objects' positions in
      the others; the goal holds object i's position at t in its block, the desired goals of
      the objects before it and the positions at t of the objects after it. The gripper must
      reach object i while the placed objects stay placed and the others stay where they are.
    - manipulate object i: phi is every object's position; the goal holds the desired goals
      of objects 1..i and the positions at t of the objects after it. The last one is the task.
    """
    n = len(objects)
    reward = blocks_reward(threshold, n)

    def positions(obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs[..., o] for o in objects], axis=-1)

    def held_goal(obs: np.ndarray, g: np.ndarray, placed: int) -> np.ndarray:
        """The desired goals of the first `placed` objects, the others where they are at t."""
        g = np.asarray(g)
        blocks = [g[..., 3 * k: 3 * k + 3] if k < placed else obs[..., o]
                  for k, o in enumerate(objects)]
        return np.concatenate(blocks, axis=-1)

    def reach(i: int) -> Subtask:
        def achieved(obs):
            blocks = [obs[..., gripper] if k == i else obs[..., o] for k, o in enumerate(objects)]
            return np.concatenate(blocks, axis=-1)

        return Subtask(f"reach{i + 1}", achieved, lambda obs, g: held_goal(obs, g, i), reward,
                       threshold)

    def manipulate(i: int) -> Subtask:
        return Subtask("task" if i == n - 1 else f"place{i + 1}", positions,
                       lambda obs, g: held_goal(obs, g, i + 1), reward, threshold)

    subtasks = tuple(s for i in range(n) for s in (reach(i), manipulate(i)))
    return Decomposition(subtasks=subtasks, gripper=gripper, objects=tuple(objects),
                         stage_threshold=stage_threshold, place_threshold=threshold)
