"""One deterministic episode of a goal-conditioned policy: the loop that test evaluation,
shipped-policy evaluation and video recording share."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

# act(observation (obs_dim,) float32, desired_goal (goal_dim,)) -> action (act_dim,)
ActFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Episode:
    obs: np.ndarray  # (T + 1, obs_dim) float32
    actions: np.ndarray  # (T, act_dim) float32
    last: dict  # the final observation dict (observation, achieved_goal, desired_goal)
    success: float  # info["is_success"] after the last step
    frames: list[np.ndarray]  # rendered RGB frames (T + 1), when asked for


def run_episode(env: gym.Env, act: ActFn, seed: int | None = None,
                render: bool = False) -> Episode:
    """Reset (seeded if `seed` is given) and act until the time limit truncates the episode."""
    od, _ = env.reset(seed=seed)
    obs, actions, info = [np.asarray(od["observation"], np.float32)], [], {}
    frames = [np.asarray(env.render())] if render else []
    done = False
    while not done:
        actions.append(np.asarray(act(obs[-1], od["desired_goal"]), np.float32))
        od, _, term, trunc, info = env.step(actions[-1])
        obs.append(np.asarray(od["observation"], np.float32))
        if render:
            frames.append(np.asarray(env.render()))
        done = term or trunc
    return Episode(np.stack(obs), np.stack(actions), od, float(info["is_success"]), frames)
