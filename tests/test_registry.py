"""A new relabeler is one class and one registration."""

from __future__ import annotations

import csv
from dataclasses import dataclass

import pytest

from conftest import TINY
from mrher import registry
from mrher.cli import main
from mrher.config import ConfigError, resolve
from mrher.tasks import Decomposition


@dataclass
class NextState:
    """Relabel with phi(s_{t+1}): every relabeled transition is a success."""

    dec: Decomposition

    def __call__(self, buf, ep, t, goal, j, rng):
        return self.dec.subtasks[j].achieved(buf.obs[ep, t + 1]), {"next_state_frac": 1.0}


@pytest.fixture
def next_state():
    registry.register_relabeler("next-state", lambda cfg, dec, policy, model: NextState(dec),
                                stats=("next_state_frac",))
    yield
    del registry.RELABELERS["next-state"]


def test_a_registered_relabeler_trains_and_logs_its_statistics(tmp_path, next_state):
    run = tmp_path / "run"
    assert main(["train", "--out", str(run), *TINY, "--algo", "her", "--env", "FetchReach",
                 "--relabel", "next-state", "--epochs", "1"]) == 0
    (row,) = list(csv.DictReader(open(run / "progress.csv", newline="")))
    assert float(row["next_state_frac"]) == 1.0
    assert float(row["relabel_pos_frac"]) == 1.0  # phi(s_{t+1}) is always within threshold


def test_unknown_relabeler_names_the_registered_ones():
    with pytest.raises(ConfigError, match="future"):
        resolve({"relabel": "no-such"})


def test_model_use_follows_the_components():
    assert registry.uses_model(resolve({"algo": "mrher"}))
    assert not registry.uses_model(resolve({"algo": "rher"}))
    assert registry.uses_model(resolve({"algo": "her", "curiosity_scale": 0.1}))
    assert [e.name for e in registry.extras(resolve({"algo": "iher"}))] == ["curiosity",
                                                                              "imagination"]
