"""The behaviour-cloning job grid and where each policy's checkpoint and cached features live.

Stage `bc` trains one policy per job and writes it to `policy_dir(...)`; stages `bc_features`,
`bc_eval` and `eval_bench` read the same grid from conf/bc.yaml. The grid is a pure function of
conf/bc.yaml (tracked as a param of every such stage), so the stages share this module instead of
importing each other.

Protocols (conf/bc.yaml `protocols`): "frozen" (the encoder frozen, a head trained on its cached
features) and "finetuned" (the backbone's last stages trained with the head).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

IDM_METHOD = "robogpt_idm"
PROTOCOLS = ("frozen", "finetuned")


def policy_dir(bc_checkpoints: Path, protocol: str, demos: int, method: str, task: str, seed: int) -> Path:
    """One policy's folder under the bc stage's checkpoint folder (checkpoints/bc)."""
    return Path(bc_checkpoints) / protocol / f"demos_{demos}" / method / task / f"seed_{seed}"


def is_random_init(spec: dict) -> bool:
    return spec.get("backbone") == "robogpt_cnn" and not spec.get("init")


def init_name(spec: dict, seed: int) -> str:
    """The bc_features folder of one backbone initialisation: per training seed for a random init."""
    return f"seed_{seed}" if is_random_init(spec) else "pretrained"


def method_spec(cfg: dict[str, Any], protocol: str, method: str) -> dict:
    if method == IDM_METHOD:
        return {}
    return dict(cfg["protocols"][protocol][method])


def methods_of(cfg: dict[str, Any], protocol: str, demos: int) -> list[str]:
    """The methods of `protocol` cloned from `demos` demonstrations (conf/bc.yaml `demos_methods`,
    null = all)."""
    if protocol not in cfg["protocols"]:
        return []
    chosen = ((cfg.get("demos_methods") or {}).get(protocol) or {}).get(f"demos_{demos}")
    if chosen is None:
        return list(cfg["protocols"][protocol])
    unknown = [m for m in chosen if m not in cfg["protocols"][protocol]]
    if unknown:
        raise ValueError(f"conf/bc.yaml demos_methods.{protocol}.demos_{demos}: unknown method(s) {unknown}")
    return list(chosen)


def demo_counts(cfg: dict[str, Any]) -> list[int]:
    """The demo counts some method is cloned from, in ascending order."""
    return [n for n in (1, 3) if any(methods_of(cfg, p, n) for p in cfg["protocols"])]


def jobs_of(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """Every (protocol, demos, method, task, seed) the config asks for, the most expensive first."""
    tasks = {1: cfg["tasks_1_demo"], 3: cfg["tasks_3_demos"]}
    jobs = [
        dict(protocol=p, demos=n, method=m, task=t, seed=s)
        for p in cfg["protocols"]
        for n in (3, 1)
        for m in methods_of(cfg, p, n)
        for t in tasks[n]
        for s in cfg["seeds"]
    ]
    if cfg["idm"]["enabled"]:
        jobs += [
            dict(protocol="frozen", demos=n, method=IDM_METHOD, task=t, seed=s)
            for n in (3, 1)
            if n in cfg["idm"]["demos"]
            for t in tasks[n]
            for s in cfg["seeds"]
        ]

    def cost(j: dict) -> int:
        if j["protocol"] != "finetuned":
            return 3
        return 0 if method_spec(cfg, "finetuned", j["method"]).get("backbone") == "efficientnet" else 1

    return sorted(jobs, key=lambda j: (cost(j), -j["demos"]))
