"""Table 1: real env steps until the mean test success first reaches 0.9 and 0.95.

For each (label, env) under a results root, the seeds' curves are cut to their common length
and averaged. Steps-to-threshold is read on the raw mean and on a smoothed mean (trailing
moving average over `window` epochs: no look-ahead). The 95% confidence interval is a
percentile bootstrap over seeds: resample the seeds with replacement, recompute the mean curve
and its steps-to-threshold, 2,000 times. A resample that never reaches the threshold counts as
"not reached" (the upper bound then reads "> last step").
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# The paper's Table 1 (env steps to 95%, 5 seeds, FetchPush-v1 / FetchPickAndPlace-v1).
PAPER = {("her", "FetchPush"): "1170K", ("iher", "FetchPush"): "~80K",
         ("rher", "FetchPush"): "72.5K", ("mrher", "FetchPush"): "62.5K",
         ("her", "FetchPickAndPlace"): "2175K", ("iher", "FetchPickAndPlace"): "~300K",
         ("rher", "FetchPickAndPlace"): "245K", ("mrher", "FetchPickAndPlace"): "210K"}


@dataclass
class Curves:
    label: str
    env: str
    steps: np.ndarray  # (E,) env steps, common to all seeds
    success: np.ndarray  # (S, E) test success per seed
    seeds: list[str]
    sec_per_epoch: float  # mean wall seconds per epoch, for time estimates


def load(root: Path, complete_only: bool = True) -> list[Curves]:
    """Every results/<label>/<env>/seed*/progress.csv group under `root`. Runs still in
    progress are left out by default: the seeds' curves are cut to their common length, so
    one unfinished seed would shorten the whole group."""
    from mrher.bench.sweep import is_complete

    groups: dict[tuple[str, str], list[Path]] = {}
    for path in sorted(root.glob("*/*/seed*/progress.csv")):
        if complete_only and not is_complete(path.parent):
            continue
        label, env = path.parts[-4], path.parts[-3]
        groups.setdefault((label, env), []).append(path)
    out = []
    for (label, env), paths in sorted(groups.items()):
        runs, walls = [], []
        for p in paths:
            with open(p, newline="") as f:
                rows = list(csv.DictReader(f))
            if rows:
                runs.append(rows)
                walls.append(float(rows[-1]["wall_s"]) / len(rows))
        if not runs:
            continue
        n = min(len(r) for r in runs)
        steps = np.array([float(r["env_steps"]) for r in runs[0][:n]])
        success = np.array([[float(r["test_success"]) for r in run[:n]] for run in runs])
        out.append(Curves(label, env, steps, success, [p.parent.name for p in paths],
                          float(np.mean(walls))))
    return out


def smooth(curve: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average over `window` epochs along the last axis (no look-ahead)."""
    c = np.cumsum(np.pad(curve, [(0, 0)] * (curve.ndim - 1) + [(1, 0)]), axis=-1)
    idx = np.arange(1, curve.shape[-1] + 1)
    lo = np.maximum(idx - window, 0)
    return (c[..., idx] - c[..., lo]) / (idx - lo)


def steps_to(steps: np.ndarray, mean: np.ndarray, threshold: float) -> float:
    """First env step where `mean` >= threshold; inf if never. mean (..., E) -> (...)."""
    hit = mean >= threshold
    first = np.where(hit.any(-1), hit.argmax(-1), -1)
    return np.where(first >= 0, steps[first], np.inf)


def bootstrap_steps(c: Curves, threshold: float, window: int, n: int = 2000,
                    seed: int = 0) -> tuple[float, float, float]:
    """(point, low, high) of steps-to-threshold of the seed-mean curve, 95% percentile CI."""
    rng = np.random.default_rng(seed)
    curve = c.success if window <= 1 else smooth(c.success, window)
    point = float(steps_to(c.steps, curve.mean(0), threshold))
    S = curve.shape[0]
    idx = rng.integers(0, S, size=(n, S))
    boot = steps_to(c.steps, curve[idx].mean(1), threshold)
    # "not reached" sorts above every step: percentiles on ranks, mapped back to steps
    never = 2 * c.steps[-1]
    lo, hi = np.percentile(np.where(np.isfinite(boot), boot, never), [2.5, 97.5],
                           method="lower")
    return point, *(float(x) if x < never else float("inf") for x in (lo, hi))


def fmt_k(x: float, last: float) -> str:
    return f"> {last / 1000:g}K" if not np.isfinite(x) else f"{x / 1000:g}K"


def cell(c: Curves, threshold: float, window: int) -> str:
    p, lo, hi = bootstrap_steps(c, threshold, window)
    last = c.steps[-1]
    if len(c.seeds) == 1 or not np.isfinite(p):
        return fmt_k(p, last)
    return f"{fmt_k(p, last)} [{fmt_k(lo, last)}, {fmt_k(hi, last)}]"


def markdown(curves: list[Curves], window: int = 3) -> str:
    lines = [
        "| algo | env | seeds | epochs | to 0.9 (raw) | to 0.95 (raw) | "
        f"to 0.9 (smoothed, {window} ep) | to 0.95 (smoothed, {window} ep) | paper, to 0.95 | "
        "each seed, to 0.95 (raw) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in curves:
        algo = c.label
        lines.append(
            f"| {algo} | {c.env} | {len(c.seeds)} | {len(c.steps)} | {cell(c, 0.9, 1)} | "
            f"{cell(c, 0.95, 1)} | {cell(c, 0.9, window)} | {cell(c, 0.95, window)} | "
            f"{PAPER.get((algo, c.env), '')} | {per_seed(c, 0.95)} |")
    return "\n".join(lines)


def per_seed(c: Curves, threshold: float) -> str:
    """Each seed's own first step at `threshold`, in seed order: the spread behind the mean."""
    last = c.steps[-1]
    return ", ".join(f"{name.removeprefix('seed')}: {fmt_k(steps_to(c.steps, s, threshold), last)}"
                     for name, s in zip(c.seeds, c.success, strict=True))


def missing_cells(root: Path, jobs,
                  default_sec_per_epoch: dict[str, float]) -> list[tuple[str, float]]:
    """Jobs of a spec whose run is not complete, with the estimated minutes on one core."""
    from mrher.bench.sweep import completed_epochs, is_complete
    from mrher.envs import get_spec

    measured = {(c.label, c.env): c.sec_per_epoch for c in load(root, complete_only=False)}
    out = []
    for job in jobs:
        d = job.run_dir(root)
        if is_complete(d):
            continue
        cfg = d / "config.json"
        epochs = json.loads(cfg.read_text())["epochs"] if cfg.exists() else \
            get_spec(job.env).epochs
        left = epochs - completed_epochs(d)
        sec = measured.get((job.label, job.env), default_sec_per_epoch.get(job.algo, 120.0))
        minutes = left * sec / 60
        out.append((f"{job.label} {job.env} seed {job.seed}: {left} of {epochs} epochs left, "
                    f"~{minutes:.0f} min on one core", minutes))
    return out
