"""Whole runs through the CLI: determinism, exact resume, SIGKILL recovery, checkpoint errors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import mrher
from conftest import TINY, rows
from mrher import checkpoint, nets, provenance
from mrher.algos import ALGOS
from mrher.cli import main
from mrher.config import ConfigError
from mrher.train import Run


def train(out: Path, *extra: str) -> None:
    assert main(["train", "--out", str(out), *TINY, *extra]) == 0


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_every_algorithm_runs_and_logs(tmp_path, algo):
    env = "FetchReach" if algo in ("ddpg", "her", "mher", "ddpg-fr") else "FetchPush"
    t0 = time.perf_counter()
    train(tmp_path / algo, "--algo", algo, "--env", env, "--epochs", "1")
    took = time.perf_counter() - t0
    with open(tmp_path / algo / "progress.csv", newline="") as f:
        assert 0 < float(next(csv.DictReader(f))["wall_s"]) <= took  # the epoch's own time
    (row,) = rows(tmp_path / algo)
    assert row["epoch"] == "1" and row["env_steps"] == "100"
    for col in ("test_success", "train_success", "critic_loss", "actor_loss", "mean_q"):
        assert row[col] not in ("", "nan")
    assert (tmp_path / algo / "config.json").exists()
    assert (tmp_path / algo / "command.txt").read_text().startswith("mrher train")


def test_reach_subtask_logs_its_relabeling_too(tmp_path):
    train(tmp_path / "m", "--algo", "mrher", "--env", "FetchPush", "--epochs", "1")
    (row,) = rows(tmp_path / "m")
    for col in ("fr_reset_frac", "relabel_pos_frac", "fr_reset_frac_reach",
                "relabel_pos_frac_reach"):
        assert 0.0 <= float(row[col]) <= 1.0


def test_a_run_logged_with_fewer_columns_resumes_with_them_empty(tmp_path):
    out = tmp_path / "m"
    train(out, "--algo", "mrher", "--env", "FetchPush", "--epochs", "1")
    path = out / "progress.csv"
    with open(path, newline="") as f:  # as an older version wrote it
        old = [{k: v for k, v in r.items() if not k.endswith("_reach") or "success" in k
                or "q_" in k or "loss" in k} for r in csv.DictReader(f)]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(old[0]))
        w.writeheader()
        w.writerows(old)
    assert main(["train", "--resume", str(out), "--epochs", "2", "--no-progress"]) == 0
    first, second = rows(out)
    assert first["fr_reset_frac_reach"] == "nan" and second["fr_reset_frac_reach"] != "nan"
    assert first["test_success"] == old[0]["test_success"]


def test_same_seed_same_numbers(tmp_path):
    for name in ("a", "b"):
        train(tmp_path / name, "--algo", "mrher", "--env", "FetchPush", "--epochs", "2")
    assert rows(tmp_path / "a") == rows(tmp_path / "b")
    train(tmp_path / "c", "--algo", "mrher", "--env", "FetchPush", "--epochs", "2", "--seed", "1")
    assert rows(tmp_path / "a") != rows(tmp_path / "c")


@pytest.mark.parametrize("algo,env", [("her", "FetchReach"), ("mrher", "FetchPush")])
def test_resume_equals_uninterrupted(tmp_path, algo, env):
    train(tmp_path / "straight", "--algo", algo, "--env", env, "--epochs", "2")
    train(tmp_path / "resumed", "--algo", algo, "--env", env, "--epochs", "1")
    assert main(["train", "--resume", str(tmp_path / "resumed"), "--epochs", "2"]) == 0
    assert rows(tmp_path / "resumed") == rows(tmp_path / "straight")
    assert len(rows(tmp_path / "straight")) == 2
    # a finished run loads back for analysis, exactly where it stopped, writing nothing
    before = sorted(p.name for p in (tmp_path / "resumed").iterdir())
    run = Run.from_dir(tmp_path / "resumed", tensorboard=False)
    assert (run.epoch, run.env_steps) == (2, int(rows(tmp_path / "resumed")[-1]["env_steps"]))
    assert sorted(p.name for p in (tmp_path / "resumed").iterdir()) == before
    # the code a run was made with is on record (in a git checkout, as CI's clean clone is)
    versions = json.loads((tmp_path / "resumed" / "versions.json").read_text())
    assert versions["torch"] == torch.__version__
    if (Path(mrher.__file__).parent.parent / ".git").exists():
        assert len(versions["mrher_commit"].split("-")[0]) == 40
        assert "resumed_with" not in versions  # resumed with the same code
    assert versions["cpu"] == provenance.cpu() and "resumed_on" not in versions
    # the name says whether bf16 is emulated, as TABLE1's list of such runs reads it
    assert provenance.emulates_bf16(versions["cpu"]) == (not nets.NATIVE_BF16)


def test_a_finished_run_resumed_again_records_no_resume(tmp_path):
    # run_queue.sh calls `mrher train --resume` on finished runs too; one that trains no
    # further must not list this commit or CPU as one it was trained on
    train(tmp_path, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    record = json.loads((tmp_path / "versions.json").read_text())
    record["cpu"], record["mrher_commit"] = "Another CPU (AVX512, bf16 native)", "a" * 40
    (tmp_path / "versions.json").write_text(json.dumps(record))
    assert main(["train", "--resume", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "versions.json").read_text()) == record
    assert len(rows(tmp_path)) == 1
    # trained further (here from Python, as the README's example resumes), it is noted
    Run.from_dir(tmp_path, epochs=2).train()
    assert json.loads((tmp_path / "versions.json").read_text())["resumed_on"] == [
        provenance.cpu()]
    assert len(rows(tmp_path)) == 2


def test_a_resume_on_another_cpu_or_commit_is_on_record(tmp_path):
    (tmp_path / "versions.json").write_text(json.dumps(
        {"torch": "2.13.0", "mrher_commit": "a" * 40, "cpu": "Another CPU (AVX512, bf16 native)"}))
    provenance.note_resume(tmp_path)
    provenance.note_resume(tmp_path)  # the same CPU and commit again: recorded once
    record = json.loads((tmp_path / "versions.json").read_text())
    assert record["resumed_on"] == [provenance.cpu()]
    commit = provenance.git_commit()
    assert record.get("resumed_with") == ([commit] if commit else None)


def test_sigkill_mid_epoch_loses_at_most_that_epoch(tmp_path):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    args = ["--algo", "her", "--env", "FetchReach", "--epochs", "3"]
    train(straight, *args)
    cmd = [sys.executable, "-m", "mrher.cli", "train", "--out", str(killed), *TINY, *args,
           "--episodes-per-epoch", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill once the first epoch is checkpointed, while the second is in flight
    deadline = time.time() + 120
    while not (killed / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (killed / "checkpoint.pt").exists()
    assert main(["train", "--resume", str(killed)]) == 0
    assert rows(killed) == rows(straight)


def test_corrupt_checkpoint_is_a_clear_error(tmp_path, capsys):
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    data = (run / "checkpoint.pt").read_bytes()
    (run / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mrher: error: checkpoint") and "corrupt" in err
    assert len(err.splitlines()) == 1


def test_an_epoch_rewrites_only_the_buffer_chunks_its_episodes_went_to(tmp_path, monkeypatch):
    monkeypatch.setattr(mrher.buffer, "CHUNK_EPISODES", 3)
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")  # 2 episodes an epoch
    chunks = run / checkpoint.CHUNKS
    (first,) = sorted(chunks.iterdir())
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 0  # episodes 2, 3
    names = sorted(p.name for p in chunks.iterdir())
    assert len(names) == 2 and first.name not in names  # the partial chunk's old file is gone
    mtime = os.stat(chunks / names[0]).st_mtime_ns
    assert main(["train", "--resume", str(run), "--epochs", "3"]) == 0  # episodes 4, 5
    after = sorted(chunks.iterdir())
    assert after[0].name == names[0] and after[1].name != names[1]  # chunk 0 is full
    assert os.stat(after[0]).st_mtime_ns == mtime  # ... so its file was not written again
    resumed = Run.from_dir(run)
    assert resumed.buffer.n_stored == 6


@pytest.mark.parametrize("damage", ["missing", "corrupt"])
def test_a_damaged_buffer_chunk_is_a_clear_error(tmp_path, capsys, damage):
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    (chunk,) = (run / checkpoint.CHUNKS).iterdir()
    if damage == "missing":
        chunk.unlink()
    else:
        chunk.write_bytes(chunk.read_bytes()[:-100])
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mrher: error:") and damage in err and chunk.name in err
    assert len(err.splitlines()) == 1


def test_mismatched_checkpoint_is_a_clear_error(tmp_path, capsys):
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    cfg = (run / "config.json").read_text().replace('"batch_size": 16', '"batch_size": 32')
    (run / "config.json").write_text(cfg)
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 2
    err = capsys.readouterr().err
    assert "does not match" in err and "batch_size=16" in err


def test_existing_run_is_not_overwritten(tmp_path, capsys):
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    assert main(["train", "--out", str(run), *TINY, "--algo", "her", "--env", "FetchReach"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_eval_and_plot(tmp_path, capsys):
    run = tmp_path / "run"
    train(run, "--algo", "her", "--env", "FetchReach", "--epochs", "1")
    assert main(["eval", str(run), "--episodes", "3"]) == 0
    assert "success" in capsys.readouterr().out
    out = tmp_path / "curve.png"
    assert main(["plot", str(run), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_denormals_flush_by_default_and_old_runs_keep_them(tmp_path):
    from mrher.config import Config, resolve
    from mrher.train import Run

    def denormals_kept() -> bool:  # a float32 denormal survives conversion and a multiply
        return (torch.tensor([1e-40]) * 1.0).item() > 0.0

    cfg = resolve({"algo": "her", "env": "FetchReach", "progress": False, "tensorboard": False})
    try:
        Run(cfg, tmp_path / "new")
        assert not denormals_kept()  # flushed: Adam's decayed moments cost nothing
        # a config.json written before the field existed resumes with denormals kept
        old = Config.from_dict({k: v for k, v in cfg.to_dict().items()
                                if k != "flush_denormals"})
        assert old.flush_denormals is False
        Run(old, tmp_path / "old")
        assert denormals_kept()
    finally:
        torch.set_flush_denormal(False)


def test_a_diverged_run_stops_keeps_its_last_good_checkpoint_and_resumes(tmp_path, capsys,
                                                                        monkeypatch):
    from mrher.ddpg import DDPG

    run = tmp_path / "run"
    straight = tmp_path / "straight"
    args = ["--algo", "her", "--env", "FetchReach"]
    train(straight, *args, "--epochs", "2")
    train(run, *args, "--epochs", "1")
    good = (run / "checkpoint.pt").read_bytes()
    real = DDPG.update

    def poisoned(self, batch, j):  # a NaN enters the critic during epoch 2
        info = real(self, batch, j)
        with torch.no_grad():
            next(self.critic.parameters())[0, 0] = float("nan")
        return info

    monkeypatch.setattr(DDPG, "update", poisoned)
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "diverged at epoch 2" in err and "critic" in err
    assert (run / "checkpoint.pt").read_bytes() == good
    assert len(rows(run)) == 1
    monkeypatch.setattr(DDPG, "update", real)
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 0
    assert rows(run) == rows(straight)


def test_episode_steps_sets_the_horizon_and_a_two_object_run_logs_its_relay(tmp_path):
    train(tmp_path / "p", "--algo", "rher", "--env", "Push2", "--epochs", "1",
          "--episode-steps", "7")
    (row,) = rows(tmp_path / "p")
    assert row["env_steps"] == str(2 * 7)  # two training episodes of 7 steps
    assert 0.0 <= float(row["test_success_relay"]) <= 1.0
    run = Run.from_dir(tmp_path / "p", tensorboard=False)
    assert run.T == 7 and run.buffer.obs.shape[1] == 8
    assert run.evaluate(1)[1][0].actions.shape[0] == 7
    # one object: the relay is the task's own policy, so no relay column
    train(tmp_path / "f", "--algo", "rher", "--env", "FetchPush", "--epochs", "1")
    assert "test_success_relay" not in rows(tmp_path / "f")[0]


def test_sges_actor_is_checked_and_old_runs_keep_the_tasks_policy(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "x"), "--sges-actor", "relay"]) == 2
    assert "--sges-actor 'relay'" in capsys.readouterr().err
    from mrher.config import Config

    assert Config.from_dict({}).sges_actor == "task"  # a config.json from before the field
    assert Config().sges_actor == "subtask"


def test_stop_by_stops_after_a_whole_epoch_and_the_resume_equals_uninterrupted(tmp_path,
                                                                                capsys):
    args = [*TINY, "--algo", "her", "--env", "FetchReach", "--epochs", "3"]
    assert main(["train", "--out", str(tmp_path / "straight"), *args]) == 0
    past = "2000-01-01T00:00"
    # a fresh run has no pace yet: it trains its first epoch, then stops before the second
    assert main(["train", "--out", str(tmp_path / "stopped"), *args, "--stop-by", past]) == 4
    out = capsys.readouterr().out
    assert "stopped at epoch 1 of 3" in out and f"--resume {tmp_path / 'stopped'}" in out
    assert len(rows(tmp_path / "stopped")) == 1
    assert "--stop-by" not in (tmp_path / "stopped" / "command.txt").read_text()
    # resumed, it has the last epoch's pace: past the time, it trains nothing
    assert main(["train", "--resume", str(tmp_path / "stopped"), "--stop-by", past]) == 4
    assert len(rows(tmp_path / "stopped")) == 1
    # with time to spare it finishes, exactly as a run never stopped
    assert main(["train", "--resume", str(tmp_path / "stopped"), "--stop-by", "3h"]) == 0
    assert rows(tmp_path / "stopped") == rows(tmp_path / "straight")
    assert main(["train", "--resume", str(tmp_path / "stopped"), "--stop-by", "soon"]) == 2
    assert "--stop-by 'soon'" in capsys.readouterr().err


def test_stop_by_reads_a_time_of_day_a_date_or_a_duration():
    import datetime as dt

    from mrher.cli import parse_stop_by

    now = dt.datetime(2026, 12, 22, 8, 30).timestamp()
    assert parse_stop_by("2h30m", now) == now + 9000
    assert parse_stop_by("90m", now) == parse_stop_by("1h30m", now) == now + 5400
    assert parse_stop_by("09:05", now) == now + 35 * 60  # today's
    assert parse_stop_by("08:00", now) == now + (24 * 60 - 30) * 60  # tomorrow's
    assert parse_stop_by("2026-12-22T09:05", now) == now + 35 * 60
    for bad in ("", "h", "25:00", "9:5", "tomorrow"):
        with pytest.raises(ConfigError, match="--stop-by"):
            parse_stop_by(bad, now)
