"""DVC stage `bc`: behaviour cloning from 1 or 3 demonstrations on every backbone, side by side.

Needs: datasets/metaworld_demos (demo subsets "1_demo", "3_demos"), checkpoints/robogpt (stage
robogpt), conf/bc.yaml. Writes checkpoints/bc/demos_<n>/<method>/<task>/seed_<s>/ (self-contained:
weights.safetensors + meta.json with the policy config, normalisation, task, instruction, camera
and resolution) and reports/bc/train.json (losses per policy; run times go to reports/timings/bc.json),
reports/bc/curves/ (DVC plots: plots/metrics/demos_<n>/<method>/<task>/seed_<s>/loss.tsv, the loss
of every step, or of every k-th step so that a curve keeps at most CURVE_POINTS rows;
curves/metrics.json the last steps).
    efm stage bc

Every method of a (task, demos, seed) sees the same demonstration episodes. Policies train in
parallel processes (one torch thread each); the results do not depend on the number of workers.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.bc_policy import BCPolicy, PolicyConfig
from models.bc_training import BCTraining, norm_stats, normalise, train_bc, train_inverse_dynamics
from models.checkpoint_io import prefixed, save_checkpoint, unprefixed
from models.robogpt import InverseDynamics
from models.train_curves import CurveLog, write_summary
from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config, portable_path, stage_output
from pipelines.data.bc_grid import IDM_METHOD, jobs_of, policy_dir
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.policy_runner import PROPRIO_DIMS
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)
CURVE_POINTS = 1000  # rows per loss curve at most (the paper profile trains 20,000 steps per policy)


_CACHE: dict = {}


def _demos(cfg: dict, task: str, demos: int):
    key = (task, demos, cfg["image_size"], cfg["efficientnet_input"])
    if key not in _CACHE:
        root = stage_output(cfg["dataset"])
        episodes = load_subset(root, subset_name(demos), [task])
        if len(episodes) < demos:
            raise ValueError(
                f"{root}: subset {subset_name(demos)} has {len(episodes)} episode(s) of {task}, need {demos}"
            )
        sizes = {cfg["image_size"], cfg["efficientnet_input"]}
        _CACHE[key] = {
            s: load_episodes(root, cfg["camera"], s, episodes, desc=f"{task} demos") for s in sizes
        }
    return _CACHE[key]


def _video_shape(cfg: dict) -> list[int]:
    """[height, width] of the demos' camera: what evaluation renders (the policy resizes)."""
    info = json.loads((stage_output(cfg["dataset"]) / "meta" / "info.json").read_text())
    return list(info["features"][cfg["camera"]]["shape"][:2])


def _init(threads: int) -> None:
    torch.set_num_threads(threads)


