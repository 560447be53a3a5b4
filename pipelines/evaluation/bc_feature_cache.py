"""The frozen protocol's feature cache, as stage `bc_features` computes it: every frozen backbone of
conf/shared.yaml `bc_grid.protocols.frozen` over every frame of the demos it is cloned from (and the
held-out demos stage bc_gate scores the heads on), `bc_grid.aug_copies` copies (copy 0 unshifted,
the others random-shifted by `bc_grid.random_shift` pixels).

    summary = write_feature_cache(bc_tasks, bc_grid, robogpt_model, checkpoints_folder)

The shifts of an episode are drawn from a seed of (task, episode), the same for every backbone
(paired); a random-init backbone gets one initialisation per training seed.
"""

from __future__ import annotations

import logging
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.bc.build import BuildConfig, build_policy
from models.bc.training import precompute, to_float
from models.core.checkpoint_io import prefixed, save_checkpoint
from models.core.feature_stats import effective_rank, top_variance
from pipelines.config import portable_path, stage_output
from pipelines.data.bc_backbones import build_config
from pipelines.data.bc_grid import demo_counts, init_name, is_random_init, methods_of
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.policy_runner import PROPRIO_DIMS
from pipelines.shared_config import BcGrid, BcTasks, RobogptModel

log = logging.getLogger(__name__)


def shift_seed(task: str, episode: int, offset: int) -> int:
    return (zlib.crc32(f"{task}/{episode}".encode()) + offset) % 2**31


def frozen_backbones(grid: BcGrid) -> list[str]:
    """The frozen protocol's methods that read images (sorted: the output order is fixed)."""
    used = {m for n in demo_counts(grid) for m in methods_of(grid, "frozen", n)}
    return sorted(m for m in used if grid.protocols["frozen"][m].backbone != "none")


def feature_jobs(tasks: BcTasks, grid: BcGrid) -> list[tuple[str, str, int | None]]:
    """(method, task, training seed or None for a pretrained backbone) of every feature set."""
    return [
        (m, t, s)
        for m in frozen_backbones(grid)
        for t in tasks.all()
        for s in (grid.seeds if is_random_init(grid.protocols["frozen"][m]) else [None])
    ]


class _Frames:
    """Each task's demo (and held-out) episodes, decoded once per frame size."""

    def __init__(self, tasks: BcTasks, grid: BcGrid):
        self.root, self.camera, self.counts = stage_output(tasks.dataset), tasks.camera, demo_counts(grid)
        self.decoded: dict[tuple, list] = {}
        self.demo_of: dict[tuple, set[int]] = {}

    def of(self, task: str, size: int) -> tuple[list, set[int]]:
        """(every episode of the task at `size`, the indices of its demo episodes)."""
        key = (task, size)
        if key not in self.decoded:
            root = self.root
            demo_eps = sorted({e for n in self.counts for e in load_subset(root, subset_name(n), [task])})
            episodes = sorted({*demo_eps, *load_subset(root, "held_out", [task])})  # held out: stage bc_gate
            self.decoded[key] = load_episodes(root, self.camera, size, episodes, desc=f"{task} demos")
            self.demo_of[key] = set(demo_eps)
        return self.decoded[key], self.demo_of[key]


def _feature_set(
    grid: BcGrid, build: BuildConfig, frames: _Frames, job: tuple[str, str, int | None], out: Path
) -> tuple[np.ndarray, int]:
    """Compute and save one feature set; returns (the unshifted copy over the demo frames (N, D),
    the number of demo episodes)."""
    method, task, seed = job
    spec = grid.protocols["frozen"][method]
    if seed is not None:
        torch.manual_seed(grid.seed_offset + seed)  # the random init of this training seed
    robogpt_root = stage_output("checkpoints") / "robogpt"
    policy, init = build_policy(spec.model_dump(exclude_unset=True), "frozen", build, robogpt_root)
    policy.eval()
    episodes, demo_ids = frames.of(task, policy.cfg.image_size)
    tensors = {}
    for ep in episodes:
        gen = torch.Generator().manual_seed(shift_seed(task, ep.index, grid.seed_offset))
        feats = precompute(policy.prefix, to_float(ep.frames), grid.aug_copies, grid.random_shift, gen)
        tensors[f"episode_{ep.index}"] = feats.float().contiguous()  # (copies, T, D)
    if seed is not None:
        tensors.update(prefixed("encoder", policy.cnn.state_dict()))
    meta = {
        "method": method,
        "task": task,
        "seed": seed,
        "policy": policy.config_dict(),
        "init": None if init is None else {**init, "checkpoint": portable_path(init["checkpoint"])},
        "copies": grid.aug_copies,
        "shift": grid.random_shift,
        "episodes": [ep.index for ep in episodes],
    }
    save_checkpoint(out / method / task / init_name(spec, seed or 0), tensors, meta)
    demo_eps = [ep for ep in episodes if ep.index in demo_ids]
    unshifted = torch.cat([tensors[f"episode_{ep.index}"][0] for ep in demo_eps]).numpy()  # (N, D)
    return unshifted, len(demo_eps)


def write_feature_cache(
    tasks: BcTasks, grid: BcGrid, robogpt_model: RobogptModel, out: Path
) -> dict[str, Any]:
    """Every feature set under `out` (<method>/<task>/<init>/); returns the summary: copies, shift,
    per backbone and task the spread of the unshifted features over the demo frames (effective
    rank, the variance share of the 5 leading principal directions), and each backbone's median rank."""
    build = build_config(grid, robogpt_model, PROPRIO_DIMS)
    jobs = feature_jobs(tasks, grid)
    methods = frozen_backbones(grid)
    log.info(
        "bc_features: %d backbone(s) x %d task(s): %d feature sets", len(methods), len(tasks.all()), len(jobs)
    )
    summary: dict[str, Any] = {"copies": grid.aug_copies, "shift": grid.random_shift, "features": {}}
    frames = _Frames(tasks, grid)
    for job in tqdm(jobs, desc="frozen features", unit="set"):
        unshifted, n_demo = _feature_set(grid, build, frames, job, out)
        method, task, _ = job
        entry = (
            summary["features"]
            .setdefault(method, {})
            .setdefault(
                task,
                {
                    "episodes": n_demo,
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
    return summary
