"""The behaviour-cloning job grid and where each policy's checkpoint lives.

Stage `bc` trains one policy per job and writes it to `policy_dir(...)`; stages `bc_eval` and
`eval_bench` read the same grid from conf/bc.yaml and find the checkpoints there. The grid is a
pure function of conf/bc.yaml (tracked as a param of all three stages), so the stages share this
module instead of importing each other.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

IDM_METHOD = "robogpt_idm"


def policy_dir(bc_checkpoints: Path, demos: int, method: str, task: str, seed: int) -> Path:
    """One policy's folder under the bc stage's checkpoint folder (checkpoints/bc)."""
    return Path(bc_checkpoints) / f"demos_{demos}" / method / task / f"seed_{seed}"


def jobs_of(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """Every (demos, method, task, seed) the config asks for, the most expensive first."""
    tasks = {1: cfg["tasks_1_demo"], 3: cfg["tasks_3_demos"]}
    jobs = [
        dict(demos=n, method=m, task=t, seed=s)
        for n in (3, 1)
        for m in cfg["methods"]
        for t in tasks[n]
        for s in cfg["seeds"]
    ]
    if cfg["idm"]["enabled"]:
        jobs += [
            dict(demos=n, method=IDM_METHOD, task=t, seed=s)
            for n in (3, 1)
            if n in cfg["idm"]["demos"]
            for t in tasks[n]
            for s in cfg["seeds"]
        ]
    cost = {"imagenet_finetuned": 0, "imagenet_frozen": 1}
    return sorted(jobs, key=lambda j: (cost.get(j["method"], 2), -j["demos"]))
