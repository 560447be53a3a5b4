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


def methods_of(cfg: dict[str, Any], demos: int) -> list[str]:
    """The methods cloned from `demos` demonstrations (conf/bc.yaml `demos_methods`, default all)."""
    chosen = (cfg.get("demos_methods") or {}).get(f"demos_{demos}")
    if chosen is None:
        return list(cfg["methods"])
    unknown = [m for m in chosen if m not in cfg["methods"]]
    if unknown:
        raise ValueError(f"conf/bc.yaml demos_methods.demos_{demos}: unknown method(s) {unknown}")
    return list(chosen)


def jobs_of(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """Every (demos, method, task, seed) the config asks for, the most expensive first."""
    tasks = {1: cfg["tasks_1_demo"], 3: cfg["tasks_3_demos"]}
    jobs = [
        dict(demos=n, method=m, task=t, seed=s)
        for n in (3, 1)
        for m in methods_of(cfg, n)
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
