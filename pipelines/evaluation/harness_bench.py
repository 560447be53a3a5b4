"""Throughput of the Metaworld evaluation harness (stage `eval_bench`): env-steps/s of a bare
render + step loop, of the harness (rendering + policy inference), and the wall time of one job
grid through a spawned pool of 1 and of N worker processes.

    camera, size, bare, harness = harness_rates(folder, task, placements, max_steps, env_seed, bare_steps)
    times = grid_seconds(grid, env_seed, (1, workers))
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm import tqdm

from pipelines.evaluation.metaworld_env import MetaworldEnv
from pipelines.evaluation.metaworld_eval import EvalJob, _init, _policy, _worker, camera_of, run_job
from pipelines.job_pool import spawn_pool


def bare_loop(
    task: str, env_seed: int, camera: str, size: tuple[int, int], steps: int, placement: int
) -> float:
    """env-steps/s of render + step with random actions (resetting at truncation)."""
    env = MetaworldEnv(task, env_seed, [camera], size)
    rng = np.random.default_rng(0)
    env.reset(placement)
    env.render()  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        env.render()
        if env.step(rng.uniform(-1, 1, 4)).truncated:
            env.reset(placement)
    return steps / (time.perf_counter() - t0)


def harness_rates(
    folder: str, task: str, placements: list[int], max_steps: int, env_seed: int, bare_steps: int
) -> tuple[str, tuple[int, int], float, float]:
    """(camera, resolution, bare env-steps/s, harness env-steps/s) of the policy in `folder` on
    `task`, in this process with 1 torch thread (after a warm-up that loads the policy and builds
    every env)."""
    torch.set_num_threads(1)
    job = EvalJob(folder, task, placements, max_steps)
    run_job(EvalJob(folder, task, placements, 2), 0)  # warm-up: load the policy, build every env
    camera, size = camera_of(_policy(folder).meta)
    bare = bare_loop(task, env_seed, camera, size, bare_steps, placements[0])
    t0 = time.perf_counter()
    res = run_job(job, env_seed)
    harness = sum(r["steps"] for r in res) / (time.perf_counter() - t0)
    return camera, size, bare, harness


def grid_seconds(grid: list[EvalJob], env_seed: int, workers: tuple[int, ...]) -> dict[int, float]:
    """Wall seconds of the job grid through a fresh spawned pool of each worker count (the same
    start-up costs for each)."""
    times = {}
    for w in workers:
        t0 = time.perf_counter()
        with spawn_pool(w, initializer=_init) as pool:
            done = list(
                tqdm(
                    pool.imap_unordered(_worker, [(j, env_seed) for j in grid]),
                    total=len(grid),
                    desc=f"eval grid, {w} worker(s)",
                    unit="job",
                )
            )
        times[w] = time.perf_counter() - t0
        assert sum(len(d) for d in done) == sum(len(j.placements) for j in grid)
    return times
