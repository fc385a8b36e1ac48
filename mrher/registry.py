"""The components an algorithm composes, registered by name: learners, relabelers and batch
extras.

A learner (mrher/ddpg.py, mrher/td3.py) owns the networks, their update and their checkpoint
state; a relabeler (mrher/relabel.py) gives transitions new goals; a batch extra
(mrher/imagine.py) changes a relabeled minibatch before the learner sees it (IHER's curiosity
bonus, its imaginary transitions). A new one is one class and one `register_*` call: the
config accepts its name, the run builds it, knows whether it needs the dynamics models, and
writes the statistics it returns to progress.csv, one column each, from the names registered
here.

    register_relabeler("mine", lambda cfg, dec, policy, model: Mine(dec), stats=("my_frac",))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mrher.buffer import Batch
    from mrher.config import Config
    from mrher.train import Run


@dataclass(frozen=True)
class Relabeling:
    name: str
    # (config, decomposition, policy, model predict or None) -> a relabeler, or None
    build: Callable[..., Any]
    uses_model: bool = False
    stats: tuple[str, ...] = ()  # what its relabeler returns: one progress.csv column each


@dataclass(frozen=True)
class Extra:
    name: str
    enabled: Callable[[Config], bool]
    # (run, relabeled batch of subtask j, j) -> the batch the learner sees
    apply: Callable[[Run, Batch, int], Batch]
    reserve: Callable[[Config], int] = lambda cfg: 0  # minibatch rows it fills itself
    uses_model: bool = True
    stats: tuple[str, ...] = ()
    # (run, ep, t) of the minibatch's real rows, before the dynamics models train on them:
    # returns what `apply` reads back as run.seen[name] (IHER's curiosity: the model's error
    # on transitions it has not just been trained on)
    before_model: Callable[[Run, Any, Any], Any] | None = None


LEARNERS: dict[str, Callable[..., Any]] = {}  # (cfg, obs_dim, goal_dim, act_dim, M) -> learner
RELABELERS: dict[str, Relabeling] = {}
EXTRAS: dict[str, Extra] = {}  # applied in registration order


def register_learner(name: str, build: Callable[..., Any]) -> None:
    LEARNERS[name] = build


def register_relabeler(name: str, build: Callable[..., Any], uses_model: bool = False,
                       stats: tuple[str, ...] = ()) -> Relabeling:
    RELABELERS[name] = Relabeling(name, build, uses_model, stats)
    return RELABELERS[name]


def register_extra(name: str, enabled: Callable[[Config], bool],
                   apply: Callable[[Run, Batch, int], Batch],
                   reserve: Callable[[Config], int] = lambda cfg: 0, uses_model: bool = True,
                   stats: tuple[str, ...] = (),
                   before_model: Callable[[Run, Any, Any], Any] | None = None) -> Extra:
    EXTRAS[name] = Extra(name, enabled, apply, reserve, uses_model, stats, before_model)
    return EXTRAS[name]


def _load() -> None:
    """Import the modules that register the built-in components (they import torch, so not
    at `import mrher.config`)."""
    import mrher.ddpg  # noqa: F401
    import mrher.imagine  # noqa: F401
    import mrher.relabel  # noqa: F401
    import mrher.td3  # noqa: F401


def learner(name: str) -> Callable[..., Any]:
    _load()
    return LEARNERS[name]


def learner_names() -> tuple[str, ...]:
    _load()
    return tuple(LEARNERS)


def relabeling(name: str) -> Relabeling:
    _load()
    return RELABELERS[name]


def relabeler_names() -> tuple[str, ...]:
    _load()
    return tuple(RELABELERS)


def extras(cfg: Config) -> list[Extra]:
    """The extras a config turns on, in order."""
    _load()
    return [e for e in EXTRAS.values() if e.enabled(cfg)]


def uses_model(cfg: Config) -> bool:
    """Whether the run needs the dynamics ensemble."""
    return relabeling(cfg.relabel).uses_model or any(e.uses_model for e in extras(cfg))
