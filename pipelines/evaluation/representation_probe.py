"""Linear probes from frozen backbones (stage `representation_probe`): does a backbone's frame
embedding hold the hand position and the next action linearly?

    metrics = probe_metrics(cfg)   # ProbeConfig: conf/representation_probe.yaml + bc_tasks

R² (mean over target dimensions) of out-of-fold ridge predictions: each frame is predicted by a model
fitted without its episode, the penalty chosen by inner CV on the training episodes
(models/core/linear_probe.py); intervals: a bootstrap over episodes within task, paired across backbones.
`proprio_only` (hand xyz + gripper opening -> action) is the trivial baseline a policy already has.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch

from models.core.intervals import percentile_interval
from models.core.linear_probe import GroupedRidge, episode_bootstrap, grouped_ridge_oof, r2_score
from pipelines.config import ConfigError, StageConfig, portable_path, stage_output
from pipelines.data.episode_arrays import load_episodes, resize_frames
from pipelines.data.lerobot_writer import read_efm_episodes
from pipelines.shared_config import BcTasks

log = logging.getLogger(__name__)
TARGETS = {"hand_pos": lambda e: e.state[:, :3], "action": lambda e: e.action}
PROPRIO_DIMS = 4  # hand xyz + gripper opening: what the BC policies append


class ProbeConfig(StageConfig):
    """conf/representation_probe.yaml, with the BC tasks whose demonstrations are probed."""

    SHARED = {"bc_tasks": "bc_tasks"}
    backbones: list[str]
    imagenet_input: int
    folds: int
    alphas: list[float]
    bootstrap: int
    seed: int
    threads: int
    bc_tasks: BcTasks


def fold_ids(task_of: list[str], n_folds: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Per episode (given its task): (outer fold, inner fold). Within each task a seeded permutation
    ranks the episodes; rank r is outer fold r % n_folds and inner fold r, so every outer fold holds
    out one demonstration of each task and the inner CV leaves one rank out at a time."""
    outer, inner = np.zeros(len(task_of), int), np.zeros(len(task_of), int)
    for t in sorted(set(task_of)):
        members = [i for i, x in enumerate(task_of) if x == t]
        order = np.random.default_rng([seed, len(members)]).permutation(len(members))
        for rank, k in enumerate(order):
            outer[members[k]], inner[members[k]] = rank % n_folds, rank
    return outer, inner


@torch.no_grad()
def _encode_cnn(encoder: torch.nn.Module, frames: np.ndarray, batch: int = 256) -> np.ndarray:
    out = []
    for i in range(0, len(frames), batch):
        x = torch.from_numpy(frames[i : i + batch]).permute(0, 3, 1, 2).float().div_(255.0)  # (B, 3, S, S)
        out.append(encoder(x).numpy())
    return np.concatenate(out)


def features(name: str, episodes, ckpts: Path, imagenet_input: int, seed: int) -> np.ndarray:
    """(N, D) frozen features of every frame of `episodes` (concatenated in order) from backbone
    `name`: random_init (RoboGPT-CNN seeded with `seed`), robogpt_<variant> (stage robogpt's h under
    `ckpts`), imagenet (EfficientNet-Lite0 at `imagenet_input`)."""
    from models.robogpt.model import FrameEncoder, RoboGPTConfig
    from models.robogpt.training import load_robogpt

    if name == "imagenet":
        from models.encoders import ImageEncoder, ImageEncoderConfig

        enc = ImageEncoder(ImageEncoderConfig(name="efficientnet-lite0", input_size=imagenet_input))
        return np.concatenate([enc.encode(e.frames)["pooled"].numpy() for e in episodes])
    if name == "random_init":
        _, meta = load_robogpt(ckpts / "robogpt_2to1" / "best")  # the same architecture, untrained
        torch.manual_seed(seed)
        encoder, size = FrameEncoder(RoboGPTConfig(**meta["config"])).eval(), meta["config"]["image_size"]
    elif name.startswith("robogpt_"):
        model, meta = load_robogpt(ckpts / name / "best")
        encoder, size = model.encoder, meta["config"]["image_size"]
    else:
        raise ConfigError(
            f"conf/representation_probe.yaml: backbones: unknown {name!r} "
            "(random_init, robogpt_<variant>, imagenet)"
        )
    return np.concatenate([_encode_cnn(encoder, resize_frames(e.frames, size)) for e in episodes])


