"""Scripted-expert rollouts from Metaworld 3.1.1 recorded into a LeRobot dataset.

    record_dataset(cfg, "datasets/metaworld_demos")                  # stage metaworld_demos
    record_dataset(cfg, "datasets/metaworld_videos", action_free=True)  # stage metaworld_videos

Each (task, placement) episode is driven by `metaworld.policies` and recorded in a worker process
(one rendering env per process); the main process writes episodes in a fixed order, so the
dataset does not depend on the number of workers. Failed expert episodes are dropped (and
counted) unless `keep_failed`.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pipelines.config import ConfigSection, StageConfig
from pipelines.data.demo_subsets import make_demo_subsets
from pipelines.data.heap_zeroing import zeroed_allocations
from pipelines.data.lerobot_writer import EpisodeWriter, vector_feature, video_feature
from pipelines.data.provenance import source
from pipelines.evaluation.metaworld_env import MetaworldEnv, check_task_names, expert_policy, task_sentences
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)

# Metaworld's (39,) observation: hand, gripper opening, two objects (pos + quat), the same 18 values
# at the previous step, and the goal.
_OBJ = [f"{o}_{c}" for o in ("obj1", "obj2") for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
_CURRENT = ["hand_x", "hand_y", "hand_z", "gripper_opening", *_OBJ]
STATE_NAMES = _CURRENT + [f"prev_{n}" for n in _CURRENT] + ["goal_x", "goal_y", "goal_z"]
ACTION_NAMES = ["delta_x", "delta_y", "delta_z", "gripper_effort"]
assert len(STATE_NAMES) == 39


ROBOT_KEYS = ("observation.state", "action", "next.reward", "next.success", "next.done")


def features(cameras: list[str], image_size: tuple[int, int], action_free: bool = False) -> dict[str, dict]:
    """The dataset's features; `action_free` keeps only the camera videos (and the task text)."""
    feats = (
        {}
        if action_free
        else {
            "observation.state": vector_feature(39, STATE_NAMES),
            "action": vector_feature(4, ACTION_NAMES),
            "next.reward": vector_feature(1, ["reward"]),
            "next.success": vector_feature(1, ["success"], dtype="bool"),
            "next.done": vector_feature(1, ["done"], dtype="bool"),
        }
    )
    for cam in cameras:
        feats[f"observation.images.{cam}"] = video_feature(*image_size)
    return feats


_WORKER_ENVS: dict[str, MetaworldEnv] = {}  # one env per task, kept for the worker's lifetime


def _worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")


def record_episode(job: dict[str, Any]) -> dict[str, Any]:
    """Run the scripted expert for one (task, placement); returns arrays and metadata.

    Frame t holds o_t, the camera images of o_t, a_t, and the reward/success after a_t.
    Recording stops `steps_after_success` steps after the first success, or at `max_steps`.
    """
    task, placement = job["task"], job["placement"]
    if task not in _WORKER_ENVS:
        _WORKER_ENVS[task] = MetaworldEnv(task, job["env_seed"], job["cameras"], tuple(job["image_size"]))
    env = _WORKER_ENVS[task]
    policy = expert_policy(task)
    max_steps = min(int(job["max_steps"]), env.max_steps)
    obs = env.reset(placement)
    states, actions, rewards, successes, images = [], [], [], [], {c: [] for c in job["cameras"]}
    first_success = None
    for t in range(max_steps):
        for cam, img in env.render().items():
            images[cam].append(img)
        action = np.clip(policy.get_action(obs), -1.0, 1.0)
        step = env.step(action)
        states.append(obs)
        actions.append(action)
        rewards.append(step.reward)
        successes.append(step.success)
        obs = step.observation
        if step.success and first_success is None:
            first_success = t
        if first_success is not None and t >= first_success + job["steps_after_success"]:
            break
    n = len(states)
    done = np.zeros((n, 1), dtype=bool)
    done[-1] = True
    frames = {
        "observation.state": np.asarray(states, dtype=np.float32),
        "action": np.asarray(actions, dtype=np.float32),
        "next.reward": np.asarray(rewards, dtype=np.float32)[:, None],
        "next.success": np.asarray(successes, dtype=bool)[:, None],
        "next.done": done,
        **{f"observation.images.{c}": np.stack(v) for c, v in images.items()},
    }
    meta = {
        "task": task,
        "env_seed": job["env_seed"],
        "placement": placement,
        "success": first_success is not None,
        "first_success_step": -1 if first_success is None else first_success,
    }
    return {"frames": frames, "meta": meta}


class DemoSubsets(ConfigSection):
    """Named, seeded selections of episode indices per task ("1_demo", "3_demos")."""

    seed: int
    demos: list[int]


class RecordingConfig(StageConfig):
    """What to record (conf/metaworld_demos.yaml, conf/metaworld_videos.yaml)."""

    tasks: list[str]
    episodes_per_task: int
    env_seed: int
    max_steps: int
    steps_after_success: int
    cameras: list[str]
    image_size: tuple[int, int]
    fps: int
    keep_failed: bool
    workers: int
    vcodec: str
    crf: int
    subsets: DemoSubsets | None


