"""Table 1: real env steps until the mean test success reaches 0.9 and 0.95.

For each (label, env) under a results root, the seeds' curves are cut to their common length
and averaged. Steps-to-threshold is read two ways on that mean: its first crossing, and the
first crossing that holds (the mean stays at or above the threshold for `window` consecutive
epochs; the step of the first of them).

Intervals only where they mean something: with 5 or more seeds, a 95% percentile bootstrap
over seeds (rliable's stratified bootstrap resamples the seeds with replacement; the mean
curve and its steps are recomputed, 2,000 times; a resample that never reaches the threshold
counts as "not reached" and the bound reads "> last step"). With fewer seeds the cell shows
the range of the seeds' own crossings, marked as such: two or three numbers give no
confidence interval.

Every cell names its numerics (precision, denormal flushing); a cell whose seeds differ in
them says so.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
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
    numerics: list[str] = field(default_factory=list)  # per seed: "bf16/ftz", "fp32/ieee"

    def numerics_label(self) -> str:
        """The cell's numerics, or MIXED with which seeds have which."""
        kinds = sorted(set(self.numerics))
        if len(kinds) <= 1:
            return kinds[0] if kinds else ""
        by = {k: [s.removeprefix("seed") for s, n in zip(self.seeds, self.numerics,
                                                            strict=True) if n == k]
              for k in kinds}
        return "MIXED " + "; ".join(f"{k} ({','.join(v)})" for k, v in by.items())


def numerics_of(run_dir: Path) -> str:
    """'precision/ftz' or 'precision/ieee' from a run's config.json (its legacy defaults for
    fields it predates)."""
    from mrher.config import Config

    path = run_dir / "config.json"
    if not path.exists():
        return "?"
    cfg = Config.from_dict(json.loads(path.read_text()))
    return f"{cfg.precision}/{'ftz' if cfg.flush_denormals else 'ieee'}"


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
        runs, numerics, names = [], [], []
        for p in paths:
            with open(p, newline="") as f:
                rows = list(csv.DictReader(f))
            if rows:
                runs.append(rows)
                numerics.append(numerics_of(p.parent))
                names.append(p.parent.name)
        if not runs:
            continue
        n = min(len(r) for r in runs)
        steps = np.array([float(r["env_steps"]) for r in runs[0][:n]])
        success = np.array([[float(r["test_success"]) for r in run[:n]] for run in runs])
        out.append(Curves(label, env, steps, success, names, numerics))
    return out


def emulated_bf16_runs(root: Path, curves: list[Curves]) -> list[str]:
    """The bf16 runs of the table made or resumed on a CPU without native bf16 multiplies
    (versions.json's `cpu` and `resumed_on`): same precision and denormal mode, so the same
    numerics, but another summation order and so not the same trajectory bit for bit."""
    from mrher.provenance import emulates_bf16

    out = []
    for c in curves:
        for seed, numerics in zip(c.seeds, c.numerics, strict=True):
            path = root / c.label / c.env / seed / "versions.json"
            if not numerics.startswith("bf16") or not path.exists():
                continue
            record = json.loads(path.read_text())
            cpus = [record.get("cpu", ""), *record.get("resumed_on", [])]
            if any(emulates_bf16(cpu) for cpu in cpus):
                out.append(f"{c.label} {c.env} {seed}")
    return out


def numerics_outliers(curves: list[Curves]) -> list[str]:
    """The cells whose numerics are not those of most cells of their task (MIXED cells
    included): Table 1 sets a task's cells side by side, and one comparison takes one
    numerics. A task's most common numerics counts cells, ties broken by name."""
    by_env: dict[str, list[Curves]] = {}
    for c in curves:
        by_env.setdefault(c.env, []).append(c)
    out = []
    for env, cells in by_env.items():
        labels = [c.numerics_label() for c in cells]
        common = max(sorted(set(labels)), key=labels.count)
        out += [f"{c.label} {env}: {n} (most of the task's cells: {common})"
                for c, n in zip(cells, labels, strict=True) if n != common]
    return out


