"""IHER: imaginary rollouts and a curiosity bonus (our reading; no public code of IHER exists).

IHER's description: learned dynamics models generate short imaginary rollouts from real states
with the current policy; imaginary transitions are relabeled with HER and mixed into the value
and policy updates; exploration is driven by a curiosity reward from model prediction error.
Our choices, each a config field:

- `imagine_ratio`: the fraction of every minibatch that is imaginary (the rest is real).
- An imaginary transition starts at a real state s_t of the buffer, follows the current
  policy + `rollout_noise` through the ensemble for a uniform 0..`imagine_steps`-1 steps, and
  keeps the last imagined step (s', a', s''). Its goal is HER-relabeled: with probability
  `relabel_ratio` a future achieved goal of the same real episode (k in [t+1, T]), else the
  episode's goal; its reward is the task reward of phi(s'') against that goal.
- `curiosity_scale`: real transitions get r + scale * min(e, 1), e the ensemble's squared
  prediction error of s_{t+1} in normalized units: transitions the model has not learned yet
  look better to the critic, which steers exploration toward them. e is measured before the
  models' update on that minibatch (measured after it, on the rows just fitted, it read
  low). progress.csv logs e's mean (`curiosity`) and the reward actually added
  (`curiosity_bonus`), beside the task's reward of -1 per step.

IHER's paper (McCarthy, Wang and Redmond, arXiv:2110.02414) was not readable from here: the
search tool holds only its abstract, which says that imaginary data enter the policy updates,
that the policy is trained with standard HER, and that it gets curiosity-based intrinsic
rewards. Every number above is ours (docs/investigations/README.md, "IHER").
"""

from __future__ import annotations

import numpy as np

from mrher.buffer import Batch, EpisodeBuffer
from mrher.dynamics import DynamicsEnsemble
from mrher.registry import register_extra
from mrher.relabel import PolicyFn, future_index
from mrher.tasks import Decomposition


def imagine_batch(buf: EpisodeBuffer, dec: Decomposition, j: int, policy: PolicyFn,
                  model: DynamicsEnsemble, steps: int, ratio: float, noise: float,
                  rng: np.random.Generator, ep: np.ndarray, t: np.ndarray) -> Batch:
    """Imaginary transitions of subtask j from the real states (ep, t). All shapes (n, dim)."""
    sub = dec.subtasks[j]
    n = len(ep)
    g = buf.g[ep, t]
    goal = sub.goal(buf.obs[ep, t], g).copy()
    relabeled = rng.random(n) < ratio
    goal[relabeled] = sub.achieved(buf.obs[ep[relabeled], future_index(t[relabeled], buf.T,
                                                                     rng)])
    depth = rng.integers(0, steps, size=n)  # imagined steps before the kept one
    s = buf.obs[ep, t]
    for step in range(steps):
        a = policy(s, goal, j, False)
        a = np.clip(a + noise * rng.standard_normal(a.shape).astype(np.float32), -1.0, 1.0)
        s2 = model.predict(s, a)
        keep = depth == step
        if step == 0:
            obs, act, obs2 = s.copy(), a.copy(), s2.copy()
        else:
            obs[keep], act[keep], obs2[keep] = s[keep], a[keep], s2[keep]
        s = s2
    goal2 = sub.goal(obs2, g).copy()  # the reach goal moves with the (imagined) object
    goal2[relabeled] = goal[relabeled]
    reward = sub.reward(sub.achieved(obs2), goal)
    return Batch(obs.astype(np.float32), act.astype(np.float32), obs2.astype(np.float32), goal,
                 goal2, reward, relabeled, {"imagined_pos_frac": float((reward == 0).mean())})


def curiosity(model: DynamicsEnsemble, obs: np.ndarray, actions: np.ndarray,
              obs2: np.ndarray) -> np.ndarray:
    """Squared prediction error of s_{t+1} per transition, in the model's normalized delta
    units (so every state dimension counts alike). (B, .) -> (B,)."""
    pred = model.predict(obs, actions)
    err = (pred - obs2) / model.d_norm.std
    return np.square(err).mean(axis=-1).astype(np.float32)


def mix(real: Batch, imagined: Batch) -> Batch:
    """One minibatch: the real transitions, then the imaginary ones."""
    return Batch.concat([real, imagined], {**real.stats, **imagined.stats})


def _error_before_update(run, ep: np.ndarray, t: np.ndarray) -> np.ndarray:
    return curiosity(run.model, *run.buffer.transitions(ep, t))


def _curiosity_bonus(run, batch: Batch, j: int) -> Batch:
    # the real rows come first and in (ep, t) order: the same transitions as run.seen's
    err = run.seen["curiosity"]
    bonus = run.cfg.curiosity_scale * np.minimum(err, 1.0)
    batch.reward = batch.reward + bonus
    batch.stats["curiosity"] = float(err.mean())
    batch.stats["curiosity_bonus"] = float(bonus.mean())
    return batch


def _imagination_rows(cfg) -> int:
    return round(cfg.imagine_ratio * cfg.batch_size)


def _imagined(run, batch: Batch, j: int) -> Batch:
    cfg = run.cfg
    ei, ti = run.buffer.sample_index(run.rng, _imagination_rows(cfg))
    return mix(batch, imagine_batch(run.buffer, run.dec, j, run.agent.act, run.model,
                                    cfg.imagine_steps, cfg.relabel_ratio, cfg.rollout_noise,
                                    run.rng, ei, ti))


register_extra("curiosity", lambda cfg: cfg.curiosity_scale > 0, _curiosity_bonus,
               stats=("curiosity", "curiosity_bonus"), before_model=_error_before_update)
register_extra("imagination", lambda cfg: cfg.imagine_ratio > 0, _imagined,
               reserve=_imagination_rows, stats=("imagined_pos_frac",))
