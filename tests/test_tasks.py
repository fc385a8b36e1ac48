import numpy as np

from mrher.config import Config
from mrher.ddpg import DDPG
from mrher.explore import choose_subtask, explore_action


def obs_with(grip, obj):
    o = np.zeros(25, np.float32)
    o[:3], o[3:6] = grip, obj
    return o


def test_stage_check_eq_4_2(hand_dec):
    far = obs_with([1.0, 0.7, 0.4], [1.1, 0.7, 0.4])  # 0.10 apart
    near = obs_with([1.0, 0.7, 0.4], [1.02, 0.7, 0.4])  # 0.02 apart
    edge = np.zeros(25)
    edge[3] = 0.03  # exactly d (float64): not yet reached
    np.testing.assert_array_equal(hand_dec.stage(np.stack([far, near])), [0, 1])
    assert hand_dec.stage(edge) == 0
    assert hand_dec.n_stages == 2 and hand_dec.n_subtasks == 2
    assert not hand_dec.reached(far) and hand_dec.reached(near)


GOAL = np.array([1.3, 0.8, 0.42], np.float32)


def test_sges_reach_policy_only_before_reaching(hand_dec):
    rng = np.random.default_rng(0)
    far = obs_with([1.0, 0.7, 0.4], [1.2, 0.7, 0.4])
    near = obs_with([1.0, 0.7, 0.4], [1.01, 0.7, 0.4])
    n = 20_000
    far_picks = np.array([choose_subtask(hand_dec, far, GOAL, 0.5, rng) for _ in range(n)])
    near_picks = np.array([choose_subtask(hand_dec, near, GOAL, 0.5, rng) for _ in range(n)])
    # the reach policy (0) acts half the time before reaching (4 sigma = 0.014) ...
    assert abs((far_picks == 0).mean() - 0.5) < 0.014
    # ... and never once reached
    assert (near_picks == 1).all()


def test_random_actions_only_replace_the_main_branch(hand_dec):
    cfg = Config(hidden=8, layers=1)
    agent = DDPG(cfg, 25, 3, 4, 2)
    agent.update_normalizers(np.zeros((2, 25)), [np.zeros((2, 3))] * 2)
    far = obs_with([1.0, 0.7, 0.4], [1.2, 0.7, 0.4])
    rng = np.random.default_rng(1)
    n, big = 4000, 0
    for _ in range(n):
        a, j = explore_action(agent, hand_dec, far, np.zeros(3), rng, noise_eps=0.0,
                              random_eps=1.0, reach_prob=0.5)
        if j == 0:  # reach branch: the deterministic reach action, never random
            np.testing.assert_allclose(a, agent.act(far[None], far[None, 3:6], 0)[0],
                                       atol=1e-6)
        else:
            big += 1
    assert abs(big / n - 0.5) < 0.035


def test_slot_encoding_zeroes_the_other_slots():
    cfg = Config(hidden=8, layers=1)
    agent = DDPG(cfg, 5, 3, 4, 2)
    rng = np.random.default_rng(0)
    agent.update_normalizers(rng.normal(size=(10, 5)),
                             [rng.normal(1.0, 0.1, (10, 3)), rng.normal(1.2, 0.1, (10, 3))])
    obs, goal = np.ones((2, 5), np.float32), np.full((2, 3), 1.1, np.float32)
    x0, x1 = agent.encode(obs, goal, 0).numpy(), agent.encode(obs, goal, 1).numpy()
    assert x0.shape == (2, 5 + 6)
    # reach: its goal in the first slot (RHER's ag slot); the task slot holds a raw zero goal,
    # normalized with the task slot's statistics; and the other way round
    np.testing.assert_allclose(x0[:, 5:8], agent.g_norms[0](goal))
    np.testing.assert_allclose(x0[:, 8:], agent.g_norms[1](np.zeros((2, 3))))
    np.testing.assert_allclose(x1[:, 5:8], agent.g_norms[0](np.zeros((2, 3))))
    np.testing.assert_allclose(x1[:, 8:], agent.g_norms[1](goal))
    # the empty slot sits far outside the goal region (clipped), so the subtasks never overlap
    assert (x0[:, 8:] == -cfg.norm_clip).all() and (x1[:, 5:8] == -cfg.norm_clip).all()
    np.testing.assert_array_equal(x0[:, :5], x1[:, :5])


def test_onehot_encoding():
    cfg = Config(hidden=8, layers=1, goal_encoding="onehot")
    agent = DDPG(cfg, 5, 3, 4, 2)
    x = agent.encode(np.zeros((1, 5), np.float32), np.zeros((1, 3), np.float32), 1).numpy()
    assert x.shape == (1, 5 + 3 + 2)
    np.testing.assert_array_equal(x[0, -2:], [0, 1])
