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


def test_sampling_ranges():
    buf = EpisodeBuffer(capacity=40, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    for e in range(2):
        ep = hand_episode(10, e)
        buf.store(ep["obs"], ep["g"], ep["actions"])
    ep, t = buf.sample_index(np.random.default_rng(0), 10_000)
    assert set(ep) == {0, 1}  # only filled slots
    assert t.min() == 0 and t.max() == 9


def test_fifo_wraparound():
    buf = EpisodeBuffer(capacity=30, T=10, obs_dim=6, goal_dim=3, act_dim=4)  # 3 episodes
    for e in range(5):
        ep = hand_episode(10, e)
        buf.store(ep["obs"], ep["g"], ep["actions"])
    assert buf.size == 3 and buf.n_stored == 5
    # episodes 3 and 4 overwrote the oldest slots 0 and 1; slot 2 still holds episode 2
    np.testing.assert_array_equal(buf.obs[:, 0, 1], [3, 4, 2])


def test_empty_buffer_error():
    buf = EpisodeBuffer(capacity=30, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    with pytest.raises(RuntimeError, match="empty replay buffer"):
        buf.sample_index(np.random.default_rng(0), 4)


def test_checkpoint_state_is_lossless_and_smaller(hand_buffer):
    rng = np.random.default_rng(0)
    hand_buffer.obs[:] += rng.normal(size=hand_buffer.obs.shape).astype(np.float32)
    state = hand_buffer.state_dict()
    other = EpisodeBuffer(capacity=50, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    other.load_state_dict(state)
    for k in ("obs", "g", "actions"):
        np.testing.assert_array_equal(getattr(other, k), getattr(hand_buffer, k))
    assert other.n_stored == hand_buffer.n_stored
    raw = sum(getattr(hand_buffer, k).nbytes for k in ("obs", "g", "actions"))
    assert sum(c[k].numel() for c in state["chunks"] for k in ("obs", "g", "actions")) < raw


def _store(buf: EpisodeBuffer, episodes: range) -> None:
    for e in episodes:
        ep = hand_episode(buf.T, e)
        buf.store(ep["obs"], ep["g"], ep["actions"])


def test_only_the_chunks_stored_into_are_packed_again():
    buf = EpisodeBuffer(capacity=60, T=10, obs_dim=6, goal_dim=3, act_dim=4, chunk_episodes=2)
    _store(buf, range(3))  # chunks [0, 1] and [2]
    first = buf.state_dict()["chunks"]
    assert [c["episodes"] for c in first] == [2, 1]
    _store(buf, range(3, 4))  # fills the second chunk; the first is untouched
    second = buf.state_dict()["chunks"]
    assert second[0] is first[0] and second[1]["digest"] != first[1]["digest"]
    _store(buf, range(4, 8))  # the buffer (6 episodes) wraps: slots 0 and 1 are overwritten
    third = buf.state_dict()["chunks"]
    assert third[0]["digest"] != first[0]["digest"] and len(third) == 3
    other = EpisodeBuffer(capacity=60, T=10, obs_dim=6, goal_dim=3, act_dim=4, chunk_episodes=2)
    other.load_state_dict(buf.state_dict())
    np.testing.assert_array_equal(other.obs, buf.obs)
    assert other.state_dict()["chunks"][2] is third[2]  # loaded chunks are reused as packed


def test_a_chunked_state_of_another_chunk_size_is_refused(hand_buffer):
    other = EpisodeBuffer(capacity=50, T=10, obs_dim=6, goal_dim=3, act_dim=4, chunk_episodes=2)
    with pytest.raises(ValueError, match="chunks of 1000 episodes, expected 2"):
        other.load_state_dict(hand_buffer.state_dict())


def test_a_second_format_buffer_state_still_loads(hand_buffer):
    from mrher.buffer import _pack

    old = {k: _pack(getattr(hand_buffer, k)[:5]) for k in ("obs", "g", "actions")}
    other = EpisodeBuffer(capacity=50, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    other.load_state_dict({**old, "n_stored": 5, "episodes": 5})
    np.testing.assert_array_equal(other.obs, hand_buffer.obs)


def test_a_first_format_buffer_state_still_loads(hand_buffer):
    import torch

    old = {k: torch.from_numpy(getattr(hand_buffer, k)[:5].copy()) for k in ("obs", "g",
                                                                          "actions")}
    old["ag"] = old["obs"][:, :, 3:6].clone()
    old["n_stored"] = 5
    other = EpisodeBuffer(capacity=50, T=10, obs_dim=6, goal_dim=3, act_dim=4)
    other.load_state_dict(old)
    np.testing.assert_array_equal(other.obs, hand_buffer.obs)
