"""Does a run's critic predict the returns its policy gets? (main task, test episodes)

For deterministic test episodes of the run's last checkpoint, compares the critic's
Q(s_t, pi(s_t)) with the realised discounted return from s_t: the sparse rewards of the rest of
the episode plus gamma^(T-t) Q(s_T, pi(s_T)) for what lies past the time limit (Fetch episodes
only truncate, so the critic learns an unending return). Reports the mean of both at the
episode's start (t = 0) and over all steps, and their correlation over steps.

    python scripts/q_calibration.py results/rher/FetchPush/seed0 [--episodes 30]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from mrher import checkpoint
from mrher.episode import run_episode
from mrher.explore import test_action
from mrher.train import Run


@torch.no_grad()
def q_values(run: Run, obs: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """The critic's Q(s, pi(s)) for the main task, obs (T+1, d) -> (T+1,)."""
    j = run.dec.n_subtasks - 1
    goal = run.dec.subtasks[j].goal(obs, np.broadcast_to(desired, (len(obs), len(desired))))
    x = run.agent.encode(obs, goal.astype(np.float32), j)
    return run.agent.critic(x, run.agent.actor(x)).squeeze(1).numpy()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--episodes", type=int, default=30)
    args = p.parse_args()
    torch.set_num_threads(1)
    for run_dir in args.run_dirs:
        run = checkpoint.load_run(run_dir)
        main_task, gamma = run.dec.subtasks[-1], run.cfg.gamma

        def act(o, g, run=run):
            return test_action(run.agent, run.dec, o, g)

        pred, real, wins = [], [], []
        for _ in range(args.episodes):
            ep = run_episode(run.test_env, act)
            desired = np.asarray(ep.last["desired_goal"], np.float32)
            q = q_values(run, ep.obs, desired)
            T = len(ep.actions)
            r = main_task.reward(main_task.achieved(ep.obs[1:]),
                                 np.broadcast_to(desired, (T, len(desired))))
            g = np.empty(T)
            tail = q[T]  # bootstrap past the time limit
            for t in reversed(range(T)):
                tail = r[t] + gamma * tail
                g[t] = tail
            pred.append(q[:T])
            real.append(g)
            wins.append(ep.success)
        pred, real = np.array(pred), np.array(real)
        corr = np.corrcoef(pred.ravel(), real.ravel())[0, 1]
        print(f"{run_dir}: success {np.mean(wins):.2f}; at t=0 Q {pred[:, 0].mean():.2f} vs "
              f"return {real[:, 0].mean():.2f}; all steps Q {pred.mean():.2f} vs return "
              f"{real.mean():.2f}, correlation {corr:.2f}")


if __name__ == "__main__":
    main()
