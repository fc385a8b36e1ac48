"""`mrher train | eval | record | export | plot | sweep | table`: the command line. Bad input
is one line on stderr, exit code 2."""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
import sys
from pathlib import Path

from mrher.bench.specs import SPECS
from mrher.config import RESUME_FREE_FIELDS, Config, ConfigError, Diverged, field_docs, resolve

TYPES = {"int": int, "float": float, "str": str}
DIVERGED = 3  # exit code of a run stopped by the divergence guard
STOPPED = 4  # exit code of a run stopped by --stop-by before its last epoch
STOP_BY_HELP = ("stop cleanly, checkpoint written, before an epoch that would end after this "
                "time: HH:MM (its next occurrence), an ISO date and time, or a duration from "
                "now such as 2h30m or 90m")


def parse_stop_by(text: str, now: float | None = None) -> float:
    """`--stop-by` as a `time.time()`: HH:MM (local time, its next occurrence), an ISO date
    and time (local unless it names a zone), or a duration from now (2h, 90m, 1h30m)."""
    import datetime as dt
    import re
    import time

    now = time.time() if now is None else now
    duration = re.fullmatch(r"(?:(\d+)h)?(?:(\d+)m)?", text.strip())
    if duration and any(duration.groups()):
        hours, minutes = (int(g or 0) for g in duration.groups())
        return now + 3600 * hours + 60 * minutes
    try:
        if re.fullmatch(r"\d{1,2}:\d{2}", text.strip()):
            hour, minute = (int(x) for x in text.split(":"))
            at = dt.datetime.fromtimestamp(now).replace(hour=hour, minute=minute, second=0,
                                                        microsecond=0)
            if at.timestamp() <= now:
                at += dt.timedelta(days=1)
            return at.timestamp()
        return dt.datetime.fromisoformat(text.strip()).timestamp()
    except ValueError:
        raise ConfigError(f"--stop-by {text!r}: expected HH:MM, an ISO date and time "
                          "(2026-12-22T09:05) or a duration (2h30m, 90m)") from None


def _without_stop_by(argv: list[str]) -> list[str]:
    """argv without `--stop-by WHEN`: command.txt records what reproduces the run."""
    out, skip = [], False
    for a in argv:
        if skip or a.startswith("--stop-by="):
            skip = False
            continue
        skip = a == "--stop-by"
        if not skip:
            out.append(a)
    return out


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise ConfigError(message)


def _add_config_flags(p: argparse.ArgumentParser) -> None:
    docs = field_docs()
    for f in dataclasses.fields(Config):
        flag = "--" + f.name.replace("_", "-")
        kind = f.type.split(" |")[0]  # "float | None": None takes the algorithm's value
        helptext = docs.get(f.name, "") + f" (default: {f.default})"
        if kind == "bool":
            p.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction,
                           default=None, help=helptext)
        else:
            p.add_argument(flag, dest=f.name, type=_typed(f.name, TYPES[kind]), default=None,
                           metavar=kind.upper(), help=helptext)


def _typed(name: str, kind: type):
    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--{name.replace('_', '-')}: {text!r} is not a valid {kind.__name__}") from None
    parse.__name__ = kind.__name__
    return parse


def _note_emulated_bf16(precision: str) -> None:
    from mrher import nets

    if precision == "bf16" and not nets.NATIVE_BF16:
        print("note: this CPU has no bf16 multiply (no avx512_bf16 or AMX), so bf16 is "
              "emulated in fp32, no faster than --precision fp32 here and up to 1.3x slower; "
              "it keeps the numerics of the committed bf16 results (docs/fast-path.md)")


