"""mrher: Model-based Relay Hindsight Experience Replay and its relatives, in PyTorch.

Importing mrher registers our own scenes with gymnasium, so other libraries can make them by
id: `import mrher; gym.make("mrher/Drawer-v0")` (or `gym.register_envs(mrher)` first).
"""

import mrher.envs.scenes  # noqa: F401  (registers mrher/Drawer-v0, mrher/Insert-v0)

__version__ = "0.1.0"
