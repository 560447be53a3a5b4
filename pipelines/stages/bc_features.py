"""DVC stage `bc_features`: the frozen protocol's feature cache.

Needs: datasets/metaworld_demos (demo subsets), checkpoints/robogpt (stage robogpt), conf/bc.yaml
(`protocols.frozen`), conf/bc_features.yaml. Writes checkpoints/bc_features/<method>/<task>/<init>/
(weights.safetensors: `episode_<i>` = (copies, T, D) features of every frame of demo episode i (the
demo subsets' episodes and the `held_out` ones, which stage bc_gate scores the heads on),
copy 0 unshifted, copies 1.. random-shifted by `random_shift` pixels; a random-init backbone's
`encoder.*` weights, one initialisation per training seed) and reports/bc_features.json (shapes, and
how many directions each backbone's features of a task's demo frames spread over: effective rank and
the variance share of the 5 leading principal directions, of the unshifted copy).
    efm stage bc_features

Each frozen backbone is computed once here, so stage bc trains its heads in seconds. The shifts of
an episode are drawn from a seed of (task, episode), the same for every backbone (paired).
"""

from __future__ import annotations

import json
import logging
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.bc_build import build_policy
from models.bc_training import precompute, to_float
from models.checkpoint_io import prefixed, save_checkpoint
from models.feature_stats import effective_rank, top_variance
from pipelines.config import Outputs, as_outputs, load_stage_config, portable_path, stage_output
from pipelines.data.bc_backbones import build_config
from pipelines.data.bc_grid import demo_counts, init_name, is_random_init, methods_of
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.policy_runner import PROPRIO_DIMS

log = logging.getLogger(__name__)


def shift_seed(task: str, episode: int, offset: int) -> int:
    return (zlib.crc32(f"{task}/{episode}".encode()) + offset) % 2**31


def frozen_backbones(bc: dict) -> list[str]:
    """The frozen protocol's methods that read images (sorted: the output order is fixed)."""
    used = {m for n in demo_counts(bc) for m in methods_of(bc, "frozen", n)}
    return sorted(m for m in used if bc["protocols"]["frozen"][m].get("backbone") != "none")


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    bc = load_stage_config("bc", cfg.get("profile"))
    torch.set_num_threads(max(1, int(cfg["threads"])))
    root = stage_output(bc["dataset"])
    build = build_config(bc, PROPRIO_DIMS)
    robogpt_root = stage_output("checkpoints") / "robogpt"
    tasks = sorted(set(bc["tasks_1_demo"]) | set(bc["tasks_3_demos"]))
    counts = demo_counts(bc)
    methods = frozen_backbones(bc)
    summary: dict[str, Any] = {"copies": bc["aug_copies"], "shift": bc["random_shift"], "features": {}}
    jobs = [
        (m, t, s)
        for m in methods
        for t in tasks
        for s in (bc["seeds"] if is_random_init(bc["protocols"]["frozen"][m]) else [None])
    ]
    log.info("bc_features: %d backbone(s) x %d task(s): %d feature sets", len(methods), len(tasks), len(jobs))
    decoded: dict[tuple, list] = {}
    demo_of: dict[tuple, set[int]] = {}
    for method, task, seed in tqdm(jobs, desc="frozen features", unit="set"):
        spec = bc["protocols"]["frozen"][method]
        if seed is not None:
            torch.manual_seed(bc["seed_offset"] + seed)  # the random init of this training seed
        policy, init = build_policy(spec, "frozen", build, robogpt_root)
        policy.eval()
        size = policy.cfg.image_size
        key = (task, size)
        if key not in decoded:
            demo_eps = sorted({e for n in counts for e in load_subset(root, subset_name(n), [task])})
            episodes = sorted({*demo_eps, *load_subset(root, "held_out", [task])})  # held out: stage bc_gate
            decoded[key] = load_episodes(root, bc["camera"], size, episodes, desc=f"{task} demos")
            demo_of[key] = set(demo_eps)
        tensors = {}
        for ep in decoded[key]:
            gen = torch.Generator().manual_seed(shift_seed(task, ep.index, bc["seed_offset"]))
            feats = precompute(policy.prefix, to_float(ep.frames), bc["aug_copies"], bc["random_shift"], gen)
            tensors[f"episode_{ep.index}"] = feats.float().contiguous()  # (copies, T, D)
        if seed is not None:
            tensors.update(prefixed("encoder", policy.cnn.state_dict()))
        meta = {
            "method": method,
            "task": task,
            "seed": seed,
            "policy": policy.config_dict(),
            "init": None if init is None else {**init, "checkpoint": portable_path(init["checkpoint"])},
            "copies": bc["aug_copies"],
            "shift": bc["random_shift"],
            "episodes": [ep.index for ep in decoded[key]],
        }
        save_checkpoint(outputs.checkpoints / method / task / init_name(spec, seed or 0), tensors, meta)
        demo_eps = [ep for ep in decoded[key] if ep.index in demo_of[key]]
        unshifted = torch.cat([tensors[f"episode_{ep.index}"][0] for ep in demo_eps]).numpy()  # (N, D)
        entry = (
            summary["features"]
            .setdefault(method, {})
            .setdefault(
                task,
                {
                    "episodes": len(demo_eps),
                    "frames": int(len(unshifted)),
                    "dim": int(unshifted.shape[1]),
                    "effective_rank": [],
                    "top5_variance": [],
                },
            )
        )  # the spread per initialisation (one, or one per training seed at random init)
        entry["effective_rank"].append(round(effective_rank(unshifted), 3))
        entry["top5_variance"].append(round(top_variance(unshifted, 5), 4))
    summary["effective_rank"] = {  # per backbone: the median over tasks and initialisations
        m: round(float(np.median([r for t in per.values() for r in t["effective_rank"]])), 3)
        for m, per in summary["features"].items()
    }
    outputs.main.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(outputs.main, json.dumps(summary, indent=2))
    seconds = round(time.time() - t0, 1)
    log.info("bc_features: %d feature sets in %.0f s", len(jobs), seconds)
    return {**summary, "timings": {"seconds": seconds}}
