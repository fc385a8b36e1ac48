"""Named sweep specs: the paper's Table 1 and Figures 3-5, and a smoke sweep for CI.

A job is one run: (label, algo, env, seed, overrides). Its directory is
ROOT/label/env/seedN, where the label is the algorithm's name plus a tag for its overrides
(`mrher-n5`), so runs of one cell sit side by side and `mrher table` can group them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

SEEDS = (0, 1, 2, 3, 4)
FIG3_ALGOS = ("her", "mher", "iher", "rher", "mrher")
ABLATIONS = ("mrher", "rher", "ddpg-fr", "rher-mbr")


@dataclass(frozen=True)
class Job:
    label: str
    algo: str
    env: str
    seed: int
    overrides: tuple[tuple[str, str | None], ...] = field(default=())

    def run_dir(self, root: Path) -> Path:
        return root / self.label / self.env / f"seed{self.seed}"

    def argv(self, root: Path) -> list[str]:
        """`mrher train` arguments of a fresh run."""
        extra: list[str] = []
        for k, v in self.overrides:  # a value of None is a bare flag (--no-tensorboard)
            extra += [f"--{k.replace('_', '-')}"] + ([] if v is None else [v])
        return ["train", "--algo", self.algo, "--env", self.env, "--seed", str(self.seed),
                "--out", str(self.run_dir(root)), "--no-progress", *extra]


def _grid(algos, envs, seeds, overrides=(), tag="") -> list[Job]:
    return [Job(a + tag, a, e, s, tuple(overrides)) for a in algos for e in envs for s in seeds]


def smoke(seeds=(0, 1)) -> list[Job]:
    """A few tiny epochs of three algorithms: exercises every stage of a sweep in seconds."""
    tiny = (("epochs", "2"), ("episodes_per_epoch", "2"), ("updates_per_episode", "2"),
            ("batch_size", "16"), ("test_episodes", "2"), ("subtask_test_episodes", "1"),
            ("hidden", "16"), ("model_hidden", "16"), ("model_warmup_updates", "2"),
            ("model_warmup_batch", "16"), ("no_tensorboard", None))
    jobs = []
    for algo in ("her", "rher", "mrher"):
        jobs += [Job(algo, algo, "FetchPush", s, tiny) for s in seeds]
    return jobs


def spec(name: str, seeds=SEEDS) -> list[Job]:
    envs4 = ("FetchPush", "FetchPickAndPlace", "Drawer", "Insert")
    if name == "smoke":
        return smoke(seeds[:2])
    if name == "table1":
        # 5 seeds where Table 1 compares (the relay pair, and IHER on FetchPush, the baseline
        # the paper puts nearest); 2 for the baselines whose flat curve is the expected result
        both, two = ("FetchPush", "FetchPickAndPlace"), seeds[:2]
        return (_grid(("rher", "mrher"), both, seeds) + _grid(("iher",), ("FetchPush",), seeds)
                + _grid(("her",), both, two) + _grid(("iher",), ("FetchPickAndPlace",), two))
    if name == "fig3":
        # at least 2 seeds per curve, and Table 1's 5 where the cell is one of its
        return _merged(_grid(FIG3_ALGOS, envs4, seeds[:2]), spec("table1", seeds))
    if name == "fig4":
        # 2 seeds per n (the figure compares FR's horizons, not the relay with its baselines);
        # n = 3 is the default: those runs are plain `mrher`, and on PickAndPlace Table 1's 5
        jobs = []
        for n in (1, 3, 5, 7):
            jobs += _grid(("mrher",), ("FetchPickAndPlace", "Drawer"), seeds[:2],
                          (("rollout_steps", str(n)),) if n != 3 else (),
                          tag=f"-n{n}" if n != 3 else "")
        return _merged(jobs, spec("table1", seeds))
    if name == "fig5":
        # 2 seeds per arm, with the control beside plain rher: the only other "no FR" arm
        # differs from MRHER in its random-action rate too
        return _grid(ABLATIONS, ("Drawer",), seeds[:2]) + control(("Drawer",), seeds[:2])
    if name == "control":
        return control(("FetchPush", "FetchPickAndPlace"), seeds)
    if name == "fr-reset":
        # our ablation of eq. 4.4 (docs/investigations): on FetchPush the 5 cm reset turns
        # almost every FR goal back into phi(s_k); no reset, and a 5 mm one, beside plain mrher
        # (2 seeds each, as the evidence issue asks)
        jobs = []
        for tag, d in FR_RESET.items():
            jobs += _grid(("mrher",), ("FetchPush",), seeds[:2], (("fr_reset_threshold", d),),
                          tag=f"-{tag}")
        return jobs
    if name == "multi":
        # two cubes one after the other (Push2 to 500K env steps, Stack2 to 1M), with RHER's
        # multi-object settings on TD3: on Push2 the other settings tried kept the task's test
        # success at or near 0 (docs/investigations/README.md, "Push2"). HER, which
        # is expected to stall, with the same learner, episodes and batches on one seed and,
        # on Stack2, over its first 250K steps only
        two, one = seeds[:2], seeds[:1]
        her = (("episode_steps", "60"), ("batch_size", "512"), ("terminal_at_goal", None)) + TD3
        return (_grid(("rher", "mrher"), ("Push2",), two, RHER_CODE + TD3 + _epochs(500_000))
                + _grid(("rher", "mrher"), ("Stack2",), two, RHER_CODE + TD3 + _epochs(1_000_000))
                + _grid(("her",), ("Push2",), one, her + _epochs(500_000))
                + _grid(("her",), ("Stack2",), one, her + _epochs(250_000)))
    if name == "push2-rher-code":
        # Push2 with what RHER's multi-object code does besides its curriculum (the start-stage
        # SGES, 60-step episodes, its reach test, decaying exploration that also covers the
        # guides, no updates of solved subtasks, one learning step on the unsolved subtasks'
        # batches together, HER copies with the next step's goal as episode ends) at its
        # 1.2M-step budget, on DDPG and on TD3. Its batches are 2,048
        # per subtask; 512 keeps a step's cost that of our four 256-row steps on this CPU
        # (docs/investigations/README.md, "Push2"). The third arm is RHER's TD3 learner as
        # written: 2 x 256 networks, Polyak 0.99 after every actor step, the L2 term on Q, not
        # the action, and the reach subtask after a solved object sampled twice
        rher_td3 = (("layers", "2"), ("polyak", "0.99"), ("polyak_every", "actor_step"),
                    ("actor_penalty", "q"), ("curriculum_repeat_next", None))
        base = "investigations/push2-rher-code/"
        rher_code = RHER_CODE + (("epochs", "400"),)
        return [Job(base + lab, "rher", "Push2", s, rher_code + extra)
                for lab, extra in (("ddpg", ()), ("td3", TD3), ("td3-rher-learner", TD3 + rher_td3))
                for s in seeds[:1]]
    if name == "iher-screen":
        # IHER's curiosity with the error measured before the models' update: at scale 0.05
        # with a quarter of each batch imagined (the reading before the screen), at 1.0, and
        # at 1.0 with half imagined, the reading it chose (docs/investigations/README.md, "IHER")
        base, two = "investigations/iher/", seeds[:2]
        quarter = (("imagine_ratio", "0.25"),)
        screened = {"heldout": (("curiosity_scale", "0.05"),) + quarter,
                    "scale1": (("curiosity_scale", "1.0"),) + quarter,
                    "scale1-share0.5": (("curiosity_scale", "1.0"), ("imagine_ratio", "0.5"))}
        return [Job(base + lab, "iher", "FetchPush", s, o) for lab, o in screened.items()
                for s in two]
    raise KeyError(name)


# What RHER's multi-object code does besides its curriculum, as flags: the start-stage SGES,
# 60-step episodes (50 of them an epoch), its reach test, exploration that decays with each
# subtask's success and also covers the guides, no updates of solved subtasks, one learning
# step on the unsolved subtasks' batches together, HER copies with the next step's goal as
# episode ends. Its batches are 2,048 per subtask; 512 keeps a step's cost that of our four
# 256-row steps on this CPU (docs/investigations/README.md, "Push2").
RHER_CODE = (("episode_steps", "60"), ("sges_actor", "curriculum"), ("reach_test", "moved"),
             ("explore_decay", None), ("random_guides", None), ("no_curriculum_train_all", None),
             ("joint_update", None), ("batch_size", "512"), ("terminal_at_goal", None))
TD3 = (("learner", "td3"),)


def _epochs(env_steps: int, episode_steps: int = 60, episodes: int = 50) -> tuple:
    """The `epochs` override that ends a run at the first epoch boundary at or past
    `env_steps` (Push2 500K: 167 epochs of 50 x 60 steps)."""
    return (("epochs", str(-(-env_steps // (episode_steps * episodes)))),)


def _merged(jobs: list[Job], table1: list[Job]) -> list[Job]:
    """`jobs`, with Table 1's seeds added to the cells they share with it (one job per run)."""
    cells = {(j.label, j.env) for j in jobs}
    out = {j.run_dir(Path(".")): j for j in jobs}
    out.update({j.run_dir(Path(".")): j for j in table1 if (j.label, j.env) in cells})
    return list(out.values())


def control(envs, seeds) -> list[Job]:
    """`rher-eps0.05`: RHER at MRHER's random-action rate (5% instead of 20%), the "no FR" arm
    at MRHER's exploration: it tells FR's share of MRHER's margin from the rate's
    (docs/investigations/README.md, FetchPickAndPlace)."""
    return _grid(("rher",), envs, seeds, (("random_eps", "0.05"),), tag="-eps0.05")


# fr-reset sweep: label tag -> --fr-reset-threshold (negative: never reset)
FR_RESET = {"noreset": "-1", "reset5mm": "0.005"}
SPECS = ("smoke", "table1", "control", "fig3", "fig4", "fig5", "fr-reset", "multi", "iher-screen",
         "push2-rher-code")
