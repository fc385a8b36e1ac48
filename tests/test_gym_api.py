"""Our scenes for other libraries: made the gymnasium way, trained by Stable-Baselines3."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_import_mrher_registers_the_scenes_with_gymnasium():
    code = ("import gymnasium as gym, mrher; gym.register_envs(mrher); "
            "e = gym.make('mrher/Drawer-v0'); o, _ = e.reset(seed=0); "
            "print(sorted(o), e.spec.max_episode_steps)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "['achieved_goal', 'desired_goal', 'observation'] 50" in out


@pytest.mark.parametrize("gym_id", ["mrher/Drawer-v0", "mrher/Insert-v0"])
def test_sb3_ddpg_with_her_trains_on_our_scenes(gym_id):
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import numpy as np

    import mrher

    gym.register_envs(mrher)
    env = gym.make(gym_id)
    model = sb3.DDPG("MultiInputPolicy", env, replay_buffer_class=sb3.HerReplayBuffer,
                     replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                     learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32, 32]),
                     device="cpu", seed=0, verbose=0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and model.replay_buffer.size() > 0
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1)
