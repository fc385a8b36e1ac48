"""Two checks of a trained run, on deterministic test episodes of its last checkpoint.

- Q calibration: does the critic predict the returns its policy gets? Compares the main
  task's Q(s_t, pi(s_t)) with the realised discounted return from s_t: the sparse rewards of
  the rest of the episode plus gamma^(T-t) Q(s_T, pi(s_T)) for what lies past the time limit
  (Fetch episodes only truncate, so the critic learns an unending return). Means at the
  episode's start (t = 0) and over all steps, and their correlation over steps.
- Guide policy (decomposed runs): what does the reach subtask's policy, the one SGES mixes in,
  do to the object? Its final and closest gripper-object distance, its success (final
  distance under the reach threshold) and how far it moved the object. A guide that shoves
  the object off the table feeds the main task bad data.
- Foresight Relabeling (runs with `--relabel foresight`): on transitions from the run's own
  replay buffer, how far does phi of the main task move in one real step, and in one model
  step of FR's rollouts? Eq. 4.4 keeps a predicted goal only if it moved at least the reward
  threshold since the previous virtual state, so this says how often FR's goals are virtual
  at all. Also the share of FR goals that differ from phi(s_k), the rollout's real start,
  and the positive-reward share of FR's goals against HER future's on the same transitions.
  For every subtask: on the reach subtask phi is the gripper, which moves centimetres a step.
- The relay (several objects): on the test episodes, acted as `test_success` acts them (the
  task's policy), as `test_success_relay` acts them (each step by the manipulate subtask of
  the object worked on) and with the reach subtasks acting in the reach stages (the guides
  SGES mixes in, without noise), which objects get placed, when, whether they stay placed,
  and whether the gripper then reaches the next one.
- Training episodes (runs on a task with objects, decomposed or not), from the replay
  buffer: how often each object ends off the table and when it leaves it, how often and when
  the gripper reached it (the stage check's distance), and how close it came to its goal.

    python scripts/diagnose_run.py results/rher/FetchPush/seed0 [...] [--episodes 30]
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import numpy as np
import torch

from mrher.envs import decomposition_for, get_spec
from mrher.episode import Episode, run_lockstep
from mrher.explore import relay_actions, test_actions
from mrher.relabel import Foresight, Future, future_index, reset_goals, virtual_goals
from mrher.tasks import Decomposition
from mrher.train import Run


@torch.no_grad()
def q_values(run: Run, ep: Episode) -> np.ndarray:
    """The critic's Q(s, pi(s)) of the main task along an episode: (T+1,)."""
    j = run.dec.n_subtasks - 1
    desired = np.broadcast_to(np.asarray(ep.last["desired_goal"], np.float32),
                              (len(ep.obs), ep.last["desired_goal"].shape[0]))
    x = run.agent.encode(ep.obs, run.dec.subtasks[j].goal(ep.obs, desired), j)
    return run.agent.critic(x, run.agent.actor(x)).squeeze(1).numpy()


def q_calibration(run: Run, n: int) -> str:
    task, gamma = run.dec.subtasks[-1], run.cfg.gamma
    success, eps = run.evaluate(n)
    pred, real = [], []
    for ep in eps:
        q = q_values(run, ep)
        T = len(ep.actions)
        desired = np.broadcast_to(ep.last["desired_goal"], (T, ep.last["desired_goal"].shape[0]))
        r = task.reward(task.achieved(ep.obs[1:]), desired)
        # G_t = sum_i gamma^i r_t+i up to the time limit, + gamma^(T-t) Q(s_T)
        discounts = gamma ** np.arange(T + 1)
        rewards = np.append(r, q[T])  # r_0 .. r_T-1, then Q(s_T) for the rest
        g = np.array([np.dot(discounts[: T + 1 - t], rewards[t:]) for t in range(T)])
        pred.append(q[:T])
        real.append(g)
    pred, real = np.array(pred), np.array(real)
    corr = np.corrcoef(pred.ravel(), real.ravel())[0, 1]
    return (f"success {success:.2f}; Q at t=0 {pred[:, 0].mean():.2f} "
            f"vs return {real[:, 0].mean():.2f}; all steps Q {pred.mean():.2f} vs return "
            f"{real.mean():.2f}, correlation {corr:.2f}")


