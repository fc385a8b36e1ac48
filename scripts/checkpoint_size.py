"""Size of a run's checkpoint in format 1 (raw replay buffer, with the achieved goals) and in
today's format 3 (the buffer compressed losslessly in chunk files), same state, and what a
commit of it after one more epoch adds (checkpoint.pt and the chunks that epoch's episodes go
to):

    python scripts/checkpoint_size.py results/investigations/fp32/mrher-noreset/FetchPush/seed1
"""

from __future__ import annotations

import io
import sys

import torch

from mrher.train import Run


def size(obj) -> int:
    b = io.BytesIO()
    torch.save(obj, b)
    return b.tell()


def main() -> None:
    run = Run.from_dir(sys.argv[1], tensorboard=False)
    state = run.state_dict()
    buf, n = run.buffer, run.buffer.size
    ag = run.spec.achieved  # format 1 stored the achieved goals beside the observations
    old_buffer = {"obs": torch.from_numpy(buf.obs[:n]),
                  "ag": torch.from_numpy(buf.obs[:n, :, ag].copy()),
                  "g": torch.from_numpy(buf.g[:n]), "actions": torch.from_numpy(buf.actions[:n]),
                  "n_stored": buf.n_stored}
    old = size({"format": 1, **state, "buffer": old_buffer})
    chunks = [size(c) for c in state["buffer"]["chunks"]]
    main_file = size({"format": 3, **state, "buffer": {**state["buffer"], "chunks": [""] * len(
        chunks)}})
    new = main_file + sum(chunks)
    # the slots the next epoch's episodes are stored in, and so the chunks it rewrites
    slots = [(buf.n_stored + i) % buf.max_episodes for i in range(run.cfg.episodes_per_epoch)]
    touched = {s // buf.chunk_episodes for s in slots}
    epoch = main_file + sum(chunks[c] if c < len(chunks) else chunks[-1] for c in touched)
    print(f"{sys.argv[1]} at epoch {run.epoch} ({n} episodes): format 1 {old / 1e6:.1f} MB, "
          f"format 3 {new / 1e6:.1f} MB ({new / old:.2f}): checkpoint.pt {main_file / 1e6:.1f} "
          f"MB + {len(chunks)} buffer chunks of {buf.chunk_episodes} episodes, "
          f"{sum(chunks) / 1e6:.1f} MB; one more epoch writes about {epoch / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