def _jobs(cfg: RecordingConfig) -> list[dict[str, Any]]:
    """One job per (task, placement), tasks in the configured order."""
    return [
        dict(
            task=t,
            placement=p,
            env_seed=cfg.env_seed,
            cameras=list(cfg.cameras),
            image_size=tuple(cfg.image_size),
            max_steps=cfg.max_steps,
            steps_after_success=cfg.steps_after_success,
        )
        for t in cfg.tasks
        for p in range(cfg.episodes_per_task)
    ]


def _card(cfg: RecordingConfig, action_free: bool) -> dict[str, Any]:
    return {
        "source": "Metaworld 3.1.1 scripted experts (metaworld.policies)"
        + (", videos only (states and actions not written)" if action_free else ""),
        "generated": "simulated robot " + ("videos" if action_free else "demonstrations") + ", not human",
        "profile": cfg.profile,
        # what determines the data (the worker count does not, so it is left out: same bytes from any count)
        "config": cfg.model_dump(
            mode="json", include=set(RecordingConfig.model_fields) - {"profile", "workers"}
        ),
    }


@dataclass
class _Tally:
    """What the recording kept: failed episodes dropped per task, the kept successes' indices."""

    dropped: dict[str, int]
    kept_by_task: dict[str, list[int]]
    n_frames: int = 0


def _add_episode(
    writer: EpisodeWriter,
    result: dict[str, Any],
    sentences: dict[str, str],
    keep_failed: bool,
    action_free: bool,
    tally: _Tally,
) -> None:
    """Write one recorded episode (or count it as dropped when it failed and failures are not kept)."""
    meta = result["meta"]
    if not meta["success"] and not keep_failed:
        tally.dropped[meta["task"]] += 1
        log.warning("dropped failed expert episode: %s placement %d", meta["task"], meta["placement"])
        return
    record = f"{meta['task']}/placement_{meta['placement']}"
    if action_free:
        result["frames"] = {k: v for k, v in result["frames"].items() if k not in ROBOT_KEYS}
    n = len(next(iter(result["frames"].values())))
    prov = source(
        f"metaworld/{meta['task']}",
        f"env_seed {meta['env_seed']}, placement {meta['placement']}",
        0,
        n,
        "step",
        n,
    )  # generated: the env and the expert's seeded placement
    idx = writer.add_episode(result["frames"], sentences[meta["task"]], record, meta, provenance=prov)
    if meta["success"]:
        tally.kept_by_task[meta["task"]].append(idx)
    tally.n_frames += n


def record_dataset(cfg: RecordingConfig, output: str | Path, action_free: bool = False) -> dict[str, Any]:
    """Record the configured tasks x episodes into a LeRobot dataset at `output`; returns a summary.

    `action_free`: write only the videos and instructions (no states, actions or rewards), as
    human-like video for pretraining (stage metaworld_videos)."""
    tasks = list(cfg.tasks)
    check_task_names(tasks)
    sentences = task_sentences()
    cameras = list(cfg.cameras)
    image_size = tuple(cfg.image_size)
    jobs = _jobs(cfg)
    workers = min(n_workers(cfg.workers), len(jobs))
    card = _card(cfg, action_free)
    log.info(
        "recording %d episodes (%d tasks) with %d worker(s) at %s", len(jobs), len(tasks), workers, image_size
    )
    tally = _Tally({t: 0 for t in tasks}, {t: [] for t in tasks})
    t0 = time.time()
    with (
        zeroed_allocations(),  # video bytes that depend on the frames alone (the workers only render)
        EpisodeWriter(
            output,
            cfg.fps,
            features(cameras, image_size, action_free),
            robot_type="sawyer",
            vcodec=cfg.vcodec,
            crf=cfg.crf,
            card=card,
        ) as writer,
    ):
        with spawn_pool(workers, initializer=_worker_init) as pool:
            bar = tqdm(pool.imap(record_episode, jobs), total=len(jobs), desc="metaworld episodes", unit="ep")
            for result in bar:
                _add_episode(writer, result, sentences, cfg.keep_failed, action_free, tally)
                bar.set_postfix(frames=tally.n_frames)
        if cfg.subsets:
            subsets = make_demo_subsets(tally.kept_by_task, cfg.subsets.demos, cfg.subsets.seed)
            writer.set_subsets(subsets)
        summary = {
            "episodes_attempted": len(jobs),
            "episodes_written": len(writer.episodes),
            "frames": tally.n_frames,
            "dropped_failed": tally.dropped,
        }
        writer.card["recording"] = summary  # what the config and seed determine; run times go to `timings`
    timings = {"seconds": round(time.time() - t0, 1), "workers": workers}
    log.info("metaworld_demos: %s %s", summary, timings)
    return {**summary, "timings": timings}
