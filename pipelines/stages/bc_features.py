"""DVC stage `bc_features`: the frozen protocol's feature cache.

Needs: datasets/metaworld_demos (demo subsets), checkpoints/robogpt (stage robogpt),
conf/bc_features.yaml, conf/shared.yaml bc_tasks, bc_grid (`protocols.frozen`, the sizes, shifts and
copies) and robogpt_model (a random-init backbone's shape). Writes checkpoints/bc_features/<method>/<task>/<init>/
(weights.safetensors: `episode_<i>` = (copies, T, D) features of every frame of demo episode i (the
demo subsets' episodes and the `held_out` ones, which stage bc_gate scores the heads on),
copy 0 unshifted, copies 1.. random-shifted by `random_shift` pixels; a random-init backbone's
`encoder.*` weights, one initialisation per training seed) and reports/bc_features.json (shapes, and
how many directions each backbone's features of a task's demo frames spread over: effective rank and
the variance share of the 5 leading principal directions, of the unshifted copy).
    efm stage bc_features

Each frozen backbone is computed once here, so stage bc trains its heads in seconds. The shifts of
an episode are drawn from a seed of (task, episode), the same for every backbone (paired). The
computation is pipelines/evaluation/bc_feature_cache.py.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import torch

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, StageConfig, as_outputs
from pipelines.evaluation.bc_feature_cache import feature_jobs, write_feature_cache
from pipelines.shared_config import BcGrid, BcTasks, RobogptModel

log = logging.getLogger(__name__)


class Config(StageConfig):
    """conf/bc_features.yaml, with conf/shared.yaml bc_tasks, bc_grid and robogpt_model."""

    SHARED = {"bc_tasks": "bc_tasks", "bc_grid": "bc_grid", "robogpt_model": "robogpt_model"}
    threads: int
    bc_tasks: BcTasks
    bc_grid: BcGrid
    robogpt_model: RobogptModel


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    torch.set_num_threads(max(1, int(cfg.threads)))
    summary = write_feature_cache(cfg.bc_tasks, cfg.bc_grid, cfg.robogpt_model, outputs.checkpoints)
    outputs.main.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(outputs.main, json.dumps(summary, indent=2))
    seconds = round(time.time() - t0, 1)
    log.info("bc_features: %d feature sets in %.0f s", len(feature_jobs(cfg.bc_tasks, cfg.bc_grid)), seconds)
    return {**summary, "timings": {"seconds": seconds}}
