"""One behaviour-cloning policy per job of the grid (pipelines/data/bc_grid.py), as stage `bc` runs
them: the job's demonstrations, its backbone (stage bc_features' cached features for the frozen
protocol), the fit to the training-loss plateau, and the checkpoint.

    train_job((cfg, job, bc_checkpoints, curves_root))   # one policy; a process pool maps it

`BcTrainingConfig` is conf/bc.yaml (the training settings) with the shared sections it reads
(conf/shared.yaml bc_tasks, bc_grid, robogpt_model); stage bc's `Config` is it.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from models.bc.build import BuildConfig, build_policy
from models.bc.training import BCTraining, norm_stats, normalise, train_bc, train_inverse_dynamics
from models.core.checkpoint_io import load_checkpoint, prefixed, save_checkpoint, unprefixed
from models.core.train_curves import CurveLog
from models.robogpt.model import InverseDynamics
from pipelines.config import ConfigError, ConfigSection, StageConfig, portable_path, stage_output
from pipelines.data.bc_backbones import build_config
from pipelines.data.bc_grid import IDM_METHOD, init_name, is_random_init, method_spec, policy_dir
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.policy_runner import PROPRIO_DIMS
from pipelines.shared_config import BcGrid, BcTasks, MethodSpec, RobogptModel

log = logging.getLogger(__name__)


class PlateauSteps(ConfigSection):
    """conf/bc.yaml `steps.<protocol>`: at most `max` steps, stopping at the training-loss plateau
    (`patience` blocks of `block` steps not `min_delta` x the first block's loss below the best)."""

    max: int
    block: int
    patience: int
    min_delta: float


class BcTrainingConfig(StageConfig):
    """conf/bc.yaml, and the shared sections stage bc reads."""

    SHARED = {"bc_tasks": "bc_tasks", "bc_grid": "bc_grid", "robogpt_model": "robogpt_model"}
    steps: dict[str, PlateauSteps]  # per protocol
    lr_schedule: Literal["constant", "cosine"]
    batch_size: int
    lr: float
    backbone_lr: float
    weight_decay: float
    workers: int
    bc_tasks: BcTasks
    bc_grid: BcGrid
    robogpt_model: RobogptModel


_CACHE: dict = {}


def _demos(tasks: BcTasks, task: str, demos: int, size: int):
    """The demo episodes of (task, demos), frames decoded at `size`."""
    key = (task, demos, size)
    if key not in _CACHE:
        root = stage_output(tasks.dataset)
        episodes = load_subset(root, subset_name(demos), [task])
        if len(episodes) < demos:
            raise ValueError(
                f"{root}: subset {subset_name(demos)} has {len(episodes)} episode(s) of {task}, need {demos}"
            )
        _CACHE[key] = load_episodes(root, tasks.camera, size, episodes, desc=f"{task} demos")
    return _CACHE[key]


def _video_shape(tasks: BcTasks) -> list[int]:
    """[height, width] of the demos' camera: what evaluation renders (the policy resizes)."""
    info = json.loads((stage_output(tasks.dataset) / "meta" / "info.json").read_text())
    return list(info["features"][tasks.camera]["shape"][:2])


def run_name(job: dict) -> str:
    return f"{job['protocol']}/demos_{job['demos']}/{job['method']}/{job['task']}/seed_{job['seed']}"


BACKBONE_FIELDS = ("backbone", "image_size", "robogpt", "frozen_backbone", "finetune_from_block")


def cached_features(job: dict, spec: MethodSpec, episodes: list[int], policy) -> torch.Tensor:
    """(copies, N, D): stage bc_features' features of the job's demo frames, in episode order;
    a random-init backbone gets the encoder weights its features were computed with."""
    folder = (
        stage_output("checkpoints")
        / "bc_features"
        / job["method"]
        / job["task"]
        / init_name(spec, job["seed"])
    )
    tensors, meta, _ = load_checkpoint(folder)
    mine = policy.config_dict()
    if any(meta["policy"][k] != mine[k] for k in BACKBONE_FIELDS):
        raise ConfigError(f"{folder}: features of another backbone configuration (rerun stage bc_features)")
    missing = [e for e in episodes if f"episode_{e}" not in tensors]
    if missing:
        raise ConfigError(f"{folder}: no features of demo episode(s) {missing} (rerun stage bc_features)")
    if is_random_init(spec):
        policy.cnn.load_state_dict(unprefixed("encoder", tensors))
    return torch.cat([tensors[f"episode_{e}"] for e in episodes], 1)


def steps_of(cfg: BcTrainingConfig, protocol: str) -> dict:
    """{max, block, patience, min_delta} of a protocol's fits (conf/bc.yaml `steps`)."""
    return cfg.steps[protocol].model_dump()


def uses_proprio(grid: BcGrid, spec: MethodSpec | None) -> bool:
    """Whether a method's policy reads proprioception: its own `proprio`, else bc_grid.proprioception."""
    own = None if spec is None else spec.proprio
    return bool(grid.proprioception if own is None else own)


def _job_meta(cfg: BcTrainingConfig, job: dict, eps, a_stats, p_stats, plan: dict) -> dict[str, Any]:
    """What the checkpoint's meta.json says of the job before its fit (the policy's part follows)."""
    return {
        "protocol": job["protocol"],
        "method": job["method"],
        "task": job["task"],
        "instruction": eps[0].task,
        "demos": job["demos"],
        "seed": job["seed"],
        "dataset": cfg.bc_tasks.dataset,
        "camera": cfg.bc_tasks.camera,
        "episodes": [e.index for e in eps],
        "source_resolution": _video_shape(cfg.bc_tasks),
        "action_stats": a_stats,
        "proprio_stats": p_stats,
        "steps": plan,
        "profile": cfg.profile,
    }


def train_job(args: tuple[BcTrainingConfig, dict, Path, Path]) -> dict[str, Any]:
    """Train and save the policy of one job; returns the job with its training summary."""
    cfg, job, bc_checkpoints, curves_root = args
    grid = cfg.bc_grid
    curves = CurveLog(curves_root, run_name(job))
    t0 = time.time()
    protocol, task, demos, method, seed = (job[k] for k in ("protocol", "task", "demos", "method", "seed"))
    spec = method_spec(grid, protocol, method)
    proprio_on = uses_proprio(grid, spec)
    build = build_config(grid, cfg.robogpt_model, PROPRIO_DIMS if proprio_on else 0)
    ckpts = stage_output("checkpoints")  # the inputs: checkpoints/robogpt, checkpoints/bc_features
    size = (
        grid.efficientnet_input if spec is not None and spec.backbone == "efficientnet" else grid.image_size
    )
    eps = _demos(cfg.bc_tasks, task, demos, size)
    actions = np.concatenate([e.action for e in eps])
    a_stats = norm_stats(actions, 0.05)
    proprio = [e.state[:, :PROPRIO_DIMS] for e in eps] if proprio_on else None
    p_stats = norm_stats(np.concatenate(proprio), grid.proprio_std_floor) if proprio else None
    plan = steps_of(cfg, protocol)
    meta = _job_meta(cfg, job, eps, a_stats, p_stats, plan)
    train_seed = grid.seed_offset + seed
    # seed before building: the head's (and scratch backbone's) initial weights must not depend on
    # which job this worker process ran before (the pool hands jobs out in completion order)
    torch.manual_seed(train_seed)
    if method == IDM_METHOD:
        tensors, meta = _train_idm(cfg, eps, proprio, a_stats, p_stats, ckpts, train_seed, meta, curves)
        losses, info = meta["losses"], {"steps": len(meta["losses"]), "stopped": "max_steps"}
    else:
        fit = (eps, actions, proprio, a_stats, p_stats, plan, train_seed)
        tensors, losses, info = _train_policy(cfg, job, spec, build, ckpts, fit, meta, curves)
    summary = {
        "first_loss": float(np.mean(losses[:20])),
        "final_loss": float(np.mean(losses[-20:])),
        "frames": int(sum(len(e.action) for e in eps)),
        **info,
    }
    meta.pop("losses", None)
    meta["train"] = summary  # the checkpoint holds what the config and seed determine, no run time
    save_checkpoint(policy_dir(bc_checkpoints, protocol, demos, method, task, seed), tensors, meta)
    log.info("bc: %s stopped at step %d (%s)", run_name(job), info["steps"], info["stopped"])
    return {**job, **summary, "seconds": round(time.time() - t0, 1)}


def _train_policy(
    cfg: BcTrainingConfig,
    job: dict,
    spec: MethodSpec,
    build: BuildConfig,
    ckpts: Path,
    fit: tuple,
    meta: dict,
    curves: CurveLog,
) -> tuple[dict, list[float], dict]:
    """Build the job's BC policy (after the caller seeded torch) and fit it; `fit` is (episodes,
    actions, proprioception, action stats, proprioception stats, step plan, training seed).
    Returns (weights, per-step losses, {steps, stopped}); adds the policy's part to `meta`."""
    eps, actions, proprio, a_stats, p_stats, plan, train_seed = fit
    protocol, method, grid = job["protocol"], job["method"], cfg.bc_grid
    frozen = protocol == "frozen"
    policy, init_meta = build_policy(spec.model_dump(exclude_unset=True), protocol, build, ckpts / "robogpt")
    if init_meta is not None:
        init_meta["checkpoint"] = portable_path(init_meta["checkpoint"])
    features = None
    if frozen and policy.needs_images:
        features = cached_features(job, spec, [e.index for e in eps], policy)
    frames = np.concatenate([e.frames for e in eps]) if not frozen else None
    y = normalise(actions, a_stats).numpy()
    p = normalise(np.concatenate(proprio), p_stats).numpy() if proprio else None
    if frozen and not policy.needs_images:  # proprioception only: one zero-width "feature" copy
        features = torch.zeros(1, len(y), 0)
    run = BCTraining(
        plan["max"],
        cfg.batch_size,
        cfg.lr,
        cfg.weight_decay,
        grid.random_shift,
        grid.aug_copies,
        train_seed,
        backbone_lr=cfg.backbone_lr,
        schedule=cfg.lr_schedule,
        desc=f"{protocol} {method} {job['task']} {job['demos']} demo(s)",
        curves=curves,
        block=int(plan["block"]),
        patience=int(plan["patience"]),
        min_delta=float(plan["min_delta"]),
    )
    losses, fit_info = train_bc(policy, frames, p, y, run, features=features)
    meta.update(kind="bc", policy=policy.config_dict(), init=init_meta)
    return policy.state_dict(), losses, {"steps": fit_info.steps, "stopped": fit_info.stopped}


def _train_idm(cfg: BcTrainingConfig, eps, proprio, a_stats, p_stats, ckpts, seed, meta, curves=None):
    """The section 7.3 policy: RoboGPT variant bc_grid.idm.predictor (frozen) predicts h(x_{t+1}),
    an inverse-dynamics head Omega maps (h(x_t), predicted h(x_{t+1})) to a_t."""
    from models.encoders import TextEncoder, TextEncoderConfig
    from models.robogpt.training import load_robogpt

    grid = cfg.bc_grid
    folder = ckpts / "robogpt" / grid.idm.predictor / "best"
    predictor, rmeta = load_robogpt(folder)
    if rmeta.get("frame_stride", 1) != 1:
        raise ConfigError(
            f"{folder}: the inverse-dynamics policy pairs consecutive frames, but this predictor was "
            f"trained at frame_stride {rmeta['frame_stride']} (set conf/robogpt.yaml frame_stride: 1)"
        )
    if "text" not in _CACHE:
        _CACHE["text"] = TextEncoder(TextEncoderConfig(name=rmeta.get("text_encoder", "minilm")))
    text = _CACHE["text"].encode([eps[0].task])["pooled"][0]
    omega_cfg = dict(
        emb_dim=rmeta["config"]["emb_dim"],
        action_dim=4,
        proprio_dim=PROPRIO_DIMS if proprio else 0,
        hidden=grid.head_hidden,
    )
    omega = InverseDynamics(**omega_cfg)
    ys = [normalise(e.action, a_stats).numpy() for e in eps]
    ps = [normalise(q, p_stats).numpy() for q in proprio] if proprio else None
    run = BCTraining(
        steps_of(cfg, "frozen")["max"],
        cfg.batch_size,
        cfg.lr,
        cfg.weight_decay,
        grid.random_shift,
        grid.aug_copies,
        seed,
        desc=f"idm {eps[0].meta.get('task', '')}",
        curves=curves,
    )
    losses = train_inverse_dynamics(omega, predictor, [e.frames for e in eps], ps, ys, run)
    tensors = {
        **prefixed("robogpt", predictor.state_dict()),
        **prefixed("omega", omega.state_dict()),
        "text": text,
    }
    assert unprefixed("omega", tensors).keys() == omega.state_dict().keys()
    meta.update(
        kind="idm",
        robogpt=rmeta["config"],
        omega=omega_cfg,
        losses=losses,
        init={"checkpoint": portable_path(folder), "variant": grid.idm.predictor},
    )
    return tensors, meta
