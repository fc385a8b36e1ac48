"""Checkpoint benchmark: what an epoch's checkpoint costs, format 2 (the whole replay buffer
packed into checkpoint.pt) against format 3 (the buffer in chunk files, mrher/buffer.py),
on a real run's state:

    python benchmarks/checkpoint.py RUN_DIR [--epochs 20]

From RUN_DIR's last checkpoint it trains nothing: it stores `--epochs` epochs of episodes
(copies of the buffer's own, so the data compresses as a run's does) and writes a checkpoint
after each, as training does. It reports the seconds one epoch's checkpoint takes in each
format, and what a session that ran those epochs adds to git when it commits the checkpoint
once at its end: the whole file in format 2, the new chunk files and checkpoint.pt in format 3.
Bytes are exact; seconds are from this machine as it was (the report says how loaded).

Writes results/benchmarks/checkpoint.json and checkpoint.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import torch

from mrher import checkpoint, provenance
from mrher.buffer import ARRAYS, _pack
from mrher.train import Run


def format2(state: dict, buf) -> dict:
    """The same state as format 2 wrote it: the filled slots of each array packed whole."""
    n = buf.size
    return {**state, "format": 2, "buffer": {**{k: _pack(getattr(buf, k)[:n]) for k in ARRAYS},
                                             "n_stored": buf.n_stored, "episodes": n}}


def files(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size for p in folder.rglob("*")
            if p.is_file()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--out", default="results/benchmarks")
    args = ap.parse_args()
    run = Run.from_dir(args.run_dir, tensorboard=False)
    buf, per_epoch = run.buffer, run.cfg.episodes_per_epoch
    state = {k: v for k, v in run.state_dict().items() if k != "buffer"}
    work = Path(tempfile.mkdtemp())
    two, three = work / "format2", work / "format3"
    two.mkdir(), three.mkdir()
    torch.save(format2(state, buf), two / checkpoint.FILE)
    checkpoint.write(three, {**state, "buffer": buf.state_dict()})
    base = files(three)  # what the session started from (already in git)
    load0, start = os.getloadavg()[0], buf.size
    t2 = t3 = 0.0
    for _ in range(args.epochs):
        for i in range(per_epoch):  # an earlier episode again: a run's data, new slots
            src = (buf.n_stored + i * 7919) % buf.size
            buf.store(buf.obs[src].copy(), buf.g[src].copy(), buf.actions[src].copy())
        t = time.perf_counter()
        torch.save(format2(state, buf), two / checkpoint.FILE)
        t2 += time.perf_counter() - t
        t = time.perf_counter()
        checkpoint.write(three, {**state, "buffer": buf.state_dict()})
        t3 += time.perf_counter() - t
    end = files(three)
    added3 = sum(size for name, size in end.items() if name not in base
                 or name == checkpoint.FILE)
    size2 = (two / checkpoint.FILE).stat().st_size  # format 2 commits its one file whole
    res = {
        "run": args.run_dir, "episodes_at_start": start, "capacity_episodes": buf.max_episodes,
        "episodes_per_epoch": per_epoch,
        "epochs": args.epochs, "cpu": provenance.cpu(), "loadavg_at_start": load0,
        "format2_checkpoint_mb": size2 / 1e6,
        "format3_checkpoint_mb": sum(end.values()) / 1e6,
        "format3_chunks": len(end) - 1,
        "format2_epoch_save_s": t2 / args.epochs, "format3_epoch_save_s": t3 / args.epochs,
        "format2_session_commit_mb": size2 / 1e6,
        "format3_session_commit_mb": added3 / 1e6,
    }
    res["epoch_save_3_vs_2"] = res["format3_epoch_save_s"] / res["format2_epoch_save_s"]
    res["session_commit_3_vs_2"] = added3 / size2
    shutil.rmtree(work)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "checkpoint.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "# Checkpoint cost per epoch and per session, format 2 vs format 3",
        "",
        f"Made by `python benchmarks/checkpoint.py {args.run_dir} --epochs {args.epochs}` on "
        f"{res['cpu']} (load average {load0:.1f} at the start: seconds are indicative, bytes "
        f"exact). The run's buffer holds {start} episodes of {buf.max_episodes}; {args.epochs} "
        f"epochs of {per_epoch} episodes are stored (FIFO once full) and checkpointed after "
        "each.",
        "",
        "| measure | format 2 (one file) | format 3 (chunk files) | 3 / 2 |",
        "|---|---|---|---|",
        f"| checkpoint on disk | {res['format2_checkpoint_mb']:.1f} MB | "
        f"{res['format3_checkpoint_mb']:.1f} MB ({res['format3_chunks']} chunks + "
        f"checkpoint.pt) | {res['format3_checkpoint_mb'] / res['format2_checkpoint_mb']:.2f} |",
        f"| one epoch's checkpoint write | {res['format2_epoch_save_s']:.2f} s | "
        f"{res['format3_epoch_save_s']:.2f} s | {res['epoch_save_3_vs_2']:.2f} |",
        f"| a session's commit of the checkpoint after {args.epochs} epochs | "
        f"{res['format2_session_commit_mb']:.1f} MB | {res['format3_session_commit_mb']:.1f} MB"
        f" | {res['session_commit_3_vs_2']:.2f} |",
    ]
    (out / "checkpoint.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