def steps_to(steps: np.ndarray, mean: np.ndarray, threshold: float) -> float:
    """First env step where `mean` >= threshold; inf if never. mean (..., E) -> (...)."""
    hit = mean >= threshold
    first = np.where(hit.any(-1), hit.argmax(-1), -1)
    return np.where(first >= 0, steps[first], np.inf)


def steps_to_holding(steps: np.ndarray, mean: np.ndarray, threshold: float,
                     hold: int) -> float:
    """First env step from which `mean` stays >= threshold for `hold` consecutive epochs
    (the step of the first of them); inf if never. mean (..., E) -> (...)."""
    hit = (mean >= threshold).astype(np.int64)
    E = hit.shape[-1]
    if hold <= 1:
        return steps_to(steps, mean, threshold)
    if E < hold:
        return np.full(hit.shape[:-1], np.inf) if hit.ndim > 1 else np.inf
    c = np.cumsum(np.pad(hit, [(0, 0)] * (hit.ndim - 1) + [(1, 0)]), axis=-1)
    runs = c[..., hold:] - c[..., :-hold]  # epochs hit in the window starting at each epoch
    full = runs == hold
    first = np.where(full.any(-1), full.argmax(-1), -1)
    return np.where(first >= 0, steps[first], np.inf)


def crossing(steps: np.ndarray, curves: np.ndarray, threshold: float, hold: int) -> np.ndarray:
    """First crossing (hold <= 1) or first crossing that holds `hold` epochs."""
    return steps_to_holding(steps, curves, threshold, hold) if hold > 1 else \
        steps_to(steps, curves, threshold)


@contextmanager
def rliable_rng(seed: int) -> Iterator[None]:
    """rliable 1.2's bootstraps draw their resamples from numpy's global generator (their
    `random_state` argument seeds only arch's, which they do not use): seed it for the call,
    so that TABLE1.md is the same every time it is made, and give the caller's state back."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def bootstrap_steps(c: Curves, threshold: float, hold: int, n: int = 2000,
                    seed: int = 0) -> tuple[float, float, float]:
    """(point, low, high) of steps-to-threshold of the seed-mean curve, 95% percentile CI.

    The resamples are rliable's stratified bootstrap over runs (one stratum, the cell). It
    resamples every entry of its score matrix on its own, so it is given the runs' indices
    (S, 1) and the statistic draws whole curves by them: a curve's epochs stay together."""
    from rliable.library import StratifiedBootstrap

    curve = c.success
    point = float(crossing(c.steps, curve.mean(0), threshold, hold))
    S = curve.shape[0]

    def stat(idx: np.ndarray) -> np.ndarray:
        return np.atleast_1d(crossing(c.steps, curve[idx[:, 0].astype(int)].mean(0),
                                      threshold, hold))

    with rliable_rng(seed):
        bs = StratifiedBootstrap(np.arange(S, dtype=float)[:, None])
        boot = bs.apply(stat, reps=n)[:, 0]
    # "not reached" sorts above every step: percentiles on ranks, mapped back to steps
    never = 2 * c.steps[-1]
    lo, hi = np.percentile(np.where(np.isfinite(boot), boot, never), [2.5, 97.5],
                           method="lower")
    return point, *(float(x) if x < never else float("inf") for x in (lo, hi))


def fmt_k(x: float, last: float) -> str:
    return f"> {last / 1000:g}K" if not np.isfinite(x) else f"{x / 1000:g}K"


CI_SEEDS = 5  # fewer seeds: the seeds' range, never a "CI"


