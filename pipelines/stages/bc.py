"""DVC stage `bc`: behaviour cloning from 1 or 3 demonstrations on every backbone, two protocols.

Needs: datasets/metaworld_demos (demo subsets "1_demo", "3_demos"), checkpoints/robogpt (stage
robogpt), checkpoints/bc_features (stage bc_features: the frozen protocol's cached features),
conf/bc.yaml (training), conf/shared.yaml bc_tasks, bc_grid and robogpt_model (the grid, how each
policy is built). Writes checkpoints/bc/<protocol>/demos_<n>/<method>/<task>/seed_<s>/ (self-contained:
weights.safetensors + meta.json with the policy config, normalisation, task, instruction, camera
and resolution) and reports/bc/train.json (per policy: losses, the steps it ran and why it stopped;
run times go to reports/timings/bc.json), reports/bc/curves/ (DVC plots: the mean loss of every
block of steps, plots/metrics/<protocol>/demos_<n>/<method>/<task>/seed_<s>/loss.tsv).
    efm stage bc

Protocols: "frozen" trains the head (LayerNorm + MLP on features and proprioception) on the cached
features of a frozen encoder; "finetuned" trains the encoder's last stages with the head. Both
stop at the training-loss plateau (conf/bc.yaml `steps`). Every method of a (task, demos, seed)
sees the same demonstration episodes. Policies train in parallel processes (one torch thread
each); the results do not depend on the number of workers. One policy's training is
pipelines/evaluation/bc_training_jobs.py `train_job`.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from models.core.atomic_io import write_atomic
from models.core.train_curves import write_summary
from pipelines.config import Outputs, as_outputs
from pipelines.data.bc_grid import jobs_of
from pipelines.evaluation.bc_training_jobs import BcTrainingConfig, run_name, train_job
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)


class Config(BcTrainingConfig):
    """conf/bc.yaml (training settings), with conf/shared.yaml bc_tasks, bc_grid and robogpt_model."""


def _init(threads: int) -> None:
    torch.set_num_threads(threads)


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    output = outputs.main
    jobs = jobs_of(cfg.bc_tasks, cfg.bc_grid)
    curves_root = output / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a policy no longer configured
    workers = min(n_workers(cfg.workers), len(jobs))
    log.info("bc: %d policies in %d worker(s)", len(jobs), workers)
    args = [(cfg, j, outputs.checkpoints, curves_root) for j in jobs]
    if workers == 1:
        _init(max(1, os.cpu_count() or 1))
        results = list(tqdm(map(train_job, args), total=len(jobs), desc="bc policies", unit="policy"))
    else:
        with spawn_pool(workers, initializer=_init, initargs=(1,)) as pool:
            it = pool.imap_unordered(train_job, args)
            results = list(tqdm(it, total=len(jobs), desc="bc policies", unit="policy"))
    results.sort(key=lambda r: (r["protocol"], r["demos"], r["method"], r["task"], r["seed"]))
    output.mkdir(parents=True, exist_ok=True)
    write_summary(curves_root)
    timings = {
        "seconds": round(time.time() - t0, 1),
        "workers": workers,
        "policy_seconds": {run_name(r): r.pop("seconds") for r in results if "seconds" in r},
    }
    stops = {}
    for r in results:
        stops.setdefault(r["protocol"], {}).setdefault(r["stopped"], 0)
        stops[r["protocol"]][r["stopped"]] += 1
    summary = {"policies": results, "stopped": stops}
    write_atomic(output / "train.json", json.dumps(summary, indent=2))
    log.info("bc: %d policies in %.0f s; stops %s", len(results), timings["seconds"], stops)
    return {**summary, "timings": timings}
