"""The protocol of stage `bc_eval`: which placements, step limits and policies are rolled out, the
evaluation's planned size, and how the episodes become success rates and paired differences.

    plan = plan_evaluation(cfg)          # placements, step limits, camera, the EvalJob grid, power
    metrics = aggregate(results, cfg)    # bc_success, bc_success_diff, per_task, mean_return, ...
    metrics["protocol"] = protocol_summary(cfg, plan, metrics.pop("ci_half_width"))

Evaluation placements (MT1 seed `env_seed`, placements first_placement..+episodes-1) are checked
disjoint from every demonstration's placement. Every method runs the same training seeds on the same
placements. 95% intervals: a hierarchical bootstrap (training seeds, then placements within each
task; tasks fixed) of the mean over tasks of per-task success, with one draw shared by all methods,
so each configured difference a - b (`comparisons`, bc_success_diff) is paired.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.core.intervals import percentile_interval
from pipelines.config import ConfigError, ConfigSection, StageConfig, stage_output
from pipelines.data.bc_grid import IDM_METHOD, PROTOCOLS, demo_counts, jobs_of, methods_of, policy_dir
from pipelines.data.lerobot_writer import read_efm_episodes
from pipelines.evaluation.bootstrap import hierarchical_bootstrap
from pipelines.evaluation.metaworld_eval import EvalJob
from pipelines.shared_config import BcGrid, BcTasks

log = logging.getLogger(__name__)


class PowerPlan(ConfigSection):
    """conf/bc_eval.yaml `power`: the sizing, computed and logged before any rollout."""

    planning_sd: float  # sd of a paired per-episode success difference
    target_half_width: float


class BcEvalConfig(StageConfig):
    """conf/bc_eval.yaml, with the shared sections the evaluation reads (the grid of stage bc)."""

    SHARED = {"bc_tasks": "bc_tasks", "bc_grid": "bc_grid"}
    env_seed: int
    first_placement: int
    episodes: int
    power: PowerPlan
    max_steps: int
    time_limit_factor: float | None
    methods: dict[str, list[str] | None]  # protocol -> evaluated methods (null = all trained)
    lockstep: int
    workers: int
    bootstrap: int
    bootstrap_seed: int
    ci_level: float
    comparisons: dict[str, dict[str, list[tuple[str, str]]]]  # protocol -> demos_<n> -> [(a, b)]
    video_task: str | None
    video_demos: list[int]
    video_fps: int
    bc_tasks: BcTasks
    bc_grid: BcGrid


def eval_placements(first: int, count: int, demo_placements: dict[str, set[int]]) -> list[int]:
    """Placements first..first+count-1 of MT1's 50, checked disjoint from every task's demos'."""
    placements = list(range(first, first + count))
    if placements[-1] >= 50:
        raise ConfigError(f"conf/bc_eval.yaml: placements up to {placements[-1]}; MT1 has 50 (0..49)")
    for task, used in demo_placements.items():
        if used & set(placements):
            raise ConfigError(
                f"conf/bc_eval.yaml: evaluation placements {sorted(used & set(placements))} of "
                f"{task} were demonstration placements"
            )
    return placements


def step_limits(
    episodes, tasks: list[str], max_steps: int, time_limit_factor: float | None
) -> dict[str, int]:
    """Per task: max_steps, or `time_limit_factor` x the longest expert demonstration (capped);
    `episodes` is the demos' episode table (meta/efm/episodes.parquet)."""
    limits = {}
    for t in tasks:
        if time_limit_factor is None:
            limits[t] = max_steps
            continue
        ok = episodes[(episodes["task"] == t) & episodes["success"]]
        longest = int(ok["first_success_step"].max()) + 1 if len(ok) else max_steps
        limits[t] = min(max_steps, math.ceil(time_limit_factor * longest))
    return limits


def evaluated_methods(cfg: BcEvalConfig, protocol: str, demos: int) -> list[str]:
    """The trained methods of (protocol, demos) that are evaluated: conf/bc_eval.yaml `methods.<protocol>`
    (null = all that stage bc trains), in conf/shared.yaml bc_grid's order."""
    trained = methods_of(cfg.bc_grid, protocol, demos)
    chosen = cfg.methods.get(protocol)
    if chosen is None:
        return trained
    unknown = [m for m in chosen if m not in cfg.bc_grid.protocols.get(protocol, {})]
    if unknown:
        raise ConfigError(
            f"conf/bc_eval.yaml methods.{protocol}: {unknown} not in conf/shared.yaml bc_grid.protocols.{protocol}"
        )
    return [m for m in trained if m in chosen]


