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

    python scripts/diagnose_run.py results/rher/FetchPush/seed0 [...] [--episodes 30]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from mrher import checkpoint
from mrher.episode import Episode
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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--episodes", type=int, default=30)
    args = p.parse_args()
    for run_dir in args.run_dirs:
        run = checkpoint.load_run(run_dir)
        print(f"{run_dir}:\n  Q calibration: {q_calibration(run, args.episodes)}")
        if run.dec.n_subtasks > 1:
            print(f"  guide policy: {guide_policy(run, args.episodes)}")


if __name__ == "__main__":
    main()
