"""How large the commits since BASE are, measured the way a submission is capped:

    python scripts/submission_size.py BASE      # BASE: the commit this session started from

A submission may pack to at most 512 MiB and its commits' diffs, added up as text, to at most
256 MiB, every version of a file counted (a checkpoint committed three times counts three
times). A session over either cap loses everything it committed, its runs among them, so check
before committing another in-flight checkpoint.

The diff total adds up each commit's diff against its parent as text: text files as git prints
them, and each binary file as git's binary patch of the version it writes (its deflated bytes
in base85, a 67-character line per 52 bytes), so a checkpoint costs up to 1.29 times its size
(1.2 for the checkpoints committed so far), not its size: counting file sizes let a session
pass this check at 220 MiB of files and be refused. Only the forward patch is counted (`git
diff --binary` also prints a reverse one): that count is 212 MiB for a submission that landed
(base 6b62d8a), where the doubled one is 259 MiB. The largest files listed are the blobs' own
sizes, a guide to what to leave out. A warning is printed past 90% of either cap.

The forward count is a lower bound, not the cap's own measure: the submission of 2026-12-25
(morning) was refused for its size at 228 MiB by it (89%). So the total of git's own `diff
--binary` text, reverse hunks included (a replaced or deleted binary file's old version sent
back), is printed beside it as an upper bound, and the warning also fires when that bound
passes 90% of the cap: below that, a submission is under the cap by either reading.
"""

from __future__ import annotations

import subprocess
import sys
import zlib

PACK_CAP, DIFF_CAP = 512 * 2**20, 256 * 2**20
WARN_AT = 0.9


def git(*args: str, stdin: bytes | None = None) -> bytes:
    return subprocess.run(["git", *args], input=stdin, capture_output=True, check=True).stdout


def commits_since(base: str) -> list[str]:
    return git("rev-list", "--reverse", f"{base}..HEAD").decode().split()


def binary_patch_bytes(blob: bytes) -> int:
    """Bytes of git's binary patch of a file: its deflated bytes in base85, 52 bytes to a line
    of 67 characters (a length character, 65 digits, a newline)."""
    packed = len(zlib.compress(blob))
    return -(-packed // 52) * 67


def changes(commits: list[str]) -> list[tuple[str, str, str]]:
    """(blob, commit, path) of every file each commit writes; for a deletion the old blob,
    which is what its diff sends."""
    rows = []
    for commit in commits:
        raw = git("diff-tree", "-r", "--no-commit-id", "--raw", "-z", f"{commit}^", commit)
        fields = raw.decode().split("\0")
        for meta, path in zip(fields[0::2], fields[1::2], strict=False):
            _, _, old, new, status = meta.lstrip(":").split()
            rows.append((old if status.startswith("D") else new, commit, path))
    return rows


def blob_sizes(blobs: list[str]) -> list[int]:
    """The blobs' sizes, from one cat-file for all of them, not a process per file."""
    if not blobs:
        return []
    listing = "".join(f"{b}\n" for b in blobs).encode()
    out = git("cat-file", "--batch-check=%(objectsize)", stdin=listing)
    return [int(n) for n in out.decode().split()]


def diff_text_bytes(commit: str, blobs: dict[str, str]) -> int:
    """Bytes of COMMIT's diff against its first parent as text: the text files' diff as git
    prints it, each binary file as the forward binary patch of the blob it sends (`blobs`:
    path -> blob, from `changes`)."""
    text = len(git("diff", "--no-color", "--no-ext-diff", "--no-renames", f"{commit}^", commit))
    numstat = git("diff", "--numstat", "-z", "--no-renames", f"{commit}^", commit).decode()
    binary = [f.split("\t", 2)[2] for f in numstat.split("\0") if f.startswith("-\t-\t")]
    return text + sum(binary_patch_bytes(git("cat-file", "blob", blobs[path]))
                      for path in binary)


def git_binary_diff_bytes(commit: str) -> int:
    """Bytes of COMMIT's diff as `git diff --binary` prints it: forward and reverse hunks."""
    return len(git("diff", "--binary", "--no-color", "--no-ext-diff", "--no-renames",
                   f"{commit}^", commit))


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
    commits = commits_since(base)
    written = changes(commits)
    sent: dict[str, dict[str, str]] = {c: {} for c in commits}  # commit -> path -> blob
    for blob, commit, path in written:
        sent[commit][path] = blob
    diffs = sum(diff_text_bytes(c, sent[c]) for c in commits)
    both_ways = sum(git_binary_diff_bytes(c) for c in commits)
    rows = [(n, c[:7], p) for n, (_, c, p) in zip(blob_sizes([b for b, _, _ in written]),
                                                   written, strict=True)]
    files = sum(n for n, _, _ in rows)
    packed = packed_bytes(base)
    for size, commit, path in sorted(rows, reverse=True)[:10]:
        print(f"{size / 2**20:8.1f} MiB  {commit}  {path}")
    print(f"diffs {diffs / 2**20:.1f} MiB of {DIFF_CAP / 2**20:.0f} "
          f"(the files themselves: {files / 2**20:.1f} MiB; git's --binary text, reverse "
          f"hunks included: {both_ways / 2**20:.1f} MiB); "
          f"packed {packed / 2**20:.1f} MiB of {PACK_CAP / 2**20:.0f}")
    over = diffs > DIFF_CAP or packed > PACK_CAP
    if over:
        print("OVER THE CAP: this submission would be refused whole", file=sys.stderr)
    elif max(diffs, both_ways) > WARN_AT * DIFF_CAP or packed > WARN_AT * PACK_CAP:
        print(f"warning: past {WARN_AT:.0%} of a cap; commit no more checkpoints",
              file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
