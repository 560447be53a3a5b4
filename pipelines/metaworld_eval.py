"""Metaworld evaluation harness: rendered closed-loop rollouts of policy checkpoints.

    ev = MetaworldEvaluator(env_seed=0, workers=2)
    results = ev.run([EvalJob("checkpoints/bc/.../seed_0", "drawer-open-v3", [10, 11, 12], 200)])

Each job runs its episodes in lockstep (one env per episode, kept for the worker's life; the
policy sees a batch of frames), renders with the checkpoint's camera and resolution, and ends an
episode at the simulator's first `info["success"]` (success) or at the job's step limit. Jobs are
spread over processes; a job's result does not depend on which process ran it or on how many
there are (the lockstep groups are fixed by the jobs).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.policy_runner import load_policy
from pipelines.metaworld_env import MetaworldEnv


@dataclass
class EvalJob:
    policy: str                       # checkpoint folder, or "expert:<task>"
    task: str
    placements: list[int]            # MT1 placements (0..49), one episode each, run in lockstep
    max_steps: int
    video_placements: list[int] = field(default_factory=list)  # keep the frames of these episodes
    key: dict = field(default_factory=dict)                      # carried into each result (demos, method, ...)
    camera: str | None = None         # render camera; None = the checkpoint's (meta "camera")
    image_size: tuple[int, int] | None = None  # None = the checkpoint's source resolution


_ENVS: dict[tuple, MetaworldEnv] = {}
_POLICY: dict[str, Any] = {}


def _env(task: str, slot: int, env_seed: int, camera: str | None, size: tuple[int, int]) -> MetaworldEnv:
    key = (task, slot, env_seed, camera, size)
    if key not in _ENVS:
        _ENVS[key] = MetaworldEnv(task, env_seed, [camera] if camera else [], size)
    return _ENVS[key]


def _policy(path: str):
    if path not in _POLICY:
        _POLICY.clear()
        _POLICY[path] = load_policy(path)
    return _POLICY[path]


def camera_of(meta: dict) -> tuple[str | None, tuple[int, int]]:
    cam = meta.get("camera")
    size = tuple(meta.get("source_resolution", (128, 128)))
    return (cam.rsplit(".", 1)[-1] if cam else None), size


def run_job(job: EvalJob, env_seed: int) -> list[dict[str, Any]]:
    """Roll out every placement of the job; one result dict per episode."""
    policy = _policy(job.policy)
    camera, size = camera_of(policy.meta)
    camera, size = job.camera or camera, tuple(job.image_size or size)
    render = policy.needs_frames or bool(job.video_placements)
    envs = [_env(job.task, i, env_seed, camera if render else None, size) for i in range(len(job.placements))]
    obs = np.stack([env.reset(p) for env, p in zip(envs, job.placements, strict=True)])
    n = len(envs)
    active = np.ones(n, bool)
    returns, steps, first = np.zeros(n), np.zeros(n, int), np.full(n, -1)
    video = {i: [] for i, p in enumerate(job.placements) if p in job.video_placements}
    policy.reset()
    for t in range(job.max_steps):
        ids = np.flatnonzero(active)
        frames = np.stack([envs[i].render()[camera] for i in ids]) if render else None
        for k, i in enumerate(ids):
            if i in video:
                video[i].append(frames[k])
        actions = policy.act(frames, obs[ids], ids)
        for k, i in enumerate(ids):
            step = envs[i].step(actions[k])
            obs[i] = step.observation
            returns[i] += step.reward
            steps[i] = t + 1
            if step.success:
                first[i] = t
                active[i] = False
            elif step.truncated:
                active[i] = False
        if not active.any():
            break
    results = []
    for i, p in enumerate(job.placements):
        r = {**job.key, "task": job.task, "placement": int(p), "success": bool(first[i] >= 0),
             "first_success_step": int(first[i]), "return": float(returns[i]), "steps": int(steps[i]),
             "max_steps": job.max_steps}
        if i in video:
            r["video"] = np.stack(video[i])
        results.append(r)
    return results


def _worker(args: tuple[EvalJob, int]) -> list[dict[str, Any]]:
    return run_job(*args)


def _init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)


class MetaworldEvaluator:
    """Runs EvalJobs over `workers` processes (0 = one per core; 1 = in this process)."""

    def __init__(self, env_seed: int = 0, workers: int = 0):
        from pipelines.metaworld_demos import n_workers

        self.env_seed, self.workers = env_seed, n_workers(workers)

    def run(self, jobs: list[EvalJob], desc: str = "evaluation") -> list[dict[str, Any]]:
        """Every episode's result, in job order then placement order."""
        n_eps = sum(len(j.placements) for j in jobs)
        bar = tqdm(total=n_eps, desc=desc, unit="ep")
        out: list[list[dict]] = [None] * len(jobs)  # type: ignore[list-item]
        args = [(j, self.env_seed) for j in jobs]
        if self.workers == 1 or len(jobs) == 1:
            _init()
            for k, a in enumerate(args):
                out[k] = _worker(a)
                bar.update(len(out[k]))
        else:
            with mp.get_context("spawn").Pool(min(self.workers, len(jobs)), initializer=_init) as pool:
                for k, res in _imap_indexed(pool, args):
                    out[k] = res
                    bar.update(len(res))
                    bar.set_postfix(success=f"{np.mean([r['success'] for o in out if o for r in o]):.2f}")
        bar.close()
        return [r for res in out for r in res]


def _indexed(a):
    k, args = a
    return k, _worker(args)


def _imap_indexed(pool, args):
    yield from pool.imap_unordered(_indexed, list(enumerate(args)))