@dataclass
class EvalPlan:
    """What stage bc_eval rolls out: the tasks, placements, per-task step limits, the camera and
    resolution of the demos, every EvalJob, and the planned size (`planned_power`)."""

    tasks: list[str]
    placements: list[int]
    limits: dict[str, int]
    camera: str
    size: tuple[int, int]
    jobs: list[EvalJob]
    power: dict[str, Any]


def eval_tasks(cfg: BcEvalConfig) -> list[str]:
    """Every task some method is cloned on, sorted."""
    return sorted({t for n in demo_counts(cfg.bc_grid) for t in cfg.bc_tasks.of(n)})


def plan_evaluation(cfg: BcEvalConfig) -> EvalPlan:
    """The evaluation's grid, checked against the demos (placements, durations, camera)."""
    root = stage_output(cfg.bc_tasks.dataset)
    episodes = read_efm_episodes(root)
    if episodes is None:
        raise ConfigError(f"{root}: no meta/efm/episodes.parquet (placements of the demonstrations)")
    tasks = eval_tasks(cfg)
    demo_pl = {t: set(episodes.loc[episodes["task"] == t, "placement"].astype(int)) for t in tasks}
    placements = eval_placements(cfg.first_placement, cfg.episodes, demo_pl)
    limits = step_limits(episodes, tasks, cfg.max_steps, cfg.time_limit_factor)
    camera_key = cfg.bc_tasks.camera
    camera = camera_key.rsplit(".", 1)[-1]
    size = tuple(json.loads((root / "meta" / "info.json").read_text())["features"][camera_key]["shape"][:2])
    jobs = eval_jobs(cfg, tasks, placements, limits, camera, size)
    log.info(
        "bc_eval: %d jobs, %d episodes, placements %s, step limits %s",
        len(jobs),
        sum(len(j.placements) for j in jobs),
        placements,
        limits,
    )
    power = planned_power(
        cfg.power,
        {n: len(cfg.bc_tasks.of(n)) for n in demo_counts(cfg.bc_grid)},
        len(cfg.bc_grid.seeds),
        len(placements),
    )
    log.info("bc_eval: planned 95%% half-widths of the paired differences (before any rollout): %s", power)
    return EvalPlan(tasks, placements, limits, camera, size, jobs, power)


def eval_jobs(
    cfg: BcEvalConfig,
    tasks: list[str],
    placements: list[int],
    limits: dict[str, int],
    camera: str,
    size: tuple[int, int],
) -> list[EvalJob]:
    """The scripted expert on every task (the ceiling, on the same placements and limits), then every
    evaluated policy of stage bc, each in chunks of `lockstep` placements; the first episode of a
    video task's first chunk is recorded."""
    video_task = cfg.video_task or tasks[0]
    chunks = [placements[i : i + cfg.lockstep] for i in range(0, len(placements), cfg.lockstep)]
    jobs = []
    for t in tasks:
        for c in chunks:
            video = [c[0]] if t == video_task and c is chunks[0] else []
            key = {"protocol": "expert", "demos": 0, "method": "expert", "seed": 0}
            jobs.append(EvalJob(f"expert:{t}", t, c, limits[t], video, key, camera, size))
    ckpts = stage_output("checkpoints") / "bc"
    for j in jobs_of(cfg.bc_tasks, cfg.bc_grid):
        if j["method"] != IDM_METHOD and j["method"] not in evaluated_methods(cfg, j["protocol"], j["demos"]):
            continue
        folder = policy_dir(ckpts, j["protocol"], j["demos"], j["method"], j["task"], j["seed"])
        if not (folder / "meta.json").exists():
            raise FileNotFoundError(f"{folder}: no checkpoint (run stage bc first)")
        want_video = (
            j["task"] == video_task and j["demos"] in cfg.video_demos and j["seed"] == cfg.bc_grid.seeds[0]
        )
        key = {"protocol": j["protocol"], "demos": j["demos"], "method": j["method"], "seed": j["seed"]}
        for c in chunks:
            video = [c[0]] if want_video and c is chunks[0] else []
            jobs.append(EvalJob(str(folder), j["task"], c, limits[j["task"]], video, dict(key), camera, size))
    return jobs


