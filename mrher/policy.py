"""A trained policy on its own: the actor and its normalizers, without the training state.

`Policy.from_run(RUN_DIR)` takes it from a run's checkpoint; `save`/`load` write and read a
small file (tensors and plain values only, read with `weights_only=True`: loading never runs
pickled code). `act` is the deterministic main-task action used at test time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mrher.config import Config
from mrher.ddpg import DDPG
from mrher.episode import run_episode

FORMAT = "mrher-policy-1"


def _digest(state: dict, meta: dict) -> str:
    """SHA-256 over every weight and statistic: a changed byte is a load error, not a policy
    that silently acts differently."""
    import hashlib
    import json

    h = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
    for k, v in sorted(state["actor"].items()):
        h.update(k.encode())
        h.update(v.detach().contiguous().numpy().tobytes())
    h.update(json.dumps([state["o_norm"], state["g_norms"]], sort_keys=True).encode())
    return h.hexdigest()


class PolicyError(RuntimeError):
    """A policy file that is missing, truncated, tampered with or of another format."""


PRETRAINED = Path(__file__).parent / "pretrained"


def pretrained_path(name: str) -> Path:
    """The shipped policy file for a task short name (mrher/pretrained/NAME.pt)."""
    path = PRETRAINED / f"{name}.pt"
    if not path.exists():
        have = sorted(p.stem for p in PRETRAINED.glob("*.pt"))
        raise PolicyError(f"no pretrained policy {name!r}; shipped: {', '.join(have) or 'none'}")
    return path


def evaluate(policy: Policy, episodes: int, seed: int) -> float:
    """Success rate of the deterministic policy over `episodes` episodes seeded seed, seed+1..."""
    from mrher.envs import make_env

    env = make_env(policy.env_name, episode_steps=policy.cfg.episode_steps)
    return sum(run_episode(env, policy.act, seed=seed + e).success
               for e in range(episodes)) / episodes


class Policy:
    def __init__(self, cfg: Config, dims: dict[str, int], state: dict) -> None:
        self.cfg, self.dims, self.env_name = cfg, dims, cfg.env
        self.agent = DDPG(cfg, dims["obs"], dims["goal"], dims["act"], dims["subtasks"])
        self.agent.actor.load_state_dict(state["actor"])
        self.agent.o_norm.load_state_dict(state["o_norm"])
        for norm, s in zip(self.agent.g_norms, state["g_norms"], strict=True):
            norm.load_state_dict(s)
        self.main = dims["subtasks"] - 1
        self.epoch: int | None = None  # the checkpoint's, when made by `from_run`
        self.env_steps: int | None = None

    def act(self, obs: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """The main task's deterministic action (act_dim,) for one observation."""
        return self.agent.act(np.asarray(obs, np.float32)[None],
                              np.asarray(desired_goal, np.float32)[None], self.main)[0]

    @classmethod
    def from_run(cls, run_dir: Path) -> Policy:
        from mrher import checkpoint
        from mrher.envs import make_env

        cfg = checkpoint.load_config(run_dir)
        saved = checkpoint.read(run_dir, buffer=False)
        state = saved["agent"]
        env = make_env(cfg.env, episode_steps=cfg.episode_steps)
        space = env.observation_space
        dims = {"obs": space["observation"].shape[0], "goal": space["desired_goal"].shape[0],
                "act": env.action_space.shape[0], "subtasks": len(state["g_norms"])}
        policy = cls(cfg, dims, state)
        # a run still training keeps moving; the export records where it was taken
        policy.epoch, policy.env_steps = int(saved["epoch"]), int(saved["env_steps"])
        return policy

    def save(self, path: Path, meta: dict) -> None:
        a = self.agent
        state = {"actor": a.actor.state_dict(), "o_norm": a.o_norm.state_dict(),
                 "g_norms": [n.state_dict() for n in a.g_norms]}
        torch.save({"format": FORMAT, "config": self.cfg.to_dict(), "dims": self.dims,
                    "meta": meta, "state": state, "sha256": _digest(state, meta)}, path)

    @classmethod
    def load(cls, path: Path) -> tuple[Policy, dict]:
        if not path.exists():
            raise PolicyError(f"no policy file {path}")
        try:
            blob = torch.load(path, weights_only=True)
            if blob.get("format") != FORMAT:
                raise ValueError("format")
            if blob["sha256"] != _digest(blob["state"], blob["meta"]):
                raise ValueError("checksum")
            return cls(Config.from_dict(blob["config"]), blob["dims"], blob["state"]), \
                blob["meta"]
        except Exception as e:
            why = "checksum mismatch" if str(e) == "checksum" else type(e).__name__
            raise PolicyError(f"policy file {path} is corrupt, tampered with or not an mrher "
                              f"policy ({why})") from None
