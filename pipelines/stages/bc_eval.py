"""DVC stage `bc_eval`: rendered Metaworld evaluation of every BC checkpoint and the scripted expert.

Needs: checkpoints/bc (stage bc), datasets/metaworld_demos (for the demos' placements and
durations), conf/bc_eval.yaml, conf/bc.yaml. Writes reports/bc_eval/:
    metrics.json   bc_success.demos_<n>.<method> = {mean, ci95_low, ci95_high, n_tasks, n_seeds,
                   n_episodes} (`expert` = the scripted ceiling on the same placements),
                   bc_success_diff.demos_<n>.<a>_vs_<b> = {mean, ci95_low, ci95_high, agreement},
                   per-task success, protocol
    runs/demos_<n>/<method>/<task>/seed_<s>.json   one metrics file per (task, demos, method, seed)
    per_task.csv, per_episode.csv, success.png (like Fig. 7.5/7.6), per_task.png, videos/*.mp4
    efm stage bc_eval
    efm stage bc_eval --shard 3/8     # one block of the job grid (an array-job task); a later
                                      # `efm stage bc_eval` merges the shards and runs what is missing

Evaluation placements (MT1 seed `env_seed`, placements first_placement..+episodes-1) are checked
disjoint from every demonstration's placement. Every method runs the same training seeds on the same
placements. 95% intervals: a hierarchical bootstrap (training seeds, then placements within each
task; tasks fixed) of the mean over tasks of per-task success, with one draw shared by all methods,
so each configured difference a - b (`comparisons`, bc_success_diff) is paired.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from models.atomic_io import atomic_file, write_atomic
from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config, stage_output
from pipelines.data.bc_grid import IDM_METHOD, PROTOCOLS, demo_counts, jobs_of, methods_of, policy_dir
from pipelines.data.lerobot_writer import read_efm_episodes
from pipelines.data.shards import Shard
from pipelines.evaluation.bootstrap import hierarchical_bootstrap, interval
from pipelines.evaluation.metaworld_eval import EvalJob, MetaworldEvaluator

log = logging.getLogger(__name__)


def eval_placements(cfg: dict, demo_placements: dict[str, set[int]]) -> list[int]:
    placements = list(range(cfg["first_placement"], cfg["first_placement"] + cfg["episodes"]))
    if placements[-1] >= 50:
        raise ConfigError(f"conf/bc_eval.yaml: placements up to {placements[-1]}; MT1 has 50 (0..49)")
    for task, used in demo_placements.items():
        if used & set(placements):
            raise ConfigError(
                f"conf/bc_eval.yaml: evaluation placements {sorted(used & set(placements))} of "
                f"{task} were demonstration placements"
            )
    return placements


def step_limits(cfg: dict, episodes, tasks: list[str]) -> dict[str, int]:
    """Per task: max_steps, or `time_limit_factor` x the longest expert demonstration (capped)."""
    limits = {}
    for t in tasks:
        if cfg["time_limit_factor"] is None:
            limits[t] = cfg["max_steps"]
            continue
        ok = episodes[(episodes["task"] == t) & episodes["success"]]
        longest = int(ok["first_success_step"].max()) + 1 if len(ok) else cfg["max_steps"]
        limits[t] = min(cfg["max_steps"], math.ceil(cfg["time_limit_factor"] * longest))
    return limits


def shards_dir(output: Path) -> Path:
    return output.parent / f".{output.name}.shards"


def run(cfg: dict[str, Any], outputs: Outputs | str | Path, shard: Shard | None = None) -> dict[str, Any]:
    """The stage; with `shard` (K/N), only that block of the job grid, written to the shards folder
    for a later unsharded run to merge (which runs any shard still missing)."""
    outputs = as_outputs(outputs)
    output = outputs.main
    t0 = time.time()
    output = Path(output)
    bc = load_stage_config("bc", cfg.get("profile"))
    root = stage_output(bc["dataset"])
    episodes = read_efm_episodes(root)
    if episodes is None:
        raise ConfigError(f"{root}: no meta/efm/episodes.parquet (placements of the demonstrations)")
    tasks = sorted({t for n in demo_counts(bc) for t in bc["tasks_1_demo" if n == 1 else "tasks_3_demos"]})
    demo_pl = {t: set(episodes.loc[episodes["task"] == t, "placement"].astype(int)) for t in tasks}
    placements = eval_placements(cfg, demo_pl)
    limits = step_limits(cfg, episodes, tasks)
    ckpts = stage_output("checkpoints") / "bc"
    camera = bc["camera"].rsplit(".", 1)[-1]
    size = tuple(json.loads((root / "meta" / "info.json").read_text())["features"][bc["camera"]]["shape"][:2])
    video_task = cfg["video_task"] or tasks[0]
    chunks = [placements[i : i + cfg["lockstep"]] for i in range(0, len(placements), cfg["lockstep"])]
    jobs = []
    for t in tasks:  # the scripted expert: the ceiling, on the same placements and limits
        for c in chunks:
            jobs.append(
                EvalJob(
                    f"expert:{t}",
                    t,
                    c,
                    limits[t],
                    [c[0]] if t == video_task and c is chunks[0] else [],
                    {"protocol": "expert", "demos": 0, "method": "expert", "seed": 0},
                    camera,
                    size,
                )
            )
    for j in jobs_of(bc):
        if j["method"] != IDM_METHOD and j["method"] not in evaluated_methods(
            bc, cfg, j["protocol"], j["demos"]
        ):
            continue
        folder = policy_dir(ckpts, j["protocol"], j["demos"], j["method"], j["task"], j["seed"])
        if not (folder / "meta.json").exists():
            raise FileNotFoundError(f"{folder}: no checkpoint (run stage bc first)")
        want_video = (
            j["task"] == video_task and j["demos"] in cfg["video_demos"] and j["seed"] == bc["seeds"][0]
        )
        for c in chunks:
            jobs.append(
                EvalJob(
                    str(folder),
                    j["task"],
                    c,
                    limits[j["task"]],
                    [c[0]] if want_video and c is chunks[0] else [],
                    {
                        "protocol": j["protocol"],
                        "demos": j["demos"],
                        "method": j["method"],
                        "seed": j["seed"],
                    },
                    camera,
                    size,
                )
            )
    log.info(
        "bc_eval: %d jobs, %d episodes, placements %s, step limits %s",
        len(jobs),
        sum(len(j.placements) for j in jobs),
        placements,
        limits,
    )
    power = planned_power(
        cfg["power"],
        {n: len(bc["tasks_1_demo" if n == 1 else "tasks_3_demos"]) for n in demo_counts(bc)},
        len(bc["seeds"]),
        len(placements),
    )
    log.info("bc_eval: planned 95%% half-widths of the paired differences (before any rollout): %s", power)
    evaluator = MetaworldEvaluator(cfg["env_seed"], cfg["workers"])
    if shard is not None:
        folder = evaluator.run_shard(jobs, shard, shards_dir(output), desc="metaworld rollouts")
        log.info(
            "bc_eval: wrote shard %d/%d to %s; run the stage without --shard to merge",
            shard.index,
            shard.count,
            folder,
        )
        return {"shard": str(folder)}
    results = evaluator.run(jobs, desc="metaworld rollouts", shards_dir=shards_dir(output))
    output.mkdir(parents=True, exist_ok=True)
    _write_videos(results, output / "videos", fps=cfg["video_fps"])
    metrics = aggregate(results, bc, cfg)
    metrics["protocol"] = {
        "placements": placements,
        "step_limits": limits,
        "env_seed": cfg["env_seed"],
        "camera": camera,
        "resolution": list(size),
        "episodes_per_policy": len(placements),
        "tasks": tasks,
        "seeds": bc["seeds"],
        "ci_half_width": metrics.pop("ci_half_width"),  # per configured difference
        "power": power,  # what the sizing planned before the run
        "ci": (
            f"hierarchical bootstrap, {cfg['bootstrap']} resamples: training seeds, then placements within "
            "each task, the same draw for every method (differences are paired)"
        ),
    }
    timings = {"seconds": round(time.time() - t0, 1), "workers": evaluator.workers}
    _write_runs(results, output / "runs")
    _write_csv(results, output)
    write_atomic(output / "metrics.json", json.dumps(metrics, indent=2))
    from pipelines.report.bc_figures import per_task_figure, success_figure

    success_figure(metrics, output / "success.png")
    per_task_figure(metrics, output / "per_task.png")
    shutil.rmtree(shards_dir(output), ignore_errors=True)
    log.info("bc_eval: %s (%s)", json.dumps(metrics["bc_success"]), timings)
    return {**metrics, "timings": timings}


def planned_power(
    power: dict, tasks_per_count: dict[int, int], seeds: int, placements: int
) -> dict[str, Any]:
    """The evaluation's size, planned before it runs: per demo count, the paired episodes behind
    each difference (tasks x seeds x placements) and the 95% half-width they give at the planning
    standard deviation of a paired per-episode difference, 1.96 sd / sqrt(n), beside the target."""
    sd, target = float(power["planning_sd"]), float(power["target_half_width"])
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
                "target %.3f (conf/bc_eval.yaml episodes, conf/bc.yaml seeds)",
                n,
                pairs,
                planned,
                target,
            )
    return out


def evaluated_methods(bc: dict, cfg: dict, protocol: str, demos: int) -> list[str]:
    """The trained methods of (protocol, demos) that are evaluated: conf/bc_eval.yaml `methods.<protocol>`
    (null = all that stage bc trains), in conf/bc.yaml's order."""
    trained = methods_of(bc, protocol, demos)
    chosen = (cfg.get("methods") or {}).get(protocol)
    if chosen is None:
        return trained
    unknown = [m for m in chosen if m not in bc["protocols"].get(protocol, {})]
    if unknown:
        raise ConfigError(
            f"conf/bc_eval.yaml methods.{protocol}: {unknown} not in conf/bc.yaml protocols.{protocol}"
        )
    return [m for m in trained if m in chosen]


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


