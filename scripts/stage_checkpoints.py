"""Stage the checkpoints of the runs under results/ for a session's closing commit:

    python scripts/stage_checkpoints.py [--dry-run] [--untrack-complete] [RUN_DIR ...]

A run in flight (a checkpoint, and fewer rows in progress.csv than its config's epochs) gets
its `checkpoint.pt` and `checkpoint_buffer/` staged (`git add -f`: both are ignored
otherwise). A complete run whose checkpoint is tracked gets its final checkpoint staged the
same way, so the committed checkpoint matches the committed progress.csv; an untracked one is
left alone. Untracking a complete run's checkpoint (`--untrack-complete`, `git rm --cached`:
the files stay on disk) shrinks no clone, since history keeps every version, but its deletion
counts against the submission's diff cap as much as adding the files did. Without RUN_DIRs,
every run under results/. A run may be writing a checkpoint while it is staged, so the staged
checkpoint.pt is read back and must name exactly the staged chunk files; if not, that run is
staged again. Then commit, and check the totals with `python scripts/submission_size.py BASE`
before the session stops.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import time
from pathlib import Path

import torch

from mrher import checkpoint
from mrher.bench.sweep import is_complete


def git(*args: str) -> bytes:
    return subprocess.run(["git", *args], capture_output=True, check=True).stdout


def tracked(path: Path) -> list[str]:
    return git("ls-files", "--", str(path)).decode().split()


def staged_chunks_match(run_dir: Path) -> bool:
    """Whether the staged checkpoint.pt names exactly the staged chunk files."""
    data = git("show", f":{run_dir / checkpoint.FILE}")
    state = torch.load(io.BytesIO(data), weights_only=True)
    if state.get("format", 0) < 3:
        return True
    names = {Path(p).name for p in tracked(run_dir / checkpoint.CHUNKS)}
    return names == set(state["buffer"]["chunks"])


def stage(run_dir: Path) -> None:
    for _ in range(5):
        git("add", "-f", "--", str(run_dir / checkpoint.FILE))
        chunks = run_dir / checkpoint.CHUNKS
        if tracked(chunks) or chunks.exists():
            git("add", "-f", "-A", "--", str(chunks))
        if staged_chunks_match(run_dir):
            return
        time.sleep(5)  # an epoch's checkpoint was being written: take it once it is whole
    raise SystemExit(f"error: could not stage a consistent checkpoint of {run_dir}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", type=Path)
    ap.add_argument("--dry-run", action="store_true", help="say what would be staged")
    ap.add_argument("--untrack-complete", action="store_true",
                    help="untrack a complete run's tracked checkpoint instead of staging it")
    args = ap.parse_args()
    runs = args.runs or sorted(p.parent for p in Path("results").rglob(checkpoint.FILE))
    for run_dir in runs:
        if not (run_dir / checkpoint.FILE).exists():
            print(f"error: {run_dir} has no {checkpoint.FILE}", file=sys.stderr)
            return 2
        if is_complete(run_dir):
            files = tracked(run_dir / checkpoint.FILE) + tracked(run_dir / checkpoint.CHUNKS)
            if files and args.untrack_complete:
                print(f"untrack (complete): {run_dir}")
                if not args.dry_run:
                    git("rm", "-r", "-q", "--cached", "--", *files)
            elif files:
                print(f"stage (complete, final checkpoint): {run_dir}")
                if not args.dry_run:
                    stage(run_dir)
        else:
            print(f"stage (in flight): {run_dir}")
            if not args.dry_run:
                stage(run_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
