"""Insert: lower the closed gripper, as a peg, into a square hole (our own scene; ENVS.md).

A 0.2 x 0.2 x 0.08 m block with a 0.04 x 0.04 m hole, built from four wall boxes, stands on the
table; each reset moves it so that the hole centre is uniform in x [1.10, 1.45],
y [0.50, 0.85]. The goal is the bottom of the hole (cx, cy, 0.37), success within 0.01 m.
Observation (13-D): tip (grip site - 0.02 m in z) 3, pseudo-object 3, fingers 2, grip velp 3,
finger vel 2. The pseudo-object is the hole mouth (cx, cy, 0.44) until the tip is within
0.01 m in xy and 0.09 m in z of the goal, then the tip itself; it is the achieved goal.

Unlike the original, the tip never starts inside the block: the gripper starts at the usual
Fetch height, above the block's top, and every reset checks it.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from mrher.envs.scene import FetchScene, scene_file

TABLE_TOP = 0.36
BLOCK_TOP = 0.44
GOAL_Z = 0.37
HOLE_HALF = 0.02
TIP_OFFSET = 0.02
HOLE_X, HOLE_Y = (1.10, 1.45), (0.50, 0.85)

_WALL = 'rgba="0.3 0.45 0.7 1" condim="3"'
WORLDBODY = f"""
    <body name="table0" pos="1.3 0.75 0.18">
      <geom size="0.25 0.35 0.18" type="box" mass="2000" material="table_mat"/>
    </body>
    <body name="block" pos="1.3 0.7 {TABLE_TOP}">
      <geom name="block:left" type="box" pos="0 -0.06 0.04" size="0.1 0.04 0.04" {_WALL}/>
      <geom name="block:right" type="box" pos="0 0.06 0.04" size="0.1 0.04 0.04" {_WALL}/>
      <geom name="block:front" type="box" pos="-0.06 0 0.04" size="0.04 0.02 0.04" {_WALL}/>
      <geom name="block:back" type="box" pos="0.06 0 0.04" size="0.04 0.02 0.04" {_WALL}/>
    </body>
"""


class InsertEnv(FetchScene, EzPickle):
    """Fetch inserts its closed gripper into a hole whose position changes every reset."""

    def __init__(self, reward_type: str = "sparse", **kwargs):
        self.hole = np.array([1.3, 0.7])
        FetchScene.__init__(
            self, scene_file("insert", WORLDBODY), has_object=False, block_gripper=True,
            gripper_extra_height=0.2, distance_threshold=0.01, reward_type=reward_type,
            **kwargs)
        EzPickle.__init__(self, reward_type=reward_type, **kwargs)

    def _reset_sim(self):
        self._reset_robot()
        self.hole = np.array([self.np_random.uniform(*HOLE_X), self.np_random.uniform(*HOLE_Y)])
        block = self._model_names.body_name2id["block"]
        self.model.body_pos[block, :2] = self.hole
        self._mujoco.mj_forward(self.model, self.data)
        if self.tip()[2] <= BLOCK_TOP:
            raise RuntimeError(f"Insert reset put the tip at z {self.tip()[2]:.3f}, inside "
                               "the block's height")
        return True

    def _sample_goal(self):
        return np.array([*self.hole, GOAL_Z])

    def tip(self) -> np.ndarray:
        return self._site("robot0:grip") - np.array([0.0, 0.0, TIP_OFFSET])

    def pseudo_object(self, tip: np.ndarray) -> np.ndarray:
        goal = np.array([*self.hole, GOAL_Z])
        aligned = (np.linalg.norm(tip[:2] - goal[:2]) < 0.01) and (abs(tip[2] - goal[2]) < 0.09)
        return tip.copy() if aligned else np.array([*self.hole, BLOCK_TOP])

    def _get_obs(self):
        dt = self.n_substeps * self.model.opt.timestep
        tip = self.tip()
        grip_velp = self._utils.get_site_xvelp(self.model, self.data, "robot0:grip") * dt
        robot_qpos, robot_qvel = self._utils.robot_get_obs(
            self.model, self.data, self._model_names.joint_names)
        obj = self.pseudo_object(tip)
        obs = np.concatenate([tip, obj, robot_qpos[-2:], grip_velp, robot_qvel[-2:] * dt])
        return {"observation": obs.copy(), "achieved_goal": obj.copy(),
                "desired_goal": self.goal.copy()}
