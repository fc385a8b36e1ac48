"""scripts/diagnose_run.py on a tiny two-cube run: the relay's report reads the episodes it
ran (the stage shares add up, the task's policy scores its test success, the test RNG is left
where it was)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

from conftest import TINY
from mrher.cli import main
from mrher.train import Run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from diagnose_run import ACTORS, relay, relay_episodes  # noqa: E402


def test_the_relay_report_of_a_two_cube_run(tmp_path):
    args = [*TINY, "--algo", "rher", "--env", "Push2", "--episode-steps", "10", "--epochs", "1"]
    assert main(["train", "--out", str(tmp_path / "run"), *args]) == 0
    run = Run.from_dir(tmp_path / "run", tensorboard=False)
    rng = run.test_env.unwrapped.np_random.bit_generator
    before = rng.state
    reports = {actor: relay(run, actor) for actor in ACTORS}
    for report in reports.values():
        assert report.startswith("success ") and report.count("object ") == 2
        shares = [int(p) for p in re.search(r"steps per stage (.*)$", report).group(1)
                  .replace("%", "").split(", ")]
        assert len(shares) == 4 and abs(sum(shares) - 100) <= 2  # rounded percentages
    assert rng.state == before
    # the task's policy acts the task test's own episodes, step for step
    ours, relayed = relay_episodes(run, "task"), relay_episodes(run, "manipulate")
    assert not np.array_equal(ours[0].obs, relayed[0].obs)  # same start, other actor
    assert np.array_equal(ours[0].obs[0], relayed[0].obs[0])
    _, test = run.evaluate(run.cfg.test_episodes)
    assert len(ours) == len(test)
    assert all(np.array_equal(a.obs, b.obs) for a, b in zip(ours, test, strict=True))
