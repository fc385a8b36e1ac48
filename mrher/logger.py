"""Per-epoch logging: progress.csv (one row per epoch, fixed columns) and TensorBoard."""

from __future__ import annotations

import csv
import math
from pathlib import Path


class EpochLogger:
    """Writes each epoch's metrics to `progress.csv` and, optionally, TensorBoard.

    `truncate(n)` drops rows beyond epoch n: a resumed run rewrites the epoch that was in
    flight when it was killed, so the file ends up identical to an uninterrupted run's.
    """

    def __init__(self, run_dir: Path, columns: list[str], tensorboard: bool, start_epoch: int):
        self.path = run_dir / "progress.csv"
        self.columns = columns
        self.truncate(start_epoch)
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            # purge_step drops events of an epoch in flight when the run was killed
            self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=start_epoch + 1)

    def truncate(self, epochs: int) -> None:
        rows = []
        if self.path.exists():
            with open(self.path, newline="") as f:
                rows = list(csv.DictReader(f))
            old = list(rows[0].keys()) if rows else []
            # a run resumed by newer code may log more columns: its old rows leave them empty
            if not set(old) <= set(self.columns):
                raise ValueError(f"{self.path} has columns {old}, expected {self.columns}")
        with open(self.path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.columns, restval="nan")
            w.writeheader()
            w.writerows(rows[:epochs])

    def last_epoch_seconds(self) -> float | None:
        """The training wall time of the last logged epoch (`wall_s` counts up over a run),
        None before any."""
        with open(self.path, newline="") as f:
            walls = [float(r["wall_s"]) for r in csv.DictReader(f)][-2:]
        return walls[-1] - (walls[0] if len(walls) == 2 else 0.0) if walls else None

    def write(self, row: dict[str, float]) -> None:
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow(
                {k: _fmt(row.get(k, float("nan"))) for k in self.columns})
        if self.tb is not None:
            step = int(row["env_steps"])
            for k, v in row.items():
                if k not in ("epoch", "env_steps") and not math.isnan(float(v)):
                    group = "test" if k.startswith("test") else "train"
                    self.tb.add_scalar(f"{group}/{k}", float(v), step)
            self.tb.flush()

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _fmt(v: float) -> str:
    if isinstance(v, int):
        return str(v)
    return repr(float(v)) if not float(v).is_integer() else str(int(v))
