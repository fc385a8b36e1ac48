"""Learning-curve figures of a results root: per environment, every algorithm's seed-mean test
success against env steps, with a band: a 95% bootstrap band over seeds with 5 or more seeds,
the seeds' range (min to max) with fewer. A curve whose seeds mix numerics says so. Beside
them, the paper's Figures 3-5: the cells of each figure's sweep, one panel per task."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from mrher.bench import specs
from mrher.bench.table import CI_SEEDS, Curves, load, rliable_rng
from mrher.plot import style_success_axes

BAND = f"band: 95% bootstrap CI ({CI_SEEDS}+ seeds), seeds' range (fewer)"
# the paper's figures: title, and legend names where a label alone would mislead
PAPER_FIGURES: dict[str, tuple[str, dict[str, str]]] = {
    "fig3": ("Figure 3: the relay and its baselines", {}),
    "fig4": ("Figure 4: Foresight Relabeling's horizon n",
             {"mrher-n1": "mrher, n=1", "mrher": "mrher, n=3 (default)", "mrher-n5": "mrher, n=5",
              "mrher-n7": "mrher, n=7"}),
    "fig5": ("Figure 5: ablations on Drawer", {}),
}


def band(c: Curves, n: int = 1000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean curve and its band, each (E,): with 5 or more seeds the pointwise 95% interval of
    the mean from rliable's stratified bootstrap (epochs as strata: each epoch's seeds are
    resampled), else the seeds' min and max."""
    from rliable import library as rly

    S = c.success.shape[0]
    if S < CI_SEEDS:
        return c.success.mean(0), c.success.min(0), c.success.max(0)
    with rliable_rng(seed):
        _, ci = rly.get_interval_estimates({"c": c.success}, lambda x: x.mean(0), reps=n)
    lo, hi = ci["c"]
    return c.success.mean(0), lo, hi


def plot_root(root: Path, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = load(root)
    if not curves:
        from mrher.config import ConfigError

        raise ConfigError(f"no results/<algo>/<env>/seed*/progress.csv under {root}")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for env in sorted({c.env for c in curves}):
        fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
        for i, c in enumerate(c for c in curves if c.env == env):
            draw(ax, c, f"C{i % 10}")
        ax.set_title(f"{env}: mean test success; {BAND}", fontsize=8)
        style_success_axes(ax)
        fig.tight_layout()
        path = out_dir / f"{env}.png"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    for name in PAPER_FIGURES:
        path = plot_figure(curves, name, out_dir / f"{name}.png")
        if path is not None:
            written.append(path)
    return written


def draw(ax, c: Curves, colour: str, name: str | None = None) -> None:
    """One cell: its seed mean and band, labelled with its seed count (and MIXED numerics)."""
    mean, lo, hi = band(c)
    x = c.steps / 1000
    mixed = " MIXED numerics" if c.numerics_label().startswith("MIXED") else ""
    seeds = f"{len(c.seeds)} seed{'s' if len(c.seeds) > 1 else ''}"
    ax.plot(x, mean, color=colour, label=f"{name or c.label} ({seeds}){mixed}")
    ax.fill_between(x, lo, hi, color=colour, alpha=0.2, linewidth=0)


def plot_figure(curves: list[Curves], name: str, out: Path) -> Path | None:
    """The paper's figure `name` (`PAPER_FIGURES`) from the cells of its sweep: one panel per
    task, each label in one colour on every panel. Cells without a complete run are left
    out and counted in the title. None (and no file) while no cell has one."""
    import matplotlib.pyplot as plt

    title, names = PAPER_FIGURES[name]
    jobs = specs.spec(name)
    labels = list(dict.fromkeys(j.label for j in jobs))
    envs = list(dict.fromkeys(j.env for j in jobs))
    cells = {(j.label, j.env) for j in jobs}
    have = {(c.label, c.env): c for c in curves if (c.label, c.env) in cells}
    if not have:
        return None
    colours = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    fig, axes = plt.subplots(1, len(envs), figsize=(4.5 * len(envs), 3.8), dpi=120,
                             squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        for label in labels:
            if (label, env) in have:
                draw(ax, have[label, env], colours[label], names.get(label))
        ax.set_title(env, fontsize=9)
        style_success_axes(ax, legend=bool(ax.lines))
        if not ax.lines:
            ax.text(0.5, 0.5, "no complete run yet", ha="center", transform=ax.transAxes)
    left = len(cells) - len(have)
    text = (f"{title} (mrher sweep {name}); {BAND}"
            + (f"; {left} of {len(cells)} cells have no complete run yet" if left else ""))
    # wrapped to the figure's width (about 14 characters an inch at 8 pt): a one-panel
    # figure would otherwise cut the title off at both edges
    fig.suptitle(textwrap.fill(text, width=int(14 * fig.get_figwidth())), fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
