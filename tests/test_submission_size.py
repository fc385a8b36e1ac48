"""scripts/submission_size.py on a throwaway repository: every committed version of a file
counts, as the submission cap counts it (a binary file as git's binary patch), and a bad BASE
is one line and exit code 2; scripts/stage_checkpoints.py stages what a closing commit needs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "submission_size.py"
ENV = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
       "GIT_COMMITTER_EMAIL": "t@t"}


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=repo, env=ENV, capture_output=True, text=True,
                          check=True).stdout.strip()


def size_report(repo: Path, base: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), base], cwd=repo, env=ENV,
                          capture_output=True, text=True)


def test_every_version_of_a_file_counts_and_a_deletion_counts_its_old_version(tmp_path):
    git(tmp_path, "init", "-q")
    (tmp_path / "README").write_text("start\n")
    git(tmp_path, "add", "."), git(tmp_path, "commit", "-qm", "base")
    base = git(tmp_path, "rev-parse", "HEAD")
    mib = 2**20
    for i in range(3):  # a 1 MiB "checkpoint" committed three times
        (tmp_path / "checkpoint.pt").write_bytes(os.urandom(mib))
        git(tmp_path, "add", "."), git(tmp_path, "commit", "-qm", f"ckpt {i}")
    git(tmp_path, "rm", "-q", "checkpoint.pt"), git(tmp_path, "commit", "-qm", "drop")
    out = size_report(tmp_path, base)
    assert out.returncode == 0, out.stderr
    # three versions added, one removed: 4 MiB of files, each sent as a base85 binary patch
    # of its deflated bytes (random bytes do not deflate), 67 characters per 52 bytes
    diffs = float(out.stdout.split("diffs ")[1].split(" MiB")[0])
    assert 4.0 * 66 / 52 < diffs < 4.0 * 68 / 52
    assert "(the files themselves: 4.0 MiB;" in out.stdout
    # git's own text sends the three versions forward and, backward, the two that later
    # commits replace and the one deleted: six binary patches of 1 MiB each
    both = float(out.stdout.split("reverse hunks included: ")[1].split(" MiB")[0])
    assert 6.0 * 66 / 52 < both < 6.0 * 68 / 52
    packed = float(out.stdout.split("packed ")[1].split(" MiB")[0])
    assert 2.9 < packed < 3.2  # random bytes do not compress: the three versions' blobs


def test_a_base_that_is_not_a_commit_is_one_line_and_exit_2(tmp_path):
    git(tmp_path, "init", "-q")
    out = size_report(tmp_path, "no-such-rev")
    assert out.returncode == 2
    assert out.stderr.strip() == "error: BASE 'no-such-rev' is not a commit"


STAGE = SCRIPT.parent / "stage_checkpoints.py"


def test_stage_checkpoints_stages_runs_in_flight_and_complete_tracked_ones(tmp_path):
    from conftest import TINY
    from mrher.cli import main

    git(tmp_path, "init", "-q")
    (tmp_path / ".gitignore").write_text("results/**/checkpoint.pt\n"
                                         "results/**/checkpoint_buffer/\n")
    runs = tmp_path / "results" / "her" / "FetchReach"
    for seed, epochs in ((0, 1), (1, 2), (2, 1)):
        assert main(["train", "--out", str(runs / f"seed{seed}"), *TINY, "--algo", "her",
                     "--env", "FetchReach", "--epochs", str(epochs), "--seed", str(seed)]) == 0
    # seed 1 is made in flight again: its config plans a third epoch
    cfg = runs / "seed1" / "config.json"
    cfg.write_text(cfg.read_text().replace('"epochs": 2', '"epochs": 3'))
    # seed 0 is complete with its checkpoint tracked, seed 2 complete and never tracked
    git(tmp_path, "add", "-f", "results/her/FetchReach/seed0/checkpoint.pt")
    git(tmp_path, "commit", "-qm", "seed 0's checkpoint")

    def stage(*flags: str) -> list[tuple[str, str]]:
        out = subprocess.run([sys.executable, str(STAGE), *flags], cwd=tmp_path, env=ENV,
                             capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        status = git(tmp_path, "diff", "--cached", "--name-status").splitlines()
        return [tuple(line.split("\t")) for line in status]

    staged = stage()
    paths = [p for _, p in staged]
    assert "results/her/FetchReach/seed1/checkpoint.pt" in paths
    assert any(p.startswith("results/her/FetchReach/seed1/checkpoint_buffer/") for p in paths)
    # the complete, tracked run's final checkpoint: its chunks join the checkpoint.pt
    assert any(p.startswith("results/her/FetchReach/seed0/checkpoint_buffer/") for p in paths)
    assert all(s == "A" for s, p in staged if "seed0" in p)
    assert not any("seed2" in p for p in paths)
    git(tmp_path, "reset", "-q")
    staged = stage("--untrack-complete")
    assert ("D", "results/her/FetchReach/seed0/checkpoint.pt") in staged
    assert not any("seed2" in p for _, p in staged)
    assert (runs / "seed0" / "checkpoint.pt").exists()  # the files stay on disk
