"""`mrher record`: render a saved policy acting in its environment, to MP4 or GIF.

Rendering is MuJoCo's offscreen renderer: EGL by default, OSMesa as the fallback (the env's
red target site marks the goal). The frames go through imageio.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mrher.config import ConfigError

# closer than gymnasium-robotics' default view: the table fills the frame
CAMERA = {"distance": 1.25, "azimuth": 145.0, "elevation": -28.0,
          "lookat": np.array([1.3, 0.72, 0.42])}
# the drawer slides towards the robot: from the side the pull (and the goal) is in view
TASK_CAMERA = {"Drawer": {"distance": 1.3, "azimuth": 90.0, "elevation": -25.0,
                          "lookat": np.array([1.3, 0.75, 0.5])}}

BACKENDS = {"egl": "libegl1 (Debian: apt-get install libegl1)",
            "osmesa": "libosmesa6 (Debian: apt-get install libosmesa6)"}


def choose_gl_backend() -> str:
    """Set MUJOCO_GL to the first offscreen backend that can open a context."""
    wanted = os.environ.get("MUJOCO_GL")
    for name in ([wanted] if wanted else ["egl", "osmesa"]):
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            elif name == "osmesa":
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
                from mujoco.osmesa import GLContext
            else:
                raise ConfigError(f"MUJOCO_GL={name!r} is not an offscreen backend; "
                                  "use egl or osmesa")
            ctx = GLContext(16, 16)
            ctx.free()
            os.environ["MUJOCO_GL"] = name
            return name
        except ConfigError:
            raise
        except Exception:
            continue
    raise ConfigError("no offscreen OpenGL renderer for MuJoCo: install "
                      + " or ".join(BACKENDS.values()))


def record(policy, episodes: int, out: Path, size: int = 240, fps: int = 25,
           seed: int = 0) -> int:
    """Render `episodes` episodes of `policy` (mrher.policy.Policy) to `out` (.mp4 or .gif).
    Returns the number of frames written (episodes x (T + 1))."""
    import imageio.v2 as imageio

    from mrher.envs import make_env
    from mrher.episode import run_episode

    if out.suffix not in (".mp4", ".gif"):
        raise ConfigError(f"--out {out}: the file must end in .mp4 or .gif")
    choose_gl_backend()
    env = make_env(policy.env_name, render_mode="rgb_array",
                   episode_steps=policy.cfg.episode_steps, width=size, height=size,
                   default_camera_config=TASK_CAMERA.get(policy.env_name, CAMERA))
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = 0
    kwargs = {"fps": fps} if out.suffix == ".mp4" else {"duration": 1000 / fps, "loop": 0}
    with imageio.get_writer(out, **kwargs) as writer:
        for e in range(episodes):
            for frame in run_episode(env, policy.act, seed=seed + e, render=True).frames:
                writer.append_data(frame)
                frames += 1
    env.close()
    return frames
