import numpy as np
import pytest

from conftest import hand_episode
from mrher.buffer import EpisodeBuffer


def test_transition_indexing_at_episode_boundaries(hand_buffer):
    T = hand_buffer.T
    for e in range(hand_buffer.size):
        # the last transition of an episode pairs s_{T-1} with its own final s_T
        assert hand_buffer.obs[e, T - 1, 0] == T - 1
        assert hand_buffer.obs[e, T, 0] == T
        assert hand_buffer.obs[e, T, 1] == e  # never the next episode's first state
        assert hand_buffer.ag[e, T, 0] == 10 * T


def test_sampling_ranges():
    buf = EpisodeBuffer(capacity=40, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    for e in range(2):
        ep = hand_episode(10, e)
        buf.store(ep["obs"], ep["ag"], ep["g"], ep["actions"])
    ep, t = buf.sample_index(np.random.default_rng(0), 10_000)
    assert set(ep) == {0, 1}  # only filled slots
    assert t.min() == 0 and t.max() == 9


def test_fifo_wraparound():
    buf = EpisodeBuffer(capacity=30, T=10, obs_dim=6, goal_dim=3, act_dim=4)  # 3 episodes
    for e in range(5):
        ep = hand_episode(10, e)
        buf.store(ep["obs"], ep["ag"], ep["g"], ep["actions"])
    assert buf.size == 3 and buf.n_stored == 5
    # episodes 3 and 4 overwrote the oldest slots 0 and 1; slot 2 still holds episode 2
    np.testing.assert_array_equal(buf.obs[:, 0, 1], [3, 4, 2])


def test_empty_buffer_error():
    buf = EpisodeBuffer(capacity=30, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    with pytest.raises(RuntimeError, match="empty replay buffer"):
        buf.sample_index(np.random.default_rng(0), 4)