def cmd_train(args: argparse.Namespace, argv: list[str]) -> int:
    from mrher import checkpoint
    from mrher.train import Run

    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(Config)}
    stop_by = None if args.stop_by is None else parse_stop_by(args.stop_by)
    if args.resume:
        run_dir = Path(args.resume)
        checkpoint.load_config(run_dir)  # a clear error before the lock for a non-run dir
        lock = checkpoint.lock(run_dir)
        changed = [k for k, v in overrides.items()
                   if v is not None and k not in RESUME_FREE_FIELDS]
        if changed:
            raise ConfigError(f"cannot change {', '.join(changed)} when resuming {run_dir}")
        if overrides["epochs"] is not None and overrides["epochs"] <= 0:
            raise ConfigError(f"--epochs {overrides['epochs']}: must be positive")
        run = Run.from_dir(run_dir, **{k: overrides[k] for k in RESUME_FREE_FIELDS
                                       if overrides[k] is not None})
        cfg = run.cfg
    else:
        cfg = resolve(overrides)
        run_dir = Path(args.out or f"runs/{cfg.algo}/{cfg.env}/seed{cfg.seed}")
        run_dir.mkdir(parents=True, exist_ok=True)
        lock = checkpoint.lock(run_dir)
        if (run_dir / checkpoint.FILE).exists():
            raise ConfigError(f"{run_dir} already holds a run; continue it with "
                              f"--resume {run_dir}, or pick another --out")
        (run_dir / "command.txt").write_text("mrher " + shlex.join(_without_stop_by(argv))
                                             + "\n")
        run = Run(cfg, run_dir)
    _note_emulated_bf16(cfg.precision)
    finished = run.train(stop_by)
    lock.close()
    if not finished:
        print(f"{cfg.algo} {cfg.env} seed {cfg.seed}: stopped at epoch {run.epoch} of "
              f"{run.epochs} ({run.env_steps} env steps), as --stop-by {args.stop_by} asks; "
              f"continue with: mrher train --resume {run_dir}", flush=True)
        return STOPPED
    print(f"{cfg.algo} {cfg.env} seed {cfg.seed}: {run.epoch} epochs, {run.env_steps} env steps"
          f" -> {run_dir / 'progress.csv'}")
    return 0


def _policy_source(args: argparse.Namespace):
    """The Policy of `RUN_DIR` or of `--pretrained NAME` (exactly one of them)."""
    from mrher.policy import Policy, pretrained_path

    if bool(args.run_dir) == bool(args.pretrained):
        raise ConfigError("give a RUN_DIR or --pretrained NAME (one of them)")
    if args.pretrained:
        policy, meta = Policy.load(pretrained_path(args.pretrained))
        return policy, meta
    return Policy.from_run(Path(args.run_dir)), None


def cmd_eval(args: argparse.Namespace) -> int:
    from mrher.train import TEST_SEED_OFFSET, Run

    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    if args.pretrained or not args.run_dir:
        from mrher.policy import evaluate

        policy, meta = _policy_source(args)
        seed = 0 if args.seed is None else args.seed
        success = evaluate(policy, args.episodes, seed)
        print(f"pretrained {args.pretrained}: success {success:.3f} over {args.episodes} "
              f"episodes (seeds {seed}..{seed + args.episodes - 1}); shipped with "
              f"{meta['success']:.3f} over {meta['episodes']}")
        return 0
    run_dir = Path(args.run_dir)
    run = Run.from_dir(run_dir, tensorboard=False, progress=False)
    cfg = run.cfg
    seed = cfg.seed + TEST_SEED_OFFSET if args.seed is None else args.seed
    run.test_env.reset(seed=seed)
    success = run.evaluate(args.episodes)[0]
    print(f"{cfg.algo} {cfg.env} seed {cfg.seed} epoch {run.epoch}: "
          f"success {success:.3f} over {args.episodes} episodes (env seed {seed})")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """Run directories give one curve each; a results root gives the per-env sweep figures."""
    from mrher.plot import plot_runs

    dirs = [Path(d) for d in args.run_dirs]
    for d in dirs:
        if not d.is_dir():
            raise ConfigError(f"{d} is not a directory")
    if all((d / "progress.csv").exists() for d in dirs):
        columns = [c for c in args.column.split(",") if c]
        print(f"wrote {plot_runs(dirs, Path(args.out or 'success.png'), columns)}")
        return 0
    from mrher.bench.figures import plot_root

    for d in dirs:
        for path in plot_root(d, Path(args.out or d / "figures")):
            print(f"wrote {path}")
    return 0


def cmd_table(args: argparse.Namespace) -> int:
    from mrher.bench.table import load, markdown, report

    root = Path(args.results_dir)
    if args.window < 1:
        raise ConfigError(f"--window must be >= 1, got {args.window}")
    curves = load(root)
    if not curves:
        raise ConfigError(f"no <algo>/<env>/seed*/progress.csv under {root}")
    table = markdown(curves, args.window)
    print(table)
    if args.out:
        Path(args.out).write_text(report(root, Path(args.out), args.window, table))
        print(f"wrote {args.out}")
    return 0


