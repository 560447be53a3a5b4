"""Metaworld 3.1.1 environments with deterministic placements and fast, upright CPU rendering.

Two EGL pitfalls are handled here: two rendering envs in one process silently render each
other's scene (so `render` makes its own GL context current before every frame), and freeing
one env's GL context makes envs created later render black (so `close` never frees it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import yaml

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

CAMERAS = ("topview", "corner", "corner2", "corner3", "corner4", "behindGripper", "gripperPOV")
# These cameras render upside down in Metaworld 3.1.1 (rotated 180 degrees).
ROTATED_CAMERAS = frozenset({"corner", "corner2", "corner3"})
N_PLACEMENTS = 50
_KEEP_ALIVE: list = []  # closed rendering envs, never freed (see MetaworldEnv.close)  # MT1 builds this many object/goal placements per seed


def task_sentences() -> dict[str, str]:
    """Metaworld task name -> natural-language instruction (conf/metaworld_tasks.yaml)."""
    from pipelines.config import CONF_DIR

    with open(CONF_DIR / "metaworld_tasks.yaml") as f:
        return yaml.safe_load(f)


def check_task_names(tasks: list[str]) -> None:
    """Raise ValueError naming any task Metaworld does not know."""
    from metaworld.policies import ENV_POLICY_MAP

    unknown = [t for t in tasks if t not in ENV_POLICY_MAP]
    if unknown:
        raise ValueError(f"unknown Metaworld task(s) {unknown}; known: {sorted(ENV_POLICY_MAP)}")


@dataclass
class Step:
    observation: np.ndarray  # (39,) float64
    reward: float
    success: bool
    truncated: bool


class MetaworldEnv:
    """One Metaworld MT1 task with placements fixed by `env_seed` and optional rendering.

    `reset(placement)` puts the objects at placement `placement` (0..49) of the seed's list, so
    the same (task, env_seed, placement) always starts from the same state.
    """

    def __init__(
        self,
        task: str,
        env_seed: int,
        cameras: list[str] | tuple[str, ...] = (),
        image_size: tuple[int, int] = (128, 128),
    ):
        import metaworld
        import mujoco

        check_task_names([task])
        bad = [c for c in cameras if c not in CAMERAS]
        if bad:
            raise ValueError(f"unknown camera(s) {bad}; known: {CAMERAS}")
        self.task, self.env_seed, self.cameras = task, env_seed, list(cameras)
        height, width = image_size
        benchmark = metaworld.MT1(task, seed=env_seed)
        self._tasks = [t for t in benchmark.train_tasks if t.env_name == task]
        env_cls = benchmark.train_classes[task]
        render_kwargs = (
            dict(render_mode="rgb_array", camera_name=self.cameras[0], width=width, height=height)
            if self.cameras
            else {}
        )
        self.env = env_cls(**render_kwargs)
        self.max_steps = int(self.env.max_path_length)
        self._camera_ids = {
            c: mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in self.cameras
        }
        if self.cameras:
            # Fast CPU rendering: no multisampling, no shadows or reflections (~8x faster, same scene).
            self.env.model.vis.quality.offsamples = 0
            self._viewer = self.env.mujoco_renderer._get_viewer("rgb_array")
            self._viewer.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self._viewer.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    @property
    def n_placements(self) -> int:
        return len(self._tasks)

    def reset(self, placement: int) -> np.ndarray:
        """Reset to placement `placement`; returns the (39,) observation."""
        if not 0 <= placement < len(self._tasks):
            raise ValueError(f"placement {placement} outside 0..{len(self._tasks) - 1} for {self.task}")
        self.env.set_task(self._tasks[placement])
        obs, _ = self.env.reset(seed=self.env_seed)
        # Metaworld's reset moves the goal site in the model but leaves its world position (site_xpos)
        # at the previous episode's until the next step, so the first frame drew the last goal and
        # depended on what the env ran before. Position stages only: the physics state (qpos, qvel,
        # qacc_warmstart) and so every trajectory stay bit for bit what they were.
        import mujoco

        model, data = self.env.unwrapped.model, self.env.unwrapped.data
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        return obs

    def step(self, action: np.ndarray) -> Step:
        obs, reward, _terminated, truncated, info = self.env.step(np.asarray(action, dtype=np.float64))
        return Step(obs, float(reward), bool(info["success"]), bool(truncated))

    def render(self) -> dict[str, np.ndarray]:
        """camera -> (H, W, 3) uint8 upright image of the current state."""
        if not self.cameras:
            return {}
        renderer = self.env.mujoco_renderer
        self._viewer.make_context_current()
        frames = {}
        for cam in self.cameras:
            renderer.camera_id = self._camera_ids[cam]
            img = renderer.render("rgb_array")
            if cam in ROTATED_CAMERAS:
                img = img[::-1, ::-1]
            frames[cam] = np.ascontiguousarray(img)
        return frames

    def close(self) -> None:
        """Release the env. A rendering env is kept alive until the process exits: freeing one
        EGL context makes every env created afterwards in the process render black (measured
        here with Mesa llvmpipe; see tests/test_metaworld_demos.py)."""
        if self.cameras:
            _KEEP_ALIVE.append(self.env)
        else:
            self.env.close()


def expert_policy(task: str):
    """The scripted expert of `task` (an object with `get_action(obs) -> (4,)`)."""
    from metaworld.policies import ENV_POLICY_MAP

    return ENV_POLICY_MAP[task]()
