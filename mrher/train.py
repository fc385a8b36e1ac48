"""The training loop of paper Algorithm 1: collect a trajectory with SGES, store it, then
N_batch update iterations, each updating every subtask once (models, relabel, DDPG step).

A `Run` owns everything that a checkpoint must restore: networks, optimizers, normalizers,
replay buffer, dynamics models and every RNG. A checkpoint is written after each epoch, so a
killed run loses at most the epoch in flight, and a resumed run continues bit for bit.
"""

from __future__ import annotations

import time
from collections import defaultdict
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from mrher import checkpoint, provenance, registry
from mrher.buffer import EpisodeBuffer
from mrher.config import RESUME_FREE_FIELDS, Config, ConfigError, Diverged
from mrher.dynamics import DynamicsEnsemble
from mrher.envs import decomposition_for, get_spec, make_env
from mrher.episode import Episode, run_lockstep
from mrher.explore import explore_action, explore_scale, relay_actions, start_stage, test_actions
from mrher.logger import EpochLogger
from mrher.relabel import episode_goals, sample_batch

TEST_SEED_OFFSET = 10_000  # the test env draws its own goals, apart from training


# the logged quantities that must stay finite (with their per-subtask variants)
GUARDED = ("critic_loss", "actor_loss", "mean_q", "model_loss")


