"""DVC stage `eval_bench`: throughput of the Metaworld evaluation harness, measured in one run.

Needs: checkpoints/bc (stage bc), conf/eval_bench.yaml. Writes reports/eval_bench.json:
    ratio    env-steps/s of the harness (rendering + policy inference, in this process) over a
             bare step + render loop of the same task, camera and resolution
    speedup  wall time of the same job grid with 1 worker over `workers` workers (each a fresh
             spawned pool, so both pay the same start-up)
    efm stage eval_bench
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.atomic_io import write_atomic
from pipelines.config import Outputs, as_outputs, load_stage_config, stage_output
from pipelines.data.bc_grid import policy_dir
from pipelines.evaluation.metaworld_env import MetaworldEnv
from pipelines.evaluation.metaworld_eval import EvalJob, _init, _worker, camera_of, run_job
from pipelines.job_pool import spawn_pool

log = logging.getLogger(__name__)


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


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    output = outputs.main
    output = Path(output)
    bc = load_stage_config("bc", cfg.get("profile"))
    task = cfg["task"] or bc["tasks_3_demos"][0]
    folder = policy_dir(
        stage_output("checkpoints") / "bc", cfg["protocol"], cfg["demos"], cfg["method"], task, bc["seeds"][0]
    )
    if not (folder / "meta.json").exists():
        raise FileNotFoundError(f"{folder}: no checkpoint (run stage bc first)")
    placements = list(range(cfg["first_placement"], cfg["first_placement"] + cfg["lockstep"]))
    torch.set_num_threads(1)
    job = EvalJob(str(folder), task, placements, cfg["max_steps"])
    run_job(EvalJob(str(folder), task, placements, 2), 0)  # warm-up: load the policy, build every env
    from pipelines.evaluation.metaworld_eval import _policy

    camera, size = camera_of(_policy(str(folder)).meta)
    bare = bare_loop(task, cfg["env_seed"], camera, size, cfg["bare_steps"], placements[0])
    t0 = time.perf_counter()
    res = run_job(job, cfg["env_seed"])
    harness = sum(r["steps"] for r in res) / (time.perf_counter() - t0)
    log.info("eval_bench: bare %.1f steps/s, harness %.1f steps/s", bare, harness)
    grid = [
        EvalJob(
            str(folder),
            task,
            [(cfg["first_placement"] + i * cfg["lockstep"] + k) % 50 for k in range(cfg["lockstep"])],
            cfg["max_steps"],
        )
        for i in range(cfg["grid_jobs"])
    ]
    times = {}
    for w in (1, cfg["workers"]):  # both through a fresh spawned pool: the same start-up costs
        t0 = time.perf_counter()
        with spawn_pool(w, initializer=_init) as pool:
            done = list(
                tqdm(
                    pool.imap_unordered(_worker, [(j, cfg["env_seed"]) for j in grid]),
                    total=len(grid),
                    desc=f"eval grid, {w} worker(s)",
                    unit="job",
                )
            )
        times[w] = time.perf_counter() - t0
        assert sum(len(d) for d in done) == cfg["grid_jobs"] * cfg["lockstep"]
    result = {
        "eval_bench": {
            "task": task,
            "policy": f"demos_{cfg['demos']}/{cfg['method']}",
            "camera": camera,
            "resolution": list(size),
            "bare_steps_per_s": round(bare, 2),
            "harness_steps_per_s": round(harness, 2),
            "ratio": round(harness / bare, 3),
            "ratio_target": 0.8,
            "grid_episodes": cfg["grid_jobs"] * cfg["lockstep"],
            "workers": cfg["workers"],
            "seconds_1_worker": round(times[1], 2),
            f"seconds_{cfg['workers']}_workers": round(times[cfg["workers"]], 2),
            "speedup": round(times[1] / times[cfg["workers"]], 3),
            "speedup_target": 1.6,
            "note": "policy inference with 1 torch thread; the grid runs through a spawned pool of 1 and of N "
            "processes (start-up included)",
        }
    }
    output.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(output, json.dumps(result, indent=2))
    log.info("eval_bench: %s", result["eval_bench"])
    return result