def planned_power(
    power: PowerPlan, tasks_per_count: dict[int, int], seeds: int, placements: int
) -> dict[str, Any]:
    """The evaluation's size, planned before it runs: per demo count, the paired episodes behind
    each difference (tasks x seeds x placements) and the 95% half-width they give at the planning
    standard deviation of a paired per-episode difference, 1.96 sd / sqrt(n), beside the target."""
    sd, target = float(power.planning_sd), float(power.target_half_width)
    out: dict[str, Any] = {"planning_sd": sd, "target_half_width": target}
    for n, t in tasks_per_count.items():
        pairs = t * seeds * placements
        planned = 1.96 * sd / math.sqrt(pairs)
        out[f"demos_{n}"] = {
            "paired_episodes": pairs,
            "planned_half_width": round(planned, 4),
            "meets_target": planned <= target,
        }
        if planned > target:
            log.warning(
                "bc_eval: demos_%d: %d paired episodes plan a half-width of %.3f, above the "
                "target %.3f (conf/bc_eval.yaml episodes, conf/shared.yaml bc_grid.seeds)",
                n,
                pairs,
                planned,
                target,
            )
    return out


def protocol_summary(cfg: BcEvalConfig, plan: EvalPlan, ci_half_width: dict) -> dict[str, Any]:
    """metrics.json `protocol`: what was rolled out and how the intervals were computed."""
    return {
        "placements": plan.placements,
        "step_limits": plan.limits,
        "env_seed": cfg.env_seed,
        "camera": plan.camera,
        "resolution": list(plan.size),
        "episodes_per_policy": len(plan.placements),
        "tasks": plan.tasks,
        "seeds": cfg.bc_grid.seeds,
        "ci_half_width": ci_half_width,  # per configured difference
        "power": plan.power,  # what the sizing planned before the run
        "ci": (
            f"hierarchical bootstrap, {cfg.bootstrap} resamples: training seeds, then placements within "
            "each task, the same draw for every method (differences are paired)"
        ),
    }


def success_grid(
    results: list[dict], protocol: str, demos: int, method: str, tasks: list[str], seeds: list[int]
) -> np.ndarray:
    """(T, S, P) successes of one method of one protocol (the expert: the same placements for every
    seed), placements in sorted order."""
    seeds = [0] if method == "expert" else seeds
    cells: dict[tuple, dict[int, float]] = {}
    for r in results:
        mine = (
            r["method"] == "expert"
            if method == "expert"
            else (r["protocol"] == protocol and r["method"] == method and r["demos"] == demos)
        )
        if mine:
            cells.setdefault((r["task"], r["seed"]), {})[r["placement"]] = float(r["success"])
    missing = [(t, s) for t in tasks for s in seeds if (t, s) not in cells]
    if missing:
        raise ValueError(f"bc_eval: no episodes of {protocol}/{method} ({demos} demos) for {missing}")
    grid = [[[v for _, v in sorted(cells[(t, s)].items())] for s in seeds] for t in tasks]
    return np.asarray(grid, float)


def _slot(out: dict, key: str, protocol: str) -> dict:
    """Where a protocol's entries go: the fine-tuned protocol at the top (bc_success.demos_<n>, as
    before the frozen protocol existed), the frozen one under "frozen" (bc_success.frozen.demos_<n>)."""
    return out[key] if protocol == "finetuned" else out[key].setdefault(protocol, {})


@dataclass
class _Group:
    """One demo count's evaluated columns (protocol, method), their success grids stacked (M, T, S, P)
    and the bootstrap draws of their means (B, M), shared by every column."""

    n: int
    tasks: list[str]
    cols: list[tuple[str, str]]
    grids: dict[tuple[str, str], np.ndarray]
    x: np.ndarray
    boots: np.ndarray

    @property
    def name(self) -> str:
        return f"demos_{self.n}"

    def col(self, c: tuple[str, str]) -> int:
        return list(self.grids).index(c)