def _probe_episodes(tasks: BcTasks) -> tuple[Path, list[str], list]:
    """(dataset root, the BC tasks sorted, every episode of them decoded at the camera's resolution)."""
    root = stage_output(tasks.dataset)
    side = read_efm_episodes(root)
    if side is None or "task" not in side.columns:
        raise ConfigError(f"{root}: no meta/efm/episodes.parquet with a task column")
    names = tasks.all()
    ids = [int(e) for e in side.loc[side["task"].isin(names), "episode_index"]]
    size = json.loads((root / "meta" / "info.json").read_text())["features"][tasks.camera]["shape"][0]
    episodes = load_episodes(root, tasks.camera, size, episodes=ids, desc="probe: decoding demonstrations")
    return root, names, episodes


def _out_of_fold(
    inputs: dict[str, np.ndarray], targets: dict[str, np.ndarray], outer, inner, alphas: list[float]
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict]]:
    """Out-of-fold ridge predictions per target and backbone, and the penalty chosen for each."""
    chosen: dict[str, dict] = {}
    oof: dict[str, dict[str, np.ndarray]] = {t: {} for t in targets}
    for b, X in inputs.items():
        ridge = GroupedRidge(X.astype(np.float64), outer, inner)  # one basis per fold, shared by the targets
        for t, Y in targets.items():
            if b == "proprio_only" and t == "hand_pos":
                continue  # the hand position is part of proprioception
            oof[t][b], chosen.setdefault(b, {})[t] = grouped_ridge_oof(X, Y, outer, inner, alphas, ridge)
    return oof, chosen


def _intervals(oof, targets, episode, stratum, n_boot: int, seed: int) -> tuple[dict, dict]:
    """(R^2 per backbone and target, R^2 differences from random_init), each with its interval."""
    r2, diff = {}, {}
    for t, Y in targets.items():
        boot = episode_bootstrap(oof[t], Y, episode, stratum, n_boot, seed)
        point = {b: r2_score(Y, p) for b, p in oof[t].items()}
        for b in oof[t]:
            r2.setdefault(b, {})[t] = percentile_interval(boot[b], point[b])
            if b != "random_init" and "random_init" in oof[t]:
                diff.setdefault(f"{b}_vs_random_init", {})[t] = percentile_interval(
                    boot[b] - boot["random_init"], point[b] - point["random_init"]
                )
    return r2, diff


def probe_metrics(cfg: ProbeConfig) -> dict[str, Any]:
    """Stage representation_probe's metrics: probe_r2, probe_r2_diff and the protocol."""
    root, tasks, episodes = _probe_episodes(cfg.bc_tasks)
    task_of = [str(e.meta.get("task", e.task)) for e in episodes]  # the task name (e.task: its sentence)
    n_folds = min(cfg.folds, min(task_of.count(t) for t in set(task_of)))
    if n_folds < 2:
        raise ConfigError(f"{root}: a BC task has fewer than 2 demonstrations; a held-out probe needs 2")
    outer_ep, inner_ep = fold_ids(task_of, n_folds, cfg.seed)
    lengths = [len(e.frames) for e in episodes]
    outer, inner = np.repeat(outer_ep, lengths), np.repeat(inner_ep, lengths)
    episode = np.repeat(np.arange(len(episodes)), lengths)
    stratum = np.repeat([tasks.index(t) for t in task_of], lengths)
    targets = {k: np.concatenate([f(e) for e in episodes]).astype(np.float64) for k, f in TARGETS.items()}
    ckpts = stage_output("checkpoints") / "robogpt"
    inputs = {b: features(b, episodes, ckpts, cfg.imagenet_input, cfg.seed) for b in cfg.backbones}
    inputs["proprio_only"] = np.concatenate([e.state[:, :PROPRIO_DIMS] for e in episodes])
    log.info(
        "probe: %d episodes (%d frames) of %d tasks, %d folds; features %s",
        len(episodes),
        len(episode),
        len(tasks),
        n_folds,
        {k: v.shape[1] for k, v in inputs.items()},
    )
    oof, alphas = _out_of_fold(inputs, targets, outer, inner, cfg.alphas)
    r2, diff = _intervals(oof, targets, episode, stratum, cfg.bootstrap, cfg.seed)
    return {
        "probe_r2": r2,
        "probe_r2_diff": diff,
        "protocol": {
            "dataset": portable_path(root),
            "camera": cfg.bc_tasks.camera,
            "tasks": tasks,
            "episodes": len(episodes),
            "frames": int(len(episode)),
            "folds": n_folds,
            "alphas": cfg.alphas,
            "alpha_chosen": alphas,
            "bootstrap": cfg.bootstrap,
            "r2": "1 - SSE/SST per target dimension, mean over dimensions, pooled over the held-out frames",
            "targets": {"hand_pos": "observation.state[:, :3]", "action": "action (a_t)"},
            "ci": "percentile bootstrap over episodes within task, the same resamples for every backbone",
        },
    }
