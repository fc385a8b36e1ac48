"""Learning curves: test success against real env steps, one line per run."""

from __future__ import annotations

import csv
import json
from pathlib import Path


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
    for d in run_dirs:
        steps, success = read_progress(d, column)
        label = str(d)
        cfg_path = d / "config.json"
        if cfg_path.exists():
            c = json.loads(cfg_path.read_text())
            label = f"{c['algo']} {c['env']} seed {c['seed']}"
        ax.plot([s / 1000 for s in steps], success, label=label)
    style_success_axes(ax, column)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
