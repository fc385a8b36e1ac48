"""One resolution and validation of the config, for the CLI and for Python alike."""

from __future__ import annotations

import dataclasses
import math

import pytest

from mrher.algos import ALGOS
from mrher.cli import main
from mrher.config import DOMAINS, Config, ConfigError, flag, resolve


def _outside(name: str):
    """A value outside field `name`'s domain."""
    dom = DOMAINS[name]
    if len(dom) == 5 and dom[0] in ("int", "float"):
        kind, lo, hi, lo_open, _ = dom
        if lo == -math.inf:
            return math.nan
        return lo - 1 if kind == "int" else (lo if lo_open else lo - 0.5)
    return "no-such-" + name


FIELDS = [f.name for f in dataclasses.fields(Config)]


@pytest.mark.parametrize("name", [n for n in FIELDS if n in DOMAINS])
def test_every_field_outside_its_domain_is_a_one_line_error_naming_it(name):
    bad = _outside(name)
    with pytest.raises(ConfigError) as e:
        resolve({"algo": "mrher", "env": "FetchPush", name: bad})
    msg = str(e.value)
    assert flag(name) in msg and repr(bad) in msg and "\n" not in msg


@pytest.mark.parametrize("name,bad", [("polyak", 1.5), ("gamma", 1.0), ("noise_eps", -0.1),
                                      ("lr_actor", math.nan), ("lr_critic", math.inf),
                                      ("seed", -1), ("random_eps", 2.0), ("batch_size", 0),
                                      ("progress", "yes"), ("hidden", 2.5)])
def test_values_that_used_to_train_silently_or_crash_are_refused(name, bad):
    with pytest.raises(ConfigError, match=flag(name)):
        resolve({name: bad})


def test_bad_values_on_the_command_line_exit_2_with_one_line(capsys):
    for argv in (["--polyak", "1.5"], ["--gamma", "2"], ["--lr-actor", "nan"],
                 ["--seed", "-3"], ["--precision", "fp8"]):
        assert main(["train", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and argv[0] in err and argv[1] in err


def test_the_default_config_is_mrher_on_fetchpush_with_the_papers_settings():
    cfg = Config().resolved()
    assert (cfg.algo, cfg.env, cfg.relabel, cfg.decompose, cfg.random_eps) == (
        "mrher", "FetchPush", "foresight", True, 0.05)
    assert cfg.epochs == 30 and cfg.stage_threshold == 0.05
    assert cfg.resolved() == cfg  # resolving a resolved config changes nothing
    assert resolve({}) == cfg


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_an_algorithm_sets_its_components_and_an_explicit_value_wins(algo):
    cfg = Config(algo=algo).resolved()
    for k, v in ALGOS[algo].items():
        assert getattr(cfg, k) == v
    assert Config(algo=algo, random_eps=0.05).resolved().random_eps == 0.05