def _only(jobs: list, what: str, given: str | None, spec: str) -> list:
    """The jobs whose label (`what` = "labels") or env ("envs") is one of `given`, a
    comma-separated list; all of them when it is None. A name the sweep does not have is an
    error, not an empty sweep."""
    if given is None:
        return jobs
    key = (lambda j: j.label) if what == "labels" else (lambda j: j.env)
    have = list(dict.fromkeys(key(j) for j in jobs))
    wanted = [w for w in given.split(",") if w]
    unknown = [w for w in wanted if w not in have]
    if not wanted:
        raise ConfigError(f"--{what}: {given!r} names none of sweep {spec}'s {what}")
    if unknown:
        raise ConfigError(f"--{what}: {', '.join(map(repr, unknown))} not in sweep {spec}; "
                          f"its {what}: {', '.join(have)}")
    return [j for j in jobs if key(j) in wanted]


def cmd_sweep(args: argparse.Namespace) -> int:
    from mrher.bench import specs, sweep

    if args.spec not in specs.SPECS:
        raise ConfigError(f"unknown sweep {args.spec!r}; valid: {', '.join(specs.SPECS)}")
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    seeds = specs.SEEDS
    if args.seeds:
        try:
            seeds = tuple(int(s) for s in args.seeds.split(","))
        except ValueError:
            raise ConfigError(f"--seeds: {args.seeds!r} is not a comma-separated list of "
                              "integers") from None
    jobs = _only(_only(specs.spec(args.spec, seeds), "labels", args.labels, args.spec),
                 "envs", args.envs, args.spec)
    root = Path(args.root)
    stop_by = None if args.stop_by is None else parse_stop_by(args.stop_by)

    def report(job, what):
        print(f"{job.label} {job.env} seed {job.seed}: {what}", flush=True)

    if args.dry_run:
        for job in jobs:
            print(f"{job.label} {job.env} seed {job.seed}: {sweep.state(job, root)} -> "
                  f"{job.run_dir(root)}")
        return 0
    if args.ray:
        results = sweep.run_ray(jobs, root, args.ray, args.jobs, report, stop_by)
    else:
        results = sweep.run_local(jobs, root, args.jobs, report, stop_by)
    failed = [j for j, what in results if what.startswith("failed")]
    left = sum(what.startswith(("stopped", "not started")) for _, what in results)
    print(f"{len(results) - len(failed) - left} of {len(results)} runs done"
          + (f", {left} left for later (--stop-by)" if left else ""))
    return 1 if failed else 0


