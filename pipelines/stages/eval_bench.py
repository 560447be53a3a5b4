"""DVC stage `eval_bench`: throughput of the Metaworld evaluation harness, measured in one run.

Needs: checkpoints/bc (stage bc), conf/eval_bench.yaml, conf/shared.yaml bc_tasks.tasks_3_demos and
bc_grid.seeds (which policy). Writes reports/eval_bench.json:
    ratio    env-steps/s of the harness (rendering + policy inference, in this process) over a
             bare step + render loop of the same task, camera and resolution
    speedup  wall time of the same job grid with 1 worker over `workers` workers (each a fresh
             spawned pool, so both pay the same start-up)
    efm stage eval_bench

The measurements are pipelines/evaluation/harness_bench.py.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, StageConfig, as_outputs, stage_output
from pipelines.data.bc_grid import policy_dir
from pipelines.evaluation.harness_bench import grid_seconds, harness_rates
from pipelines.evaluation.metaworld_eval import EvalJob
from pipelines.shared_config import BcGrid, BcTasks

log = logging.getLogger(__name__)


class Config(StageConfig):
    """conf/eval_bench.yaml, with conf/shared.yaml bc_tasks and bc_grid (the policy's task and seed)."""

    SHARED = {"bc_tasks": "bc_tasks", "bc_grid": "bc_grid"}
    task: str | None  # None = the first 3-demo BC task
    protocol: str
    demos: int
    method: str
    env_seed: int
    first_placement: int
    lockstep: int
    max_steps: int
    bare_steps: int
    grid_jobs: int
    workers: int
    bc_tasks: BcTasks
    bc_grid: BcGrid


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    output = Path(as_outputs(outputs).main)
    task = cfg.task or cfg.bc_tasks.tasks_3_demos[0]
    folder = policy_dir(
        stage_output("checkpoints") / "bc", cfg.protocol, cfg.demos, cfg.method, task, cfg.bc_grid.seeds[0]
    )
    if not (folder / "meta.json").exists():
        raise FileNotFoundError(f"{folder}: no checkpoint (run stage bc first)")
    placements = list(range(cfg.first_placement, cfg.first_placement + cfg.lockstep))
    camera, size, bare, harness = harness_rates(
        str(folder), task, placements, cfg.max_steps, cfg.env_seed, cfg.bare_steps
    )
    log.info("eval_bench: bare %.1f steps/s, harness %.1f steps/s", bare, harness)
    grid = [
        EvalJob(
            str(folder),
            task,
            [(cfg.first_placement + i * cfg.lockstep + k) % 50 for k in range(cfg.lockstep)],
            cfg.max_steps,
        )
        for i in range(cfg.grid_jobs)
    ]
    times = grid_seconds(grid, cfg.env_seed, (1, cfg.workers))
    result = {
        "eval_bench": {
            "task": task,
            "policy": f"demos_{cfg.demos}/{cfg.method}",
            "camera": camera,
            "resolution": list(size),
            "bare_steps_per_s": round(bare, 2),
            "harness_steps_per_s": round(harness, 2),
            "ratio": round(harness / bare, 3),
            "ratio_target": 0.8,
            "grid_episodes": cfg.grid_jobs * cfg.lockstep,
            "workers": cfg.workers,
            "seconds_1_worker": round(times[1], 2),
            f"seconds_{cfg.workers}_workers": round(times[cfg.workers], 2),
            "speedup": round(times[1] / times[cfg.workers], 3),
            "speedup_target": 1.6,
            "note": "policy inference with 1 torch thread; the grid runs through a spawned pool of 1 and of N "
            "processes (start-up included)",
        }
    }
    output.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(output, json.dumps(result, indent=2))
    log.info("eval_bench: %s", result["eval_bench"])
    return result