def guide_policy(run: Run, n: int) -> str:
    reach, task = run.dec.subtasks[0], run.dec.subtasks[-1]
    final, closest, moved = [], [], []
    for ep in run.evaluate(n, 0)[1]:
        dist = np.linalg.norm(reach.achieved(ep.obs) - reach.goal(ep.obs, None), axis=1)
        obj = task.achieved(ep.obs)
        final.append(dist[-1])
        closest.append(dist.min())
        moved.append(np.linalg.norm(obj[-1] - obj[0]))
    final, closest, moved = map(np.array, (final, closest, moved))
    return (f"reach success {np.mean(final < reach.threshold):.2f}, final distance median "
            f"{np.median(final):.3f} m, closest median {np.median(closest):.3f} m, object "
            f"moved median {np.median(moved):.3f} m (off the table, > 0.3 m, in "
            f"{np.mean(moved > 0.3):.0%})")


# who acts the relay's test episodes: the task's policy (as `test_success`), the manipulate
# subtask of the object worked on (as `test_success_relay`), or the subtask of the stage
ACTORS = ("task", "manipulate", "guides")


def relay_episodes(run: Run, actor: str) -> list[Episode]:
    """The test episodes (the task test's own, the test RNG left as it was), each step acted
    as `actor` says (`ACTORS`): by the task's policy, by the manipulate subtask of the object
    worked on or by the subtask of the stage (the reach subtask of that object before the
    gripper reaches it)."""
    act = (partial(test_actions, run.agent, run.dec) if actor == "task"
           else partial(relay_actions, run.agent, run.dec, guided=actor == "guides"))
    rng = run.test_env.unwrapped.np_random.bit_generator
    state = rng.state
    pool = [run.make_env() for _ in range(run.cfg.test_episodes)]
    eps = run_lockstep(run.test_env, pool, act)
    rng.state = state
    return eps


def relay(run: Run, actor: str) -> str:
    """Per object, over the test episodes acted as `actor` says: the share in which the gripper
    reached it (the stage check's distance) and in which it got placed (within the task's
    threshold of its goal), the median step of its first placement, and the share still placed
    at the end; with the task's success."""
    dec = run.dec
    eps = relay_episodes(run, actor)
    obs = np.stack([e.obs for e in eps])  # (E, T+1, obs_dim)
    goal = np.broadcast_to(np.stack([e.last["desired_goal"] for e in eps])[:, None],
                           (*obs.shape[:2], eps[0].last["desired_goal"].shape[0]))
    thr = dec.subtasks[-1].threshold
    parts = []
    for i, o in enumerate(dec.objects):
        near = np.linalg.norm(obs[..., dec.gripper] - obs[..., o], axis=-1) < dec.stage_threshold
        placed = np.linalg.norm(obs[..., o] - goal[..., 3 * i: 3 * i + 3], axis=-1) <= thr
        first = placed.argmax(1)[placed.any(1)]
        step = f"{np.median(first):.0f}" if len(first) else "-"
        parts.append(f"object {i + 1}: reached {near.any(1).mean():.0%}, placed "
                     f"{placed.any(1).mean():.0%} (first at step {step}, median), placed at the "
                     f"end {placed[:, -1].mean():.0%}")
    stages = np.bincount(dec.stage(obs, goal).ravel(), minlength=dec.n_stages) / obs[..., 0].size
    return (f"success {np.mean([e.success for e in eps]):.2f}; " + "; ".join(parts)
            + "; steps per stage " + ", ".join(f"{f:.0%}" for f in stages))


def training_episodes(run: Run, last: int = 500, dec: Decomposition | None = None) -> str:
    """What the replay buffer's training episodes did to each object: the share that ended with
    it more than 5 cm below where it started (off the table), over all stored episodes and the
    last `last`; over the last `last`, the share in which the gripper came within the stage
    threshold of it and the median step it first did, the median step it left the table, and
    how close it came to its goal (median; share within the task's threshold at some step).
    An object's goal is the goal's i-th block of 3, as on the Fetch and two-cube tasks."""
    buf, dec = run.buffer, dec or run.dec
    obs, goals = buf.obs[: buf.n_stored], buf.g[: buf.n_stored]
    thr = dec.subtasks[-1].threshold
    parts = []
    recent, recent_goals = obs[-last:], goals[-last:]
    for i, o in enumerate(dec.objects):
        off = obs[:, -1, o][:, 2] < obs[:, 0, o][:, 2] - 0.05
        pos = recent[..., o]  # the rest over the last `last` episodes only
        below = pos[..., 2] < pos[:, :1, 2] - 0.05
        off_last = below[:, -1]
        near = np.linalg.norm(recent[..., dec.gripper] - pos, axis=-1) < dec.stage_threshold
        to_goal = np.linalg.norm(pos[:, :-1] - recent_goals[..., 3 * i: 3 * i + 3], axis=-1)
        reach_t = np.median(near.argmax(1)[near.any(1)]) if near.any() else float("nan")
        off_t = np.median(below.argmax(1)[below.any(1)]) if below.any() else float("nan")
        parts.append(f"object {i + 1} off the table {off.mean():.0%} (last {last}: "
                     f"{off_last.mean():.0%}, leaving it at step {off_t:.0f}, median), reached "
                     f"in {near.any(1).mean():.0%} of the last {last} (first at step "
                     f"{reach_t:.0f}, median), closest to its goal {np.median(to_goal.min(1)):.3f}"
                     f" m (median; from {np.median(to_goal[:, 0]):.3f} m at the start), within "
                     f"{thr} m of it at some step in {np.mean(to_goal.min(1) <= thr):.0%}")
    return f"{len(obs)} episodes; " + "; ".join(parts)


