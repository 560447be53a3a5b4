"""DVC stage `bc_gate`: the frozen backbones' gate, before any rollout.

Needs: checkpoints/bc (stage bc: the frozen protocol's heads), checkpoints/bc_features (the features
of every demonstration, held-out ones included), datasets/metaworld_demos, conf/bc_gate.yaml,
conf/shared.yaml bc_tasks and bc_grid. Writes reports/bc_gate/metrics.json:
    heldout_action_mse.<method>       the head trained on a task's `demos_<n>` subset, scored on the
                                      task's held-out demonstrations (normalised actions, the scale the
                                      head was fitted on): mean over tasks, seeds and episodes
    heldout_action_mse_diff.<a>_vs_<b>  paired a - b with a 95% interval (hierarchical bootstrap:
                                      training seeds, then held-out episodes within each task)
    probe_r2.<method>.<target>        ridge from a frame's features to the object / goal position
                                      (conf `targets`: slices of observation.state), within each task,
                                      leave one placement out (R^2 > 0: better than the mean placement)
    effective_rank.<method>           of the features over a task's demo frames (median over tasks)
    efm stage bc_gate

The gate is calibrated on a known order (the note of the issue that added it gives the rollout order
it reproduced). It trains nothing: the heads are stage bc's, the features stage bc_features'.
The scoring is pipelines/evaluation/bc_gate.py.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import torch

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, as_outputs
from pipelines.evaluation.bc_gate import BcGateConfig, gate_metrics

log = logging.getLogger(__name__)


class Config(BcGateConfig):
    """conf/bc_gate.yaml, with conf/shared.yaml bc_tasks and bc_grid."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    torch.set_num_threads(max(1, int(cfg.threads)))
    metrics = gate_metrics(cfg)
    outputs.main.mkdir(parents=True, exist_ok=True)
    write_atomic(outputs.main / "metrics.json", json.dumps(metrics, indent=2))
    log.info("bc_gate: %s", json.dumps(metrics["heldout_action_mse_diff"]))
    return {**metrics, "timings": {"seconds": round(time.time() - t0, 1)}}
