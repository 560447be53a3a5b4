"""Metaworld evaluation harness: rendered closed-loop rollouts of policy checkpoints.

    ev = MetaworldEvaluator(env_seed=0, workers=2)
    results = ev.run([EvalJob("checkpoints/bc/.../seed_0", "drawer-open-v3", [10, 11, 12], 200)])

    # a cluster: one array task per shard of the job grid, then the merge (runs what is missing)
    ev.run_shard(jobs, Shard(3, 8), shards_dir); results = ev.run(jobs, shards_dir=shards_dir)

Each job runs its episodes in lockstep (one env per episode, kept for the worker's life; the
policy sees a batch of frames), renders with the checkpoint's camera and resolution, and ends an
episode at the simulator's first `info["success"]` (success) or at the job's step limit. Jobs are
spread over processes; a job's result does not depend on which process ran it or on how many
there are (the lockstep groups are fixed by the jobs). Shard k of N is the k-th contiguous block of
the job list; a shard's per-episode results are written atomically (JSON + one .npy per saved
video, nothing pickled) with the job grid's fingerprint, so a merge takes exactly the shards of the
same grid, reruns the missing ones, and returns results in job order as an unsharded run does.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.core.atomic_io import building
from pipelines.data.shards import Shard
from pipelines.evaluation.metaworld_env import MetaworldEnv
from pipelines.evaluation.policy_runner import load_policy
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)


@dataclass
class EvalJob:
    policy: str  # checkpoint folder, or "expert:<task>"
    task: str
    placements: list[int]  # MT1 placements (0..49), one episode each, run in lockstep
    max_steps: int
    video_placements: list[int] = field(default_factory=list)  # keep the frames of these episodes
    key: dict = field(default_factory=dict)  # carried into each result (demos, method, ...)
    camera: str | None = None  # render camera; None = the checkpoint's (meta "camera")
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
        r = {
            **job.key,
            "task": job.task,
            "placement": int(p),
            "success": bool(first[i] >= 0),
            "first_success_step": int(first[i]),
            "return": float(returns[i]),
            "steps": int(steps[i]),
            "max_steps": job.max_steps,
        }
        if i in video:
            r["video"] = np.stack(video[i])
        results.append(r)
    return results


def _worker(args: tuple[EvalJob, int]) -> list[dict[str, Any]]:
    return run_job(*args)


def _init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    # Mesa's llvmpipe rasterises in the calling thread (no helper threads): with one process per core
    # that renders 48 frames/s at 128 px here, against 36 with its default threads (measured alone)
    os.environ.setdefault("LP_NUM_THREADS", "0")
    torch.set_num_threads(1)


class MetaworldEvaluator:
    """Runs EvalJobs over `workers` processes (0 = one per core; 1 = in this process)."""

    def __init__(self, env_seed: int = 0, workers: int = 0):
        self.env_seed, self.workers = env_seed, n_workers(workers)

    def fingerprint(self, jobs: list[EvalJob]) -> str:
        """The job grid and the checkpoints' files (size, mtime): retrained policies invalidate shards."""

        def stamp(policy: str):
            files = sorted(Path(policy).glob("*")) if Path(policy).is_dir() else []
            return [(f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files if f.is_file()]

        grid = {
            "env_seed": self.env_seed,
            "jobs": [asdict(j) for j in jobs],
            "checkpoints": {p: stamp(p) for p in sorted({j.policy for j in jobs})},
        }
        return hashlib.sha256(json.dumps(grid, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def run_shard(
        self, jobs: list[EvalJob], shard: Shard, shards_dir: str | Path, desc: str = "evaluation"
    ) -> Path:
        """Run shard k of N of the job grid and write its results under `shards_dir`; returns its folder."""
        a, b = shard.bounds(len(jobs))
        results = self._run_jobs(jobs[a:b], f"{desc} shard {shard.index}/{shard.count}")
        folder = Path(shards_dir) / f"shard-{shard.index:03d}-of-{shard.count:03d}"
        with building(folder) as tmp:
            rows = []
            for i, r in enumerate(results):
                r = dict(r)
                if "video" in r:
                    np.save(tmp / f"video_{i}.npy", r.pop("video"))
                    r["video_file"] = f"video_{i}.npy"
                rows.append(r)
            (tmp / "results.json").write_text(
                json.dumps(
                    {
                        "fingerprint": self.fingerprint(jobs),
                        "shard": shard.index,
                        "count": shard.count,
                        "jobs": [a, b],
                        "episodes": rows,
                    }
                )
            )
        return folder

    def _load_shards(self, jobs: list[EvalJob], shards_dir: Path) -> dict[int, list[dict]]:
        """Results of complete shards of this job grid: job index -> its episodes' results."""
        out: dict[int, list[dict]] = {}
        fp = self.fingerprint(jobs)
        for f in sorted(shards_dir.glob("shard-*/results.json")):
            data = json.loads(f.read_text())
            if data["fingerprint"] != fp:
                continue
            a, b = data["jobs"]
            eps = iter(data["episodes"])
            for k in range(a, b):
                rs = [next(eps) for _ in jobs[k].placements]
                for r in rs:
                    if "video_file" in r:
                        r["video"] = np.load(f.parent / r.pop("video_file"))
                out.setdefault(k, rs)
        return out

    def run(
        self,
        jobs: list[EvalJob],
        desc: str = "evaluation",
        shards_dir: str | Path | None = None,
        pool: bool = False,
    ) -> list[dict[str, Any]]:
        """Every episode's result, in job order then placement order. With `shards_dir`, the jobs
        that complete shards there already hold are not run again. `pool`: spawn worker processes
        even for 1 worker (benchmarks compare equal start-up costs)."""
        done = self._load_shards(jobs, Path(shards_dir)) if shards_dir and Path(shards_dir).exists() else {}
        todo = [k for k in range(len(jobs)) if k not in done]
        if done:
            log.info("%s: %d of %d jobs taken from shards in %s", desc, len(done), len(jobs), shards_dir)
        ran = iter(self._run_jobs([jobs[k] for k in todo], desc, pool))
        per_job = {k: [next(ran) for _ in jobs[k].placements] for k in todo} | done
        return [r for k in range(len(jobs)) for r in per_job[k]]

    def _run_jobs(self, jobs: list[EvalJob], desc: str, pool: bool = False) -> list[dict[str, Any]]:
        n_eps = sum(len(j.placements) for j in jobs)
        bar = tqdm(total=n_eps, desc=desc, unit="ep")
        out: list[list[dict]] = [None] * len(jobs)  # type: ignore[list-item]
        args = [(j, self.env_seed) for j in jobs]
        if not jobs:
            bar.close()
            return []
        if not pool and (self.workers == 1 or len(jobs) == 1):
            _init()
            for k, a in enumerate(args):
                out[k] = _worker(a)
                bar.update(len(out[k]))
        else:
            with spawn_pool(min(self.workers, len(jobs)), initializer=_init) as workers:
                for k, res in _imap_indexed(workers, args):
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
