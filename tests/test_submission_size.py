"""scripts/submission_size.py on a throwaway repository: every committed version of a file
counts, as the submission cap counts it, and a bad BASE is one line and exit code 2."""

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
    assert "diffs 4.0 MiB of 256" in out.stdout  # three versions added, one removed
    packed = float(out.stdout.split("packed ")[1].split(" MiB")[0])
    assert 2.9 < packed < 3.2  # random bytes do not compress: the three versions' blobs


def test_a_base_that_is_not_a_commit_is_one_line_and_exit_2(tmp_path):
    git(tmp_path, "init", "-q")
    out = size_report(tmp_path, "no-such-rev")
    assert out.returncode == 2
    assert out.stderr.strip() == "error: BASE 'no-such-rev' is not a commit"


STAGE = SCRIPT.parent / "stage_checkpoints.py"


def test_stage_checkpoints_adds_runs_in_flight_and_untracks_complete_ones(tmp_path):
    from conftest import TINY
    from mrher.cli import main

    git(tmp_path, "init", "-q")
    (tmp_path / ".gitignore").write_text("results/**/checkpoint.pt\n"
                                         "results/**/checkpoint_buffer/\n")
    runs = tmp_path / "results" / "her" / "FetchReach"
    for seed, epochs in ((0, 1), (1, 2)):
        assert main(["train", "--out", str(runs / f"seed{seed}"), *TINY, "--algo", "her",
                     "--env", "FetchReach", "--epochs", str(epochs), "--seed", str(seed)]) == 0
    # seed 1 is made in flight again: its config plans a third epoch
    cfg = runs / "seed1" / "config.json"
    cfg.write_text(cfg.read_text().replace('"epochs": 2', '"epochs": 3'))
    git(tmp_path, "add", "-f", "results/her/FetchReach/seed0/checkpoint.pt")  # tracked, complete
    out = subprocess.run([sys.executable, str(STAGE)], cwd=tmp_path, env=ENV,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    staged = git(tmp_path, "diff", "--cached", "--name-only").split()
    assert "results/her/FetchReach/seed1/checkpoint.pt" in staged
    assert any(p.startswith("results/her/FetchReach/seed1/checkpoint_buffer/") for p in staged)
    assert not any("seed0" in p for p in staged)  # added, then untracked: nothing staged
    assert (runs / "seed0" / "checkpoint.pt").exists()  # the files stay on disk