def _group(results: list[dict], cfg: BcEvalConfig, n: int) -> _Group | None:
    """Demo count n's columns, grids and shared bootstrap draw (None: no method is evaluated)."""
    grid = cfg.bc_grid
    cols: list[tuple[str, str]] = []
    for protocol in PROTOCOLS:
        methods = evaluated_methods(cfg, protocol, n)
        if protocol == "frozen" and grid.idm.enabled and n in grid.idm.demos:
            methods.append(IDM_METHOD)
        cols += [(protocol, m) for m in methods]
    if not cols:
        return None
    cols.append(("expert", "expert"))
    tasks = cfg.bc_tasks.of(n)
    grids = {c: success_grid(results, c[0], n, c[1], tasks, grid.seeds) for c in cols}
    s = len(grid.seeds)
    x = np.stack([np.repeat(g, s, 1) if g.shape[1] == 1 else g for g in grids.values()])  # (M, T, S, P)
    boots = hierarchical_bootstrap(x, cfg.bootstrap, cfg.bootstrap_seed)  # (B, M)
    return _Group(n, tasks, cols, grids, x, boots)


def _method_entries(out: dict, results: list[dict], g: _Group, protocol: str, ci_level: float) -> None:
    """bc_success, per_task and mean_return of every method of `protocol` (and the expert) in g."""
    for c in [*[c for c in g.cols if c[0] == protocol], ("expert", "expert")]:
        grid, m, i = g.grids[c], c[1], g.col(c)
        rs = [
            r
            for r in results
            if (
                r["method"] == "expert"
                if m == "expert"
                else (r["protocol"], r["method"], r["demos"]) == (protocol, m, g.n)
            )
        ]
        _slot(out, "bc_success", protocol).setdefault(g.name, {})[m] = {
            **percentile_interval(g.boots[:, i], g.x[i].mean(), ci_level, digits=4),
            "n_tasks": len(g.tasks),
            "n_seeds": grid.shape[1],
            "n_episodes": int(grid.size),
        }
        _slot(out, "per_task", protocol).setdefault(g.name, {})[m] = {
            t: round(float(grid[k].mean()), 4) for k, t in enumerate(g.tasks)
        }
        _slot(out, "mean_return", protocol).setdefault(g.name, {})[m] = round(
            float(np.mean([r["return"] for r in rs])), 2
        )


def _comparison_entries(out: dict, cfg: BcEvalConfig, g: _Group, protocol: str) -> None:
    """The configured paired differences a - b of `protocol` in g (bc_success_diff, ci_half_width)."""
    for a, b in (cfg.comparisons.get(protocol) or {}).get(g.name) or []:
        ca, cb = (protocol, a), (protocol, b)
        if ca not in g.grids or cb not in g.grids:
            raise ConfigError(
                f"conf/bc_eval.yaml comparisons.{protocol}.{g.name}: {a} or {b} is not evaluated"
            )
        i, j = g.col(ca), g.col(cb)
        diff = g.boots[:, i] - g.boots[:, j]
        point = g.x[i].mean() - g.x[j].mean()
        agree = float((g.x[i] == g.x[j]).mean())
        entry = {
            **percentile_interval(diff, point, cfg.ci_level, digits=4),
            "agreement": round(agree, 4),  # share of (task, seed, placement) with the same outcome
        }
        entry["half_width"] = round((entry["ci95_high"] - entry["ci95_low"]) / 2, 4)
        _slot(out, "bc_success_diff", protocol).setdefault(g.name, {})[f"{a}_vs_{b}"] = entry
        out["ci_half_width"].setdefault(protocol, {}).setdefault(g.name, {})[f"{a}_vs_{b}"] = entry[
            "half_width"
        ]


def aggregate(results: list[dict], cfg: BcEvalConfig) -> dict[str, Any]:
    """bc_success (per protocol and method: mean over tasks, seeds and placements with its
    hierarchical-bootstrap interval), bc_success_diff (the configured paired differences, with
    their interval half-widths in ci_half_width), per-task success. One bootstrap draw per demo
    count is shared by every method of both protocols, so every difference is paired."""
    out: dict[str, Any] = {
        "bc_success": {},
        "bc_success_diff": {},
        "per_task": {},
        "mean_return": {},
        "ci_half_width": {},
    }
    for n in demo_counts(cfg.bc_grid):
        g = _group(results, cfg, n)
        if g is None:
            continue
        for protocol in PROTOCOLS:
            if not any(c[0] == protocol for c in g.cols):
                continue
            _method_entries(out, results, g, protocol, cfg.ci_level)
            _comparison_entries(out, cfg, g, protocol)
    return out
