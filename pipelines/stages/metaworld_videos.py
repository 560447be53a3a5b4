"""DVC stage `metaworld_videos`: action-free Metaworld videos for RoboGPT pretraining.

Needs: conf/metaworld_videos.yaml (+ the active profile). Writes: datasets/metaworld_videos.
    efm stage metaworld_videos

Rendered scripted-expert episodes of tasks that are NOT among the behaviour-cloning tasks
(conf/bc.yaml), stored as videos plus the instruction only: pretraining never sees a robot
state or action, and never a task it is later evaluated on (checked here and in stage robogpt).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config
from pipelines.evaluation.expert_demos import record_dataset


def check_disjoint_from_bc(tasks: list[str], profile: str | None) -> None:
    """Raise ConfigError if any pretraining task is also a behaviour-cloning task."""
    bc = load_stage_config("bc", profile)
    overlap = sorted(set(tasks) & set(bc["tasks_1_demo"]) | set(tasks) & set(bc["tasks_3_demos"]))
    if overlap:
        raise ConfigError(
            f"conf/metaworld_videos.yaml: tasks {overlap} are also behaviour-cloning tasks "
            "(conf/bc.yaml); pretraining on them would leak the evaluation tasks"
        )


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    check_disjoint_from_bc(list(cfg["tasks"]), cfg.get("profile"))
    return record_dataset(cfg, as_outputs(outputs).main, action_free=True)
