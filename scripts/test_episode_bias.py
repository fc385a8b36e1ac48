"""How much does the number of test episodes move "env steps to 0.95 mean success"?

RHER's published logs test 10 episodes per epoch, we test 50. The first epoch at which a noisy
mean curve crosses 0.95 comes earlier the noisier the curve is. This resamples our committed
curves: each seed's success rate p at each epoch (our 50-episode estimate) is redrawn as
Binomial(n, p) / n for n = 10 and n = 50, and the seed-mean's first crossing is recorded.

    python scripts/test_episode_bias.py results/rher/FetchPush [--draws 10000]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def load(root: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Env steps (E,) and test success (S, E) of every complete seed under root."""
    seeds, curves, steps = [], [], None
    for path in sorted(root.glob("seed*/progress.csv")):
        rows = list(csv.DictReader(path.open()))
        s = np.array([float(r["env_steps"]) for r in rows])
        if steps is not None and len(s) != len(steps):
            continue  # an unfinished run
        steps = s
        curves.append([float(r["test_success"]) for r in rows])
        seeds.append(path.parent.name)
    return steps, np.array(curves), seeds


def first_crossing(steps: np.ndarray, mean: np.ndarray, level: float) -> np.ndarray:
    """Steps at which each curve (D, E) first reaches `level` (inf if never)."""
    hit = mean >= level
    first = np.where(hit.any(1), hit.argmax(1), -1)
    return np.where(first >= 0, steps[np.maximum(first, 0)], np.inf)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", type=Path)
    p.add_argument("--draws", type=int, default=10000)
    p.add_argument("--level", type=float, default=0.95)
    args = p.parse_args()
    steps, success, seeds = load(args.root)
    rng = np.random.default_rng(0)
    print(f"{args.root}: {len(seeds)} seeds ({', '.join(seeds)}), {len(steps)} epochs")
    raw = first_crossing(steps, success.mean(0, keepdims=True), args.level)[0]
    print(f"  committed curves (50 episodes): mean first reaches {args.level} at {raw:.0f}")
    for n in (10, 50):
        draws = rng.binomial(n, success, size=(args.draws, *success.shape)) / n
        cross = first_crossing(steps, draws.mean(1), args.level)
        finite = cross[np.isfinite(cross)]
        q = np.percentile(finite, [10, 50, 90]) if len(finite) else [np.inf] * 3
        print(f"  resampled with {n:2d} test episodes: median {q[1]:.0f} "
              f"(10-90%: {q[0]:.0f}-{q[2]:.0f}), never reached in "
              f"{100 * (1 - len(finite) / len(cross)):.0f}% of draws")


if __name__ == "__main__":
    main()
