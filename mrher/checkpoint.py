"""Checkpoint files: one per run, written atomically, read with a format check.

`checkpoint.pt` holds what `Run.state_dict()` returns: networks, optimizers, normalizers,
dynamics models, every RNG state and the run counters, and the names of the replay buffer's
chunk files in `checkpoint_buffer/` beside it (mrher/buffer.py). Each file is written to a
temporary file and renamed, the chunks before the checkpoint that names them, so a run killed
mid-write keeps its previous checkpoint whole. A chunk file is named by the digest of its
bytes and never rewritten: an epoch writes the chunks its episodes went to, and a git commit
of an in-flight run adds those, not the whole buffer again. Everything loads with
`weights_only=True`: tensors and plain Python values only, never pickled code.

The run directory's `.lock` is here too: `mrher train` holds it while it trains, and a sweep
asks it whether a run is in training.

This module knows files and formats, not runs: `Run.save`, `Run.load_state_dict` and
`Run.from_dir` (mrher/train.py) use it.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import torch

from mrher.buffer import chunk_digest
from mrher.config import RESUME_FREE_FIELDS, Config, ConfigError

# 1: the first format; 2: the replay buffer's arrays compressed (mrher/buffer.py); 3: the
# buffer in chunk files of its own. All three load.
FORMAT = 3
FORMATS = (1, 2, 3)
FILE = "checkpoint.pt"
CHUNKS = "checkpoint_buffer"  # the folder of the replay buffer's chunk files
LOCK = ".lock"


class CheckpointError(RuntimeError):
    """A missing, corrupt or mismatched checkpoint (never a silent restart)."""


def lock(run_dir: Path):
    """An exclusive lock on the run directory for this process's lifetime (released by the
    OS even on SIGKILL): the same run never trains twice at once. Returns the open lock file,
    to be kept open while training."""
    f = open(run_dir / LOCK, "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ConfigError(f"{run_dir} is being trained by another process") from None
    return f


def in_training(run_dir: Path) -> bool:
    """Whether a process holds the run directory's lock now."""
    if not (run_dir / LOCK).exists():
        return False
    with open(run_dir / LOCK) as f:
        try:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f, fcntl.LOCK_UN)
    return False


def _replace(path: Path, obj: object) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def write(run_dir: Path, state: dict) -> None:
    """Atomically replace run_dir/checkpoint.pt with `state`: the buffer's new chunks first,
    then the checkpoint, then the chunk files it no longer names."""
    buffer, names = state["buffer"], []
    if "chunks" in buffer:
        folder = run_dir / CHUNKS
        folder.mkdir(exist_ok=True)
        for i, chunk in enumerate(buffer["chunks"]):
            names.append(f"{i:04d}-{chunk['digest']}.pt")
            if not (folder / names[-1]).exists():
                _replace(folder / names[-1], chunk)
        state = {**state, "buffer": {**buffer, "chunks": names}}
    _replace(run_dir / FILE, {"format": FORMAT, **state})
    if (run_dir / CHUNKS).is_dir():
        for stale in set(os.listdir(run_dir / CHUNKS)) - set(names):
            os.remove(run_dir / CHUNKS / stale)


def read(run_dir: Path, buffer: bool = True) -> dict:
    """The checkpoint's state. With `buffer=False` the replay buffer's chunk files are
    neither read nor checked: a policy export needs only the agent, and a large buffer costs
    seconds to read (`state["buffer"]` then still names its chunks)."""
    path = run_dir / FILE
    if not path.exists():
        raise CheckpointError(f"no checkpoint in {run_dir} (expected {path})")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as e:  # truncated, garbled or not a torch file
        raise CheckpointError(f"checkpoint {path} is corrupt: {type(e).__name__}") from None
    if not isinstance(state, dict) or state.get("format") not in FORMATS:
        raise CheckpointError(f"checkpoint {path} has an unknown format")
    if buffer and state["format"] >= 3:
        state["buffer"] = {**state["buffer"],
                           "chunks": [_read_chunk(run_dir / CHUNKS / name, path)
                                      for name in state["buffer"]["chunks"]]}
    return state


def _read_chunk(path: Path, checkpoint: Path) -> dict:
    if not path.exists():
        raise CheckpointError(f"checkpoint {checkpoint} is missing its replay buffer chunk "
                              f"{CHUNKS}/{path.name}")
    try:
        chunk = torch.load(path, weights_only=True)
        intact = (chunk["digest"] == chunk_digest(chunk)
                  and path.stem.endswith("-" + chunk["digest"]))
    except Exception:  # truncated, garbled or not a torch file
        intact = False
    if not intact:
        raise CheckpointError(f"replay buffer chunk {path} is corrupt")
    return chunk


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
