"""Learning curves: test success against real env steps, one line per run."""

from __future__ import annotations

import csv
import json
from pathlib import Path


def read_progress(run_dir: Path) -> tuple[list[float], list[float]]:
    path = run_dir / "progress.csv"
    if not path.exists():
        from mrher.config import ConfigError

        raise ConfigError(f"{run_dir} has no progress.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [float(r["env_steps"]) for r in rows], [float(r["test_success"]) for r in rows]


def style_success_axes(ax) -> None:
    """Shared look of every success-vs-steps plot."""
    ax.set_xlabel("env steps (K)")
    ax.set_ylabel("test success")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def plot_runs(run_dirs: list[Path], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for d in run_dirs:
        steps, success = read_progress(d)
        label = str(d)
        cfg_path = d / "config.json"
        if cfg_path.exists():
            c = json.loads(cfg_path.read_text())
            label = f"{c['algo']} {c['env']} seed {c['seed']}"
        ax.plot([s / 1000 for s in steps], success, label=label)
    style_success_axes(ax)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
