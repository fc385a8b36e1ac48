"""Run a grid of independent, resumable runs: one process per core, or on a Ray cluster.

Each job runs `mrher train` in its own process, so runs share nothing but the disk. A job is
skipped when its run is complete and resumed when it has a checkpoint; `mrher train` holds an
exclusive lock on its run directory, so the same run never trains twice at once, whichever
sweep (or person) started it; a sweep skips a run whose lock another process holds, so two
sweeps over overlapping grids share the work.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path

from mrher.bench.specs import Job
from mrher.checkpoint import FILE, in_training, load_config
from mrher.config import RESUME_FREE_FIELDS, Config, flag, resolve


def completed_epochs(run_dir: Path) -> int:
    path = run_dir / "progress.csv"
    if not path.exists():
        return 0
    with open(path, newline="") as f:
        return sum(1 for _ in csv.DictReader(f))


def planned_epochs(run_dir: Path) -> int | None:
    """The epochs the run in `run_dir` trains to (its config.json), None without one."""
    cfg = run_dir / "config.json"
    return json.loads(cfg.read_text())["epochs"] if cfg.exists() else None


def at_epoch(run_dir: Path) -> str:
    """`epoch k of n`: where the run in `run_dir` stands, for the sweep's reports."""
    return f"epoch {completed_epochs(run_dir)} of {planned_epochs(run_dir)}"


def is_complete(run_dir: Path) -> bool:
    epochs = planned_epochs(run_dir)
    return epochs is not None and completed_epochs(run_dir) >= epochs


@functools.cache
def _parser():
    from mrher.cli import build_parser

    return build_parser()


def job_config(job: Job) -> Config:
    """The resolved config a fresh run of `job` trains with (parsed as `mrher train` parses
    the job's arguments)."""
    args = _parser().parse_args(job.argv(Path(".")))
    return resolve({f.name: getattr(args, f.name) for f in dataclasses.fields(Config)})


def config_mismatch(job: Job, root: Path) -> list[str]:
    """Where the run in the job's directory was made with another config than the job's, one
    `--field saved (job: asked)` per differing field; else []. Such a run is not the job's:
    a sweep neither counts it as done nor resumes it. Compared: the fields the run's
    config.json records and the fields the job sets itself, but not the resume-free ones. A
    field the run predates and the job leaves at its default is not compared: the runs in
    the sweeps' directories that predate `sges_actor` or `gcsl_norm` are one-object or
    non-MHER runs, on which their legacy value and today's default act alike."""
    path = job.run_dir(root) / "config.json"
    if not path.exists():
        return []
    recorded = set(json.loads(path.read_text()))
    saved, asked = load_config(job.run_dir(root)).to_dict(), job_config(job).to_dict()
    own = {k.removeprefix("no_") if k not in asked else k for k, _ in job.overrides}
    own |= {"algo", "env", "seed"}
    return [f"{flag(k)} {saved[k]} (job: {asked[k]})" for k in asked
            if (k in recorded or k in own) and k not in RESUME_FREE_FIELDS
            and saved[k] != asked[k]]


def state(job: Job, root: Path) -> str:
    """`complete`, `in training by another process` (its lock is held), `resumes at epoch k
    of n` (a checkpoint in its directory), `to run`, or why the job's directory holds
    another run (dry runs)."""
    differs = config_mismatch(job, root)
    if differs:
        return f"another config in its directory ({', '.join(differs)})"
    run_dir = job.run_dir(root)
    if is_complete(run_dir):
        return "complete"
    if in_training(run_dir):
        return f"in training by another process, at {at_epoch(run_dir)}"
    if (run_dir / FILE).exists():
        return f"resumes at {at_epoch(run_dir)}"
    return "to run"


def execute(job: Job, root: Path, stop_by: float | None = None) -> tuple[Job, str]:
    """Run one job to completion (or skip it), or with `stop_by` (a `time.time()`) until
    `mrher train --stop-by` stops it. Returns the job and what happened."""
    run_dir = job.run_dir(root)
    differs = config_mismatch(job, root)
    if differs:
        return job, (f"failed: {run_dir} holds a run made with another config "
                     f"({', '.join(differs)}); move it away or change the spec")
    if is_complete(run_dir):
        return job, "complete, skipped"
    if in_training(run_dir):  # another sweep's (or person's) run: theirs to finish
        return job, "in training by another process, skipped"
    if (run_dir / FILE).exists():
        argv, what = ["train", "--resume", str(run_dir), "--no-progress"], "resumed"
    else:
        argv, what = job.argv(root), "trained"
    if stop_by is not None:
        if time.time() >= stop_by:
            return job, "not started: past --stop-by"
        argv += ["--stop-by", datetime.fromtimestamp(stop_by).isoformat(timespec="seconds")]
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / "train.log", "a") as log:
        code = subprocess.call([sys.executable, "-m", "mrher.cli", *argv], stdout=log,
                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    if code == 3:  # mrher.cli.DIVERGED: its last good checkpoint is kept
        return job, "diverged (exit 3): resume it with a changed config or leave it"
    if code == 4:  # mrher.cli.STOPPED
        return job, f"stopped by --stop-by at {at_epoch(run_dir)}; the sweep resumes it"
    if code != 0:
        tail = (run_dir / "train.log").read_text().strip().splitlines()[-1:]
        return job, f"failed (exit {code}): {tail[0] if tail else ''}"
    return job, what


def run_local(jobs: Iterable[Job], root: Path, n_jobs: int,
              report: Callable[[Job, str], None],
              stop_by: float | None = None) -> list[tuple[Job, str]]:
    """Run jobs with `n_jobs` at a time, one process each. Once `stop_by` has stopped one
    run, no later one starts: a fresh run has no pace yet and would train an epoch past it."""
    out, stopped = [], threading.Event()

    def one(job: Job) -> tuple[Job, str]:
        if stopped.is_set():
            return job, "not started: an earlier run stopped at --stop-by"
        job, what = execute(job, root, stop_by)
        if what.startswith("stopped"):
            stopped.set()
        return job, what

    with ThreadPoolExecutor(max_workers=n_jobs) as pool:
        for job, what in pool.map(one, jobs):
            report(job, what)
            out.append((job, what))
    return out


def _ray_execute(job: Job, root: Path, stop_by: float | None) -> tuple[Job, str]:
    # Ray starts workers at niceness 15: beside other work on the node a run would crawl.
    # A run is a full-core job, so take normal priority back where we may (root can).
    try:
        os.setpriority(os.PRIO_PROCESS, 0, 0)
    except PermissionError:
        pass
    return execute(job, root, stop_by)


def run_ray(jobs: Iterable[Job], root: Path, address: str, n_jobs: int,
            report: Callable[[Job, str], None],
            stop_by: float | None = None) -> list[tuple[Job, str]]:
    """Run jobs as Ray tasks of one CPU each. `address` is a cluster address, or `local` to
    start a Ray instance on this machine with `n_jobs` CPUs. The results root must be on a
    file system that every node sees."""
    try:
        import ray
    except ModuleNotFoundError:
        from mrher.config import ConfigError

        raise ConfigError("--ray needs ray: pip install -e '.[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=n_jobs, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(_ray_execute)
        pending = {task.remote(j, root.resolve(), stop_by): j for j in jobs}
        out = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            job, what = ray.get(done[0])
            del pending[done[0]]
            report(job, what)
            out.append((job, what))
        return out
    finally:
        if started:
            ray.shutdown()
