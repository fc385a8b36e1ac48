"""Scripted policies for our scenes: proof that each task is solvable, and demonstrations.

Each is a small state machine over the observation; `act(obs, goal)` returns an action in
[-1, 1]^4. Call `reset()` at the start of every episode.
"""

from __future__ import annotations

import numpy as np


def _toward(delta: np.ndarray, gain: float, limit: float = 1.0) -> np.ndarray:
    return np.clip(delta * gain, -limit, limit)


class DrawerScript:
    """Approach the handle from the front with the gripper open, close it, pull slowly."""

    def reset(self) -> None:
        self.phase, self.closed_for = "approach", 0

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        grip, handle = obs[:3], obs[3:6]
        a = np.zeros(4)
        if self.phase == "approach":  # above the handle, open
            target = handle + np.array([0.0, 0.0, 0.06])
            a[:3], a[3] = _toward(target - grip, 20), 1.0
            if np.linalg.norm(target - grip) < 0.01:
                self.phase = "descend"
        elif self.phase == "descend":
            a[:3], a[3] = _toward(handle - grip, 20), 1.0
            if np.linalg.norm(handle - grip) < 0.012:
                self.phase = "grasp"
        elif self.phase == "grasp":
            a[:3], a[3] = _toward(handle - grip, 10), -1.0
            self.closed_for += 1
            if self.closed_for >= 4:
                self.phase = "pull"
        else:  # pull toward the goal slowly: a fast pull over-opens the drawer
            a[:3], a[3] = _toward(goal - handle, 10, limit=0.3), -1.0
        return a


class InsertScript:
    """Align the tip over the hole, then descend."""

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        tip = obs[:3]
        a = np.zeros(4)
        xy_err = goal[:2] - tip[:2]
        if np.linalg.norm(xy_err) > 0.004:  # align above the mouth first
            target = np.array([goal[0], goal[1], max(tip[2], 0.47)])
        else:
            target = goal
        a[:3] = _toward(target - tip, 20)
        return a
