"""How much does the number of test episodes move "env steps to 0.95 mean success"?

RHER's published logs test 10 episodes per epoch, we test 50. The first epoch at which a noisy
mean curve crosses 0.95 comes earlier the noisier the curve is. This resamples our committed
curves: each seed's success rate p at each epoch (our 50-episode estimate) is redrawn as
Binomial(n, p) / n for n = 10 and n = 50, and the seed-mean's first crossing is recorded.

    python scripts/test_episode_bias.py results/rher/FetchPush [--draws 10000]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mrher.bench.table import load, steps_to


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", type=Path)
    p.add_argument("--draws", type=int, default=10000)
    p.add_argument("--level", type=float, default=0.95)
    args = p.parse_args()
    # the group's complete seeds, as Table 1 reads them (root = RESULTS/ALGO/ENV)
    (c,) = [c for c in load(args.root.parent.parent)
            if (c.label, c.env) == (args.root.parent.name, args.root.name)]
    steps, success, seeds = c.steps, c.success, c.seeds
    rng = np.random.default_rng(0)
    print(f"{args.root}: {len(seeds)} seeds ({', '.join(seeds)}), {len(steps)} epochs")
    raw = steps_to(steps, success.mean(0), args.level)
    print(f"  committed curves (50 episodes): mean first reaches {args.level} at {raw:.0f}")
    for n in (10, 50):
        draws = rng.binomial(n, success, size=(args.draws, *success.shape)) / n
        cross = steps_to(steps, draws.mean(1), args.level)
        finite = cross[np.isfinite(cross)]
        q = np.percentile(finite, [10, 50, 90]) if len(finite) else [np.inf] * 3
        print(f"  resampled with {n:2d} test episodes: median {q[1]:.0f} "
              f"(10-90%: {q[0]:.0f}-{q[2]:.0f}), never reached in "
              f"{100 * (1 - len(finite) / len(cross)):.0f}% of draws")


if __name__ == "__main__":
    main()