def aggregate(results: list[dict], bc: dict, cfg: dict) -> dict[str, Any]:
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
    s = len(bc["seeds"])
    for n in demo_counts(bc):
        tasks = bc["tasks_1_demo"] if n == 1 else bc["tasks_3_demos"]
        group = f"demos_{n}"
        cols: list[tuple[str, str]] = []
        for protocol in PROTOCOLS:
            methods = evaluated_methods(bc, cfg, protocol, n)
            if protocol == "frozen" and bc["idm"]["enabled"] and n in bc["idm"]["demos"]:
                methods.append(IDM_METHOD)
            cols += [(protocol, m) for m in methods]
        if not cols:
            continue
        cols.append(("expert", "expert"))
        grids = {c: success_grid(results, c[0], n, c[1], tasks, bc["seeds"]) for c in cols}
        x = np.stack([np.repeat(g, s, 1) if g.shape[1] == 1 else g for g in grids.values()])  # (M, T, S, P)
        boots = hierarchical_bootstrap(x, cfg["bootstrap"], cfg["bootstrap_seed"])  # (B, M)
        col = {c: i for i, c in enumerate(grids)}
        for protocol in PROTOCOLS:
            mine = [c for c in cols if c[0] == protocol]
            if not mine:
                continue
            for c in [*mine, ("expert", "expert")]:
                g, m = grids[c], c[1]
                rs = [
                    r
                    for r in results
                    if (
                        r["method"] == "expert"
                        if m == "expert"
                        else (r["protocol"], r["method"], r["demos"]) == (protocol, m, n)
                    )
                ]
                _slot(out, "bc_success", protocol).setdefault(group, {})[m] = {
                    **interval(boots[:, col[c]], x[col[c]].mean(), cfg["ci_level"]),
                    "n_tasks": len(tasks),
                    "n_seeds": g.shape[1],
                    "n_episodes": int(g.size),
                }
                _slot(out, "per_task", protocol).setdefault(group, {})[m] = {
                    t: round(float(g[i].mean()), 4) for i, t in enumerate(tasks)
                }
                _slot(out, "mean_return", protocol).setdefault(group, {})[m] = round(
                    float(np.mean([r["return"] for r in rs])), 2
                )
            for a, b in (cfg["comparisons"].get(protocol) or {}).get(group) or []:
                ca, cb = (protocol, a), (protocol, b)
                if ca not in col or cb not in col:
                    raise ConfigError(
                        f"conf/bc_eval.yaml comparisons.{protocol}.{group}: {a} or {b} is not evaluated"
                    )
                diff = boots[:, col[ca]] - boots[:, col[cb]]
                point = x[col[ca]].mean() - x[col[cb]].mean()
                agree = float((x[col[ca]] == x[col[cb]]).mean())
                entry = {
                    **interval(diff, point, cfg["ci_level"]),
                    "agreement": round(agree, 4),  # share of (task, seed, placement) with the same outcome
                }
                entry["half_width"] = round((entry["ci95_high"] - entry["ci95_low"]) / 2, 4)
                _slot(out, "bc_success_diff", protocol).setdefault(group, {})[f"{a}_vs_{b}"] = entry
                out["ci_half_width"].setdefault(protocol, {}).setdefault(group, {})[f"{a}_vs_{b}"] = entry[
                    "half_width"
                ]
    return out


