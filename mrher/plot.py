"""Learning curves: test success against real env steps, one line per run."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from mrher.config import COSMETIC_FIELDS


def read_progress(run_dir: Path, column: str = "test_success") -> tuple[list[float],
                                                                          list[float]]:
    from mrher.config import ConfigError

    path = run_dir / "progress.csv"
    if not path.exists():
        raise ConfigError(f"{run_dir} has no progress.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and column not in rows[0]:
        raise ConfigError(f"{path} has no column {column!r}; it has: {', '.join(rows[0])}")
    return [float(r["env_steps"]) for r in rows], [float(r[column]) for r in rows]


def style_success_axes(ax, ylabel: str = "test success") -> None:
    """Shared look of every success-vs-steps plot."""
    ax.set_xlabel("env steps (K)")
    ax.set_ylabel(ylabel)
    if ylabel.endswith(("success", "frac")):
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def plot_runs(run_dirs: list[Path], out: Path, column: str = "test_success") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for d, label in zip(run_dirs, run_labels(run_dirs), strict=True):
        steps, success = read_progress(d, column)
        ax.plot([s / 1000 for s in steps], success, label=label)
    style_success_axes(ax, column)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def run_labels(run_dirs: list[Path]) -> list[str]:
    """"algo env seed N", plus every other config field on which the runs differ (so that a
    comparison of, say, two stage thresholds says which curve is which)."""
    cfgs = [json.loads((d / "config.json").read_text()) if (d / "config.json").exists()
            else None for d in run_dirs]
    known = [c for c in cfgs if c]
    differ = sorted(k for k in (known[0] if known else {})
                    if k not in ("algo", "env", "seed", *COSMETIC_FIELDS)
                    and len({json.dumps(c.get(k)) for c in known}) > 1)
    labels = []
    for d, c in zip(run_dirs, cfgs, strict=True):
        if c is None:
            labels.append(str(d))
            continue
        extra = "".join(f", {k}={c.get(k)}" for k in differ)
        labels.append(f"{c['algo']} {c['env']} seed {c['seed']}{extra}")
    return labels
