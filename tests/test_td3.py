"""TD3's maths on tiny networks: the smoothed, twin-minimum target, the summed critic loss,
the per-subtask actor delay, the second critic's Polyak average; a TD3 run resumes bit for
bit."""

from __future__ import annotations

import copy

import numpy as np
import torch
from test_ddpg import ACT, GOAL, OBS, batch

from mrher.config import Config
from mrher.registry import learner
from mrher.td3 import TD3


def agent(subtasks: int = 1, **over) -> TD3:
    torch.manual_seed(0)
    fields = dict(algo="her", learner="td3", hidden=8, layers=2, precision="fp32",
                  lr_critic=1e-12, lr_actor=1e-12)
    cfg = Config(**{**fields, **over}).resolved()
    return learner(cfg.learner)(cfg, OBS, GOAL, ACT, subtasks)


def test_the_target_is_the_smaller_twin_on_a_smoothed_target_action():
    ag = agent(target_noise=5.0, target_noise_clip=0.3)
    b = batch(np.random.default_rng(0))
    x2 = ag.encode(b.obs2, b.goal2, 0)
    r = torch.from_numpy(b.reward).unsqueeze(1)
    torch.manual_seed(1)
    with torch.no_grad():
        y = ag.target(x2, r).squeeze(1).numpy()
        torch.manual_seed(1)
        pi = ag.actor_target(x2)
        noise = np.clip(torch.randn_like(pi).numpy() * 5.0, -0.3, 0.3)
        a2 = torch.from_numpy(np.clip(pi.numpy() + noise, -1.0, 1.0))
        q1 = ag.critic_target(x2, a2).squeeze(1).numpy()
        q2 = ag.critic2_target(x2, a2).squeeze(1).numpy()
    assert not np.allclose(q1, q2)  # two critics, initialised apart
    expect = np.clip(b.reward + ag.cfg.gamma * np.minimum(q1, q2), -1 / (1 - ag.cfg.gamma), 0)
    np.testing.assert_allclose(y, expect, rtol=1e-6, atol=1e-6)


def test_the_critic_loss_sums_both_critics_errors():
    ag = agent(target_noise=0.0)
    b = batch(np.random.default_rng(1))
    x, x2, a, r = ag.inputs(b, 0)
    with torch.no_grad():
        y = ag.target(x2, r)
        expect = sum(float(((c(x, a) - y) ** 2).mean()) for c in (ag.critic, ag.critic2))
    loss, mean_q = ag.critic_step(x, a, y)
    np.testing.assert_allclose(loss, expect, rtol=1e-5)
    with torch.no_grad():
        np.testing.assert_allclose(mean_q, float(ag.critic(x, a).mean()), rtol=1e-4)


def test_the_actor_steps_every_policy_delay_updates_of_each_subtask():
    ag = agent(subtasks=2, policy_delay=2, lr_actor=1e-2, lr_critic=1e-2)
    rng = np.random.default_rng(2)
    changed = []
    for j in (0, 1, 0, 1, 0, 1):  # the subtasks in turn, as Run.update does
        before = [p.clone() for p in ag.actor.parameters()]
        info = ag.update(batch(rng), j)
        moved = any(not torch.equal(p, q) for p, q in zip(before, ag.actor.parameters(),
                                                          strict=True))
        assert moved == ("actor_loss" in info)
        changed.append(moved)
    # each subtask's 2nd update steps the actor: one shared count would skip subtask 0
    assert changed == [False, False, True, True, False, False]
    assert ag.steps == [3, 3]


def test_with_polyak_every_actor_step_the_targets_move_on_the_delayed_steps_only():
    """RHER's multi-object TD3: Polyak after every actor step, so every policy_delay-th
    update, and over both critics as well as the actor."""
    ag = agent(policy_delay=2, polyak=0.9, polyak_every="actor_step")
    with torch.no_grad():  # online and target apart, so that an average shows
        for p in ag.critic2.parameters():
            p.add_(1.0)
    rng = np.random.default_rng(3)
    moved = []
    for _ in range(4):
        before = [p.clone() for p in ag.critic2_target.parameters()]
        info = ag.update(batch(rng), 0)
        now = list(ag.critic2_target.parameters())
        moved.append(any(not torch.equal(p, q) for p, q in zip(before, now, strict=True)))
        assert moved[-1] == ("actor_loss" in info)
    assert moved == [False, True, False, True]


def test_polyak_averages_the_second_critic_and_checkpoints_keep_it():
    ag = agent()
    with torch.no_grad():
        for p in ag.critic2.parameters():
            p.add_(1.0)
    before = [p.clone() for p in ag.critic2_target.parameters()]
    ag.update_targets()
    tau = ag.cfg.polyak
    for old, new, online in zip(before, ag.critic2_target.parameters(),
                                ag.critic2.parameters(), strict=True):
        torch.testing.assert_close(new, tau * old + (1 - tau) * online)
    ag.steps = [5]
    other = agent()
    other.load_state_dict(copy.deepcopy(ag.state_dict()))
    assert other.steps == [5]
    for p, q in zip(ag.critic2_target.parameters(), other.critic2_target.parameters(),
                    strict=True):
        assert torch.equal(p, q)


def test_a_td3_run_resumes_bit_for_bit(tmp_path):
    from conftest import TINY, rows
    from mrher.cli import main

    args = [*TINY, "--algo", "rher", "--learner", "td3"]
    assert main(["train", "--out", str(tmp_path / "a"), *args, "--epochs", "2"]) == 0
    assert main(["train", "--out", str(tmp_path / "b"), *args, "--epochs", "1"]) == 0
    assert main(["train", "--resume", str(tmp_path / "b"), "--epochs", "2"]) == 0
    assert rows(tmp_path / "b") == rows(tmp_path / "a")
    assert all(r["actor_loss"] != "nan" for r in rows(tmp_path / "a"))
