"""Checkpoints: one file per run holding everything a resume needs, written atomically.

`checkpoint.pt` holds networks, optimizers, normalizers, dynamics models, the replay buffer,
every RNG state and the run counters. It is written to a temporary file and renamed, so a run
killed mid-write keeps its previous checkpoint. It loads with `weights_only=True`: tensors and
plain Python values only, never pickled code.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from mrher.config import RESUME_FREE_FIELDS, Config

if TYPE_CHECKING:
    from mrher.train import Run

FORMAT = 1
FILE = "checkpoint.pt"


class CheckpointError(RuntimeError):
    """A missing, corrupt or mismatched checkpoint (never a silent restart)."""


def _env_rng(env) -> dict:
    return env.unwrapped.np_random.bit_generator.state


def save(run: Run) -> None:
    state = {
        "format": FORMAT,
        "config": run.cfg.to_dict(),
        "epoch": run.epoch, "env_steps": run.env_steps, "wall_s": run.wall_s,
        "agent": run.agent.state_dict(),
        "model": run.model.state_dict() if run.model is not None else None,
        "rng": run.rng.bit_generator.state,
        "env_rng": _env_rng(run.env), "test_env_rng": _env_rng(run.test_env),
        "torch_rng": torch.get_rng_state(),
        "buffer": run.buffer.state_dict(),
    }
    path = run.run_dir / FILE
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def read(run_dir: Path) -> dict:
    path = run_dir / FILE
    if not path.exists():
        raise CheckpointError(f"no checkpoint in {run_dir} (expected {path})")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as e:  # truncated, garbled or not a torch file
        raise CheckpointError(f"checkpoint {path} is corrupt: {type(e).__name__}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has an unknown format")
    return state


def restore(run: Run, state: dict) -> None:
    """Load a checkpoint into a freshly built Run of the same config."""
    theirs = Config.from_dict(state["config"]).to_dict()
    ours = run.cfg.to_dict()
    diff = [k for k in ours if k not in RESUME_FREE_FIELDS and ours[k] != theirs.get(k)]
    if diff:
        raise CheckpointError("checkpoint does not match the run config: " + ", ".join(
            f"{k}={theirs.get(k)!r} (run has {ours[k]!r})" for k in diff))
    try:
        run.agent.load_state_dict(state["agent"])
        if run.model is not None:
            run.model.load_state_dict(state["model"])
        run.buffer.load_state_dict(state["buffer"])
    except (KeyError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"checkpoint does not fit this run: {e}") from None
    run.rng.bit_generator.state = state["rng"]
    run.env.unwrapped.np_random.bit_generator.state = state["env_rng"]
    run.test_env.unwrapped.np_random.bit_generator.state = state["test_env_rng"]
    torch.set_rng_state(state["torch_rng"])
    run.epoch, run.env_steps, run.wall_s = state["epoch"], state["env_steps"], state["wall_s"]


def load_config(run_dir: Path) -> Config:
    path = run_dir / "config.json"
    if not path.exists():
        raise CheckpointError(f"{run_dir} is not a run directory (no config.json)")
    try:
        return Config.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path} is unreadable: {e}") from None


def load_run(run_dir: Path) -> Run:
    """A run as its last checkpoint left it, for analysis (nothing is written to run_dir)."""
    from mrher.train import Run

    cfg = load_config(run_dir)
    cfg.tensorboard = False
    run = Run(cfg, run_dir)
    restore(run, read(run_dir))
    return run
