"""The joint learning step (`joint_update`, RHER's multi-object learner): one step on the
concatenation of several subtasks' batches, each encoded for its own subtask."""

from __future__ import annotations

import numpy as np
import torch
from test_ddpg import ACT, GOAL, OBS, batch

from conftest import TINY, rows
from mrher.config import Config
from mrher.registry import learner


def agent(learner_name: str = "ddpg"):
    torch.manual_seed(0)
    cfg = Config(algo="rher", learner=learner_name, hidden=8, layers=2,
                 precision="fp32").resolved()
    return learner(cfg.learner)(cfg, OBS, GOAL, ACT, 2)


def critic_grads(ag) -> list[torch.Tensor]:
    return [p.grad.clone() for p in ag.critic.parameters()]


def test_a_joint_step_averages_the_subtasks_critic_gradients():
    ag = agent()
    rng = np.random.default_rng(0)
    reach, task = batch(rng), batch(rng)
    alone = []
    for b, j in ((reach, 0), (task, 1)):
        one = agent()  # the same initial networks
        one.update(b, j)
        alone.append(critic_grads(one))
    info = ag.update_joint([(reach, 0), (task, 1)])
    # equal halves of one mean squared error: the mean of the two subtasks' gradients
    for g, g0, g1 in zip(critic_grads(ag), *alone, strict=True):
        torch.testing.assert_close(g, (g0 + g1) / 2, rtol=1e-5, atol=1e-7)
    assert set(info) == {"critic_loss", "actor_loss", "mean_q"}


def test_a_joint_step_of_one_batch_is_that_subtasks_update():
    ag = agent()
    b = batch(np.random.default_rng(1))
    alone = agent()
    assert ag.update_joint([(b, 1)]) == alone.update(b, 1)
    for p, q in zip(ag.actor.parameters(), alone.actor.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=0)


def test_td3_counts_a_joint_step_as_one_step_of_the_last_subtask():
    ag = agent("td3")
    rng = np.random.default_rng(2)
    pair = [(batch(rng), 0), (batch(rng), 1)]
    infos = [ag.update_joint(pair) for _ in range(4)]
    assert ag.steps == [0, 4]
    assert ["actor_loss" in i for i in infos] == [False, True, False, True]  # policy_delay 2


def test_a_joint_run_makes_one_step_per_iteration_and_logs_it_as_the_task(tmp_path):
    from mrher.cli import main

    args = [*TINY, "--algo", "rher", "--env", "Push2", "--episode-steps", "10", "--epochs", "1",
            "--joint-update"]
    assert main(["train", "--out", str(tmp_path / "a"), *args]) == 0
    (row,) = rows(tmp_path / "a")
    assert row["critic_loss"] != "nan" and "critic_loss_reach1" not in row
    assert row["relabel_pos_frac_reach1"] != "nan"  # each subtask's batch is still its own
    # the same seed gives the same run
    assert main(["train", "--out", str(tmp_path / "b"), *args]) == 0
    assert rows(tmp_path / "b") == [row]
