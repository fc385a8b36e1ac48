"""Named algorithms as compositions of shared parts: learner + decomposition/SGES + relabeler
+ extras. Each entry lists the config fields it sets; everything else is the shared protocol.

The table reads like the paper's ablation list: MRHER is DDPG + DR-SGES + FR.
"""

from __future__ import annotations

from typing import Any

ALGOS: dict[str, dict[str, Any]] = {
    # goal-conditioned DDPG, no relabeling
    "ddpg": dict(relabel="none", decompose=False, random_eps=0.3),
    # DDPG + HER future, ratio 0.8
    "her": dict(relabel="future", decompose=False, random_eps=0.3),
    # DDPG + MBR from s_{t+1} (horizon 5, target policy) + GCSL term (alpha 3)
    "mher": dict(relabel="mbr", decompose=False, random_eps=0.3, gcsl_alpha=3.0),
    # DDPG + HER + imaginary model transitions (half of each batch) + curiosity bonus; the
    # two numbers are our screen's (docs/investigations/README.md, "IHER")
    "iher": dict(relabel="future", decompose=False, random_eps=0.3, imagine_ratio=0.5,
                 curiosity_scale=1.0),
    # DDPG + DR-SGES + per-subtask HER
    "rher": dict(relabel="future", decompose=True, random_eps=0.2),
    # DDPG + DR-SGES + Foresight Relabeling with learned dynamics models
    "mrher": dict(relabel="foresight", decompose=True, random_eps=0.05),
    # ablation "no DR-SGES": DDPG + FR (MRHER's other settings)
    "ddpg-fr": dict(relabel="foresight", decompose=False, random_eps=0.05),
    # ablation "DR-SGES-MBR": DDPG + DR-SGES + MBR (MRHER's other settings, no GCSL term)
    "rher-mbr": dict(relabel="mbr", decompose=True, random_eps=0.05),
}

# The component fields an algorithm sets, and their value where an entry does not name one.
COMPONENTS: dict[str, Any] = dict(relabel="future", decompose=False, random_eps=0.3,
                                  gcsl_alpha=0.0, imagine_ratio=0.0, curiosity_scale=0.0)