def cmd_record(args: argparse.Namespace) -> int:
    from mrher.record import record

    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    if args.size < 16:
        raise ConfigError(f"--size must be >= 16 pixels, got {args.size}")
    policy, _ = _policy_source(args)
    out = Path(args.out or (Path(args.run_dir) / "policy.mp4" if args.run_dir
                            else f"{args.pretrained}.mp4"))
    frames = record(policy, args.episodes, out, size=args.size, seed=args.seed)
    print(f"wrote {out} ({frames} frames)")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Evaluate a run's policy on seeded episodes and save it, with that success rate and the
    run's command and seed, as a small standalone policy file."""
    from mrher.policy import Policy, evaluate

    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    run_dir = Path(args.run_dir)
    policy = Policy.from_run(run_dir)
    success = evaluate(policy, args.episodes, args.seed)
    meta = {"success": success, "episodes": args.episodes, "eval_seed": args.seed,
            "env": policy.env_name, "algo": policy.cfg.algo, "train_seed": policy.cfg.seed,
            "run": str(run_dir), "command": (run_dir / "command.txt").read_text().strip(),
            "epoch": policy.epoch, "env_steps": policy.env_steps}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    policy.save(out, meta)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB), the policy of epoch "
          f"{policy.epoch} ({policy.env_steps} env steps): success {success:.3f} over "
          f"{args.episodes} episodes")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mrher", description=__doc__)
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    t = sub.add_parser("train", help="train an algorithm on a task (default: MRHER on FetchPush)")
    t.add_argument("--out", help="run directory (default: runs/ALGO/ENV/seedN)")
    t.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    t.add_argument("--stop-by", metavar="WHEN", help=STOP_BY_HELP)
    _add_config_flags(t)
    e = sub.add_parser("eval", help="success rate of a run's saved policy (or a shipped one)")
    e.add_argument("run_dir", nargs="?")
    e.add_argument("--pretrained", metavar="TASK", help="a policy shipped with mrher")
    e.add_argument("--episodes", type=_typed("episodes", int), default=50)
    e.add_argument("--seed", type=_typed("seed", int), default=None)
    pl = sub.add_parser("plot", help="success vs env steps: of run dirs (one PNG), or of a "
                        "results root (mean +- CI per env and the paper's Figures 3-5, PNGs in "
                        "ROOT/figures)")
    pl.add_argument("run_dirs", nargs="+", metavar="DIR")
    pl.add_argument("--out", help="PNG for run dirs (success.png), folder for a results root")
    pl.add_argument("--column", default="test_success",
                    help="progress.csv column(s) to plot for run dirs, comma-separated: one "
                    "panel each (test_success,fr_reset_frac,mean_q)")
    sw = sub.add_parser("sweep", help="run a named grid of resumable runs")
    sw.add_argument("spec", help=" | ".join(SPECS))
    sw.add_argument("--root", default="results", help="results root (default: results)")
    sw.add_argument("--jobs", type=_typed("jobs", int), default=2, help="runs at once")
    sw.add_argument("--ray", metavar="ADDRESS", help="run on Ray: a cluster address, or local")
    sw.add_argument("--seeds", help="comma-separated seeds (default 0,1,2,3,4)")
    sw.add_argument("--labels", help="only these comma-separated labels (e.g. iher,mher)")
    sw.add_argument("--envs", help="only these comma-separated tasks (e.g. Drawer,Insert)")
    sw.add_argument("--dry-run", action="store_true", help="list the runs and their state")
    sw.add_argument("--stop-by", metavar="WHEN", help=STOP_BY_HELP + "; later runs are not "
                    "started")
    rc = sub.add_parser("record", help="render a run's saved policy to MP4 or GIF")
    rc.add_argument("run_dir", nargs="?")
    rc.add_argument("--pretrained", metavar="TASK", help="a policy shipped with mrher")
    rc.add_argument("--episodes", type=_typed("episodes", int), default=3)
    rc.add_argument("--out", help="FILE.mp4 or FILE.gif (default: RUN_DIR/policy.mp4)")
    rc.add_argument("--size", type=_typed("size", int), default=240, help="frame size, pixels")
    rc.add_argument("--seed", type=_typed("seed", int), default=0, help="first episode's seed")
    ex = sub.add_parser("export", help="save a run's policy as a small standalone file")
    ex.add_argument("run_dir")
    ex.add_argument("--out", required=True, help="FILE.pt (mrher/pretrained/TASK.pt ships it)")
    ex.add_argument("--episodes", type=_typed("episodes", int), default=100)
    ex.add_argument("--seed", type=_typed("seed", int), default=0, help="first eval seed")
    tb = sub.add_parser("table", help="env steps to 0.9/0.95 success per (algo, env)")
    tb.add_argument("results_dir")
    tb.add_argument("--window", type=_typed("window", int), default=3,
                    help="epochs a crossing must hold for the second measure")
    tb.add_argument("--out", help="also write a Markdown report (e.g. results/TABLE1.md)")
    return p


def main(argv: list[str] | None = None) -> int:
    from mrher.checkpoint import CheckpointError
    from mrher.envs import UnknownEnv
    from mrher.policy import PolicyError

    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser().parse_args(argv)
        if args.command is None:
            raise ConfigError("missing command; use one of: train, eval, record, plot, sweep, "
                              "table (see --help)")
        if args.command == "train":
            return cmd_train(args, argv)
        commands = {"eval": cmd_eval, "plot": cmd_plot, "table": cmd_table, "sweep": cmd_sweep,
                    "record": cmd_record, "export": cmd_export}
        code = commands[args.command](args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below and not at exit
        return code
    except BrokenPipeError:
        # the reader went away (`mrher sweep multi --dry-run | head`): stop quietly, and
        # point stdout at devnull so the interpreter's own flush at exit does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ConfigError, CheckpointError, UnknownEnv, PolicyError) as e:
        print(f"mrher: error: {e}", file=sys.stderr)
        return 2
    except Diverged as e:
        print(f"mrher: error: {e}", file=sys.stderr)
        return DIVERGED
    except KeyboardInterrupt:
        print("mrher: interrupted; resume from the last checkpoint with --resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