def foresight(run: Run, j: int, n: int = 4096) -> str:
    """FR on subtask j (the task, or a reach subtask: phi is then the gripper)."""
    fr = run.relabeler
    task, buf, rng = run.dec.subtasks[j], run.buffer, np.random.default_rng(0)
    ep, t = buf.sample_index(rng, n)
    achieved2 = task.achieved(buf.obs[ep, t + 1])
    real_step = np.linalg.norm(achieved2 - task.achieved(buf.obs[ep, t]), axis=1)
    goal = task.goal(buf.obs[ep, t], buf.g[ep, t])
    # the full n-step rollouts from FR's start states (pick = n everywhere)
    k = future_index(t, buf.T, rng)
    traj = virtual_goals(buf.obs[ep, k], goal, j, np.full(n, fr.steps), task.achieved, fr.policy,
                         fr.model, fr.noise, rng, use_target=False)
    model_step = np.linalg.norm(np.diff(traj, axis=0), axis=2)  # (steps, n)
    thr = fr.threshold(j)
    # FR's goal: eq. 4.4 on the rollout, then one of its n+1 states uniformly
    goals, _ = reset_goals(traj, thr)
    pick = rng.integers(0, fr.steps + 1, n)
    fr_goals, raw_goals = goals[pick, np.arange(n)], traj[pick, np.arange(n)]
    at_start = np.all(fr_goals == goals[0], axis=1)
    pos_fr = np.mean(task.reward(achieved2, fr_goals) == 0)
    pos_raw = np.mean(task.reward(achieved2, raw_goals) == 0)
    pos_future = np.mean(task.reward(achieved2, Future(run.dec)(buf, ep, t, goal, j, rng)[0]) == 0)
    return (f"phi moves in one real step: median {np.median(real_step) * 100:.2f} cm, "
            f">= {thr} m in {np.mean(real_step >= thr):.2%}; in one model step: median "
            f"{np.median(model_step) * 100:.2f} cm, >= {thr} m in {np.mean(model_step >= thr):.2%}"
            f"; FR goals other than phi(s_k): {np.mean(~at_start):.2%}; "
            f"positive rewards: FR {pos_fr:.3f}, FR without the reset {pos_raw:.3f}, "
            f"HER future {pos_future:.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--episodes", type=int, default=30)
    args = p.parse_args()
    for run_dir in args.run_dirs:
        run = Run.from_dir(run_dir, tensorboard=False)
        print(f"{run_dir}:\n  Q calibration: {q_calibration(run, args.episodes)}")
        if run.dec.n_subtasks > 1:
            print(f"  guide policy: {guide_policy(run, args.episodes)}")
            print(f"  training episodes: {training_episodes(run)}")
        elif get_spec(run.cfg.env).decomposition is not None:  # HER & co. on an object task
            objects = decomposition_for(run.cfg.env, run.env, True, run.cfg.stage_threshold)
            print(f"  training episodes: {training_episodes(run, dec=objects)}")
        if len(run.dec.objects) > 1:
            print(f"  relay (the task's policy acts): {relay(run, 'task')}")
            print(f"  relay (manipulate subtasks act): {relay(run, 'manipulate')}")
            print(f"  relay (reach subtasks act in the reach stages): {relay(run, 'guides')}")
        if isinstance(run.relabeler, Foresight):
            for j, sub in enumerate(run.dec.subtasks):
                print(f"  foresight relabeling, subtask {sub.name}: {foresight(run, j)}")


if __name__ == "__main__":
    main()
