"""DVC stage `metaworld_demos`: scripted-expert demonstrations from Metaworld 3.1.1 into LeRobot.

Needs: conf/metaworld_demos.yaml (+ the active profile), conf/metaworld_tasks.yaml.
Writes: datasets/metaworld_demos (with the demo subsets "1_demo", "3_demos").
    efm stage metaworld_demos            # what dvc repro runs
    efm stage metaworld_demos --profile smoke --output /tmp/demos

The recording itself is `pipelines.evaluation.expert_demos.record_dataset`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import Outputs, as_outputs
from pipelines.evaluation.expert_demos import RecordingConfig, record_dataset


class Config(RecordingConfig):
    """conf/metaworld_demos.yaml."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Record the configured tasks x episodes into the dataset at `outputs.main`; returns a summary."""
    return record_dataset(cfg, as_outputs(outputs).main)
