"""Drawer: pull a drawer's handle out to a goal (our own scene; facts in shared/ENVS.md).

A drawer case stands on the table; the drawer slides toward the robot (world -x) on a damped
slide joint (range 0.2 m, damping 1000). The goal is the closed handle position pulled out by
U[0.04, 0.20] m; the achieved goal is the handle position; success within 0.02 m. The
observation is the standard 25-D Fetch layout with the handle as the object.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from mrher.envs.scene import FetchScene, scene_file

HANDLE_HALF = (0.012, 0.025, 0.01)  # a ~0.02 x 0.05 x 0.02 m box on the drawer front

WORLDBODY = f"""
    <body name="table0" pos="1.42 0.75 0.16">
      <geom size="0.25 0.35 0.16" type="box" mass="2000" material="table_mat"/>
    </body>
    <body name="case" pos="1.5 0.63 0.32">
      <geom name="case:bottom" type="box" pos="0 0 0.01" size="0.1 0.1 0.01"
            rgba="0.55 0.4 0.25 1"/>
      <geom name="case:top" type="box" pos="0 0 0.19" size="0.1 0.1 0.01" rgba="0.55 0.4 0.25 1"/>
      <geom name="case:left" type="box" pos="0 -0.09 0.1" size="0.1 0.01 0.08"
            rgba="0.55 0.4 0.25 1"/>
      <geom name="case:right" type="box" pos="0 0.09 0.1" size="0.1 0.01 0.08"
            rgba="0.55 0.4 0.25 1"/>
      <geom name="case:back" type="box" pos="0.09 0 0.1" size="0.01 0.08 0.08"
            rgba="0.55 0.4 0.25 1"/>
      <body name="drawer" pos="0 0 0.1">
        <joint name="drawer:slide" type="slide" axis="1 0 0" range="-0.2 0" limited="true"
               damping="1000"/>
        <geom name="drawer:front" type="box" pos="-0.1 0 0.02" size="0.01 0.075 0.055"
              rgba="0.75 0.6 0.4 1" mass="0.5"/>
        <geom name="drawer:bottom" type="box" pos="0 0 -0.055" size="0.085 0.07 0.005"
              rgba="0.75 0.6 0.4 1" mass="0.5"/>
        <geom name="drawer:back" type="box" pos="0.08 0 -0.02" size="0.005 0.07 0.03"
              rgba="0.75 0.6 0.4 1" mass="0.2"/>
        <geom name="handle" type="box" pos="-0.122 0 0.03"
              size="{HANDLE_HALF[0]} {HANDLE_HALF[1]} {HANDLE_HALF[2]}" rgba="0.2 0.2 0.2 1"
              condim="4" friction="1 0.05 0.01" mass="0.05"/>
        <site name="object0" pos="-0.122 0 0.03" size="0.005 0.005 0.005" rgba="0 0 1 0.5"/>
      </body>
    </body>
"""
# the drawer slides inside its case: their contacts would only add friction and jitter
EXTRA = '<contact><exclude body1="case" body2="drawer"/></contact>'


class DrawerEnv(FetchScene, EzPickle):
    """Fetch pulls a drawer open to a goal. Reset is deterministic: the drawer is closed."""

    pull_range = (0.04, 0.20)
    action_scale = 0.04  # the original moves 0.04 m per step, not Fetch's 0.05

    def __init__(self, reward_type: str = "sparse", **kwargs):
        # the handle is "the object" (site object0); start 0.15 above the usual height
        FetchScene.__init__(
            self, scene_file("drawer", WORLDBODY, EXTRA, gripper=True), has_object=True,
            block_gripper=False, gripper_extra_height=0.3, distance_threshold=0.02,
            reward_type=reward_type, **kwargs)
        EzPickle.__init__(self, reward_type=reward_type, **kwargs)

    def _reset_sim(self):
        self._reset_robot()
        self._mujoco.mj_forward(self.model, self.data)
        return True

    def _sample_goal(self):
        # the drawer is closed at reset: pull the handle out along -x, same y and z
        goal = self._site("object0")
        goal[0] -= self.np_random.uniform(*self.pull_range)
        return goal

    def _set_action(self, action):
        action = np.asarray(action, dtype=np.float64).copy()
        action[:3] *= self.action_scale / 0.05  # the parent scales by 0.05
        handle_z = self._site("object0")[2]
        below = self._site("robot0:grip")[2] < handle_z
        if below:  # keep the arm out of the case: no further down, as in the original
            action[2] = max(action[2], 0.0)
        super()._set_action(action)
        if below:
            mocap = self.data.mocap_pos[0]
            mocap[2] = max(mocap[2], handle_z)

    def drawer_opening(self) -> float:
        """How far the drawer is open (m, >= 0)."""
        return -float(self._utils.get_joint_qpos(self.model, self.data, "drawer:slide")[0])
