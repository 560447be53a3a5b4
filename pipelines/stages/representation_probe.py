"""DVC stage `representation_probe`: linear probes from each frozen backbone (random init, both RoboGPT
variants, ImageNet EfficientNet-Lite0) to the hand position and to the next action, on held-out
demonstration episodes of the BC tasks; cheap, and run before the expensive rollouts.

Needs: conf/representation_probe.yaml, conf/shared.yaml bc_tasks (dataset, camera, tasks),
checkpoints/robogpt.
Writes: reports/representation_probe/metrics.json:
    probe_r2.<backbone>.{hand_pos, action}.{mean, ci95_low, ci95_high}
    probe_r2_diff.<backbone>_vs_random_init.{hand_pos, action}.{mean, ci95_low, ci95_high}
R² (mean over target dimensions) of out-of-fold ridge predictions: each frame is predicted by a model
fitted without its episode, the penalty chosen by inner CV on the training episodes
(models/core/linear_probe.py); intervals: a bootstrap over episodes within task, paired across backbones.
`proprio_only` (hand xyz + gripper opening -> action) is the trivial baseline a policy already has.
    efm stage representation_probe

The probes are pipelines/evaluation/representation_probe.py.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import torch

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, as_outputs
from pipelines.evaluation.representation_probe import ProbeConfig, probe_metrics

log = logging.getLogger(__name__)


class Config(ProbeConfig):
    """conf/representation_probe.yaml, with conf/shared.yaml bc_tasks."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    metrics = probe_metrics(cfg)
    out = outputs.main
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True))
    r2 = metrics["probe_r2"]
    log.info("probe R²: %s", {b: {t: round(v["mean"], 3) for t, v in d.items()} for b, d in r2.items()})
    return metrics
