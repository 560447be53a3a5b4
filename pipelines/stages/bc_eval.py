"""DVC stage `bc_eval`: rendered Metaworld evaluation of every BC checkpoint and the scripted expert.

Needs: checkpoints/bc (stage bc), datasets/metaworld_demos (for the demos' placements and
durations), conf/bc_eval.yaml, conf/shared.yaml bc_tasks and bc_grid. Writes reports/bc_eval/:
    metrics.json   bc_success.demos_<n>.<method> = {mean, ci95_low, ci95_high, n_tasks, n_seeds,
                   n_episodes} (`expert` = the scripted ceiling on the same placements),
                   bc_success_diff.demos_<n>.<a>_vs_<b> = {mean, ci95_low, ci95_high, agreement},
                   per-task success, protocol
    runs/demos_<n>/<method>/<task>/seed_<s>.json   one metrics file per (task, demos, method, seed)
    per_task.csv, per_episode.csv, success.png (like Fig. 7.5/7.6), per_task.png, videos/*.mp4
    efm stage bc_eval
    efm stage bc_eval --shard 3/8     # one block of the job grid (an array-job task); a later
                                      # `efm stage bc_eval` merges the shards and runs what is missing

Evaluation placements (MT1 seed `env_seed`, placements first_placement..+episodes-1) are checked
disjoint from every demonstration's placement. Every method runs the same training seeds on the same
placements. 95% intervals: a hierarchical bootstrap (training seeds, then placements within each
task; tasks fixed) of the mean over tasks of per-task success, with one draw shared by all methods,
so each configured difference a - b (`comparisons`, bc_success_diff) is paired. The protocol is
pipelines/evaluation/bc_eval_protocol.py, the rollouts pipelines/evaluation/metaworld_eval.py.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, as_outputs
from pipelines.data.shards import Shard
from pipelines.evaluation.bc_eval_outputs import write_csv, write_runs, write_videos
from pipelines.evaluation.bc_eval_protocol import BcEvalConfig, aggregate, plan_evaluation, protocol_summary
from pipelines.evaluation.metaworld_eval import MetaworldEvaluator

log = logging.getLogger(__name__)


class Config(BcEvalConfig):
    """conf/bc_eval.yaml, with conf/shared.yaml bc_tasks and bc_grid."""


def shards_dir(output: Path) -> Path:
    return output.parent / f".{output.name}.shards"


def run(cfg: Config, outputs: Outputs | str | Path, shard: Shard | None = None) -> dict[str, Any]:
    """The stage; with `shard` (K/N), only that block of the job grid, written to the shards folder
    for a later unsharded run to merge (which runs any shard still missing)."""
    output = Path(as_outputs(outputs).main)
    t0 = time.time()
    plan = plan_evaluation(cfg)
    evaluator = MetaworldEvaluator(cfg.env_seed, cfg.workers)
    if shard is not None:
        folder = evaluator.run_shard(plan.jobs, shard, shards_dir(output), desc="metaworld rollouts")
        log.info(
            "bc_eval: wrote shard %d/%d to %s; run the stage without --shard to merge",
            shard.index,
            shard.count,
            folder,
        )
        return {"shard": str(folder)}
    results = evaluator.run(plan.jobs, desc="metaworld rollouts", shards_dir=shards_dir(output))
    output.mkdir(parents=True, exist_ok=True)
    write_videos(results, output / "videos", fps=cfg.video_fps)
    metrics = aggregate(results, cfg)
    metrics["protocol"] = protocol_summary(cfg, plan, metrics.pop("ci_half_width"))
    timings = {"seconds": round(time.time() - t0, 1), "workers": evaluator.workers}
    write_runs(results, output / "runs")
    write_csv(results, output)
    write_atomic(output / "metrics.json", json.dumps(metrics, indent=2))
    from pipelines.report.bc_figures import per_task_figure, success_figure

    success_figure(metrics, output / "success.png")
    per_task_figure(metrics, output / "per_task.png")
    shutil.rmtree(shards_dir(output), ignore_errors=True)
    log.info("bc_eval: %s (%s)", json.dumps(metrics["bc_success"]), timings)
    return {**metrics, "timings": timings}
