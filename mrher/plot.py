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


def style_success_axes(ax, ylabel: str = "test success", legend: bool = True) -> None:
    """Shared look of every success-vs-steps plot (`legend=False`: the caller draws one)."""
    ax.set_xlabel("env steps (K)")
    ax.set_ylabel(ylabel)
    if "success" in ylabel or "frac" in ylabel:  # also per subtask: test_success_reach1
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=7)


def plot_runs(run_dirs: list[Path], out: Path,
              columns: str | list[str] = "test_success") -> Path:
    """One panel per progress.csv column, one line per run. Seeds of the same configuration
    share a colour and one legend entry, so "5 seeds of A against 5 of B" stays readable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = [columns] if isinstance(columns, str) else columns
    fig, axes = plt.subplots(1, len(columns), figsize=(6 * len(columns), 4), dpi=120,
                             squeeze=False)
    groups = run_groups(run_dirs)
    seeds: dict[str, list[str]] = {}
    for d, group in zip(run_dirs, groups, strict=True):
        c = _config(d)
        seeds.setdefault(group, []).append(str(c["seed"]) if c else "?")
    colours = {g: f"C{i % 10}" for i, g in enumerate(seeds)}
    for ax, column in zip(axes[0], columns, strict=True):
        seen = set()
        have = [d for d in run_dirs if _has_column(d, column)]
        if not have:  # the error names the columns there are
            read_progress(run_dirs[0], column)
        for d, group in zip(run_dirs, groups, strict=True):
            if d not in have:  # e.g. fr_reset_frac: only FR runs log it
                continue
            steps, values = read_progress(d, column)
            many = len(seeds[group]) > 1
            label = None if group in seen else (
                f"{group}, seed{'s' * many} {', '.join(seeds[group])}")
            seen.add(group)
            ax.plot([s / 1000 for s in steps], values, color=colours[group], label=label,
                    alpha=0.7 if many else 1.0, lw=1.2)
        style_success_axes(ax, column, legend=False)
    # one legend under the panels: a label naming the fields on which runs differ is longer
    # than a panel is wide
    entries: dict[str, object] = {}
    for ax in axes[0]:
        for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(text, handle)
    legend_h = 0.2 * len(entries) + 0.2
    fig.set_figheight(4 + legend_h)
    fig.legend(list(entries.values()), list(entries), loc="lower center", fontsize=7,
               frameon=False)
    fig.tight_layout(rect=(0, legend_h / (4 + legend_h), 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _has_column(run_dir: Path, column: str) -> bool:
    with open(run_dir / "progress.csv", newline="") as f:
        return column in next(csv.reader(f), [])


def _config(d: Path) -> dict | None:
    """A run's config.json, with the fields it predates filled in as `Config.from_dict` does
    (their legacy value where there is one, else the default). `sges_actor` is left out for
    tasks of one object, where both of its values are the same algorithm."""
    from mrher.config import LEGACY_DEFAULTS
    from mrher.envs import UnknownEnv, get_spec

    if not (d / "config.json").exists():
        return None
    c = {**_defaults(), **LEGACY_DEFAULTS, **json.loads((d / "config.json").read_text())}
    try:
        achieved = get_spec(c["env"]).achieved
        if achieved.stop - achieved.start <= 3:  # one object's position (or none)
            c.pop("sges_actor")
    except UnknownEnv:
        pass
    return c


def _defaults() -> dict:
    from dataclasses import MISSING, fields

    from mrher.config import Config

    return {f.name: f.default for f in fields(Config) if f.default is not MISSING}


def _differing_fields(cfgs: list[dict]) -> list[str]:
    """Config fields on which the runs differ, leaving out the seed, cosmetic fields and what
    each run's algorithm sets anyway (rher vs mrher differ in relabel by definition)."""
    from mrher.algos import ALGOS

    defaults = _defaults()

    def implied(c: dict, k: str):
        return ALGOS.get(c.get("algo"), {}).get(k, defaults.get(k))

    keys = sorted({k for c in cfgs for k in c} - {"algo", "env", "seed", *COSMETIC_FIELDS})
    value = {k: [json.dumps(c.get(k)) for c in cfgs] for k in keys}
    return [k for k in keys if len(set(value[k])) > 1
            and any(v != json.dumps(implied(c, k)) for c, v in zip(cfgs, value[k], strict=True))]


def run_groups(run_dirs: list[Path]) -> list[str]:
    """Each run's label: "algo env", plus every config field on which the runs differ beyond
    what their algorithms set (so that a comparison of two stage thresholds says which curve
    is which). Runs that differ only in the seed share a label."""
    cfgs = [_config(d) for d in run_dirs]
    differ = _differing_fields([c for c in cfgs if c])
    return [str(d) if c is None else f"{c['algo']} {c['env']}"
            + "".join(f", {k}={c.get(k)}" for k in differ)
            for d, c in zip(run_dirs, cfgs, strict=True)]
