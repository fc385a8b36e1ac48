"""scripts/diagnose_run.py on a tiny two-cube run: the relay's report reads the episodes it
ran (the stage shares add up, the test RNG is left where it was)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from conftest import TINY
from mrher.cli import main
from mrher.train import Run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from diagnose_run import relay  # noqa: E402


def test_the_relay_report_of_a_two_cube_run(tmp_path):
    args = [*TINY, "--algo", "rher", "--env", "Push2", "--episode-steps", "10", "--epochs", "1"]
    assert main(["train", "--out", str(tmp_path / "run"), *args]) == 0
    run = Run.from_dir(tmp_path / "run", tensorboard=False)
    rng = run.test_env.unwrapped.np_random.bit_generator
    before = rng.state
    for guided in (False, True):
        report = relay(run, guided)
        assert report.startswith("success ") and report.count("object ") == 2
        shares = [int(p) for p in re.search(r"steps per stage (.*)$", report).group(1)
                  .replace("%", "").split(", ")]
        assert len(shares) == 4 and abs(sum(shares) - 100) <= 2  # rounded percentages
    assert rng.state == before
