"""The learner's maths on tiny networks: the target and its clamp, the action L2 term (and
RHER's multi-object Q penalty), the GCSL mask, Polyak averaging and when it happens."""

from __future__ import annotations

import copy
from collections import defaultdict

import numpy as np
import pytest
import torch

from mrher.buffer import Batch
from mrher.config import Config
from mrher.ddpg import DDPG

OBS, GOAL, ACT, B = 5, 3, 2, 16


def agent(**over) -> DDPG:
    torch.manual_seed(0)
    cfg = Config(algo="her", hidden=8, layers=2, precision="fp32", lr_critic=1e-12,
                 lr_actor=1e-12, **over).resolved()
    return DDPG(cfg, OBS, GOAL, ACT, n_subtasks=1)


def batch(rng, relabeled=None) -> Batch:
    f = np.float32
    return Batch(obs=rng.normal(size=(B, OBS)).astype(f),
                 actions=rng.uniform(-1, 1, (B, ACT)).astype(f),
                 obs2=rng.normal(size=(B, OBS)).astype(f),
                 goal=rng.normal(size=(B, GOAL)).astype(f),
                 goal2=rng.normal(size=(B, GOAL)).astype(f),
                 reward=-(rng.random(B) < 0.5).astype(f),
                 relabeled=np.zeros(B, bool) if relabeled is None else relabeled)


def expected_losses(ag: DDPG, b: Batch, gcsl_alpha: float = 0.0,
                    norm: str = "relabeled") -> tuple[float, float]:
    """Critic and actor losses written out from the paper's / baselines' formulas, on the
    networks as they are before the update (the learning rates are ~0, so the actor loss
    after the critic step is the same to 1e-6)."""
    cfg = ag.cfg
    with torch.no_grad():
        x, x2 = ag.encode(b.obs, b.goal, 0), ag.encode(b.obs2, b.goal2, 0)
        q2 = ag.critic_target(x2, ag.actor_target(x2)).squeeze(1).numpy()
        y = np.clip(b.reward + cfg.gamma * q2, -1 / (1 - cfg.gamma), 0.0)
        q = ag.critic(x, torch.from_numpy(b.actions)).squeeze(1).numpy()
        pi = ag.actor(x)
        qpi = ag.critic(x, pi).squeeze(1).numpy()
    pi = pi.numpy()
    actor = -qpi.mean() + cfg.action_l2 * (pi ** 2).mean()
    m = b.relabeled
    if gcsl_alpha > 0 and m.any() and norm == "relabeled":
        actor += gcsl_alpha * ((pi[m] - b.actions[m]) ** 2).sum(1).mean()
    elif gcsl_alpha > 0 and m.any():  # MHER: mean over action dims and the whole batch
        actor += gcsl_alpha * (((pi - b.actions) ** 2).mean(1) * m).mean()
    return float(((q - y) ** 2).mean()), float(actor)


def test_critic_and_actor_losses_follow_the_formulas():
    ag, rng = agent(), np.random.default_rng(0)
    b = batch(rng)
    want = expected_losses(ag, b)
    got = ag.update(b, 0)
    assert got["critic_loss"] == pytest.approx(want[0], rel=1e-5)
    assert got["actor_loss"] == pytest.approx(want[1], rel=1e-5)


@pytest.mark.parametrize("bias,bound", [(1e3, 0.0), (-1e4, -1 / (1 - 0.98))])
def test_the_target_is_clamped_to_the_return_range(bias, bound):
    """A target critic far above 0 (or below -1/(1-gamma)) gives targets at the bound."""
    ag, rng = agent(), np.random.default_rng(1)
    with torch.no_grad():
        ag.critic_target.net[-1].bias.fill_(bias)
    b = batch(rng)
    with torch.no_grad():
        q = ag.critic(ag.encode(b.obs, b.goal, 0), torch.from_numpy(b.actions)).squeeze(1)
    want = float(((q.numpy() - bound) ** 2).mean())
    assert ag.update(b, 0)["critic_loss"] == pytest.approx(want, rel=1e-5)


def test_action_l2_adds_the_mean_squared_action():
    rng = np.random.default_rng(2)
    b = batch(rng)
    with_l2, without = agent(action_l2=1.0), agent(action_l2=0.0)
    with torch.no_grad():
        pi = with_l2.actor(with_l2.encode(b.obs, b.goal, 0)).numpy()
    diff = with_l2.update(b, 0)["actor_loss"] - without.update(b, 0)["actor_loss"]
    assert diff == pytest.approx(float((pi ** 2).mean()), rel=1e-4)


def test_the_q_penalty_adds_the_mean_squared_q_of_the_policy():
    """`actor_penalty=q` (RHER's multi-object TD3): -Q(s, pi(s)) + l2 * Q(s, pi(s))^2."""
    rng = np.random.default_rng(2)
    b = batch(rng)
    ag = agent(action_l2=0.5, actor_penalty="q")
    with torch.no_grad():
        x = ag.encode(b.obs, b.goal, 0)
        qpi = ag.critic(x, ag.actor(x)).squeeze(1).numpy()
    want = float(-qpi.mean() + 0.5 * (qpi ** 2).mean())
    assert ag.update(b, 0)["actor_loss"] == pytest.approx(want, rel=1e-5)
    assert agent(action_l2=0.5).update(b, 0)["actor_loss"] != pytest.approx(want, rel=1e-3)


