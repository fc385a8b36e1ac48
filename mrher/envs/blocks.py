"""Push2 and Stack2: two cubes moved one after the other (our own scenes, on the Fetch robot).

- Push2 (FetchPush's table, blocked gripper): each cube pushed to its own goal on the table.
- Stack2 (FetchPickAndPlace's gripper): cube 1 placed at a goal on the table, then cube 2 on
  top of it.

Cubes and goals are sampled as in FetchPush / FetchPickAndPlace (uniform within 0.15 m of the
gripper's start in x and y, cubes at least 0.1 m from the gripper), and, so that one cube's
task never starts out blocked by the other, every pair of the four points (two cubes, two
goals on the table) is at least `SEPARATION` apart (Stack2 has one table goal, so three
points), and in Push2 no cube's straight path to its goal passes that close to the other
cube's resting place (`_clear_paths`).
Success, and the sparse reward, is every cube within 0.05 m of its goal (`blocks_reward`,
vectorised; `compute_reward` equals `is_success`). Stack2 does not check the fingers: a cube 2
held on top of cube 1 counts as stacked, as in RHER's two-block stack, whose success reads the
blocks' distances only.

The observation is the Fetch layout with one block per cube in each object field:
grip(3), pos(3N), rel_pos(3N), gripper_state(2), rot(3N), velp(3N), velr(3N), grip_velp(3),
gripper_vel(2); 40-D for N = 2. The achieved goal is obs[3:3+3N].
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from mrher.envs.scene import FetchScene, rotations, scene_file
from mrher.tasks import blocks_reward

HALF = 0.025  # cube half size, as FetchPush's
TABLE_Z = 0.4  # table top (FetchPush's table: centre 0.2, half height 0.2)
SEPARATION = 0.1
OBJ_RANGE = 0.15  # cubes and goals alike, as FetchPush's obj_range and target_range
COLOURS = ("0.85 0.25 0.2 1", "0.2 0.45 0.85 1", "0.2 0.7 0.3 1")


def _worldbody(n: int) -> str:
    table = """
    <body name="table0" pos="1.3 0.75 0.2">
      <geom size="0.25 0.35 0.2" type="box" mass="2000" material="table_mat"/>
    </body>"""
    parts = [table]
    for i in range(n):
        parts.append(f"""
    <body name="object{i}" pos="{1.2 + 0.1 * i} 0.6 {TABLE_Z + HALF}">
      <joint name="object{i}:joint" type="free" damping="0.01"/>
      <geom size="{HALF} {HALF} {HALF}" type="box" condim="3" name="object{i}"
            rgba="{COLOURS[i]}" mass="2"/>
      <site name="object{i}" pos="0 0 0" size="0.02 0.02 0.02" rgba="1 0 0 0" type="sphere"/>
    </body>
    <site name="target{i + 1}" pos="1.3 0.75 0.5" size="0.02 0.02 0.02"
          rgba="{COLOURS[i][:-1]} 0.5" type="sphere"/>""")
    return "".join(parts)


class BlocksEnv(FetchScene, EzPickle):
    """N cubes on FetchPush's table, moved one after another to their goals."""

    n_objects = 2
    stack = False

    def __init__(self, reward_type: str = "sparse", **kwargs):
        if reward_type != "sparse":
            raise ValueError(f"reward_type {reward_type!r}: only 'sparse' is defined here")
        name = f"{'stack' if self.stack else 'push'}{self.n_objects}"
        FetchScene.__init__(
            self, scene_file(name, _worldbody(self.n_objects), gripper=self.stack),
            has_object=True, block_gripper=not self.stack, gripper_extra_height=0.2
            if self.stack else 0.0, distance_threshold=0.05, reward_type=reward_type,
            **kwargs)
        EzPickle.__init__(self, reward_type=reward_type, **kwargs)
        self._reward = blocks_reward(self.distance_threshold, self.n_objects)
        # the scene builder's single-goal marker: ours are target1..N
        self.model.site_rgba[self._model_names.site_name2id["target0"], 3] = 0.0

    # --- sampling -------------------------------------------------------------------------
    def _points(self, k: int) -> np.ndarray:
        """k table points (x, y) near the gripper's start, pairwise >= SEPARATION apart, the
        first n_objects (the cubes) >= 0.1 from the gripper. Rejection sampling, as Fetch's."""
        centre = self.initial_gripper_xpos[:2]
        while True:
            p = centre + self.np_random.uniform(-OBJ_RANGE, OBJ_RANGE, size=(k, 2))
            gaps = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(k)
            near = np.linalg.norm(p[: self.n_objects] - centre, axis=-1) < 0.1
            if (gaps >= SEPARATION).all() and not near.any() and self._clear_paths(p):
                return p

    def _clear_paths(self, p: np.ndarray) -> bool:
        """Push only: no cube's straight path to its goal passes within SEPARATION of a later
        cube where it waits, or of an earlier cube's goal where it has been placed."""
        if self.stack:
            return True
        n = self.n_objects
        for i in range(n):
            start, end = p[i], p[n + i]
            others = [p[j] for j in range(i + 1, n)] + [p[n + j] for j in range(i)]
            for q in others:
                t = np.clip((q - start) @ (end - start) / max((end - start) @ (end - start),
                                                            1e-12), 0.0, 1.0)
                if np.linalg.norm(start + t * (end - start) - q) < SEPARATION:
                    return False
        return True

    def _reset_sim(self):
        self._reset_robot()
        n = self.n_objects
        points = self._points(n + (1 if self.stack else n))
        for i in range(n):
            qpos = self._utils.get_joint_qpos(self.model, self.data, f"object{i}:joint")
            qpos[:3] = [*points[i], TABLE_Z + HALF]
            qpos[3:] = [1.0, 0.0, 0.0, 0.0]
            self._utils.set_joint_qpos(self.model, self.data, f"object{i}:joint", qpos)
        self._goal_points = points[n:]
        self._mujoco.mj_forward(self.model, self.data)
        return True

    def _sample_goal(self):
        z = self.height_offset  # a cube's centre resting on the table
        if self.stack:  # cube i on top of cube i-1, the first on the table
            base = self._goal_points[0]
            return np.concatenate([[*base, z + 2 * HALF * i] for i in range(self.n_objects)])
        return np.concatenate([[*p, z] for p in self._goal_points])

    # --- reward and observation -----------------------------------------------------------
    def compute_reward(self, achieved_goal, goal, info):
        return self._reward(achieved_goal, goal)

    def _is_success(self, achieved_goal, desired_goal):
        return np.float32(self._reward(achieved_goal, desired_goal) == 0)

    def _get_obs(self):
        dt = self.n_substeps * self.model.opt.timestep
        u = self._utils
        grip = u.get_site_xpos(self.model, self.data, "robot0:grip")
        grip_velp = u.get_site_xvelp(self.model, self.data, "robot0:grip") * dt
        robot_qpos, robot_qvel = u.robot_get_obs(self.model, self.data,
                                                  self._model_names.joint_names)
        names = [f"object{i}" for i in range(self.n_objects)]
        pos = np.stack([u.get_site_xpos(self.model, self.data, s) for s in names])
        rot = np.stack([rotations.mat2euler(u.get_site_xmat(self.model, self.data, s))
                        for s in names])
        velp = np.stack([u.get_site_xvelp(self.model, self.data, s) * dt for s in names])
        velr = np.stack([u.get_site_xvelr(self.model, self.data, s) * dt for s in names])
        obs = np.concatenate([grip, pos.ravel(), (pos - grip).ravel(), robot_qpos[-2:],
                              rot.ravel(), (velp - grip_velp).ravel(), velr.ravel(), grip_velp,
                              robot_qvel[-2:] * dt])
        return {"observation": obs.copy(), "achieved_goal": pos.ravel().copy(),
                "desired_goal": self.goal.copy()}

    def _render_callback(self):
        offset = (self.data.site_xpos - self.model.site_pos).copy()
        for i in range(self.n_objects):
            sid = self._mujoco.mj_name2id(self.model, self._mujoco.mjtObj.mjOBJ_SITE,
                                          f"target{i + 1}")
            self.model.site_pos[sid] = self.goal[3 * i: 3 * i + 3] - offset[sid]
        self._mujoco.mj_forward(self.model, self.data)


class Push2Env(BlocksEnv):
    """Push two cubes, each to its own goal on the table (blocked gripper, as FetchPush)."""


class Stack2Env(BlocksEnv):
    """Place cube 1 at a goal on the table, then cube 2 on top of it (as FetchPickAndPlace)."""

    stack = True
