"""The run configuration: one typed dataclass, the single source of truth for the CLI and files.

Every field is a hyperparameter a user may override on the command line
(`--batch-size 128`, `--relabel future`). Defaults are the paper's protocol (section 5.3) and the
openai-baselines HER defaults that RHER and MHER also use; a named algorithm (see `algos.py`)
sets the component fields (`relabel`, `decompose`, `random_eps`, ...) that are left None.

`Config.resolved()` (or `resolve(overrides)`) fills those in and checks every field against its
domain, once, for the command line, sweeps, tests and Python alike:

    from mrher.config import Config
    cfg = Config(algo="rher", env="FetchPush", seed=1).resolved()
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any


@dataclass
class Config:
    # --- run -------------------------------------------------------------------------------
    algo: str = "mrher"
    """Named algorithm (see `mrher.algos.ALGOS`); it sets the component fields below."""
    env: str = "FetchPush"
    """Task short name (see `mrher.envs.ENVS`)."""
    episode_steps: int = 0
    """Horizon T of training and test episodes; 0 takes the task's (50 per object). RHER's
    multi-object code uses 60 steps for two objects."""
    seed: int = 0
    """Seeds numpy, torch and the environment (MuJoCo resets through the env's own RNG)."""
    epochs: int = 0
    """Epochs to train; 0 means the task's paper budget (Push 30, PickAndPlace 100, ...)."""
    episodes_per_epoch: int = 50
    """Training trajectories per epoch (one rollout worker)."""
    updates_per_episode: int = 40
    """N_batch: update iterations after each trajectory; each updates every subtask once."""
    batch_size: int = 256
    """Transitions per minibatch."""
    test_episodes: int = 50
    """Deterministic test trajectories after each epoch."""
    subtask_test_episodes: int = 10
    """Test trajectories per non-final subtask, acting with that subtask's policy (RHER logs)."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (FIFO over whole episodes)."""
    joint_update: bool = False
    """Each iteration makes one gradient step on the concatenation of the trained subtasks'
    batches (RHER's multi-object learner, at `batch_size` transitions per subtask) instead of
    one step per subtask."""
    terminal_at_goal: bool = False
    """A relabeled transition whose goal is exactly phi(s_{t+1}) ends its episode: its target
    is the reward alone (RHER's multi-object code ends the HER copies whose goal is the next
    step's). Off, Fetch episodes only truncate and every target bootstraps."""
    # --- the learner (DDPG, or TD3) --------------------------------------------------------
    learner: str = "ddpg"
    """ddpg (the paper's) | td3: twin critics, target policy smoothing, delayed actor updates
    (RHER's multi-object code; mrher/td3.py)."""
    policy_delay: int = 2
    """learner=td3: the actor steps on every policy_delay-th update of each subtask (of the
    joint step, with `joint_update`)."""
    target_noise: float = 0.2
    """learner=td3: std of the Gaussian noise on the target actor's actions."""
    target_noise_clip: float = 0.5
    """learner=td3: that noise is clipped to +-target_noise_clip."""
    hidden: int = 256
    """Hidden units per layer of actor and critic."""
    layers: int = 3
    """Hidden layers of actor and critic."""
    lr_actor: float = 1e-3
    """Adam learning rate of the actor."""
    lr_critic: float = 1e-3
    """Adam learning rate of the critic."""
    gamma: float = 0.98
    """Discount, 1 - 1/T for T = 50; targets are clipped to [-1/(1-gamma), 0]."""
    polyak: float = 0.95
    """Target-network averaging: target <- polyak * target + (1 - polyak) * online."""
    polyak_every: str = "trajectory"
    """When the targets are averaged: trajectory = once after each trajectory's updates
    (baselines, the paper) | actor_step = after every actor step (RHER's multi-object TD3,
    with polyak 0.99: about 0.18 of the way per trajectory at 40 updates and TD3's delay 2,
    against 0.05)."""
    action_l2: float = 1.0
    """Weight of the actor's L2 penalty (`actor_penalty` says on what)."""
    actor_penalty: str = "action"
    """What action_l2 penalises: action = the squared tanh output (baselines, the paper) |
    q = the squared Q(s, pi(s)) the actor maximises (RHER's multi-object TD3)."""
    noise_eps: float = 0.2
    """Std of the Gaussian action noise during training (fraction of the action bound)."""
    random_eps: float | None = None
    """Probability of a uniformly random action; None takes the algorithm's rate (paper 5.3)."""
    clip_obs: float = 200.0
    """Observations and goals are clipped to +-clip_obs before normalization."""
    norm_eps: float = 0.01
    """Lower bound on the normalizers' std."""
    norm_clip: float = 5.0
    """Normalized inputs are clipped to +-norm_clip."""
    # --- relabeling ------------------------------------------------------------------------
    relabel: str | None = None
    """Relabeler: none | future (HER) | mbr (MHER) | foresight (FR); None takes the algorithm's."""
    relabel_ratio: float = 0.8
    """Fraction of sampled transitions whose goal is relabeled (HER future_p, k = 4)."""
    # --- decomposition and SGES (RHER) -----------------------------------------------------
    decompose: bool | None = None
    """Decompose the task into reach/manipulate subtasks with SGES exploration (DR-SGES);
    None takes the algorithm's."""
    goal_encoding: str = "slot"
    """How the subtask is given to actor and critic: slot (RHER) | onehot."""
    stage_threshold: float = 0.0
    """d of paper eq. 4.2: the gripper has reached the object within this distance; 0 takes
    the task's value (0.03 as in the paper, 0.05 for FetchPush, whose closed gripper cannot
    come within 0.03 of the cube's centre)."""
    sges_reach_prob: float = 0.5
    """SGES: probability of acting with the reach policy while the object is not reached."""
    sges_actor: str = "subtask"
    """SGES with several objects: who acts when the reach guide does not, subtask = the
    manipulate subtask of the object being worked on, task = the task's own policy (with one
    object both are the task's policy); curriculum = RHER's multi-object rule: from
    s = max(stage, start stage), s's policy with probability `sges_reach_prob`, else the next
    subtask's (see `mrher.explore`)."""
    curriculum_window: int = 10
    """Epochs over which each subtask's test success is averaged, for the curriculum
    (sges_actor=curriculum) and for `explore_decay`."""
    curriculum_threshold: float = 0.8
    """sges_actor=curriculum: the start stage is the last subtask whose averaged test success
    reaches this."""
    curriculum_train_all: bool = True
    """sges_actor=curriculum: update every subtask at every iteration; False updates only the
    subtasks from the start stage on, as RHER's multi-object code (solved earlier subtasks
    are no longer trained)."""
    curriculum_repeat_next: bool = False
    """sges_actor=curriculum: while the start stage is an object's manipulate subtask (that
    object solved), each iteration gives the next object's reach subtask a second batch, as
    RHER's multi-object learner samples that stage's buffer twice."""
    explore_decay: bool = False
    """Scale the action noise and the random-action rate by 1 - the acting subtask's test
    success averaged over the last `curriculum_window` epochs (RHER's multi-object code)."""
    random_guides: bool = False
    """Random actions may replace the reach guides' actions too (RHER's multi-object code; its
    one-object code, and so the default, never replaces a guide's action)."""
    reach_test: str = "reached"
    """When a reach subtask's test episode succeeds: reached = its own reward at the last step
    (the gripper at the object, every other object held); moved = RHER's multi-object test,
    that or the object has moved more than 1 cm from where it started while the objects
    before it are placed. The curriculum's start stage is computed from these tests."""
    # --- dynamics models (MHER, MRHER) -----------------------------------------------------
    model_ensemble: int = 3
    """Members of the delta-state ensemble; predictions use the ensemble mean."""
    model_hidden: int = 256
    """Hidden units per layer of each dynamics model."""
    model_layers: int = 4
    """Hidden layers of each dynamics model."""
    model_lr: float = 1e-3
    """Adam learning rate of the dynamics models."""
    model_updates_per_batch: int = 2
    """Model updates on each sampled minibatch (paper 5.3); each trains one random member."""
    model_warmup_updates: int = 100
    """Model updates at batch `model_warmup_batch` after the first stored trajectory."""
    model_warmup_batch: int = 512
    """Batch size of the warm-up model updates."""
    rollout_steps: int = 3
    """n: virtual steps of FR (MBR uses `mbr_steps`)."""
    rollout_noise: float = 0.2
    """Gaussian noise on the rollout policy's actions."""
    fr_next_subtask: bool = False
    """FR rolls out with the next subtask's policy instead of the trained subtask's."""
    fr_reset_threshold: float = 0.0
    """Eq. 4.4's goal-reset distance (m): 0 = the subtask's reward threshold, < 0 = no reset."""
    mbr_steps: int = 5
    """Horizon of MHER's model-based relabeling rollout from s_{t+1}."""
    gcsl_norm: str = "mher"
    """How the GCSL term is averaged: mher = over action dimensions and the whole batch, the
    rows not relabeled masked to zero (MHER's code, the scale alpha = 3 was tuned for);
    relabeled = summed over action dimensions, averaged over the relabeled rows (5x MHER's at
    4 action dims and ratio 0.8; runs made before this field existed)."""
    gcsl_alpha: float | None = None
    """Weight of MHER's supervised actor term alpha*||a - pi(s, g')||^2 on relabeled samples;
    None takes the algorithm's (0 but for MHER)."""
    # --- imagination and curiosity (IHER; see mrher/imagine.py) ---------------------------
    imagine_ratio: float | None = None
    """Fraction of each minibatch made of imaginary model transitions (IHER); None takes the
    algorithm's."""
    imagine_steps: int = 3
    """Imaginary rollouts keep one step chosen uniformly among the first `imagine_steps`."""
    curiosity_scale: float | None = None
    """Weight of the curiosity bonus min(model error, 1) added to real rewards (IHER); None
    takes the algorithm's."""
    # --- numerics --------------------------------------------------------------------------
    precision: str = "bf16"
    """fp32 | bf16: the hidden layers of actor, critic and dynamics models multiply in
    bfloat16 (AMX; emulated in fp32 on CPUs without native bf16), from copies
    of fp32 master weights; optimizers, targets, losses and normalizers stay fp32
    (mrher/nets.py). Runs made before this field existed are fp32."""
    flush_denormals: bool = True
    """Flush denormal floats to zero (CPU FTZ/DAZ): Adam's moments of rarely-active weights
    decay into denormals, on which the CPU is many times slower (results/benchmarks). Runs
    made before this field existed had it off (`LEGACY_DEFAULTS`)."""
    # --- logging ---------------------------------------------------------------------------
    progress: bool = True
    """Show a progress bar."""
    tensorboard: bool = True
    """Write TensorBoard events beside progress.csv."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def resolved(self) -> Config:
        """A copy with the algorithm's components and the task's budget filled in, checked
        against every field's domain (ConfigError naming the flag and the value)."""
        from mrher.algos import ALGOS, COMPONENTS
        from mrher.envs import UnknownEnv, get_spec

        if self.algo not in ALGOS:
            raise ConfigError(f"--algo {self.algo!r}: unknown; valid: {', '.join(ALGOS)}")
        values = self.to_dict()
        for name, default in COMPONENTS.items():
            if values[name] is None:
                values[name] = ALGOS[self.algo].get(name, default)
        try:
            spec = get_spec(self.env)
        except UnknownEnv as e:
            raise ConfigError(f"--env {self.env!r}: {e}") from None
        cfg = Config(**values)
        validate(cfg)
        if cfg.decompose and spec.decomposition is None:
            raise ConfigError(f"--env {cfg.env!r} has no task decomposition; "
                              f"algo {cfg.algo!r} needs one")
        if cfg.epochs == 0:
            cfg.epochs = spec.epochs
        if cfg.stage_threshold == 0:
            cfg.stage_threshold = spec.stage_threshold
        return cfg

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Config:
        """A saved config; fields it predates take the value they had then."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"unknown config key(s): {', '.join(unknown)}")
        return cls(**{**LEGACY_DEFAULTS, **d})


# What a field added after runs were made meant for those runs (their config.json lacks it),
# where that differs from its default for new runs: a resume continues with the same numerics.
LEGACY_DEFAULTS: dict[str, Any] = {"flush_denormals": False, "precision": "fp32",
                                   "gcsl_norm": "relabeled", "sges_actor": "task"}


class ConfigError(ValueError):
    """A bad configuration value; the CLI prints it as one line and exits with code 2."""


class Diverged(RuntimeError):
    """A non-finite loss, Q value or parameter (`Run.check_finite`): the run stops before the
    epoch is logged or checkpointed, so the last checkpoint is the last good state. The CLI
    prints it as one line and exits with code 3."""


def resolve(overrides: dict[str, Any]) -> Config:
    """Defaults, then the named algorithm's components, then `overrides` (None values are
    ignored, as for flags not given); resolved and validated."""
    names = {f.name for f in dataclasses.fields(Config)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ConfigError(f"unknown config field(s): {', '.join(unknown)}")
    epochs = overrides.get("epochs")
    if isinstance(epochs, int) and epochs <= 0:  # the field's 0 means "the task's budget"
        raise ConfigError(f"--epochs {epochs}: must be positive")
    return Config(**{k: v for k, v in overrides.items() if v is not None}).resolved()


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


# Each field's domain: (kind, low, high, low_open, high_open) for numbers, or the valid words.
_UNIT = ("float", 0.0, 1.0, False, False)
_NONNEG = ("float", 0.0, math.inf, False, True)
_POS = ("float", 0.0, math.inf, True, True)
DOMAINS: dict[str, tuple] = {
    "seed": ("int", 0, math.inf, False, True),
    "epochs": ("int", 0, math.inf, False, True),  # 0: the task's budget
    "episode_steps": ("int", 0, math.inf, False, True),  # 0: the task's horizon
    **{n: ("int", 1, math.inf, False, True) for n in (
        "episodes_per_epoch", "updates_per_episode", "batch_size", "buffer_size", "hidden",
        "layers", "model_ensemble", "model_hidden", "model_layers", "model_warmup_batch",
        "rollout_steps", "mbr_steps", "imagine_steps", "curriculum_window", "policy_delay")},
    **{n: ("int", 0, math.inf, False, True) for n in (
        "test_episodes", "subtask_test_episodes", "model_updates_per_batch",
        "model_warmup_updates")},
    **{n: _POS for n in ("lr_actor", "lr_critic", "model_lr", "clip_obs", "norm_eps",
                         "norm_clip")},
    "gamma": ("float", 0.0, 1.0, True, True),
    **{n: _UNIT for n in ("polyak", "random_eps", "relabel_ratio", "sges_reach_prob",
                          "imagine_ratio", "curriculum_threshold")},
    **{n: _NONNEG for n in ("action_l2", "noise_eps", "rollout_noise", "gcsl_alpha",
                            "curiosity_scale", "stage_threshold", "target_noise",
                            "target_noise_clip")},
    "fr_reset_threshold": ("float", -math.inf, math.inf, True, True),  # < 0: never reset
    # relabel, learner: the names in mrher.registry.RELABELERS and LEARNERS
    "goal_encoding": ("slot", "onehot"),
    "precision": ("fp32", "bf16"),
    "gcsl_norm": ("mher", "relabeled"),
    "sges_actor": ("subtask", "task", "curriculum"),
    "reach_test": ("reached", "moved"),
    "polyak_every": ("trajectory", "actor_step"),
    "actor_penalty": ("action", "q"),
}


def validate(cfg: Config) -> None:
    """Raise ConfigError for the first field outside its domain."""
    for f in dataclasses.fields(Config):
        name, value = f.name, getattr(cfg, f.name)
        dom = DOMAINS.get(name)
        if name == "relabel":
            from mrher.registry import relabeler_names

            dom = relabeler_names()
        elif name == "learner":
            from mrher.registry import learner_names

            dom = learner_names()
        if f.type.startswith("bool"):
            if not isinstance(value, bool):
                raise ConfigError(f"{flag(name)} {value!r}: must be true or false")
        elif dom is None:  # algo, env: checked by name where they are looked up
            if not isinstance(value, str):
                raise ConfigError(f"{flag(name)} {value!r}: must be a name")
        elif dom[0] in ("int", "float") and len(dom) == 5:
            kind, lo, hi, lo_open, hi_open = dom
            ok_type = (isinstance(value, int) if kind == "int" else
                       isinstance(value, int | float)) and not isinstance(value, bool)
            if not ok_type or not math.isfinite(value):
                raise ConfigError(f"{flag(name)} {value!r}: must be a finite {kind}")
            if value < lo or value > hi or (lo_open and value == lo) or (hi_open and value == hi):
                lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
                raise ConfigError(f"{flag(name)} {value!r}: must lie in {lb}{lo:g}, {hi:g}{rb}")
        elif value not in dom:
            raise ConfigError(f"{flag(name)} {value!r}: unknown; valid: {', '.join(dom)}")


# Fields that only change logging, not the numbers of a run: a resume may change them.
COSMETIC_FIELDS = ("progress", "tensorboard")

# Fields compared when a run is resumed (all of them except the cosmetic ones and `epochs`,
# which a resume may extend).
RESUME_FREE_FIELDS = (*COSMETIC_FIELDS, "epochs")


def field_docs() -> dict[str, str]:
    """The docstring under each field, for `--help` (read from this module's source)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(Config))
    docs: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, nxt in zip(body, body[1:], strict=False):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr):
            if isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
                docs[node.target.id] = nxt.value.value  # type: ignore[union-attr]
    return docs