def test_gcsl_term_counts_only_relabeled_rows():
    rng = np.random.default_rng(3)
    mask = np.arange(B) % 4 == 0
    b = batch(rng, relabeled=mask)
    ag = agent(gcsl_alpha=3.0, gcsl_norm="relabeled")
    want = expected_losses(ag, b, gcsl_alpha=3.0)[1]
    assert ag.update(b, 0)["actor_loss"] == pytest.approx(want, rel=1e-5)
    # only relabeled rows' actions enter the actor loss (its other terms do not read actions)
    b2 = copy.deepcopy(b)
    b2.actions[~mask] = 0.0
    assert agent(gcsl_alpha=3.0, gcsl_norm="relabeled").update(b2, 0)["actor_loss"] == \
        pytest.approx(want, rel=1e-5)
    b3 = copy.deepcopy(b)
    b3.actions[mask] = 0.0
    assert agent(gcsl_alpha=3.0, gcsl_norm="relabeled").update(b3, 0)["actor_loss"] != \
        pytest.approx(want, rel=1e-3)


def test_gcsl_at_mhers_scale_is_the_masked_mean_over_dims_and_batch():
    """On a hand-made batch: pi - a is known, so the term is a number. MHER's normalisation
    is 1/(act_dim * ratio) of the relabeled-rows one: 1/(2 * 0.25) here."""
    rng = np.random.default_rng(4)
    mask = np.arange(B) % 4 == 0  # a quarter relabeled
    b = batch(rng, relabeled=mask)
    terms = {}
    for norm in ("mher", "relabeled"):
        with_term = agent(gcsl_alpha=3.0, gcsl_norm=norm).update(b, 0)["actor_loss"]
        without = agent(gcsl_alpha=0.0).update(b, 0)["actor_loss"]
        terms[norm] = with_term - without
    ag = agent()
    with torch.no_grad():
        pi = ag.actor(ag.encode(b.obs, b.goal, 0)).numpy()
    sq = (pi - b.actions) ** 2
    assert terms["mher"] == pytest.approx(3.0 * (sq.mean(1) * mask).sum() / B, rel=1e-4)
    assert terms["relabeled"] == pytest.approx(3.0 * sq[mask].sum(1).mean(), rel=1e-4)
    assert terms["relabeled"] / terms["mher"] == pytest.approx(ACT / mask.mean(), rel=1e-4)


def test_polyak_averaging_moves_targets_by_one_minus_tau():
    ag = agent(polyak=0.95)
    with torch.no_grad():
        for p in ag.actor.parameters():
            p.add_(1.0)
    before = [p.clone() for p in ag.actor_target.parameters()]
    online = [p.clone() for p in ag.actor.parameters()]
    ag.update_targets()
    for t, b, o in zip(ag.actor_target.parameters(), before, online, strict=True):
        assert torch.allclose(t, 0.95 * b + 0.05 * o, atol=1e-7)


def test_terminal_at_goal_targets_are_the_reward_where_the_goal_is_the_next_state():
    rng = np.random.default_rng(5)
    b = batch(rng)
    b.at_goal = rng.random(B) < 0.5
    targets = {}
    for on in (False, True):
        torch.manual_seed(0)
        cfg = Config(algo="her", hidden=8, layers=2, precision="fp32",
                     terminal_at_goal=on).resolved()
        ag = DDPG(cfg, OBS, GOAL, ACT, 1)
        _, x2, _, r = ag.inputs(b, 0)
        with torch.no_grad():
            targets[on] = ag.target(x2, r, ag.live(b)).squeeze(1).numpy()
    off, on = targets[False], targets[True]
    np.testing.assert_array_equal(on[b.at_goal], b.reward[b.at_goal])  # no bootstrap
    np.testing.assert_array_equal(on[~b.at_goal], off[~b.at_goal])
    assert (off[b.at_goal] != b.reward[b.at_goal]).any()  # off, every target bootstraps


@pytest.mark.parametrize("every", ["trajectory", "actor_step"])
def test_targets_move_after_each_actor_step_only_when_asked(every):
    """`polyak_every=actor_step` averages the targets inside the update, after the actor's
    step; the default leaves them to `update_targets`, once per trajectory."""
    ag = agent(polyak=0.9, polyak_every=every)
    with torch.no_grad():
        for p in ag.actor.parameters():
            p.add_(1.0)
    before = [p.clone() for p in ag.actor_target.parameters()]
    ag.update(batch(np.random.default_rng(6)), 0)
    for t, old, online in zip(ag.actor_target.parameters(), before, ag.actor.parameters(),
                              strict=True):
        want = 0.9 * old + 0.1 * online if every == "actor_step" else old
        assert torch.allclose(t, want, atol=1e-7)


@pytest.mark.parametrize("every,calls", [("trajectory", 1), ("actor_step", 3)])
def test_a_run_averages_once_per_trajectory_or_once_per_actor_step(tmp_path, every, calls):
    from mrher.train import Run

    cfg = Config(algo="her", env="FetchPush", hidden=8, layers=1, batch_size=8,
                 updates_per_episode=3, progress=False, tensorboard=False,
                 polyak_every=every)
    run = Run(cfg, tmp_path)
    ep, _, _ = run.collect_episode()
    run.store(ep)
    count = 0
    average = run.agent.update_targets

    def counted():
        nonlocal count
        count += 1
        average()

    run.agent.update_targets = counted
    run.update(defaultdict(list))
    assert count == calls
