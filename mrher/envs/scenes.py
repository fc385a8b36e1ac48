"""Register our own scenes with gymnasium (namespace `mrher`) and in the short-name registry."""

from __future__ import annotations

import gymnasium as gym

from mrher.envs import OBJECT, EnvSpec, _fetch_object, register

for name, entry in (("Drawer", "mrher.envs.drawer:DrawerEnv"),
                    ("Insert", "mrher.envs.insert:InsertEnv")):
    gym_id = f"mrher/{name}-v0"
    if gym_id not in gym.registry:
        gym.register(gym_id, entry_point=entry, max_episode_steps=50)

# reach the handle, then pull it; reach the hole mouth, then insert (d = 0.03 for both)
register(EnvSpec("Drawer", "mrher/Drawer-v0", achieved=OBJECT, epochs=50,
                 decomposition=_fetch_object))
register(EnvSpec("Insert", "mrher/Insert-v0", achieved=OBJECT, epochs=30,
                 decomposition=_fetch_object))
