import numpy as np

from mrher.envs import decomposition_for, make_env
from mrher.relabel import (
    Foresight,
    Future,
    ModelBased,
    future_index,
    reset_goals,
    sample_batch,
    virtual_goals,
)


def test_future_index_range():
    rng = np.random.default_rng(0)
    T = 50
    t = rng.integers(0, T, 100_000)
    k = future_index(t, T, rng)
    assert (k >= t + 1).all() and (k <= T).all()
    # uniform over [t+1, T]: at t = T-1 only k = T is possible, at t = 0 every k is reached
    assert set(k[t == 0]) == set(range(1, T + 1))
    assert set(k[t == T - 1]) == {T}


def test_future_relabel_on_hand_episode(hand_buffer, hand_dec):
    rng = np.random.default_rng(1)
    j = 1  # the main task: achieved goal = object position = (10k, 10e, 10)
    ep, t = hand_buffer.sample_index(rng, 4000)
    b = sample_batch(hand_buffer, hand_dec, j, Future(hand_dec), 0.8, rng, ep, t)
    # the relabel ratio holds (binomial, 4000 draws: 4 sigma is 0.025)
    assert abs(b.relabeled.mean() - 0.8) < 0.025
    # new goals come from the same episode (second coordinate) at a later step k in [t+1, T]
    g = b.goal[b.relabeled]
    e, tt = ep[b.relabeled], t[b.relabeled]
    np.testing.assert_array_equal(g[:, 1], 10 * e)
    k = g[:, 0] / 10
    assert (k >= tt + 1).all() and (k <= hand_buffer.T).all()
    # the target networks see the same relabeled goal
    np.testing.assert_array_equal(b.goal2[b.relabeled], g)
    # untouched transitions keep the episode's goal
    np.testing.assert_array_equal(b.goal[~b.relabeled], -1)
    # rewards: 0 exactly when the next achieved goal (object at t+1) equals the goal
    hit = (k == tt + 1)
    np.testing.assert_array_equal(b.reward[b.relabeled] == 0, hit)
    assert (b.reward[~b.relabeled] == -1).all()
    # the goals that are exactly phi(s_{t+1}) are marked (terminal_at_goal's episode ends)
    np.testing.assert_array_equal(b.at_goal[b.relabeled], hit)
    assert not b.at_goal[~b.relabeled].any()


def test_reach_reward_uses_next_gripper_position(hand_buffer, hand_dec):
    rng = np.random.default_rng(2)
    ep, t = hand_buffer.sample_index(rng, 2000)
    b = sample_batch(hand_buffer, hand_dec, 0, Future(hand_dec), 1.0, rng, ep, t)
    # reach goals are future gripper positions (t', e, 0) of the same episode
    np.testing.assert_array_equal(b.goal[:, 1], ep)
    np.testing.assert_array_equal(b.goal[:, 2], 0)
    # reward 0 iff the goal is the gripper position at t+1 (not at t)
    np.testing.assert_array_equal(b.reward == 0, b.goal[:, 0] == t + 1)
    # without relabeling the reach goal is the object at t, and at t+1 for the target nets
    b0 = sample_batch(hand_buffer, hand_dec, 0, None, 0.0, rng, ep, t)
    np.testing.assert_array_equal(b0.goal[:, 0], 10 * t)
    np.testing.assert_array_equal(b0.goal2[:, 0], 10 * (t + 1))


def test_fetch_rewards_match_compute_reward():
    env = make_env("FetchPush")
    env.reset(seed=0)
    dec = decomposition_for("FetchPush", env, decompose=True, d=0.03)
    rng = np.random.default_rng(0)
    ag, g = rng.uniform(0, 0.1, (500, 3)), rng.uniform(0, 0.1, (500, 3))
    np.testing.assert_array_equal(dec.subtasks[-1].reward(ag, g),
                                  env.unwrapped.compute_reward(ag, g, None))
    # phi of the main task reads the object position, which is the env's achieved goal
    od, *_ = env.step(env.action_space.sample())
    np.testing.assert_array_equal(dec.subtasks[-1].achieved(od["observation"]),
                                  od["achieved_goal"])


def test_goal_reset_rule():
    # one virtual trajectory per column: (n+1, B, 3); threshold 0.05
    start = np.zeros(3)
    big, small = np.array([0.1, 0, 0]), np.array([0.01, 0, 0])
    traj_a = np.stack([start, start + big, start + 2 * big, start + 3 * big])  # all far steps
    traj_b = np.stack([start, start + small, start + 2 * small, start + 3 * small])  # all tiny
    traj_c = np.stack([start, start + big, start + big + small, start + 2 * big + small])
    goals = np.stack([traj_a, traj_b, traj_c], axis=1)
    out, reset = reset_goals(goals, 0.05)
    np.testing.assert_array_equal(out[:, 0], traj_a)  # kept
    np.testing.assert_array_equal(out[:, 1], np.repeat(start[None], 4, 0))  # reset to phi(s_k)
    np.testing.assert_array_equal(out[:, 2], np.stack([start, start + big, start,
                                                       start + 2 * big + small]))
    np.testing.assert_array_equal(reset, [[0, 1, 0], [0, 1, 1], [0, 1, 0]])


