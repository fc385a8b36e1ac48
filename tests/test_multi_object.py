"""N objects, 2N subtasks: the stage check, the subtask goals and rewards, SGES's guide and
FR's per-object reset, on hand-built observations (N = 2)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from mrher.explore import choose_subtask, relay_actions
from mrher.relabel import reset_goals
from mrher.tasks import blocks_reward, objects_decomposition, single_task

GRIP, OBJ1, OBJ2 = slice(0, 3), slice(3, 6), slice(6, 9)
G1, G2 = np.array([1.3, 0.6, 0.42]), np.array([1.2, 0.9, 0.42])
GOAL = np.concatenate([G1, G2])
P1, P2 = np.array([1.0, 0.7, 0.42]), np.array([1.1, 0.8, 0.42])  # cubes away from their goals
FAR = np.array([1.0, 1.0, 0.6])  # the gripper away from both


def obs(grip, o1, o2) -> np.ndarray:
    return np.concatenate([grip, o1, o2, np.zeros(3)]).astype(np.float32)


@pytest.fixture
def dec():
    return objects_decomposition(GRIP, (OBJ1, OBJ2), threshold=0.05, stage_threshold=0.03)


def test_four_stages_and_subtasks_in_order(dec):
    assert dec.n_stages == 4 and dec.n_subtasks == 4
    assert [s.name for s in dec.subtasks] == ["reach1", "place1", "reach2", "task"]


def test_stage_check_none_placed_first_placed_all_placed(dec):
    cases = [
        (obs(FAR, P1, P2), 0),            # nothing placed, gripper away from object 1
        (obs(P1 + 0.01, P1, P2), 1),      # nothing placed, gripper at object 1
        (obs(P2, G1, P2), 3),             # object 1 placed, gripper at object 2
        (obs(FAR, G1, P2), 2),            # object 1 placed, gripper away from object 2
        (obs(FAR, G1, G2), 3),            # all placed: the last stage
        (obs(P1, P1, G2), 1),             # object 2 placed first: object 1 is still next
    ]
    o = np.stack([c[0] for c in cases])
    np.testing.assert_array_equal(dec.stage(o, np.broadcast_to(GOAL, (len(cases), 6))),
                                  [c[1] for c in cases])
    with pytest.raises(ValueError, match="desired goal"):
        dec.stage(o)


def test_subtask_goals_and_rewards(dec):
    grip = np.array([1.0, 1.0, 0.6])
    o = obs(grip, P1, P2)
    reach1, place1, reach2, task = dec.subtasks
    # reach object 1: gripper in block 1, goal block 1 = object 1 now, object 2 stays
    np.testing.assert_allclose(reach1.achieved(o), np.concatenate([grip, P2]))
    np.testing.assert_allclose(reach1.goal(o, GOAL), np.concatenate([P1, P2]))
    # place object 1: its goal, object 2 where it is now
    np.testing.assert_allclose(place1.achieved(o), np.concatenate([P1, P2]))
    np.testing.assert_allclose(place1.goal(o, GOAL), np.concatenate([G1, P2]))
    # reach object 2: object 1 held at its goal, gripper to object 2
    np.testing.assert_allclose(reach2.achieved(o), np.concatenate([P1, grip]))
    np.testing.assert_allclose(reach2.goal(o, GOAL), np.concatenate([G1, P2]))
    np.testing.assert_allclose(task.goal(o, GOAL), GOAL)
    # rewards on phi(s_{t+1}): every block must hold
    at_obj1 = obs(P1 + 0.01, P1, P2)
    assert reach1.reward(reach1.achieved(at_obj1), reach1.goal(o, GOAL)) == 0
    knocked = obs(P1 + 0.01, P1, P2 + 0.1)  # reached object 1 but pushed object 2 away
    assert reach1.reward(reach1.achieved(knocked), reach1.goal(o, GOAL)) == -1
    placed1 = obs(grip, G1, P2)
    assert place1.reward(place1.achieved(placed1), place1.goal(o, GOAL)) == 0
    assert task.reward(task.achieved(placed1), GOAL) == -1
    assert task.reward(task.achieved(obs(grip, G1, G2)), GOAL) == 0


def test_reward_is_success_every_object_within_threshold():
    r = blocks_reward(0.05, 2)
    ach = np.array([[0, 0, 0, 1, 1, 1], [0, 0, 0.06, 1, 1, 1], [0, 0, 0.04, 1, 1, 1.04]])
    np.testing.assert_array_equal(r(ach, np.array([0, 0, 0, 1, 1, 1])), [0, -1, 0])


@pytest.mark.parametrize("actor", ["subtask", "task"])
def test_sges_guide_is_the_reach_policy_of_the_current_object(dec, actor):
    rng = np.random.default_rng(0)
    n = 4000
    # in the reach stage of cube 1 (stage 0) and of cube 2 (stage 2): that cube's reach
    # policy half of the time, else its manipulate subtask (or, with actor="task", the task)
    for o, guide in ((obs(FAR, P1, P2), 0), (obs(FAR, G1, P2), 2)):
        other = guide + 1 if actor == "subtask" else 3
        picks = np.array([choose_subtask(dec, o, GOAL, 0.5, rng, actor) for _ in range(n)])
        assert set(picks) == {guide, other} and abs((picks == guide).mean() - 0.5) < 0.04
    # reached: no guide; cube 1 reached -> place1 (subtask 1), cube 2 or all placed -> task
    cases = ((obs(P1, P1, P2), 1), (obs(P2, G1, P2), 3), (obs(FAR, G1, G2), 3))
    for o, acting in cases:
        expect = acting if actor == "subtask" else 3
        assert {choose_subtask(dec, o, GOAL, 0.5, rng, actor) for _ in range(200)} == {expect}


def test_random_actions_replace_the_manipulate_subtasks_never_the_guides(dec):
    assert [dec.is_reach(j) for j in range(4)] == [True, False, True, False]
    one = objects_decomposition(GRIP, (OBJ1,), threshold=0.05)
    assert [one.is_reach(j) for j in range(2)] == [True, False]
    # no decomposition: the one subtask is the task, never a guide
    assert not single_task(OBJ1, blocks_reward(0.05, 1), 0.05).is_reach(0)


class ByIndex:
    """A stand-in agent whose action names the subtask that chose it."""

    def act_rows(self, o, g, j):
        return np.full((len(o), 4), float(j), np.float32)


def test_relay_acts_each_row_with_the_current_objects_manipulate_subtask(dec):
    rows = np.stack([obs(FAR, P1, P2), obs(P1, P1, P2), obs(FAR, G1, P2), obs(P2, G1, P2),
                     obs(FAR, G1, G2)])
    a = relay_actions(ByIndex(), dec, rows, np.tile(GOAL, (5, 1)))
    np.testing.assert_array_equal(a[:, 0], [1, 1, 3, 3, 3])
    # guided: the reach subtask of the object in its reach stage
    a = relay_actions(ByIndex(), dec, rows, np.tile(GOAL, (5, 1)), guided=True)
    np.testing.assert_array_equal(a[:, 0], [0, 1, 2, 3, 3])


def test_fr_goal_reset_acts_per_object_block():
    # two virtual steps of B = 1: object 1 moves 10 cm, object 2 moves 1 mm
    traj = np.array([[[0.0, 0, 0, 1, 1, 1]], [[0.1, 0, 0, 1.001, 1, 1]]], np.float32)
    out, reset = reset_goals(traj, 0.05)
    assert reset.shape == (1, 1, 2) and reset[0, 0].tolist() == [False, True]
    np.testing.assert_allclose(out[1, 0], [0.1, 0, 0, 1, 1, 1])  # object 2 reset to phi(s_k)
    # one object: the mask keeps its (n, B) shape
    single = traj[:, :, :3]
    assert reset_goals(single, 0.05)[1].shape == (1, 1)


def test_start_stage_is_the_last_subtask_solved_on_average():
    from mrher.explore import start_stage

    assert start_stage([[], [], [], []], 10, 0.8) == 0  # nothing tested yet
    # reach1 solved, place1 at 0.7 on average over the last 2 epochs, later ones not
    hist = [[1.0, 1.0, 0.9], [0.0, 0.6, 0.8], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert start_stage(hist, 2, 0.8) == 0
    hist[1].append(1.0)  # place1: (0.8 + 1.0) / 2 over the last 2
    assert start_stage(hist, 2, 0.8) == 1
    hist[3] = [0.9, 0.9]  # the task solved: it starts there, whatever came before
    assert start_stage(hist, 2, 0.8) == 3


def test_curriculum_acts_from_the_start_stage_or_the_next(dec):
    rng = np.random.default_rng(0)

    def picks(o, start, n=2000):
        return np.array([choose_subtask(dec, o, GOAL, 0.5, rng, "curriculum", start)
                         for _ in range(n)])

    # start 0: reach cube 1 -> reach1 or place1; cube 1 reached -> place1 or reach2
    for o, s in ((obs(FAR, P1, P2), 0), (obs(P1, P1, P2), 1), (obs(FAR, G1, P2), 2)):
        p = picks(o, 0)
        assert set(p) == {s, s + 1} and abs((p == s).mean() - 0.5) < 0.05
    # a later start stage overrides an earlier stage; the task acts alone once there
    assert set(picks(obs(FAR, P1, P2), 2)) == {2, 3}
    assert set(picks(obs(FAR, P1, P2), 3, 200)) == {3}
    assert set(picks(obs(P2, G1, P2), 0, 200)) == {3}


@pytest.mark.parametrize("rher_multi", [[], ["--explore-decay", "--random-guides",
                                               "--reach-test", "moved"],
                                        ["--learner", "td3", "--joint-update", "--layers", "2",
                                         "--polyak-every", "actor_step", "--actor-penalty", "q",
                                         "--curriculum-repeat-next"]])
def test_a_curriculum_run_logs_its_start_stage_and_resumes_bit_for_bit(tmp_path, rher_multi):
    from conftest import TINY, rows
    from mrher.cli import main

    args = [*TINY, "--algo", "rher", "--env", "Push2", "--episode-steps", "10",
            "--sges-actor", "curriculum", "--curriculum-window", "1",
            "--curriculum-threshold", "0.0", *rher_multi]
    assert main(["train", "--out", str(tmp_path / "a"), *args, "--epochs", "2"]) == 0
    assert main(["train", "--out", str(tmp_path / "b"), *args, "--epochs", "1"]) == 0
    assert main(["train", "--resume", str(tmp_path / "b"), "--epochs", "2"]) == 0

    assert rows(tmp_path / "b") == rows(tmp_path / "a")
    # threshold 0: every subtask counts as solved after epoch 1, so epoch 2 starts at the task
    assert [r["start_stage"] for r in rows(tmp_path / "a")] == ["0", "3"]


def test_reach_test_moved_counts_a_touched_object_as_reached(dec):
    # per episode: first observation, last observation
    episodes = [
        (obs(FAR, P1, P2), obs(P1, P1, P2)),                   # gripper at cube 1: reached
        (obs(FAR, P1, P2), obs(FAR, P1 + 0.02, P2)),            # cube 1 pushed 2 cm, left
        (obs(FAR, P1, P2), obs(FAR, P1 + 0.005, P2)),           # cube 1 moved 5 mm only
    ]
    first, last = (np.stack(x) for x in zip(*episodes, strict=True))
    goal = np.tile(GOAL, (len(episodes), 1))
    assert dec.test_success(0, first, last, goal).tolist() == [True, False, False]
    assert dec.test_success(0, first, last, goal, "moved").tolist() == [True, True, False]
    # reach cube 2: a touched cube 2 counts only with cube 1 placed (place1's reward 0)
    episodes = [
        (obs(FAR, P1, P2), obs(FAR, G1, P2 + 0.02)),            # cube 1 placed, cube 2 moved
        (obs(FAR, P1, P2), obs(FAR, P1, P2 + 0.02)),            # cube 2 moved, cube 1 not placed
        (obs(FAR, P1, P2), obs(P2, G1, P2)),                    # cube 1 placed, gripper at cube 2
    ]
    first, last = (np.stack(x) for x in zip(*episodes, strict=True))
    assert dec.test_success(2, first, last, goal).tolist() == [False, False, True]
    assert dec.test_success(2, first, last, goal, "moved").tolist() == [True, False, True]
    # manipulate subtasks: their own reward, whatever the rule
    assert dec.test_success(1, first, last, goal, "moved").tolist() == [True, False, True]


def test_exploration_decay_scales_noise_and_random_actions_by_the_acting_subtasks_success(dec):
    from mrher.explore import explore_action, explore_scale

    np.testing.assert_allclose(explore_scale([[], [1.0, 0.0, 0.5], [1.0], [0.2]], 2),
                               [1.0, 0.75, 0.0, 0.8])

    class Zero:
        def act(self, o, g, j):
            return np.zeros((len(o), 4), np.float32)

    rng = np.random.default_rng(0)
    o = obs(FAR, P1, P2)  # reach stage of cube 1: reach1 (a guide) or place1 acts

    def actions(scale, random_guides, n=400):
        return [explore_action(Zero(), dec, o, GOAL, rng, 0.2, 1.0, 0.5, "subtask", 0,
                               scale, random_guides) for _ in range(n)]

    # a solved acting subtask (scale 0): its own action, no noise, never random
    for a, _ in actions(np.zeros(4), True):
        np.testing.assert_array_equal(a, 0.0)
    # random rate 1: every manipulate action is random; a guide's only with random_guides
    for guides in (False, True):
        acts = actions(None, guides)
        guide = [np.abs(a).max() for a, j in acts if j == 0]
        place = [np.abs(a).max() for a, j in acts if j == 1]
        assert guide and place and min(place) > 0.0
        assert (np.mean(np.array(guide) > 0.7) > 0.5) == guides  # uniform in [-1, 1] or noise


def test_without_train_all_the_curriculum_stops_training_solved_subtasks(tmp_path):
    from conftest import TINY, rows
    from mrher.cli import main

    args = [*TINY, "--algo", "rher", "--env", "Push2", "--episode-steps", "10",
            "--sges-actor", "curriculum", "--curriculum-window", "1",
            "--curriculum-threshold", "0.0", "--no-curriculum-train-all", "--epochs", "2"]
    assert main(["train", "--out", str(tmp_path / "a"), *args]) == 0
    first, second = rows(tmp_path / "a")
    # epoch 1 starts at stage 0 and trains all four subtasks; epoch 2 starts at the task
    for sub in ("reach1", "place1", "reach2"):
        assert first[f"critic_loss_{sub}"] != "nan" and second[f"critic_loss_{sub}"] == "nan"
    assert second["start_stage"] == "3" and second["critic_loss"] != "nan"


@pytest.mark.parametrize("train_all,repeat,history,order", [
    (False, False, [[1.0], [1.0], [0.0], [0.0]], [1, 2, 3]),  # from the start stage on
    (False, True, [[1.0], [1.0], [0.0], [0.0]], [1, 2, 2, 3]),  # cube 1 solved: reach 2 twice
    (True, True, [[1.0], [1.0], [0.0], [0.0]], [0, 1, 2, 2, 3]),
    (False, True, [[1.0], [1.0], [1.0], [0.0]], [2, 3]),  # a reach subtask starts: no repeat
    (False, True, [[0.0], [0.0], [0.0], [0.0]], [0, 1, 2, 3]),  # nothing solved yet
    (False, True, [[1.0], [1.0], [1.0], [1.0]], [3]),  # the task alone
])
def test_the_trained_subtasks_follow_rhers_multi_object_learner(tmp_path, train_all, repeat,
                                                                history, order):
    from mrher.config import Config
    from mrher.train import Run

    cfg = Config(algo="rher", env="Push2", hidden=8, layers=1, batch_size=8,
                 updates_per_episode=2, episode_steps=10, sges_actor="curriculum",
                 curriculum_window=1, curriculum_train_all=train_all,
                 curriculum_repeat_next=repeat, progress=False, tensorboard=False)
    run = Run(cfg, tmp_path)
    run.success_history = history
    assert run.trained_subtasks() == order
    ep, _, _ = run.collect_episode()
    run.store(ep)
    assert run.update(defaultdict(list)) == 2 * len(order)  # one step per batch
