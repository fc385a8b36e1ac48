"""How large the commits since BASE are, measured the way a submission is capped:

    python scripts/submission_size.py BASE      # BASE: the commit this session started from

A submission may pack to at most 512 MiB and its commits' diffs, added up, to at most 256 MiB,
every version of a file counted (a checkpoint committed three times counts three times). A
session over either cap loses everything it committed, its runs among them, so check before
committing another in-flight checkpoint. The diff total here counts each changed file's new
version whole (a deleted file its old one): an upper bound on a text diff, and what a binary
file costs.
"""

from __future__ import annotations

import subprocess
import sys

PACK_CAP, DIFF_CAP = 512 * 2**20, 256 * 2**20


def git(*args: str, stdin: bytes | None = None) -> bytes:
    return subprocess.run(["git", *args], input=stdin, capture_output=True, check=True).stdout


def changed_blob_bytes(base: str) -> tuple[int, list[tuple[int, str, str]]]:
    """Sum over the commits in BASE..HEAD of the sizes of the blobs each one writes."""
    changes = []  # (blob, commit, path)
    for commit in git("rev-list", "--reverse", f"{base}..HEAD").decode().split():
        raw = git("diff-tree", "-r", "--no-commit-id", "--raw", "-z", f"{commit}^", commit)
        fields = raw.decode().split("\0")
        for meta, path in zip(fields[0::2], fields[1::2], strict=False):
            _, _, old, new, status = meta.lstrip(":").split()
            changes.append((old if status.startswith("D") else new, commit[:7], path))
    # one cat-file for every blob's size, not a process per file
    sizes = git("cat-file", "--batch-check=%(objectsize)",
                stdin="".join(f"{b}\n" for b, _, _ in changes).encode()).decode().split()
    rows = [(int(n), c, p) for n, (_, c, p) in zip(sizes, changes, strict=True)]
    return sum(n for n, _, _ in rows), rows


def packed_bytes(base: str) -> int:
    objects = git("rev-list", "--objects", f"{base}..HEAD")
    return len(git("pack-objects", "--stdout", "-q", stdin=objects))


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: python scripts/submission_size.py BASE", file=sys.stderr)
        return 2
    base = sys.argv[1]
    try:
        git("rev-parse", "--verify", f"{base}^{{commit}}")
    except subprocess.CalledProcessError:
        print(f"error: BASE {base!r} is not a commit", file=sys.stderr)
        return 2
    diffs, rows = changed_blob_bytes(base)
    packed = packed_bytes(base)
    for size, commit, path in sorted(rows, reverse=True)[:10]:
        print(f"{size / 2**20:8.1f} MiB  {commit}  {path}")
    print(f"diffs {diffs / 2**20:.1f} MiB of {DIFF_CAP / 2**20:.0f}; "
          f"packed {packed / 2**20:.1f} MiB of {PACK_CAP / 2**20:.0f}")
    over = diffs > DIFF_CAP or packed > PACK_CAP
    if over:
        print("OVER THE CAP: this submission would be refused whole", file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
