"""A faster observation for gymnasium-robotics' MuJoCo Fetch envs, with the same numbers.

`MujocoFetchEnv` reads the robot's joint positions and velocities with
`mujoco_utils.robot_get_obs`, which looks up every joint by name (`mj_name2id`) and builds
a small array per joint, at every step: a large share of a Fetch step (docs/fast-path.md).
Here the joints' addresses are looked up once per model and the same values are gathered by
one fancy index. The env keeps its own `_utils` module for everything else.
"""

from __future__ import annotations

import mujoco
import numpy as np

_ONE_DOF = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)


class CachedRobotObs:
    """Stands in for an env's `_utils` module: `robot_get_obs` from cached joint addresses,
    every other attribute the module's own."""

    def __init__(self, utils) -> None:
        self._utils = utils
        self._index: dict[tuple, tuple[np.ndarray, np.ndarray] | None] = {}

    def __getattr__(self, name: str):
        return getattr(self._utils, name)

    def _addresses(self, model, joint_names) -> tuple[np.ndarray, np.ndarray] | None:
        key = (id(model), tuple(joint_names))
        if key not in self._index:
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
                   for n in joint_names if n.startswith("robot")]
            # only one-dof joints are gathered by address; anything else: the module's way
            ok = ids and all(i >= 0 and model.jnt_type[i] in _ONE_DOF for i in ids)
            self._index[key] = ((np.asarray(model.jnt_qposadr[ids]),
                                 np.asarray(model.jnt_dofadr[ids])) if ok else None)
        return self._index[key]

    def robot_get_obs(self, model, data, joint_names):
        addr = self._addresses(model, joint_names) if joint_names else None
        if addr is None or data.qpos is None:
            return self._utils.robot_get_obs(model, data, joint_names)
        return data.qpos[addr[0]], data.qvel[addr[1]]


def speed_up(env):
    """Give a gymnasium-robotics MuJoCo env the cached `robot_get_obs` (other envs: as is)."""
    base = env.unwrapped
    utils = getattr(base, "_utils", None)
    if utils is not None and hasattr(utils, "robot_get_obs") and not isinstance(
            utils, CachedRobotObs):
        base._utils = CachedRobotObs(utils)
    return env
