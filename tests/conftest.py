"""Shared helpers: hand-built episodes and a tiny run configuration for fast CLI tests."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mrher.buffer import EpisodeBuffer
from mrher.envs import GRIPPER, OBJECT
from mrher.tasks import object_decomposition, sparse_reward

# a tiny but complete run: every code path, a few seconds per epoch
TINY = ["--episodes-per-epoch", "2", "--updates-per-episode", "2", "--batch-size", "16",
        "--test-episodes", "2", "--subtask-test-episodes", "1", "--hidden", "16",
        "--model-hidden", "16", "--model-warmup-updates", "2", "--model-warmup-batch", "16",
        "--no-progress", "--no-tensorboard"]


WALL = ("wall_s", "updates_per_s")  # wall-clock columns, the only ones allowed to differ


def rows(run_dir: Path) -> list[dict[str, str]]:
    """A run's progress.csv rows without the wall-clock columns."""
    with open(run_dir / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)]


def hand_episode(T: int, e: int) -> dict[str, np.ndarray]:
    """Episode e: gripper at (t, e, 0), object at (t, e, 1) * 10 (so positions name their step)
    in a 6-D observation; goal (-1, -1, -1)."""
    t = np.arange(T + 1, dtype=np.float32)
    obs = np.zeros((T + 1, 6), np.float32)
    obs[:, 0], obs[:, 1] = t, e
    obs[:, 3], obs[:, 4], obs[:, 5] = 10 * t, 10 * e, 10
    return dict(obs=obs, g=-np.ones((T, 3), np.float32),
                actions=np.zeros((T, 4), np.float32))


@pytest.fixture
def hand_buffer() -> EpisodeBuffer:
    T = 10
    buf = EpisodeBuffer(capacity=5 * T, T=T, obs_dim=6, goal_dim=3, act_dim=4)
    for e in range(5):
        ep = hand_episode(T, e)
        buf.store(ep["obs"], ep["g"], ep["actions"])
    return buf


@pytest.fixture
def hand_dec():
    return object_decomposition(GRIPPER, OBJECT, sparse_reward(0.05), 0.05)