class ExactModel:
    """The episode's own next state: s' = the real successor, found by its step coordinate."""

    def __init__(self, buf):
        self.buf = buf

    def __call__(self, obs, actions):
        e = obs[:, 1].astype(int)
        k = np.minimum(obs[:, 0].astype(int) + 1, self.buf.T)
        return self.buf.obs[e, k]


def zero_policy(obs, goal, j, target):
    return np.zeros((len(obs), 4), np.float32)


def test_foresight_start_after_t_and_goals_on_real_trajectory(hand_buffer, hand_dec):
    rng = np.random.default_rng(3)
    model = ExactModel(hand_buffer)
    fr = Foresight(hand_dec, zero_policy, model, steps=3, noise=0.0)
    ep, t = hand_buffer.sample_index(rng, 3000)
    goals, stats = fr(hand_buffer, ep, t, hand_buffer.g[ep, t], 1, rng)
    # every virtual goal is an object position of the same episode's real trajectory, at a step
    # after t and inside the episode (the start k is in [t+1, T]; the rollout clamps at T)
    np.testing.assert_array_equal(goals[:, 1], 10 * ep)
    k = goals[:, 0] / 10
    assert (k >= t + 1).all() and (k <= hand_buffer.T).all()
    assert np.allclose(k, np.round(k))
    # object steps of 10 exceed the threshold: nothing was reset, goals go up to 3 steps ahead
    assert stats["fr_reset_frac"] < 1.0
    assert (k > t + 1).mean() > 0.5


def test_foresight_reset_threshold_override(hand_buffer, hand_dec):
    ep, t = hand_buffer.sample_index(np.random.default_rng(5), 2000)

    def relabel(threshold):
        fr = Foresight(hand_dec, zero_policy, ExactModel(hand_buffer), steps=3, noise=0.0,
                       reset_threshold=threshold)
        return fr(hand_buffer, ep, t, hand_buffer.g[ep, t], 1, np.random.default_rng(6))

    # a threshold above every object step resets every virtual goal to phi(s_k): HER future
    goals, stats = relabel(100.0)
    assert stats["fr_reset_frac"] == 1.0
    k = future_index(t, hand_buffer.T, np.random.default_rng(6))  # the same draw of s_k
    np.testing.assert_array_equal(goals[:, 0], 10 * k)
    # a negative threshold never resets, not even where the rollout stands still at T
    goals, stats = relabel(-1.0)
    assert stats["fr_reset_frac"] == 0.0
    assert (goals[:, 0] / 10 > k).mean() > 0.5


def test_virtual_goals_roll_each_row_to_its_chosen_state(hand_buffer, hand_dec):
    rng = np.random.default_rng(7)
    ep, t = hand_buffer.sample_index(rng, 400)
    start = hand_buffer.obs[ep, t]
    pick = rng.integers(0, 4, size=400)
    traj = virtual_goals(start, hand_buffer.g[ep, t], 1, pick, hand_dec.subtasks[1].achieved,
                         zero_policy, ExactModel(hand_buffer), 0.0, rng, use_target=False)
    assert traj.shape == (4, 400, 3)
    steps = np.arange(4)[:, None]
    # phi of the real successors up to each row's pick (the exact model clamps at T) ...
    real = 10 * np.minimum(t[None] + steps, hand_buffer.T)
    np.testing.assert_array_equal(traj[:, :, 0][steps <= pick], real[steps <= pick])
    # ... and nothing rolled past it
    assert np.isnan(traj[:, :, 0][steps > pick]).all()


def test_mbr_starts_at_next_state(hand_buffer, hand_dec):
    rng = np.random.default_rng(4)
    seen = {}

    def recording_policy(obs, goal, j, target):
        seen.setdefault("first", (obs.copy(), goal[:, 0].astype(int)))
        seen["target"] = target
        return zero_policy(obs, goal, j, target)

    mbr = ModelBased(hand_dec, recording_policy, ExactModel(hand_buffer), steps=5, noise=0.0)
    ep, t = hand_buffer.sample_index(rng, 600)
    row_ids = np.repeat(np.arange(600, dtype=np.float32)[:, None], 3, 1)  # goal = row number
    goals, _ = mbr(hand_buffer, ep, t, row_ids, 1, rng)
    # the first model step starts, for every row that is rolled at all, at its s_{t+1}
    first, rows = seen["first"]
    np.testing.assert_array_equal(first, hand_buffer.obs[ep[rows], t[rows] + 1])
    assert 0.75 < len(rows) / 600 < 0.92  # the 5 of 6 rows whose chosen state is past s_{t+1}
    assert seen["target"] is True  # MHER rolls out with the target policy
    k = goals[:, 0] / 10
    assert (k >= t + 1).all() and (k <= np.minimum(t + 6, hand_buffer.T)).all()


def test_foresight_relabel_ratio(hand_buffer, hand_dec):
    rng = np.random.default_rng(5)
    fr = Foresight(hand_dec, zero_policy, ExactModel(hand_buffer), steps=3, noise=0.2)
    ep, t = hand_buffer.sample_index(rng, 4000)
    b = sample_batch(hand_buffer, hand_dec, 1, fr, 0.8, rng, ep, t)
    assert abs(b.relabeled.mean() - 0.8) < 0.025
    assert (b.goal[~b.relabeled] == -1).all()
