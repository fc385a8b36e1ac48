"""Push2 and Stack2: scripted solutions solve them, random actions do not, the reward is
`is_success`, the sampled scenes keep their spacing, and the README's N-object example runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrher.envs import ENVS, decomposition_for, make_env
from mrher.envs.blocks import SEPARATION
from mrher.envs.scripted import PushCubesScript, StackCubesScript

SCRIPTS = {"Push2": PushCubesScript, "Stack2": StackCubesScript}


class RandomActions:
    def __init__(self, env) -> None:
        self.space = env.action_space
        self.space.seed(0)

    def reset(self) -> None:
        pass

    def act(self, obs, goal):
        return self.space.sample()


def success_rate(env, policy, episodes: int = 100) -> float:
    wins = 0.0
    for ep in range(episodes):
        od, _ = env.reset(seed=ep)
        policy.reset()
        for _ in range(env.spec.max_episode_steps):
            od, r, _, _, info = env.step(policy.act(od["observation"], od["desired_goal"]))
            assert r == (0.0 if info["is_success"] else -1.0)  # reward == is_success
        wins += info["is_success"]
    return wins / episodes


@pytest.mark.parametrize("name", ["Push2", "Stack2"])
def test_scripted_solution_solves_and_random_does_not(name):
    env = make_env(name)
    assert success_rate(env, SCRIPTS[name]()) >= 0.95
    assert success_rate(env, RandomActions(env)) < 0.05


@pytest.mark.parametrize("name", ["Push2", "Stack2"])
def test_compute_reward_is_vectorised_is_success(name):
    env = make_env(name).unwrapped
    env.reset(seed=0)
    g = env.goal
    ag = np.stack([g, g + [0.04, 0, 0, 0, 0, 0], g + [0, 0, 0, 0.06, 0, 0], g + 0.1])
    np.testing.assert_array_equal(env.compute_reward(ag, np.broadcast_to(g, ag.shape), None),
                                  [0, 0, -1, -1])
    assert [env._is_success(a, g) for a in ag] == [1, 1, 0, 0]


@pytest.mark.parametrize("name", ["Push2", "Stack2"])
def test_sampled_cubes_and_goals_keep_their_spacing(name):
    env = make_env(name)
    for seed in range(20):
        od, _ = env.reset(seed=seed)
        cubes = od["achieved_goal"].reshape(2, 3)
        goals = od["desired_goal"].reshape(2, 3)
        table = [cubes[0], cubes[1], goals[0]] + ([] if name == "Stack2" else [goals[1]])
        pts = np.array(table)[:, :2]
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
        assert gaps.min() >= SEPARATION
        np.testing.assert_allclose(cubes[:, 2], 0.425, atol=2e-3)  # on the table
        if name == "Stack2":  # cube 2's goal is on top of cube 1's
            np.testing.assert_allclose(goals[1] - goals[0], [0, 0, 0.05], atol=1e-9)


@pytest.mark.parametrize("name", ["Push2", "Stack2"])
def test_four_stage_relay_on_the_env(name):
    env = make_env(name)
    od, _ = env.reset(seed=3)
    dec = decomposition_for(name, env, True, ENVS[name].stage_threshold)
    assert [s.name for s in dec.subtasks] == ["reach1", "place1", "reach2", "task"]
    assert int(dec.stage(od["observation"], od["desired_goal"])) == 0  # nothing reached yet
    # the task's phi is the env's achieved goal
    np.testing.assert_array_equal(dec.subtasks[-1].achieved(od["observation"]),
                                  od["achieved_goal"])


def test_readme_n_object_example_registers_a_relay():
    readme = (Path(__file__).parent.parent / "README.md").read_text()
    block = readme[readme.index("<!-- n-objects"):]
    code = block[block.index("```python") + 9: block.index("```", block.index("```python") + 9)]
    try:
        exec(compile(code, "README.md", "exec"), {})
        env = make_env("MyPush2")
        od, _ = env.reset(seed=0)
        dec = decomposition_for("MyPush2", env, True, 0.05)
        assert dec.n_subtasks == 4 and dec.n_stages == 4
        assert int(dec.stage(od["observation"], od["desired_goal"])) == 0
    finally:
        ENVS.pop("MyPush2", None)


def test_mrher_trains_an_epoch_on_push2(tmp_path):
    from conftest import TINY
    from mrher.cli import main

    out = tmp_path / "run"
    main(["train", "--algo", "mrher", "--env", "Push2", "--seed", "0", "--epochs", "1",
          "--out", str(out), *TINY])
    header = (out / "progress.csv").read_text().splitlines()[0].split(",")
    for col in ("test_success_reach2", "stage_frac_3", "fr_reset_frac"):
        assert col in header


def test_push2_is_solvable_within_rhers_60_step_horizon():
    # `--episode-steps 60`, RHER's horizon for two objects: the scripted pushes still fit
    env = make_env("Push2", episode_steps=60)
    assert env.spec.max_episode_steps == 60
    assert success_rate(env, SCRIPTS["Push2"]()) >= 0.95