def _curves(cfg: dict, job: dict, root: Path) -> CurveLog:
    every = max(1, -(-steps_of(cfg, job["demos"]) // CURVE_POINTS))  # ceil
    return CurveLog(root, f"demos_{job['demos']}/{job['method']}/{job['task']}/seed_{job['seed']}", every)


def train_job(args: tuple[dict, dict, Path, Path]) -> dict[str, Any]:
    cfg, job, bc_checkpoints, curves_root = args
    curves = _curves(cfg, job, curves_root)
    t0 = time.time()
    task, demos, method, seed = job["task"], job["demos"], job["method"], job["seed"]
    spec = cfg["methods"].get(method, {})
    size = cfg["efficientnet_input"] if spec.get("backbone") == "efficientnet" else cfg["image_size"]
    eps = _demos(cfg, task, demos)[size]
    actions = np.concatenate([e.action for e in eps])
    a_stats = norm_stats(actions, 0.05)
    proprio = [e.state[:, :PROPRIO_DIMS] for e in eps] if uses_proprio(cfg, spec) else None
    p_stats = norm_stats(np.concatenate(proprio), 0.01) if proprio else None
    ckpts = stage_output("checkpoints")  # the input: checkpoints/robogpt
    meta = {
        "method": method,
        "task": task,
        "instruction": eps[0].task,
        "demos": demos,
        "seed": seed,
        "dataset": cfg["dataset"],
        "camera": cfg["camera"],
        "episodes": [e.index for e in eps],
        "source_resolution": _video_shape(cfg),
        "action_stats": a_stats,
        "proprio_stats": p_stats,
        "steps": steps_of(cfg, demos),
        "profile": cfg.get("profile"),
    }
    train_seed = cfg["seed_offset"] + seed
    # seed before building: the head's (and scratch backbone's) initial weights must not depend on
    # which job this worker process ran before (the pool hands jobs out in completion order)
    torch.manual_seed(train_seed)
    if method == IDM_METHOD:
        tensors, meta = _train_idm(cfg, eps, proprio, a_stats, p_stats, ckpts, train_seed, meta, curves)
        losses = meta["losses"]
    else:
        policy, init_meta = _build_policy(cfg, spec, ckpts)
        frames = np.concatenate([e.frames for e in eps])
        y = normalise(actions, a_stats).numpy()
        p = normalise(np.concatenate(proprio), p_stats).numpy() if proprio else None
        run = BCTraining(
            steps_of(cfg, demos),
            cfg["batch_size"],
            cfg["lr"],
            cfg["weight_decay"],
            cfg["random_shift"],
            cfg["aug_copies"],
            train_seed,
            backbone_lr=cfg["backbone_lr"],
            schedule=cfg["lr_schedule"],
            desc=f"{method} {task} {demos} demo(s)",
            curves=curves,
        )
        losses = train_bc(policy, frames, p, y, run)
        tensors = policy.state_dict()
        meta.update(kind="bc", policy=policy.config_dict(), init=init_meta)
    summary = {
        "first_loss": float(np.mean(losses[:20])),
        "final_loss": float(np.mean(losses[-20:])),
        "frames": int(sum(len(e.frames) for e in eps)),
    }
    meta.pop("losses", None)
    meta["train"] = summary  # the checkpoint holds what the config and seed determine, no run time
    save_checkpoint(policy_dir(bc_checkpoints, demos, method, task, seed), tensors, meta)
    return {**job, **summary, "seconds": round(time.time() - t0, 1)}


def uses_proprio(cfg: dict, spec: dict) -> bool:
    """Whether a method's policy reads proprioception: its own `proprio`, else the stage default."""
    return bool(spec.get("proprio", cfg["proprioception"]))


def steps_of(cfg: dict, demos: int) -> int:
    """Gradient steps of a policy cloned from `demos` demonstrations (`steps`: a number, or per
    demo count {demos_1: n, demos_3: m})."""
    steps = cfg["steps"]
    return int(steps[f"demos_{demos}"]) if isinstance(steps, dict) else int(steps)


def _build_policy(cfg: dict, spec: dict, ckpts: Path) -> tuple[BCPolicy, dict | None]:
    proprio_dim = PROPRIO_DIMS if uses_proprio(cfg, spec) else 0
    common = dict(proprio_dim=proprio_dim, head_hidden=cfg["head_hidden"], head_layers=cfg["head_layers"])
    if spec["backbone"] == "none":
        return BCPolicy(PolicyConfig(backbone="none", image_size=cfg["image_size"], **common)), None
    frozen = cfg["cnn_frozen_stages"]
    if spec["backbone"] == "efficientnet":
        return BCPolicy(
            PolicyConfig(
                backbone="efficientnet",
                image_size=cfg["efficientnet_input"],
                finetune_from_block=spec["finetune_from_block"],
                **common,
            )
        ), None
    if spec.get("init"):
        from models.robogpt_training import load_robogpt

        folder = ckpts / "robogpt" / spec["init"] / "best"
        predictor, rmeta = load_robogpt(folder)
        policy = BCPolicy(
            PolicyConfig(
                backbone="robogpt_cnn",
                image_size=rmeta["config"]["image_size"],
                robogpt=rmeta["config"],
                frozen_stages=frozen,
                **common,
            )
        )
        policy.cnn.load_state_dict(predictor.encoder.state_dict())
        return policy, {
            "checkpoint": portable_path(folder),
            "variant": spec["init"],
            "best_val_mse": rmeta["best_val_mse"],
        }
    model = load_stage_config("robogpt", cfg.get("profile"))["model"]
    return BCPolicy(
        PolicyConfig(
            backbone="robogpt_cnn",
            image_size=model["image_size"],
            robogpt=model,
            frozen_stages=frozen,
            **common,
        )
    ), None


def _train_idm(cfg, eps, proprio, a_stats, p_stats, ckpts, seed, meta, curves=None):
    from models.encoders import TextEncoder, TextEncoderConfig
    from models.robogpt_training import load_robogpt

    folder = ckpts / "robogpt" / cfg["idm"]["predictor"] / "best"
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
        hidden=cfg["head_hidden"],
    )
    omega = InverseDynamics(**omega_cfg)
    ys = [normalise(e.action, a_stats).numpy() for e in eps]
    ps = [normalise(q, p_stats).numpy() for q in proprio] if proprio else None
    run = BCTraining(
        steps_of(cfg, meta["demos"]),
        cfg["batch_size"],
        cfg["lr"],
        cfg["weight_decay"],
        cfg["random_shift"],
        cfg["aug_copies"],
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
        init={"checkpoint": portable_path(folder), "variant": cfg["idm"]["predictor"]},
    )
    return tensors, meta


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    t0 = time.time()
    outputs = as_outputs(outputs)
    output = outputs.main
    jobs = jobs_of(cfg)
    curves_root = output / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a policy no longer configured
    workers = min(n_workers(cfg["workers"]), len(jobs))
    log.info("bc: %d policies (%d per demo count) in %d worker(s)", len(jobs), len(jobs) // 2, workers)
    results = []
    if workers == 1:
        _init(max(1, os.cpu_count() or 1))
        it = map(train_job, [(cfg, j, outputs.checkpoints, curves_root) for j in jobs])
        results = list(tqdm(it, total=len(jobs), desc="bc policies", unit="policy"))
    else:
        with spawn_pool(workers, initializer=_init, initargs=(1,)) as pool:
            it = pool.imap_unordered(train_job, [(cfg, j, outputs.checkpoints, curves_root) for j in jobs])
            results = list(tqdm(it, total=len(jobs), desc="bc policies", unit="policy"))
    results.sort(key=lambda r: (r["demos"], r["method"], r["task"], r["seed"]))
    output.mkdir(parents=True, exist_ok=True)
    write_summary(curves_root)
    timings = {
        "seconds": round(time.time() - t0, 1),
        "workers": workers,
        "policy_seconds": {
            f"{r['demos']}/{r['method']}/{r['task']}/{r['seed']}": r.pop("seconds")
            for r in results
            if "seconds" in r
        },
    }
    summary = {"policies": results}
    write_atomic(output / "train.json", json.dumps(summary, indent=2))
    log.info("bc: %d policies in %.0f s", len(results), timings["seconds"])
    return {**summary, "timings": timings}
