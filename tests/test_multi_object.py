"""N objects, 2N subtasks: the stage check, the subtask goals and rewards, SGES's guide and
FR's per-object reset, on hand-built observations (N = 2)."""

from __future__ import annotations

import numpy as np
import pytest

from mrher.explore import choose_subtask
from mrher.relabel import reset_goals
from mrher.tasks import blocks_reward, objects_decomposition

GRIP, OBJ1, OBJ2 = slice(0, 3), slice(3, 6), slice(6, 9)
G1, G2 = np.array([1.3, 0.6, 0.42]), np.array([1.2, 0.9, 0.42])
GOAL = np.concatenate([G1, G2])


def obs(grip, o1, o2) -> np.ndarray:
    return np.concatenate([grip, o1, o2, np.zeros(3)]).astype(np.float32)


@pytest.fixture
def dec():
    return objects_decomposition(GRIP, (OBJ1, OBJ2), threshold=0.05, stage_threshold=0.03)


def test_four_stages_and_subtasks_in_order(dec):
    assert dec.n_stages == 4 and dec.n_subtasks == 4
    assert [s.name for s in dec.subtasks] == ["reach1", "place1", "reach2", "task"]


def test_stage_check_none_placed_first_placed_all_placed(dec):
    p1, p2 = np.array([1.0, 0.7, 0.42]), np.array([1.1, 0.8, 0.42])
    far = np.array([1.0, 1.0, 0.6])
    cases = [
        (obs(far, p1, p2), 0),            # nothing placed, gripper away from object 1
        (obs(p1 + 0.01, p1, p2), 1),      # nothing placed, gripper at object 1
        (obs(p2, G1, p2), 3),             # object 1 placed, gripper at object 2
        (obs(far, G1, p2), 2),            # object 1 placed, gripper away from object 2
        (obs(far, G1, G2), 3),            # all placed: the last stage
        (obs(p1, p1, G2), 1),             # object 2 placed first: object 1 is still next
    ]
    o = np.stack([c[0] for c in cases])
    np.testing.assert_array_equal(dec.stage(o, np.broadcast_to(GOAL, (len(cases), 6))),
                                  [c[1] for c in cases])
    with pytest.raises(ValueError, match="desired goal"):
        dec.stage(o)


def test_subtask_goals_and_rewards(dec):
    p1, p2 = np.array([1.0, 0.7, 0.42]), np.array([1.1, 0.8, 0.42])
    grip = np.array([1.0, 1.0, 0.6])
    o = obs(grip, p1, p2)
    reach1, place1, reach2, task = dec.subtasks
    # reach object 1: gripper in block 1, goal block 1 = object 1 now, object 2 stays
    np.testing.assert_allclose(reach1.achieved(o), np.concatenate([grip, p2]))
    np.testing.assert_allclose(reach1.goal(o, GOAL), np.concatenate([p1, p2]))
    # place object 1: its goal, object 2 where it is now
    np.testing.assert_allclose(place1.achieved(o), np.concatenate([p1, p2]))
    np.testing.assert_allclose(place1.goal(o, GOAL), np.concatenate([G1, p2]))
    # reach object 2: object 1 held at its goal, gripper to object 2
    np.testing.assert_allclose(reach2.achieved(o), np.concatenate([p1, grip]))
    np.testing.assert_allclose(reach2.goal(o, GOAL), np.concatenate([G1, p2]))
    np.testing.assert_allclose(task.goal(o, GOAL), GOAL)
    # rewards on phi(s_{t+1}): every block must hold
    at_obj1 = obs(p1 + 0.01, p1, p2)
    assert reach1.reward(reach1.achieved(at_obj1), reach1.goal(o, GOAL)) == 0
    knocked = obs(p1 + 0.01, p1, p2 + 0.1)  # reached object 1 but pushed object 2 away
    assert reach1.reward(reach1.achieved(knocked), reach1.goal(o, GOAL)) == -1
    placed1 = obs(grip, G1, p2)
    assert place1.reward(place1.achieved(placed1), place1.goal(o, GOAL)) == 0
    assert task.reward(task.achieved(placed1), GOAL) == -1
    assert task.reward(task.achieved(obs(grip, G1, G2)), GOAL) == 0


def test_reward_is_success_every_object_within_threshold():
    r = blocks_reward(0.05, 2)
    ach = np.array([[0, 0, 0, 1, 1, 1], [0, 0, 0.06, 1, 1, 1], [0, 0, 0.04, 1, 1, 1.04]])
    np.testing.assert_array_equal(r(ach, np.array([0, 0, 0, 1, 1, 1])), [0, -1, 0])


def test_sges_guide_is_the_reach_policy_of_the_current_object(dec):
    rng = np.random.default_rng(0)
    p1, p2 = np.array([1.0, 0.7, 0.42]), np.array([1.1, 0.8, 0.42])
    far = np.array([1.0, 1.0, 0.6])
    n = 4000
    for o, guide in ((obs(far, p1, p2), 0), (obs(far, G1, p2), 2)):
        picks = np.array([choose_subtask(dec, o, GOAL, 0.5, rng) for _ in range(n)])
        assert set(picks) == {guide, 3} and abs((picks == guide).mean() - 0.5) < 0.04
    for o in (obs(p1, p1, p2), obs(p2, G1, p2), obs(far, G1, G2)):  # reached: the task's
        assert {choose_subtask(dec, o, GOAL, 0.5, rng) for _ in range(200)} == {3}


def test_fr_goal_reset_acts_per_object_block():
    # two virtual steps of B = 1: object 1 moves 10 cm, object 2 moves 1 mm
    traj = np.array([[[0.0, 0, 0, 1, 1, 1]], [[0.1, 0, 0, 1.001, 1, 1]]], np.float32)
    out, reset = reset_goals(traj, 0.05)
    assert reset.shape == (1, 1, 2) and reset[0, 0].tolist() == [False, True]
    np.testing.assert_allclose(out[1, 0], [0.1, 0, 0, 1, 1, 1])  # object 2 reset to phi(s_k)
    # one object: the mask keeps its (n, B) shape
    single = traj[:, :, :3]
    assert reset_goals(single, 0.05)[1].shape == (1, 1)
