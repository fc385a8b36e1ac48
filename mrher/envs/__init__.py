"""Environments by short name, each with its task decomposition.

`ENVS` maps a short name (`FetchPush`) to an `EnvSpec`: the gymnasium id, where the achieved
goal sits in the flat observation, the paper's epoch budget and the decomposition RHER/MRHER
use. Our own scenes (Drawer, Insert) join this registry with `register`.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Callable
from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

from mrher.tasks import Decomposition, object_decomposition, single_task, sparse_reward

GRIPPER = slice(0, 3)  # Fetch observation: grip pos first ...
OBJECT = slice(3, 6)  # ... then the object position (ENVS.md)


@dataclass(frozen=True)
class EnvSpec:
    """How to build a task and how to read it.

    `achieved` is the observation slice that equals `achieved_goal` (so dynamics-model
    predictions of the observation give predicted goals). `decomposition(threshold, d)` builds
    the reach/manipulate subtasks; None means the task has no object to reach.
    """

    name: str
    gym_id: str
    achieved: slice
    epochs: int
    decomposition: Callable[[float, float], Decomposition] | None = None
    stage_threshold: float = 0.03
    """d of the stage check (eq. 4.2) unless the config sets one."""
    make_kwargs: tuple[tuple[str, object], ...] = ()


ENVS: dict[str, EnvSpec] = {}


def register(spec: EnvSpec) -> EnvSpec:
    ENVS[spec.name] = spec
    return spec


def _fetch_object(threshold: float, d: float) -> Decomposition:
    return object_decomposition(GRIPPER, OBJECT, sparse_reward(threshold), threshold,
                                stage_threshold=d)


register(EnvSpec("FetchReach", "FetchReach-v4", achieved=GRIPPER, epochs=10))
# In FetchPush the gripper is blocked closed: its grip site never comes closer than 0.040 m
# to the cube's centre (from above or from the side, measured on v4), so d = 0.03 would never
# report the object reached and SGES would mix in the reach policy all episode long. We use
# the reach subtask's own success radius, 0.05: "reached" = the reach subtask is solved.
register(EnvSpec("FetchPush", "FetchPush-v4", achieved=OBJECT, epochs=30,
                 decomposition=_fetch_object, stage_threshold=0.05))
register(EnvSpec("FetchPickAndPlace", "FetchPickAndPlace-v4", achieved=OBJECT, epochs=100,
                 decomposition=_fetch_object))


class UnknownEnv(ValueError):
    pass


def get_spec(name: str) -> EnvSpec:
    _register_own_scenes()
    if name not in ENVS:
        raise UnknownEnv(f"unknown env {name!r}; valid: {', '.join(sorted(ENVS))}")
    return ENVS[name]


def _register_own_scenes() -> None:
    """Import our own scenes lazily (they register themselves), so Fetch-only use stays light."""
    try:
        import mrher.envs.scenes  # noqa: F401
    except ModuleNotFoundError as e:  # not built yet in this checkout
        if e.name != "mrher.envs.scenes":
            raise


def make_env(name: str, render_mode: str | None = None, episode_steps: int = 0,
             **kwargs) -> gym.Env:
    """A fresh gymnasium env for the short name (seed it with `reset(seed=...)`), its episodes
    truncated after `episode_steps` (0: the task's registered horizon); extra keyword
    arguments (width, height) go to the env."""
    spec = get_spec(name)
    if episode_steps:
        kwargs["max_episode_steps"] = episode_steps
    if render_mode is not None:
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering by default
    if spec.gym_id.startswith("Fetch"):
        # gymnasium-robotics prints a notice about Adroit envs on import: keep our output clean
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            import gymnasium_robotics
        gym.register_envs(gymnasium_robotics)
    from mrher.envs.fastobs import speed_up

    return speed_up(gym.make(spec.gym_id, render_mode=render_mode, **dict(spec.make_kwargs),
                             **kwargs))


def decomposition_for(name: str, env: gym.Env, decompose: bool,
                      d: float = 0.0) -> Decomposition:
    """The subtasks a run trains: the task alone, or its reach/manipulate decomposition with
    stage distance `d` (0 takes the task's `stage_threshold`)."""
    spec = get_spec(name)
    d = d or spec.stage_threshold
    threshold = float(env.unwrapped.distance_threshold)
    compute_reward = env.unwrapped.compute_reward

    def task_reward(ag: np.ndarray, g: np.ndarray) -> np.ndarray:
        # the environment's own vectorised reward, so relabeled rewards match the task exactly
        return np.asarray(compute_reward(ag, g, None), dtype=np.float32)

    if not decompose:
        return single_task(spec.achieved, task_reward, threshold)
    if spec.decomposition is None:
        raise UnknownEnv(f"env {name!r} has no task decomposition (nothing to reach)")
    dec = spec.decomposition(threshold, d)
    task = dec.subtasks[-1]
    # the main task always rewards with the env's compute_reward
    return replace(dec, subtasks=(*dec.subtasks[:-1], replace(task, reward=task_reward)))
