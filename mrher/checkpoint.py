"""Checkpoint files: one per run, written atomically, read with a format check.

`checkpoint.pt` holds what `Run.state_dict()` returns: networks, optimizers, normalizers,
dynamics models, the replay buffer, every RNG state and the run counters. It is written to a
temporary file and renamed, so a run killed mid-write keeps its previous checkpoint. It loads
with `weights_only=True`: tensors and plain Python values only, never pickled code.

This module knows files and formats, not runs: `Run.save`, `Run.load_state_dict` and
`Run.from_dir` (mrher/train.py) use it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from mrher.config import RESUME_FREE_FIELDS, Config

# 1: the first format; 2: the replay buffer's arrays compressed (mrher/buffer.py). Both load.
FORMAT = 2
FORMATS = (1, 2)
FILE = "checkpoint.pt"


class CheckpointError(RuntimeError):
    """A missing, corrupt or mismatched checkpoint (never a silent restart)."""


def write(run_dir: Path, state: dict) -> None:
    """Atomically replace run_dir/checkpoint.pt with `state`."""
    path = run_dir / FILE
    tmp = path.with_suffix(".tmp")
    torch.save({"format": FORMAT, **state}, tmp)
    os.replace(tmp, path)


def read(run_dir: Path) -> dict:
    path = run_dir / FILE
    if not path.exists():
        raise CheckpointError(f"no checkpoint in {run_dir} (expected {path})")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as e:  # truncated, garbled or not a torch file
        raise CheckpointError(f"checkpoint {path} is corrupt: {type(e).__name__}") from None
    if not isinstance(state, dict) or state.get("format") not in FORMATS:
        raise CheckpointError(f"checkpoint {path} has an unknown format")
    return state


def check_config(saved: dict, cfg: Config) -> None:
    """A checkpoint continues only the run it was written by: every field but the ones a
    resume may change must match."""
    theirs = Config.from_dict(saved).to_dict()
    ours = cfg.to_dict()
    diff = [k for k in ours if k not in RESUME_FREE_FIELDS and ours[k] != theirs.get(k)]
    if diff:
        raise CheckpointError("checkpoint does not match the run config: " + ", ".join(
            f"{k}={theirs.get(k)!r} (run has {ours[k]!r})" for k in diff))


def load_config(run_dir: Path) -> Config:
    path = run_dir / "config.json"
    if not path.exists():
        raise CheckpointError(f"{run_dir} is not a run directory (no config.json)")
    try:
        return Config.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path} is unreadable: {e}") from None