def cell(c: Curves, threshold: float, hold: int) -> str:
    """Steps of the seed mean, with a 95% CI at >= 5 seeds or the seeds' own range below."""
    last = c.steps[-1]
    S = len(c.seeds)
    if S >= CI_SEEDS:
        p, lo, hi = bootstrap_steps(c, threshold, hold)
        if not np.isfinite(p):
            return fmt_k(p, last)
        return f"{fmt_k(p, last)} [CI {fmt_k(lo, last)}, {fmt_k(hi, last)}]"
    p = float(crossing(c.steps, c.success.mean(0), threshold, hold))
    if S == 1:
        return fmt_k(p, last)
    own = crossing(c.steps, c.success, threshold, hold)
    lo, hi = fmt_k(own.min(), last), fmt_k(own.max(), last)
    return f"{fmt_k(p, last)} " + (f"(every seed {lo})" if lo == hi else f"(seeds {lo} to {hi})")


def markdown(curves: list[Curves], window: int = 3) -> str:
    lines = [
        "| algo | env | seeds | epochs | numerics | to 0.9 (first) | to 0.95 (first) | "
        f"to 0.9 (holds {window} ep) | to 0.95 (holds {window} ep) | paper, to 0.95 | "
        "each seed, to 0.95 (first) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in curves:
        algo = c.label
        lines.append(
            f"| {algo} | {c.env} | {len(c.seeds)} | {len(c.steps)} | {c.numerics_label()} | "
            f"{cell(c, 0.9, 1)} | {cell(c, 0.95, 1)} | {cell(c, 0.9, window)} | "
            f"{cell(c, 0.95, window)} | {PAPER.get((algo, c.env), '')} | "
            f"{per_seed(c, 0.95)} |")
    return "\n".join(lines)


def per_seed(c: Curves, threshold: float) -> str:
    """Each seed's own first step at `threshold`, in seed order: the spread behind the mean."""
    last = c.steps[-1]
    return ", ".join(f"{name.removeprefix('seed')}: {fmt_k(steps_to(c.steps, s, threshold), last)}"
                     for name, s in zip(c.seeds, c.success, strict=True))


def measured_sec_per_epoch(root: Path) -> tuple[dict, dict]:
    """Mean wall seconds per epoch of every run under `root` (investigations included), by
    (label, env) and by (algo, env): a job with no run of its own is estimated from runs of
    its algorithm on its task, which share its subtask count, before any FetchPush figure."""
    walls: dict[tuple[str, str], list[float]] = {}
    algos: dict[tuple[str, str], list[float]] = {}
    for path in root.rglob("seed*/progress.csv"):
        cfg_path = path.parent / "config.json"
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows or not cfg_path.exists():
            continue
        cfg = json.loads(cfg_path.read_text())
        sec = float(rows[-1]["wall_s"]) / len(rows)  # wall_s is cumulative over resumes
        label = "/".join(path.relative_to(root).parts[:-3])
        walls.setdefault((label, cfg["env"]), []).append(sec)
        algos.setdefault((cfg["algo"], cfg["env"]), []).append(sec)
    return ({k: float(np.mean(v)) for k, v in walls.items()},
            {k: float(np.mean(v)) for k, v in algos.items()})


def recent_sec_per_epoch(run_dir: Path, last: int = 5) -> float | None:
    """Mean wall seconds of an in-flight run's last `last` epochs: the pace of the machine it
    is now running on, which may not be the one its earlier epochs (and the other runs) saw."""
    path = run_dir / "progress.csv"
    if not path.exists():
        return None
    with open(path, newline="") as f:
        walls = [float(r["wall_s"]) for r in csv.DictReader(f)][-(last + 1):]
    return (walls[-1] - walls[0]) / (len(walls) - 1) if len(walls) >= 2 else None


def missing_cells(root: Path, jobs,
                  default_sec_per_epoch: dict[str, float]) -> list[tuple[str, float]]:
    """Jobs of a spec whose run is not complete, with the estimated minutes on one core."""
    from mrher.bench.sweep import completed_epochs, config_mismatch, is_complete, planned_epochs
    from mrher.envs import get_spec

    by_label, by_algo = measured_sec_per_epoch(root)
    out = []
    for job in jobs:
        d = job.run_dir(root)
        other = bool(config_mismatch(job, root))  # its directory holds another run: all to do
        if is_complete(d) and not other:
            continue
        asked = dict(job.overrides).get("epochs")  # a job's own budget, else the task's
        epochs = (None if other else planned_epochs(d)) or \
            (int(asked) if asked else get_spec(job.env).epochs)
        left = epochs - (0 if other else completed_epochs(d))
        sec = (None if other else recent_sec_per_epoch(d)) or by_label.get((job.label, job.env)) \
            or by_algo.get((job.algo, job.env)) or default_sec_per_epoch.get(job.algo, 120.0)
        minutes = left * sec / 60
        note = " (its directory holds a run made with another config)" if other else ""
        out.append((f"{job.label} {job.env} seed {job.seed}: {left} of {epochs} epochs left, "
                    f"~{minutes:.0f} min on one core{note}", minutes))
    return out


# The pairs the README compares, as (X, Y): is X better than Y?
COMPARED = (("mrher", "rher"), ("mrher", "rher-eps0.05"), ("rher-eps0.05", "rher"))
COMPARED_ENVS = ("FetchPush", "FetchPickAndPlace")


def auc(c: Curves, epochs: int) -> np.ndarray:
    """Per seed: the area under the test-success curve over the first `epochs` epochs, as the
    mean success over them (0..1). (S,)"""
    return c.success[:, :epochs].mean(1)


def auc_iqm(scores: np.ndarray, seed: int = 0, reps: int = 2000) -> str:
    """rliable's interquartile mean of the runs' AUC (S, 1): with a 95% stratified-bootstrap
    CI at 5 or more runs, the runs' range below."""
    from rliable import library as rly
    from rliable import metrics

    with rliable_rng(seed):
        point, ci = rly.get_interval_estimates({"a": scores}, metrics.aggregate_iqm, reps=reps)
    p = float(np.ravel(point["a"])[0])
    if len(scores) >= CI_SEEDS:
        lo, hi = np.ravel(ci["a"])[:2]
        return f"{p:.2f} [CI {float(lo):.2f}, {float(hi):.2f}]"
    return f"{p:.2f} (runs {float(scores.min()):.2f} to {float(scores.max()):.2f})"


def improvement(curves: list[Curves], reps: int = 2000, seed: int = 0) -> str:
    """Probability of improvement (rliable) of X over Y on the area under the success curve,
    with its 95% stratified-bootstrap CI, for every compared pair whose cells exist; both cut
    to their common epochs. Cells below 5 seeds or of mixed numerics are marked."""
    from rliable import library as rly
    from rliable import metrics

    by = {(c.label, c.env): c for c in curves}
    lines = ["| X | Y | env | seeds X, Y | epochs | numerics X; Y | AUC, IQM: X; Y "
             "| P(X > Y), 95% CI | note |", "|---|---|---|---|---|---|---|---|---|"]
    for env in COMPARED_ENVS:
        for x, y in COMPARED:
            cx, cy = by.get((x, env)), by.get((y, env))
            if cx is None or cy is None:
                continue
            n = min(len(cx.steps), len(cy.steps))
            pair = [auc(cx, n)[:, None], auc(cy, n)[:, None]]
            notes = []
            if min(len(cx.seeds), len(cy.seeds)) < CI_SEEDS:
                # a bootstrap over 1-4 runs a side is no interval worth printing
                p = float(metrics.probability_of_improvement(*pair))
                prob = f"{p:.2f} (no CI below {CI_SEEDS} seeds)"
                notes.append(f"preliminary: < {CI_SEEDS} seeds")
            else:
                with rliable_rng(seed):
                    point, ci = rly.get_interval_estimates(
                        {"xy": pair}, metrics.probability_of_improvement, reps=reps)
                lo, hi = np.ravel(ci["xy"])[:2]
                prob = f"{float(np.ravel(point['xy'])[0]):.2f} [{float(lo):.2f}, {float(hi):.2f}]"
            nx, ny = cx.numerics_label(), cy.numerics_label()
            if nx != ny or nx.startswith("MIXED"):
                notes.append("numerics differ")
            iqm = f"{auc_iqm(pair[0], seed, reps)}; {auc_iqm(pair[1], seed, reps)}"
            lines.append(f"| {x} | {y} | {env} | {len(cx.seeds)}, {len(cy.seeds)} | {n} | "
                         f"{nx}; {ny} | {iqm} | {prob} | {'; '.join(notes)} |")
    return "\n".join(lines) if len(lines) > 2 else ""


# one-core seconds per epoch where no run was measured yet: from our FetchPush runs (her,
# rher, mrher) and per-iteration timings (iher, mher), one job per core
DEFAULT_SEC_PER_EPOCH = {"her": 27.0, "rher": 50.0, "mrher": 135.0, "iher": 55.0, "mher": 67.0}


def report(root: Path, out: Path, window: int, table: str) -> str:
    """TABLE1.md: the table, the compared pairs, how to read them, what is still missing."""
    from mrher.bench import specs

    curves = load(root)
    pairs = improvement(curves)
    emulated = emulated_bf16_runs(root, curves)
    outliers = numerics_outliers(curves)
    left = {name: missing_cells(root, specs.spec(name), DEFAULT_SEC_PER_EPOCH)
            for name in specs.SPECS if name != "smoke"}
    totals = []
    for name, runs in left.items():
        hours = sum(m for _, m in runs) / 60
        totals.append(f"| `{name}` | {len(runs)} | {hours:.1f} h | {hours / 2:.1f} h |")
    text = [
        "# Table 1: env steps to 0.9 / 0.95 mean test success", "",
        f"Made by `mrher table {root} --out {out}` from the committed CSVs. Cells: the seed "
        "mean's first crossing, and its first crossing that holds for "
        f"{window} consecutive epochs. With {CI_SEEDS} or more seeds, [CI a, b] is a 95% "
        "percentile interval of rliable's stratified bootstrap over seeds (2,000 resamples of "
        "whole curves); with fewer, (seeds a to b) is the range of the seeds' "
        "own crossings: a preliminary result, not a confidence interval. `numerics` is "
        "precision/denormal mode (ftz: flushed); MIXED marks a cell whose seeds differ. The "
        "paper's numbers are on the v1 tasks.", "",
        table, "",
        "bf16 runs made or resumed on a CPU without native bf16 multiplies, where the same "
        "arithmetic is emulated in fp32 (same numerics, another summation order; "
        "`versions.json` says on which CPU): "
        + (", ".join(emulated) if emulated else "none") + ".", "",
        "Cells whose numerics differ from those of most cells of their task, so that a "
        "comparison with them mixes numerics:" + ("" if outliers else " none."), "",
        *([f"- {o}" for o in outliers] + [""] if outliers else []),
        "## Probability of improvement", "",
        "For each pair the README compares: the probability that a run of X has a larger area "
        "under its test-success curve (mean success over the common epochs) than a run of Y, "
        "P(X > Y) (rliable's `probability_of_improvement`, Mann-Whitney), with a 95% "
        "stratified-bootstrap CI over runs (2,000 resamples) when both sides have 5 seeds, "
        "the point estimate alone below. 0.5 is no difference. Beside it, "
        "each side's AUC as rliable's interquartile mean (IQM), with its CI at 5 runs and the "
        "runs' range below. Pairs whose "
        "cells have fewer than 5 seeds, or whose numerics differ, are marked: they do not "
        "yet support a claim.", "",
        pairs or "No compared pair has both cells yet.", "",
        "## What is still missing", "",
        "Runs not yet complete per sweep, and their estimated time, one run per core: an "
        "in-flight run at the pace of its last 5 epochs, a job with no run yet at that of the "
        "committed runs of its label or algorithm on its task (on the machines that made "
        "them), else from FetchPush's cost per epoch:", "",
        "| sweep | runs left | one core | 2 cores |", "|---|---|---|---|", *totals, "",
        "### Cells of Table 1 still missing", "",
        *([f"- {m}" for m, _ in left["table1"]] or ["- none"]), ""]
    return "\n".join(text)