def _write_runs(results: list[dict], folder: Path) -> None:
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["protocol"], r["demos"], r["method"], r["task"], r["seed"]), []).append(r)
    for (pr, n, m, t, s), rs in groups.items():
        path = folder / (f"expert/{t}.json" if m == "expert" else f"{pr}/demos_{n}/{m}/{t}/seed_{s}.json")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            json.dumps(
                {
                    "task": t,
                    "protocol": pr,
                    "demos": n,
                    "method": m,
                    "seed": s,
                    "success": float(np.mean([r["success"] for r in rs])),
                    "mean_return": float(np.mean([r["return"] for r in rs])),
                    "episodes": [{k: v for k, v in r.items() if k != "video"} for r in rs],
                },
                indent=1,
            )
        )


def _write_csv(results: list[dict], output: Path) -> None:
    cols = [
        "protocol",
        "demos",
        "method",
        "task",
        "seed",
        "placement",
        "success",
        "first_success_step",
        "return",
        "steps",
        "max_steps",
    ]
    with open(output / "per_episode.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(results)
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["protocol"], r["demos"], r["method"], r["task"], r["seed"]), []).append(r)
    with open(output / "per_task.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["protocol", "demos", "method", "task", "seed", "success", "n_episodes", "mean_return"])
        for (pr, n, m, t, s), rs in sorted(groups.items()):
            w.writerow(
                [
                    pr,
                    n,
                    m,
                    t,
                    s,
                    round(float(np.mean([r["success"] for r in rs])), 4),
                    len(rs),
                    round(float(np.mean([r["return"] for r in rs])), 2),
                ]
            )


def _write_videos(results: list[dict], folder: Path, fps: int) -> None:
    import av

    folder.mkdir(parents=True, exist_ok=True)
    for r in results:
        frames = r.pop("video", None)
        if frames is None:
            continue
        name = "expert" if r["method"] == "expert" else f"{r['protocol']}_demos_{r['demos']}_{r['method']}"
        path = folder / f"{name}_{r['task']}_placement_{r['placement']}.mp4"
        with atomic_file(path) as tmp, av.open(str(tmp), "w", format="mp4") as out:
            stream = out.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
            for img in frames:
                for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                    out.mux(packet)
            for packet in stream.encode():
                out.mux(packet)
