"""The behaviour-cloning job grid and where each policy's checkpoint and cached features live.

Stage `bc` trains one policy per job and writes it to `policy_dir(...)`; stages `bc_features`,
`bc_gate`, `bc_eval` and `eval_bench` read the same grid. The grid is a pure function of
conf/shared.yaml's sections `bc_tasks` and `bc_grid` (typed as `BcTasks` and `BcGrid` in
pipelines/shared_config.py, and tracked as a param of every such stage), so the stages share this
module instead of importing each other or reading each other's conf files.

Protocols (`bc_grid.protocols`): "frozen" (the encoder frozen, a head trained on its cached
features) and "finetuned" (the backbone's last stages trained with the head).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.shared_config import BcGrid, BcTasks, MethodSpec

IDM_METHOD = "robogpt_idm"
PROTOCOLS = ("frozen", "finetuned")


def policy_dir(bc_checkpoints: Path, protocol: str, demos: int, method: str, task: str, seed: int) -> Path:
    """One policy's folder under the bc stage's checkpoint folder (checkpoints/bc)."""
    return Path(bc_checkpoints) / protocol / f"demos_{demos}" / method / task / f"seed_{seed}"


def is_random_init(spec: MethodSpec | None) -> bool:
    """A RoboGPT-CNN backbone at its seeded random initialisation (no RoboGPT variant to start from)."""
    return spec is not None and spec.backbone == "robogpt_cnn" and not spec.init


def init_name(spec: MethodSpec | None, seed: int) -> str:
    """The bc_features folder of one backbone initialisation: per training seed for a random init."""
    return f"seed_{seed}" if is_random_init(spec) else "pretrained"


def method_spec(grid: BcGrid, protocol: str, method: str) -> MethodSpec | None:
    """The backbone of `method` in `protocol` (bc_grid.protocols); None for the inverse-dynamics
    policy (IDM_METHOD), which is no backbone method."""
    if method == IDM_METHOD:
        return None
    return grid.protocols[protocol][method]


def methods_of(grid: BcGrid, protocol: str, demos: int) -> list[str]:
    """The methods of `protocol` cloned from `demos` demonstrations (bc_grid.demos_methods,
    null = all)."""
    if protocol not in grid.protocols:
        return []
    chosen = (grid.demos_methods.get(protocol) or {}).get(f"demos_{demos}")
    if chosen is None:
        return list(grid.protocols[protocol])
    unknown = [m for m in chosen if m not in grid.protocols[protocol]]
    if unknown:
        raise ValueError(
            f"conf/shared.yaml bc_grid.demos_methods.{protocol}.demos_{demos}: unknown method(s) {unknown}"
        )
    return list(chosen)


def demo_counts(grid: BcGrid) -> list[int]:
    """The demo counts some method is cloned from, in ascending order."""
    return [n for n in (1, 3) if any(methods_of(grid, p, n) for p in grid.protocols)]


def jobs_of(tasks: BcTasks, grid: BcGrid) -> list[dict[str, Any]]:
    """Every (protocol, demos, method, task, seed) the grid asks for, the most expensive first."""
    jobs = [
        dict(protocol=p, demos=n, method=m, task=t, seed=s)
        for p in grid.protocols
        for n in (3, 1)
        for m in methods_of(grid, p, n)
        for t in tasks.of(n)
        for s in grid.seeds
    ]
    if grid.idm.enabled:
        jobs += [
            dict(protocol="frozen", demos=n, method=IDM_METHOD, task=t, seed=s)
            for n in (3, 1)
            if n in grid.idm.demos
            for t in tasks.of(n)
            for s in grid.seeds
        ]

    def cost(j: dict) -> int:
        if j["protocol"] != "finetuned":
            return 3
        return 0 if grid.protocols["finetuned"][j["method"]].backbone == "efficientnet" else 1

    return sorted(jobs, key=lambda j: (cost(j), -j["demos"]))
