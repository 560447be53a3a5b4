"""DVC stage `robogpt`: pretrain RoboGPT's future predictors ("2 in 1 out", "2 in 18 out").

Needs: a video dataset (conf/robogpt.yaml `dataset`; the default is the action-free
datasets/metaworld_videos, whose tasks are disjoint from the behaviour-cloning tasks, conf/shared.yaml
bc_tasks), the architecture (conf/shared.yaml robogpt_model) and the packaged MiniLM text encoder.
Writes checkpoints/robogpt/<variant>/{best,last}/ and reports/robogpt/: metrics.json (per variant:
best validation MSE, and per horizon next to copying the last input frame on the same windows, with
the gate "below copy-last-frame at every horizon"), curve_<variant>.csv (epoch, train_mse, val_mse),
curves/ (DVC plots: plots/metrics/<variant>/{train_mse,val_mse}.tsv; curves/metrics.json the last
epochs), samples_<variant>.png (input, predicted and true frames of validation windows).
    efm stage robogpt

The training itself is `pipelines.evaluation.robogpt_pretraining.pretrain`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import Outputs, as_outputs
from pipelines.evaluation.robogpt_pretraining import PretrainingConfig, pretrain


class Config(PretrainingConfig):
    """conf/robogpt.yaml, conf/shared.yaml robogpt_model, and the BC tasks (bc_tasks) it keeps clear of."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    return pretrain(cfg, outputs.main, outputs.checkpoints)
