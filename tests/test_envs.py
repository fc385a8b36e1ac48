"""Our own scenes, Drawer and Insert: interface, goal ranges, physics with scripted policies."""

from __future__ import annotations

import numpy as np
import pytest

from mrher.envs import decomposition_for, get_spec, make_env
from mrher.envs.insert import BLOCK_TOP, GOAL_Z, HOLE_X, HOLE_Y
from mrher.envs.scripted import DrawerScript, InsertScript

SCRIPTS = {"Drawer": DrawerScript, "Insert": InsertScript}
OBS_DIM = {"Drawer": 25, "Insert": 13}


def run_episode(env, policy, seed=None):
    od, _ = env.reset(seed=seed)
    if policy is not None:
        policy.reset()
    info = {}
    for _ in range(50):
        a = env.action_space.sample() if policy is None else policy.act(od["observation"],
                                                                       od["desired_goal"])
        od, _, _, _, info = env.step(a)
    return od, info


@pytest.mark.parametrize("name", ["Drawer", "Insert"])
def test_observation_keys_shapes_and_registry(name):
    env = make_env(name)
    od, _ = env.reset(seed=0)
    assert set(od) == {"observation", "achieved_goal", "desired_goal"}
    assert od["observation"].shape == (OBS_DIM[name],)
    assert od["achieved_goal"].shape == od["desired_goal"].shape == (3,)
    assert env.spec.max_episode_steps == 50 and env.spec.id == f"mrher/{name}-v0"
    assert get_spec(name).epochs == {"Drawer": 50, "Insert": 30}[name]
    # the achieved goal is the observed object slice that the decomposition reads
    np.testing.assert_array_equal(od["observation"][3:6], od["achieved_goal"])
    dec = decomposition_for(name, env, decompose=True, d=0.03)
    assert [s.name for s in dec.subtasks] == ["reach", "task"]


@pytest.mark.parametrize("name", ["Drawer", "Insert"])
def test_compute_reward_is_vectorised_and_agrees_with_is_success(name):
    env = make_env(name)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    g = rng.uniform(1.0, 1.5, (200, 3))
    ag = g + rng.normal(0, u.distance_threshold, (200, 3))
    r = u.compute_reward(ag, g, None)
    assert r.shape == (200,)
    np.testing.assert_array_equal(r == 0, np.linalg.norm(ag - g, axis=-1) < u.distance_threshold)
    policy = SCRIPTS[name]()
    for seed in range(5):
        od, info = run_episode(env, policy, seed)
        reward = u.compute_reward(od["achieved_goal"], od["desired_goal"], None)
        assert (reward == 0) == bool(info["is_success"])


def test_goal_ranges():
    drawer, insert = make_env("Drawer"), make_env("Insert")
    for seed in range(50):
        od, _ = drawer.reset(seed=seed)
        handle, goal = od["observation"][3:6], od["desired_goal"]
        assert 0.04 <= handle[0] - goal[0] <= 0.20
        np.testing.assert_allclose(goal[1:], handle[1:])
        od, _ = insert.reset(seed=seed)
        gx, gy, gz = od["desired_goal"]
        assert HOLE_X[0] <= gx <= HOLE_X[1] and HOLE_Y[0] <= gy <= HOLE_Y[1] and gz == GOAL_Z
        # the pseudo-object starts at the hole mouth
        np.testing.assert_allclose(od["observation"][3:6], [gx, gy, BLOCK_TOP])


def test_drawer_reset_is_closed_and_deterministic():
    env = make_env("Drawer")
    a, _ = env.reset(seed=0)
    b, _ = env.reset(seed=1)
    np.testing.assert_array_equal(a["observation"], b["observation"])
    assert env.unwrapped.drawer_opening() == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("name", ["Drawer", "Insert"])
def test_scripted_policy_solves_and_random_does_not(name):
    env = make_env(name)
    env.action_space.seed(0)
    scripted = np.mean([run_episode(env, SCRIPTS[name](), s)[1]["is_success"]
                        for s in range(100)])
    random = np.mean([run_episode(env, None, 1000 + s)[1]["is_success"] for s in range(100)])
    assert scripted >= 0.95, scripted
    assert random < 0.05, random


def test_reset_after_success_restores_the_task():
    drawer = make_env("Drawer")
    _, info = run_episode(drawer, DrawerScript(), seed=3)
    assert info["is_success"] and drawer.unwrapped.drawer_opening() > 0.03
    od, _ = drawer.reset()
    assert drawer.unwrapped.drawer_opening() == pytest.approx(0.0, abs=1e-9)
    assert od["observation"][3] == pytest.approx(1.378, abs=2e-3)  # handle back, drawer shut
    insert = make_env("Insert")
    od0, info = run_episode(insert, InsertScript(), seed=3)
    assert info["is_success"]
    od1, _ = insert.reset()
    assert not np.allclose(od1["desired_goal"], od0["desired_goal"])  # a new hole
    assert od1["observation"][2] > BLOCK_TOP  # the tip is back above the block


def test_insert_tip_never_starts_inside_the_block():
    env = make_env("Insert")
    for seed in range(200):
        od, _ = env.reset(seed=seed)
        assert od["observation"][2] > BLOCK_TOP + 0.05


def test_seeding_reproduces_goals():
    a, b = make_env("Insert"), make_env("Insert")
    for seed in (0, 7):
        np.testing.assert_array_equal(a.reset(seed=seed)[0]["desired_goal"],
                                      b.reset(seed=seed)[0]["desired_goal"])


@pytest.mark.parametrize("name", ["Drawer", "Insert"])
def test_rgb_array_rendering(name):
    env = make_env(name, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 5
    env.close()
