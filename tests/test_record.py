"""Policies on their own: save/load, tampering, and recording videos offscreen."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from conftest import TINY, rows
from mrher.cli import main
from mrher.config import ConfigError
from mrher.policy import Policy, PolicyError


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run") / "her"
    assert main(["train", "--out", str(d), *TINY, "--algo", "her", "--env", "FetchReach",
                 "--epochs", "1"]) == 0
    return d


def test_record_writes_every_frame(run_dir, tmp_path, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "one.gif"
    assert main(["record", str(run_dir), "--episodes", "1", "--size", "32", "--out",
                 str(out)]) == 0
    frames = imageio.mimread(out)
    assert len(frames) == 51  # the reset frame and one per step of a 50-step episode
    assert frames[0].shape[:2] == (32, 32)
    assert "51 frames" in capsys.readouterr().out


def test_record_rejects_unknown_formats(run_dir, tmp_path, capsys):
    assert main(["record", str(run_dir), "--out", str(tmp_path / "x.avi")]) == 2
    assert "x.avi" in capsys.readouterr().err


def test_missing_renderer_names_the_package(monkeypatch):
    from mrher import record

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setitem(sys.modules, "mujoco.egl", None)  # import fails: no libEGL
    monkeypatch.setitem(sys.modules, "mujoco.osmesa", None)
    with pytest.raises(ConfigError, match="libegl1"):
        record.choose_gl_backend()


def test_export_records_where_the_policy_was_taken(run_dir, tmp_path, capsys):
    out = tmp_path / "FetchReach.pt"
    assert main(["export", str(run_dir), "--out", str(out), "--episodes", "2"]) == 0
    _, meta = Policy.load(out)
    last = rows(run_dir)[-1]
    assert (meta["epoch"], meta["env_steps"]) == (1, int(last["env_steps"]))
    assert meta["env"] == "FetchReach" and meta["episodes"] == 2
    assert meta["command"] == (run_dir / "command.txt").read_text().strip()
    assert f"epoch 1 ({last['env_steps']} env steps)" in capsys.readouterr().out


def test_policy_roundtrip_and_tampering(run_dir, tmp_path):
    policy = Policy.from_run(run_dir)
    path = tmp_path / "policy.pt"
    policy.save(path, {"success": 1.0})
    again, meta = Policy.load(path)
    assert meta == {"success": 1.0}
    obs, goal = np.ones(10, np.float32), np.full(3, 1.3, np.float32)
    np.testing.assert_array_equal(policy.act(obs, goal), again.act(obs, goal))
    data = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 3])
    with pytest.raises(PolicyError, match="corrupt"):
        Policy.load(tmp_path / "cut.pt")
    garbled = bytearray(data)
    garbled[len(garbled) // 2: len(garbled) // 2 + 64] = b"\x00" * 64
    (tmp_path / "garbled.pt").write_bytes(bytes(garbled))
    with pytest.raises(PolicyError):
        Policy.load(tmp_path / "garbled.pt")


SHIPPED = sorted(p.stem for p in __import__("mrher.policy", fromlist=["PRETRAINED"])
                 .PRETRAINED.glob("*.pt"))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_reaches_its_stated_success(name):
    from mrher.policy import evaluate, pretrained_path

    policy, meta = Policy.load(pretrained_path(name))
    assert pretrained_path(name).stat().st_size < 1024 * 1024
    assert meta["env"] == name and meta["command"].startswith("mrher train")
    n, p = 20, meta["success"]
    got = evaluate(policy, n, seed=1000)  # seeds the export never saw
    assert got >= p - 3 * (p * (1 - p) / n) ** 0.5 - 1 / n


def test_cli_eval_pretrained_and_errors(capsys):
    assert main(["eval", "--pretrained", SHIPPED[0], "--episodes", "2"]) == 0
    assert "shipped with" in capsys.readouterr().out
    assert main(["eval", "--pretrained", "NoSuchTask"]) == 2
    assert "NoSuchTask" in capsys.readouterr().err
    assert main(["eval"]) == 2


def test_policy_reads_a_run_without_its_replay_buffer(run_dir, tmp_path, capsys):
    """An export needs only the agent: a run copied without its buffer chunks (say, fetched
    without them) still gives the same policy, while a resume of it is still refused."""
    import shutil

    from mrher.checkpoint import CHUNKS

    bare = tmp_path / "bare"
    shutil.copytree(run_dir, bare, ignore=shutil.ignore_patterns(CHUNKS))
    assert not (bare / CHUNKS).exists() and (run_dir / CHUNKS).is_dir()
    obs, goal = np.ones(10, np.float32), np.full(3, 1.3, np.float32)
    np.testing.assert_array_equal(Policy.from_run(bare).act(obs, goal),
                                  Policy.from_run(run_dir).act(obs, goal))
    assert main(["train", "--resume", str(bare), "--epochs", "2"]) == 2
    assert "missing its replay buffer chunk" in capsys.readouterr().err
