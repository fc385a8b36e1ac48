"""What does a run's reach policy do to the object? (the guide policy SGES mixes in)

Runs the deterministic reach-subtask policy (subtask 0) of a run's last checkpoint on the
test env and reports, over the episodes: the final and the closest gripper-object distance,
the reach subtask's success (final distance under its threshold) and how far the object was
moved. A guide policy that shoves the object off the table feeds the main task bad data.

    python scripts/reach_diagnostic.py results/rher/FetchPush/seed0 [--episodes 30]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from mrher import checkpoint
from mrher.episode import run_episode
from mrher.explore import test_action


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--episodes", type=int, default=30)
    args = p.parse_args()
    torch.set_num_threads(1)
    for run_dir in args.run_dirs:
        run = checkpoint.load_run(run_dir)
        reach, main_task = run.dec.subtasks[0], run.dec.subtasks[-1]

        def act(o, g, run=run):
            return test_action(run.agent, run.dec, o, g, 0)

        final, closest, moved = [], [], []
        for _ in range(args.episodes):
            ep = run_episode(run.test_env, act)
            dist = np.linalg.norm(reach.achieved(ep.obs) - reach.goal(ep.obs, None), axis=1)
            obj = main_task.achieved(ep.obs)
            final.append(dist[-1])
            closest.append(dist.min())
            moved.append(np.linalg.norm(obj[-1] - obj[0]))
        final, closest, moved = map(np.array, (final, closest, moved))
        print(f"{run_dir}: reach success {np.mean(final < reach.threshold):.2f}, final "
              f"distance median {np.median(final):.3f} m, closest median {np.median(closest):.3f}"
              f" m, object moved median {np.median(moved):.3f} m (off the table, > 0.3 m, in "
              f"{np.mean(moved > 0.3):.0%})")


if __name__ == "__main__":
    main()