class Run:
    def __init__(self, cfg: Config, run_dir: Path | str) -> None:
        torch.set_num_threads(1)  # reproducible, and faster for these small matrices
        torch.set_flush_denormal(cfg.flush_denormals)  # per thread; see Config
        cfg = cfg.resolved()  # the algorithm's components, checked; a no-op on a saved config
        torch.manual_seed(cfg.seed)
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.spec = get_spec(cfg.env)
        self.env, self.test_env = self.make_env(), self.make_env()
        self.dec = decomposition_for(cfg.env, self.env, cfg.decompose, cfg.stage_threshold)
        space = self.env.observation_space
        self.obs_dim = space["observation"].shape[0]
        self.goal_dim = space["desired_goal"].shape[0]
        self.act_dim = self.env.action_space.shape[0]
        self.T = self.env.spec.max_episode_steps
        M = self.dec.n_subtasks
        self.buffer = EpisodeBuffer(cfg.buffer_size, self.T, self.obs_dim, self.goal_dim,
                                    self.act_dim)
        self.agent = registry.learner(cfg.learner)(cfg, self.obs_dim, self.goal_dim,
                                                   self.act_dim, M)
        self.model = None
        if registry.uses_model(cfg):
            self.model = DynamicsEnsemble(self.obs_dim, self.act_dim, cfg.model_ensemble,
                                          cfg.model_hidden, cfg.model_layers, cfg.model_lr,
                                          cfg.norm_eps, cfg.norm_clip, cfg.precision)
        self.relabeler = self._relabeler()
        self.rng = np.random.default_rng(cfg.seed)
        self.env.reset(seed=cfg.seed)  # seeds the env RNG; every episode resets again
        self.test_env.reset(seed=cfg.seed + TEST_SEED_OFFSET)
        self._test_pool: list = []  # copies of the test env for lockstep evaluation
        self.seen: dict[str, object] = {}  # extras' reads of a minibatch before the models train
        self.epoch, self.env_steps, self.wall_s = 0, 0, 0.0
        # each subtask's test success per epoch (the task's last): SGES's curriculum reads it
        self.success_history: list[list[float]] = [[] for _ in range(M)]

    def make_env(self) -> gym.Env:
        """A fresh env of this run's task and horizon."""
        return make_env(self.cfg.env, episode_steps=self.cfg.episode_steps)

    def _relabeler(self):
        model = self.model.predict if self.model is not None else None
        return registry.relabeling(self.cfg.relabel).build(self.cfg, self.dec, self.agent.act,
                                                           model)

    # --- checkpointing --------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything a resume needs to continue bit for bit."""
        def env_rng(env) -> dict:
            return env.unwrapped.np_random.bit_generator.state

        return {
            "config": self.cfg.to_dict(),
            "epoch": self.epoch, "env_steps": self.env_steps, "wall_s": self.wall_s,
            "agent": self.agent.state_dict(),
            "model": self.model.state_dict() if self.model is not None else None,
            "rng": self.rng.bit_generator.state,
            "env_rng": env_rng(self.env), "test_env_rng": env_rng(self.test_env),
            "torch_rng": torch.get_rng_state(),
            "buffer": self.buffer.state_dict(),
            "success_history": self.success_history,
        }

    def load_state_dict(self, state: dict) -> None:
        """Continue from a checkpoint of the same config (CheckpointError otherwise)."""
        checkpoint.check_config(state["config"], self.cfg)
        try:
            self.agent.load_state_dict(state["agent"])
            if self.model is not None:
                self.model.load_state_dict(state["model"])
            self.buffer.load_state_dict(state["buffer"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise checkpoint.CheckpointError(f"checkpoint does not fit this run: {e}") from None
        self.rng.bit_generator.state = state["rng"]
        self.env.unwrapped.np_random.bit_generator.state = state["env_rng"]
        self.test_env.unwrapped.np_random.bit_generator.state = state["test_env_rng"]
        torch.set_rng_state(state["torch_rng"])
        self.epoch, self.env_steps, self.wall_s = (state["epoch"], state["env_steps"],
                                                   state["wall_s"])
        # checkpoints from before the history was kept: their runs never read it
        self.success_history = state.get("success_history",
                                         [[] for _ in range(self.dec.n_subtasks)])

    def save(self) -> None:
        checkpoint.write(self.run_dir, self.state_dict())

    @classmethod
    def from_dir(cls, run_dir: Path | str, **changes) -> Run:
        """The run in `run_dir` as its last checkpoint left it, ready to train on or to
        analyse. `changes` may set the fields a resume may change (epochs, progress,
        tensorboard); nothing is written until `train()`."""
        run_dir = Path(run_dir)
        cfg = checkpoint.load_config(run_dir)
        bad = sorted(set(changes) - set(RESUME_FREE_FIELDS))
        if bad:
            raise ConfigError(f"cannot change {', '.join(bad)} when resuming {run_dir}")
        for k, v in changes.items():
            setattr(cfg, k, v)
        state = checkpoint.read(run_dir)
        run = cls(cfg, run_dir)
        run.load_state_dict(state)
        return run

    @property
    def relays(self) -> bool:
        """Whether the relay of manipulate subtasks differs from the task's own policy (several
        objects), so that its test success is logged (`test_success_relay`)."""
        return len(self.dec.objects) > 1

    @property
    def epochs(self) -> int:
        return self.cfg.epochs or self.spec.epochs

    # --- experience -----------------------------------------------------------------------
    def collect_episode(self) -> tuple[dict[str, np.ndarray], float, np.ndarray]:
        """One training trajectory with SGES. Returns the episode, its final success and the
        number of steps spent in each stage."""
        cfg, dec = self.cfg, self.dec
        od, _ = self.env.reset()
        obs = np.empty((self.T + 1, self.obs_dim), np.float32)
        acts = np.empty((self.T, self.act_dim), np.float32)
        g = np.empty((self.T, self.goal_dim), np.float32)
        stages = np.zeros(dec.n_stages)
        info: dict = {}
        start = self.start_stage()
        scale = (explore_scale(self.success_history, cfg.curriculum_window)
                 if cfg.explore_decay else None)
        for t in range(self.T):
            obs[t], g[t] = od["observation"], od["desired_goal"]
            stages[dec.stage(obs[t], g[t])] += 1
            acts[t], _ = explore_action(self.agent, dec, obs[t], g[t], self.rng, cfg.noise_eps,
                                        cfg.random_eps, cfg.sges_reach_prob, cfg.sges_actor,
                                        start, scale, cfg.random_guides)
            od, _, _, _, info = self.env.step(acts[t])
        obs[self.T] = od["observation"]
        self.env_steps += self.T
        return dict(obs=obs, g=g, actions=acts), float(info["is_success"]), stages

    @property
    def curriculum(self) -> bool:
        """Whether SGES starts from the stage the subtasks' test success says (RHER's
        multi-object curriculum, `sges_actor="curriculum"`)."""
        return self.cfg.sges_actor == "curriculum" and bool(self.dec.objects)

    def start_stage(self) -> int:
        """The subtask SGES starts from (0 without the curriculum)."""
        if not self.curriculum:
            return 0
        return start_stage(self.success_history, self.cfg.curriculum_window,
                           self.cfg.curriculum_threshold)

    def store(self, ep: dict[str, np.ndarray]) -> None:
        self.buffer.store(ep["obs"], ep["g"], ep["actions"])
        ratio = self.cfg.relabel_ratio if self.cfg.relabel != "none" else 0.0
        goals = [episode_goals(ep["obs"], ep["g"], self.dec, j, ratio, self.rng)
                 for j in range(self.dec.n_subtasks)]
        self.agent.update_normalizers(ep["obs"][: self.T], goals)
        if self.model is not None:
            self.model.update_normalizers(ep["obs"][:-1], ep["obs"][1:])

    # --- learning -------------------------------------------------------------------------
    def train_models(self, ep: np.ndarray, t: np.ndarray, updates: int) -> list[float]:
        obs, acts, obs2 = self.buffer.transitions(ep, t)
        return [self.model.train_step(obs, acts, obs2, self.rng) for _ in range(updates)]

    def trained_subtasks(self) -> list[int]:
        """The subtasks an update iteration trains, in order, one batch each: every subtask
        (paper Algorithm 1), or with the curriculum and `curriculum_train_all` off those from
        the start stage on; `curriculum_repeat_next` repeats the reach subtask after a solved
        object (RHER's multi-object learner)."""
        start = self.start_stage()
        order = list(range(0 if self.cfg.curriculum_train_all else start, self.dec.n_subtasks))
        if self.cfg.curriculum_repeat_next and start % 2 == 1 and start + 1 < order[-1]:
            # right after its first batch: the joint step still counts as the task's (TD3)
            order.insert(order.index(start + 1), start + 1)
        return order

    def update(self, log: dict[str, list[float]]) -> int:
        """N_batch iterations; each updates the `trained_subtasks` once each, or, with
        `joint_update`, makes one step on their batches together. Returns the number of
        gradient steps made."""
        cfg = self.cfg
        extras = registry.extras(cfg)
        real = cfg.batch_size - sum(e.reserve(cfg) for e in extras)
        order = self.trained_subtasks()
        for _ in range(cfg.updates_per_episode):
            batches = []
            for j in order:
                ep, t = self.buffer.sample_index(self.rng, real)
                self.seen = {e.name: e.before_model(self, ep, t) for e in extras
                             if e.before_model is not None}
                if self.model is not None:
                    log["model_loss"] += self.train_models(ep, t, cfg.model_updates_per_batch)
                batch = sample_batch(self.buffer, self.dec, j, self.relabeler,
                                     cfg.relabel_ratio, self.rng, ep, t)
                for extra in extras:
                    batch = extra.apply(self, batch, j)
                for k, v in batch.stats.items():
                    log[k + self._suffix(j)].append(v)
                if cfg.joint_update:
                    batches.append((batch, j))
                    continue
                for k, v in self.agent.update(batch, j).items():
                    log[k + self._suffix(j)].append(v)
            if batches:  # the joint step's losses are logged as the task's
                for k, v in self.agent.update_joint(batches).items():
                    log[k].append(v)
        self.agent.end_trajectory()
        return cfg.updates_per_episode * (1 if cfg.joint_update else len(order))

    # --- evaluation -----------------------------------------------------------------------
    def evaluate(self, episodes: int, j: int | None = None,
                 relay: bool = False) -> tuple[float, list[Episode]]:
        """Success rate of subtask j's deterministic policy (default: the task) on the test
        env, and its episodes (real trajectories, for the model diagnostics). With `relay`,
        the task's success when each step is acted by the manipulate subtask of the object
        being worked on (`relay_actions`). The episodes run in lockstep on copies of the test
        env, with the episodes and numbers that running them one after another would give
        (`run_lockstep`, `DDPG.act_rows`)."""
        dec = self.dec
        while len(self._test_pool) < episodes:
            self._test_pool.append(self.make_env())
        act = (partial(relay_actions, self.agent, dec) if relay
               else partial(test_actions, self.agent, dec, j=j))
        eps = run_lockstep(self.test_env, self._test_pool[:episodes], act)
        if j is None:
            wins = sum(e.success for e in eps)
        elif eps:  # the subtask's own success at the end of the episode (`reach_test`)
            wins = int(dec.test_success(
                j, np.stack([e.obs[0] for e in eps]),
                np.stack([e.last["observation"] for e in eps]),
                np.stack([e.last["desired_goal"] for e in eps]), self.cfg.reach_test).sum())
        else:
            wins = 0
        return wins / max(episodes, 1), eps

    # --- the loop -------------------------------------------------------------------------
    def columns(self) -> list[str]:
        cols = ["epoch", "env_steps", "test_success", "train_success", "critic_loss",
                "actor_loss", "mean_q", "wall_s", "updates_per_s"]
        for sub in self.dec.subtasks[:-1]:
            cols.append(f"test_success_{sub.name}")
            if not self.cfg.joint_update:  # a joint step's losses are one, logged as the task's
                cols += [f"mean_q_{sub.name}", f"critic_loss_{sub.name}"]
        if self.relays:
            cols.append("test_success_relay")
        if self.curriculum:
            cols.append("start_stage")
        if self.dec.n_subtasks > 1:
            cols += [f"stage_frac_{i}" for i in range(self.dec.n_stages)]
        if self.relabeler is not None:
            cols.append("relabel_pos_frac")
        if self.model is not None:
            cols += ["model_loss", "model_err_1step", "model_err_nstep"]
        # what the components return (registry.py): one column each
        stats = list(registry.relabeling(self.cfg.relabel).stats)
        for extra in registry.extras(self.cfg):
            stats += extra.stats
        cols += stats
        # ... and, after the task's, every other subtask's (FR on the reach subtask)
        if self.relabeler is not None:
            stats = ["relabel_pos_frac", *stats]
        for j in range(self.dec.n_subtasks - 1):
            cols += [k + self._suffix(j) for k in stats]
        return cols

    def train(self, stop_by: float | None = None) -> bool:
        """Train to `epochs`, logging and checkpointing after every epoch; return whether the
        run got there. A fresh run first writes its config.json and versions.json, so
        `Run.from_dir` can continue it; a resumed one that trains further notes the commit
        and CPU it continues with (a finished one, resumed again, trains nothing and notes
        nothing).

        With `stop_by` (a `time.time()`), the run stops cleanly, its checkpoint written,
        before an epoch that would end after it at the pace of the last epoch (a resumed
        run's first: the last one in progress.csv). A fresh run has no pace yet and trains
        its first epoch whatever the time."""
        cfg = self.cfg
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.epoch == 0:  # a fresh run (a resumed one has a checkpoint of epoch >= 1)
            (self.run_dir / "config.json").write_text(cfg.to_json() + "\n")
            provenance.write(self.run_dir)
        elif self.epoch < self.epochs:
            provenance.note_resume(self.run_dir)
        logger = EpochLogger(self.run_dir, self.columns(), cfg.tensorboard, self.epoch)
        total = self.epochs * cfg.episodes_per_epoch
        bar = tqdm(total=total, initial=self.epoch * cfg.episodes_per_epoch,
                   disable=not cfg.progress, desc=f"{cfg.algo} {cfg.env} s{cfg.seed}",
                   unit="traj", dynamic_ncols=True)
        pace = logger.last_epoch_seconds()
        try:
            while self.epoch < self.epochs:
                if stop_by is not None and pace is not None and time.time() + pace > stop_by:
                    return False
                started = time.time()
                row = self.train_epoch(bar)
                self.check_finite(row)
                logger.write(row)
                self.save()
                bar.set_postfix(test=f"{row['test_success']:.2f}", steps=self.env_steps)
                if not cfg.progress:  # a plain line per epoch for logs of background runs
                    print(f"epoch {self.epoch}/{self.epochs} env_steps {self.env_steps} "
                          f"test_success {row['test_success']:.2f} wall {row['wall_s']:.0f}s",
                          flush=True)
                pace = time.time() - started
        finally:
            bar.close()
            logger.close()
        return True

    def _suffix(self, j: int) -> str:
        """What subtask j's logged quantities are suffixed with (none for the task)."""
        return "" if j == self.dec.n_subtasks - 1 else f"_{self.dec.subtasks[j].name}"

    def check_finite(self, row: dict[str, float]) -> None:
        """Raise Diverged naming the epoch and the first non-finite quantity."""
        guarded = {k + self._suffix(j) for k in GUARDED for j in range(self.dec.n_subtasks)}
        for k, v in row.items():
            if k in guarded and not np.isfinite(v):
                raise Diverged(f"run diverged at epoch {self.epoch}: {k} is {v}; the last "
                               f"checkpoint (epoch {self.epoch - 1}) is kept")
        nets = self.agent.networks()
        if self.model is not None:
            nets["dynamics model"] = self.model.models
        for name, net in nets.items():
            if not all(torch.isfinite(p).all() for p in net.parameters()):
                raise Diverged(f"run diverged at epoch {self.epoch}: the {name}'s parameters "
                               f"are not finite; the last checkpoint (epoch {self.epoch - 1}) "
                               "is kept")

    def train_epoch(self, bar: tqdm) -> dict[str, float]:
        cfg = self.cfg
        start = time.perf_counter()
        log: dict[str, list[float]] = defaultdict(list)
        stages = np.zeros(self.dec.n_stages)
        update_s, n_updates = 0.0, 0
        start_stage = self.start_stage()  # what this epoch's episodes start from
        for _ in range(cfg.episodes_per_epoch):
            ep, success, st = self.collect_episode()
            log["train_success"].append(success)
            stages += st
            self.store(ep)
            if self.model is not None and self.buffer.n_stored == 1:
                e, t = self.buffer.sample_index(self.rng, cfg.model_warmup_batch)
                self.train_models(e, t, cfg.model_warmup_updates)
            u0 = time.perf_counter()
            n_updates += self.update(log)
            update_s += time.perf_counter() - u0
            bar.update(1)
        self.epoch += 1
        row: dict[str, float] = {"epoch": self.epoch, "env_steps": self.env_steps}
        test_rng = self.test_env.unwrapped.np_random.bit_generator
        first = test_rng.state
        row["test_success"], test_eps = self.evaluate(cfg.test_episodes)
        for j, sub in enumerate(self.dec.subtasks[:-1]):
            row[f"test_success_{sub.name}"] = self.evaluate(cfg.subtask_test_episodes, j)[0]
        if self.relays:  # on the task test's own episodes; the test RNG goes on as without it
            last, test_rng.state = test_rng.state, first
            row["test_success_relay"] = self.evaluate(cfg.test_episodes, relay=True)[0]
            test_rng.state = last
        for j in range(self.dec.n_subtasks):
            self.success_history[j].append(row["test_success" + self._suffix(j)])
        if self.curriculum:
            row["start_stage"] = start_stage
        for k, v in log.items():
            row[k] = float(np.mean(v))
        if self.dec.n_subtasks > 1:
            for i, frac in enumerate(stages / stages.sum()):
                row[f"stage_frac_{i}"] = float(frac)
        if self.model is not None and test_eps:
            row["model_err_1step"], row["model_err_nstep"] = self.model.rollout_error(
                np.stack([e.obs for e in test_eps]), np.stack([e.actions for e in test_eps]),
                self.spec.achieved, cfg.rollout_steps)
        self.wall_s += time.perf_counter() - start
        row["wall_s"] = round(self.wall_s, 2)
        row["updates_per_s"] = round(n_updates / max(update_s, 1e-9), 1)
        return row
