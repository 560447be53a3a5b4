"""DVC stage `metaworld_videos`: action-free Metaworld videos for RoboGPT pretraining.

Needs: conf/metaworld_videos.yaml (+ the active profile). Writes: datasets/metaworld_videos.
    efm stage metaworld_videos

Rendered scripted-expert episodes of tasks that are NOT among the behaviour-cloning tasks
(conf/shared.yaml bc_tasks), stored as videos plus the instruction only: pretraining never sees a robot
state or action, and never a task it is later evaluated on (checked here and in stage robogpt).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import ConfigError, Outputs, as_outputs
from pipelines.evaluation.expert_demos import RecordingConfig, record_dataset
from pipelines.shared_config import BcTasks


class Config(RecordingConfig):
    """conf/metaworld_videos.yaml, and the behaviour-cloning tasks it must keep clear of."""

    SHARED = {"bc_tasks": "bc_tasks"}
    bc_tasks: BcTasks


def check_disjoint_from_bc(tasks: list[str], bc_tasks: BcTasks) -> None:
    """Raise ConfigError if any pretraining task is also a behaviour-cloning task."""
    overlap = sorted(set(tasks) & set(bc_tasks.all()))
    if overlap:
        raise ConfigError(
            f"conf/metaworld_videos.yaml: tasks {overlap} are also behaviour-cloning tasks "
            "(conf/shared.yaml bc_tasks); pretraining on them would leak the evaluation tasks"
        )


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    check_disjoint_from_bc(list(cfg.tasks), cfg.bc_tasks)
    return record_dataset(cfg, as_outputs(outputs).main, action_free=True)
