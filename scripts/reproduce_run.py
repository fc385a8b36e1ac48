"""Retrain the first epochs of a committed run with the config its config.json records and
compare the rows with its committed progress.csv (wall-clock columns aside).

    python scripts/reproduce_run.py results/rher/FetchPush/seed0 --epochs 3 [--out DIR]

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


def rows(path: Path, n: int) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)][:n]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--out", type=Path, help="where to train (default: a temporary folder)")
    args = p.parse_args()
    cfg = Config.from_dict(json.loads((args.run_dir / "config.json").read_text()))
    cfg.epochs, cfg.progress, cfg.tensorboard = args.epochs, False, False
    out = args.out or Path(tempfile.mkdtemp(prefix="reproduce-"))
    out.mkdir(parents=True, exist_ok=True)
    Run(cfg, out).train()
    ours, theirs = rows(out / "progress.csv", args.epochs), rows(
        args.run_dir / "progress.csv", args.epochs)
    # on the committed file's columns: newer code may log more (they did not exist then)
    same = len(ours) == len(theirs) and all(
        a.get(k) == b[k] for a, b in zip(ours, theirs, strict=True) for k in b)
    new = [k for k in (ours[0] if ours else {}) if theirs and k not in theirs[0]]
    if new:
        print(f"columns the committed run did not log, not compared: {', '.join(new)}")
    for a, b in zip(ours, theirs, strict=False):
        diff = [k for k in b if a.get(k) != b[k]]
        print(f"epoch {b['epoch']}: " + ("equal" if not diff else "differs in "
                                          + ", ".join(f"{k} {a.get(k)} vs {b[k]}" for k in diff)))
    print(f"{args.run_dir}: first {len(theirs)} epochs "
          + ("reproduced bit for bit" if same else "NOT reproduced"))
    record = args.run_dir / "versions.json"
    made_on = json.loads(record.read_text()).get("cpu") if record.exists() else None
    here = provenance.cpu()
    if not same and made_on != here:
        # another kind of CPU (AVX2, AVX-512, AMX) runs other matrix kernels, summing in
        # another order
        print(f"note: the run was made on {made_on or 'a CPU its versions.json does not name'}"
              f" and reproduced on {here}; bit-for-bit agreement is expected only on the same"
              " kind of CPU")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
