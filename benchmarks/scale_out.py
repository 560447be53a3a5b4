"""Ingestion and evaluation throughput with 1 and N workers, measured in one run on this machine.

    ./run.sh shell python benchmarks/scale_out.py [--workers 2] [--out reports/scale_out_bench.json]

Ingestion: the YouCook2-format corpus on disk (default: stage procedural_corpus's generated videos,
datasets/procedural_raw) ingested once in one process (1 shard) and once in N shards over N
processes merged with LeRobot's aggregation (pipelines/ingest/sharded.py): frames/s and the
speed-up, merge included. Evaluation: the same grid of Metaworld rollout jobs of a BC checkpoint
(stage bc) through the harness with 1 and N worker processes: env-steps/s and the speed-up.
Target speed-up on 2 cores: above 1.6x. Both sides pay the same start-up (fresh processes).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def bench_ingest(annotations: Path, video_dir: Path, workers: int, n_frames: int) -> dict:
    from pipelines.ingest.sharded import ingest_sharded
    from pipelines.ingest.youcook2 import ingest_youcook2

    kwargs = dict(
        annotations=str(annotations), video_dir=str(video_dir), n_frames=n_frames, image_size=(128, 128)
    )
    tmp = Path(tempfile.mkdtemp(prefix="efm-scale-"))
    try:
        t0 = time.perf_counter()
        one = ingest_youcook2(output=tmp / "one", **kwargs)
        t1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        many = ingest_sharded("youcook2", kwargs, tmp / "many", shards=workers, workers=workers)
        tn = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    assert one["frames"] == many["frames"] and one["episodes"] == many["episodes"]
    return {
        "episodes": one["episodes"],
        "frames": one["frames"],
        "seconds_1_worker": round(t1, 2),
        f"seconds_{workers}_workers": round(tn, 2),
        "frames_per_s_1_worker": round(one["frames"] / t1, 1),
        f"frames_per_s_{workers}_workers": round(one["frames"] / tn, 1),
        "speedup": round(t1 / tn, 3),
    }


def bench_eval(workers: int, jobs_n: int, max_steps: int) -> dict:
    from pipelines.config import load_shared, stage_output
    from pipelines.data.bc_grid import policy_dir
    from pipelines.evaluation.metaworld_eval import EvalJob, MetaworldEvaluator
    from pipelines.shared_config import BcGrid, BcTasks

    task = BcTasks.model_validate(load_shared("bc_tasks")).tasks_3_demos[0]
    seed = BcGrid.model_validate(load_shared("bc_grid")).seeds[0]
    folder = policy_dir(stage_output("checkpoints") / "bc", "frozen", 3, "robogpt_2to1", task, seed)
    if not (folder / "meta.json").exists():
        return {"skipped": f"{folder}: no checkpoint (run stage bc first)"}
    jobs = [
        EvalJob(str(folder), task, [10 + (5 * i + k) % 40 for k in range(5)], max_steps)
        for i in range(jobs_n)
    ]
    out = {"task": task, "policy": "frozen/demos_3/robogpt_2to1", "jobs": jobs_n, "episodes": 5 * jobs_n}
    seconds = {}
    for w in (1, workers):  # both through a fresh pool of spawned processes: the same start-up
        t0 = time.perf_counter()
        res = MetaworldEvaluator(0, workers=w).run(jobs, desc=f"eval, {w} worker(s)", pool=True)
        seconds[w] = time.perf_counter() - t0
        out[f"seconds_{w}_workers"] = round(seconds[w], 2)
        out[f"env_steps_per_s_{w}_workers"] = round(sum(r["steps"] for r in res) / seconds[w], 1)
    out["speedup"] = round(seconds[1] / seconds[workers], 3)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--annotations", default="datasets/procedural_raw/annotations.json")
    ap.add_argument("--video-dir", default="datasets/procedural_raw/videos")
    ap.add_argument("--frames", type=int, default=100, help="frames per video")
    ap.add_argument("--eval-jobs", type=int, default=8)
    ap.add_argument("--eval-steps", type=int, default=100)
    ap.add_argument("--out", default=None, help="also write the results here (JSON)")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    result = {
        "machine": {"cpus": os.cpu_count()},
        "workers": args.workers,
        "ingest": bench_ingest(Path(args.annotations), Path(args.video_dir), args.workers, args.frames),
        "evaluation": bench_eval(args.workers, args.eval_jobs, args.eval_steps),
        "speedup_target": 1.6,
    }
    print(json.dumps(result, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
