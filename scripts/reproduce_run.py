"""Retrain the first epochs of a committed run with the config its config.json records and
compare the rows with its committed progress.csv (wall-clock columns aside).

    python scripts/reproduce_run.py results/rher/FetchPush/seed0 --epochs 3 [--out DIR]

With --against CSV it trains nothing and compares the run's progress.csv with the rows of
another log of the same run, on the epochs both hold (from --from-epoch on): for instance the
rows a session wrote after a resume before the machine was shut down, against the rows the
next session wrote resuming from the same checkpoint.

Exit code 0 when every compared row is equal, 1 otherwise. This is how a change that must
move no number is checked against the committed curves.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from pathlib import Path

from mrher import provenance
from mrher.config import Config
from mrher.train import Run

WALL = ("wall_s", "updates_per_s")


def rows(path: Path, n: int | None = None, from_epoch: int = 1) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        kept = [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)
                if int(r["epoch"]) >= from_epoch]
    return kept[:n]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--out", type=Path, help="where to train (default: a temporary folder)")
    p.add_argument("--against", type=Path, help="another progress.csv of this run: compare, "
                   "do not train")
    p.add_argument("--from-epoch", type=int, default=1, help="with --against: first epoch")
    args = p.parse_args()
    if args.against:
        theirs = rows(args.run_dir / "progress.csv", from_epoch=args.from_epoch)
        ours = rows(args.against, len(theirs), args.from_epoch)
        theirs = theirs[:len(ours)]
    else:
        cfg = Config.from_dict(json.loads((args.run_dir / "config.json").read_text()))
        cfg.epochs, cfg.progress, cfg.tensorboard = args.epochs, False, False
        out = args.out or Path(tempfile.mkdtemp(prefix="reproduce-"))
        out.mkdir(parents=True, exist_ok=True)
        Run(cfg, out).train()
        ours, theirs = rows(out / "progress.csv", args.epochs), rows(
            args.run_dir / "progress.csv", args.epochs)
    # on the committed file's columns: newer code may log more (they did not exist then)
    same = bool(theirs) and len(ours) == len(theirs) and all(
        a.get(k) == b[k] for a, b in zip(ours, theirs, strict=True) for k in b)
    new = [k for k in (ours[0] if ours else {}) if theirs and k not in theirs[0]]
    if new:
        print(f"columns the committed run did not log, not compared: {', '.join(new)}")
    for a, b in zip(ours, theirs, strict=False):
        diff = [k for k in b if a.get(k) != b[k]]
        print(f"epoch {b['epoch']}: " + ("equal" if not diff else "differs in "
                                          + ", ".join(f"{k} {a.get(k)} vs {b[k]}" for k in diff)))
    what = (f"epochs {theirs[0]['epoch']}-{theirs[-1]['epoch']} against {args.against}"
            if args.against and theirs else f"first {len(theirs)} epochs")
    print(f"{args.run_dir}: {what} " + ("reproduced bit for bit" if same
                                        else "NOT reproduced"))
    record = args.run_dir / "versions.json"
    made_on = json.loads(record.read_text()).get("cpu") if record.exists() else None
    here = provenance.cpu()
    if not same and not args.against and made_on != here:
        # another kind of CPU (AVX2, AVX-512, AMX) runs other matrix kernels, summing in
        # another order; with --against nothing ran here, so this machine says nothing
        print(f"note: the run was made on {made_on or 'a CPU its versions.json does not name'}"
              f" and reproduced on {here}; bit-for-bit agreement is expected only on the same"
              " kind of CPU")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
