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


# act(observations (B, obs_dim), desired_goals (B, goal_dim)) -> actions (B, act_dim)
BatchActFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def run_lockstep(env: gym.Env, pool: list[gym.Env], act: BatchActFn) -> list[Episode]:
    """len(pool) deterministic episodes stepped side by side, one batched policy call per step.

    Episode i starts where the i-th of len(pool) consecutive unseeded `env.reset()` calls
    would start it: each copy in `pool` resets from the RNG state `env` has at that point, and
    `env`'s RNG is left where those resets would leave it. So a lockstep evaluation draws the
    same test episodes as one episode after another on `env`, and the next evaluation goes on
    from the same place. (Stepping draws nothing from the env RNG on the Fetch tasks.)
    """
    rng = env.unwrapped.np_random.bit_generator
    ods = []
    for e in pool:
        e.unwrapped.np_random.bit_generator.state = rng.state
        ods.append(e.reset()[0])
        rng.state = e.unwrapped.np_random.bit_generator.state
    obs = [[np.asarray(od["observation"], np.float32)] for od in ods]
    actions: list[list[np.ndarray]] = [[] for _ in pool]
    success = [0.0] * len(pool)
    active = list(range(len(pool)))
    while active:
        # float32 observations, as `run_episode` passes them
        a = np.asarray(act(np.stack([obs[i][-1] for i in active]),
                           np.stack([ods[i]["desired_goal"] for i in active])), np.float32)
        still = []
        for row, i in enumerate(active):
            actions[i].append(a[row])
            ods[i], _, term, trunc, info = pool[i].step(a[row])
            obs[i].append(np.asarray(ods[i]["observation"], np.float32))
            if term or trunc:
                success[i] = float(info["is_success"])
            else:
                still.append(i)
        active = still
    return [Episode(np.stack(o), np.stack(a), od, s, [])
            for o, a, od, s in zip(obs, actions, ods, success, strict=True)]
