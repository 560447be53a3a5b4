"""DVC stage `bc_gate`: the frozen backbones' gate, before any rollout.

Needs: checkpoints/bc (stage bc: the frozen protocol's heads), checkpoints/bc_features (the features
of every demonstration, held-out ones included), datasets/metaworld_demos, conf/bc_gate.yaml,
conf/bc.yaml. Writes reports/bc_gate/metrics.json:
    heldout_action_mse.<method>       the head trained on a task's `demos_<n>` subset, scored on the
                                      task's held-out demonstrations (normalised actions, the scale the
                                      head was fitted on): mean over tasks, seeds and episodes
    heldout_action_mse_diff.<a>_vs_<b>  paired a - b with a 95% interval (hierarchical bootstrap:
                                      training seeds, then held-out episodes within each task)
    probe_r2.<method>.<target>        ridge from a frame's features to the object / goal position
                                      (conf `targets`: slices of observation.state), within each task,
                                      leave one placement out (R^2 > 0: better than the mean placement)
    effective_rank.<method>           of the features over a task's demo frames (median over tasks)
    efm stage bc_gate

The gate is calibrated on a known order (the note of the issue that added it gives the rollout order
it reproduced). It trains nothing: the heads are stage bc's, the features stage bc_features'.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.bc_policy import BCPolicy, PolicyConfig
from models.bc_training import normalise
from models.checkpoint_io import load_checkpoint
from models.feature_stats import effective_rank
from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config, stage_output
from pipelines.data.bc_grid import init_name, methods_of, policy_dir
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.bc_gate import episode_action_mse, placement_probe_r2
from pipelines.evaluation.bootstrap import hierarchical_bootstrap, interval
from pipelines.evaluation.policy_runner import PROPRIO_DIMS

log = logging.getLogger(__name__)


def _features(method: str, spec: dict, task: str, seed: int) -> dict[str, torch.Tensor]:
    """Stage bc_features' copy-0 features of every episode of (method, task, init), (T, D) each."""
    if spec.get("backbone") == "none":
        return {}
    folder = stage_output("checkpoints") / "bc_features" / method / task / init_name(spec, seed)
    tensors, _, _ = load_checkpoint(folder)
    return {k: v[0] for k, v in tensors.items() if k.startswith("episode_")}


def _task_scores(cfg, bc, method, task, seed, episodes, demo_ids, held_ids) -> tuple[np.ndarray, dict, float]:
    """(held-out MSE per episode, {target: probe R^2}, effective rank) of one method, task, seed."""
    spec = bc["protocols"]["frozen"][method]
    tensors, meta, _ = load_checkpoint(
        policy_dir(stage_output("checkpoints") / "bc", "frozen", cfg["demos"], method, task, seed)
    )
    policy = BCPolicy(PolicyConfig(**meta["policy"]))
    policy.load_state_dict(tensors)
    if meta["episodes"] != demo_ids:
        raise ConfigError(
            f"{method}/{task}/seed_{seed}: trained on episodes {meta['episodes']}, "
            f"subset {subset_name(cfg['demos'])} is {demo_ids} (rerun stage bc)"
        )
    feats = _features(method, spec, task, seed)
    missing = [e for e in held_ids + demo_ids if feats and f"episode_{e}" not in feats]
    if missing:
        raise ConfigError(
            f"{method}/{task}: no bc_features of episode(s) {missing} (rerun stage bc_features)"
        )

    def x(e: int) -> torch.Tensor:  # the head's image input of episode e: (T, D), D = 0 for no image
        return feats[f"episode_{e}"] if feats else torch.zeros(len(episodes[e].action), 0)

    ps = meta["proprio_stats"]
    proprio = None if ps is None else [normalise(episodes[e].state[:, :PROPRIO_DIMS], ps) for e in held_ids]
    actions = [normalise(episodes[e].action, meta["action_stats"]) for e in held_ids]
    mse = episode_action_mse(policy, [x(e) for e in held_ids], proprio, actions)
    probe_x = [x(e).numpy() if feats else episodes[e].state[:, :PROPRIO_DIMS] for e in demo_ids + held_ids]
    probes = {
        name: round(
            placement_probe_r2(probe_x, [episodes[e].state[:, lo:hi] for e in demo_ids + held_ids]), 4
        )
        for name, (lo, hi) in cfg["targets"].items()
    }
    rank = effective_rank(np.concatenate([probe_x[i] for i in range(len(demo_ids))])) if feats else 0.0
    return mse, probes, rank


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    bc = load_stage_config("bc", cfg.get("profile"))
    torch.set_num_threads(max(1, int(cfg["threads"])))
    root = stage_output(bc["dataset"])
    methods = methods_of(bc, "frozen", cfg["demos"])
    tasks = bc["tasks_3_demos"] if cfg["demos"] == 3 else bc["tasks_1_demo"]
    seeds = list(bc["seeds"])
    held = {t: load_subset(root, "held_out", [t]) for t in tasks}
    n_held = min(len(v) for v in held.values())
    if n_held < 1:
        raise ConfigError(f"{root}: a task has no held-out demonstration; record more episodes per task")
    mse = np.zeros((len(methods), len(tasks), len(seeds), n_held))
    probes: dict[str, dict[str, list[float]]] = {m: {k: [] for k in cfg["targets"]} for m in methods}
    ranks: dict[str, list[float]] = {m: [] for m in methods}
    for ti, task in enumerate(tqdm(tasks, desc="bc gate", unit="task")):
        demo_ids, held_ids = load_subset(root, subset_name(cfg["demos"]), [task]), held[task][:n_held]
        episodes = {e.index: e for e in load_episodes(root, None, 16, demo_ids + held_ids, desc=task)}
        for mi, method in enumerate(methods):
            for si, seed in enumerate(seeds):
                m, p, r = _task_scores(cfg, bc, method, task, seed, episodes, demo_ids, held_ids)
                mse[mi, ti, si] = m
                if si == 0 or init_name(bc["protocols"]["frozen"][method], seed) != "pretrained":
                    for k, v in p.items():
                        probes[method][k].append(v)
                    ranks[method].append(r)
    boots = hierarchical_bootstrap(mse, cfg["bootstrap"], cfg["bootstrap_seed"])
    metrics: dict[str, Any] = {
        "protocol": {
            "demos": cfg["demos"],
            "tasks": tasks,
            "seeds": seeds,
            "heldout_episodes_per_task": n_held,
        },
        "heldout_action_mse": {m: round(float(mse[i].mean()), 5) for i, m in enumerate(methods)},
        "heldout_action_mse_diff": {},
        "probe_r2": {m: {k: round(float(np.mean(v)), 4) for k, v in probes[m].items()} for m in methods},
        "effective_rank": {m: round(float(np.median(ranks[m])), 3) for m in methods},
    }
    for a, b in cfg["comparisons"]:
        if a in methods and b in methods:
            i, j = methods.index(a), methods.index(b)
            metrics["heldout_action_mse_diff"][f"{a}_vs_{b}"] = interval(
                boots[:, i] - boots[:, j], mse[i].mean() - mse[j].mean(), 0.95
            )
    outputs.main.mkdir(parents=True, exist_ok=True)
    write_atomic(outputs.main / "metrics.json", json.dumps(metrics, indent=2))
    log.info("bc_gate: %s", json.dumps(metrics["heldout_action_mse_diff"]))
    return {**metrics, "timings": {"seconds": round(time.time() - t0, 1)}}
