"""DVC stage `bc`: behaviour cloning from 1 or 3 demonstrations on every backbone, two protocols.

Needs: datasets/metaworld_demos (demo subsets "1_demo", "3_demos"), checkpoints/robogpt (stage
robogpt), checkpoints/bc_features (stage bc_features: the frozen protocol's cached features),
conf/bc.yaml. Writes checkpoints/bc/<protocol>/demos_<n>/<method>/<task>/seed_<s>/ (self-contained:
weights.safetensors + meta.json with the policy config, normalisation, task, instruction, camera
and resolution) and reports/bc/train.json (per policy: losses, the steps it ran and why it stopped;
run times go to reports/timings/bc.json), reports/bc/curves/ (DVC plots: the mean loss of every
block of steps, plots/metrics/<protocol>/demos_<n>/<method>/<task>/seed_<s>/loss.tsv).
    efm stage bc

Protocols: "frozen" trains the head (LayerNorm + MLP on features and proprioception) on the cached
features of a frozen encoder; "finetuned" trains the encoder's last stages with the head. Both
stop at the training-loss plateau (conf/bc.yaml `steps`). Every method of a (task, demos, seed)
sees the same demonstration episodes. Policies train in parallel processes (one torch thread
each); the results do not depend on the number of workers.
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
from models.bc_build import build_policy
from models.bc_training import BCTraining, norm_stats, normalise, train_bc, train_inverse_dynamics
from models.checkpoint_io import load_checkpoint, prefixed, save_checkpoint, unprefixed
from models.robogpt import InverseDynamics
from models.train_curves import CurveLog, write_summary
from pipelines.config import ConfigError, Outputs, as_outputs, portable_path, stage_output
from pipelines.data.bc_backbones import build_config
from pipelines.data.bc_grid import IDM_METHOD, init_name, is_random_init, jobs_of, method_spec, policy_dir
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.policy_runner import PROPRIO_DIMS
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)

_CACHE: dict = {}


def _demos(cfg: dict, task: str, demos: int, size: int):
    """The demo episodes of (task, demos), frames decoded at `size`."""
    key = (task, demos, size)
    if key not in _CACHE:
        root = stage_output(cfg["dataset"])
        episodes = load_subset(root, subset_name(demos), [task])
        if len(episodes) < demos:
            raise ValueError(
                f"{root}: subset {subset_name(demos)} has {len(episodes)} episode(s) of {task}, need {demos}"
            )
        _CACHE[key] = load_episodes(root, cfg["camera"], size, episodes, desc=f"{task} demos")
    return _CACHE[key]


def _video_shape(cfg: dict) -> list[int]:
    """[height, width] of the demos' camera: what evaluation renders (the policy resizes)."""
    info = json.loads((stage_output(cfg["dataset"]) / "meta" / "info.json").read_text())
    return list(info["features"][cfg["camera"]]["shape"][:2])


def _init(threads: int) -> None:
    torch.set_num_threads(threads)


def run_name(job: dict) -> str:
    return f"{job['protocol']}/demos_{job['demos']}/{job['method']}/{job['task']}/seed_{job['seed']}"


BACKBONE_FIELDS = ("backbone", "image_size", "robogpt", "frozen_backbone", "finetune_from_block")


def cached_features(job: dict, spec: dict, episodes: list[int], policy) -> torch.Tensor:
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


def steps_of(cfg: dict, protocol: str) -> dict:
    """{max, block, patience, min_delta} of a protocol's fits (conf/bc.yaml `steps`)."""
    steps = cfg["steps"][protocol]
    return {"max": int(steps["max"]), **{k: steps[k] for k in ("block", "patience", "min_delta")}}


def train_job(args: tuple[dict, dict, Path, Path]) -> dict[str, Any]:
    cfg, job, bc_checkpoints, curves_root = args
    curves = CurveLog(curves_root, run_name(job))
    t0 = time.time()
    protocol, task, demos, method, seed = (
        job["protocol"],
        job["task"],
        job["demos"],
        job["method"],
        job["seed"],
    )
    spec = method_spec(cfg, protocol, method)
    proprio_on = uses_proprio(cfg, spec)
    build = build_config(cfg, PROPRIO_DIMS if proprio_on else 0)
    ckpts = stage_output("checkpoints")  # the inputs: checkpoints/robogpt, checkpoints/bc_features
    frozen = protocol == "frozen" and method != IDM_METHOD
    size = cfg["efficientnet_input"] if spec.get("backbone") == "efficientnet" else cfg["image_size"]
    needs_frames = not frozen or method == IDM_METHOD
    eps = _demos(cfg, task, demos, size)
    actions = np.concatenate([e.action for e in eps])
    a_stats = norm_stats(actions, 0.05)
    proprio = [e.state[:, :PROPRIO_DIMS] for e in eps] if proprio_on else None
    p_stats = norm_stats(np.concatenate(proprio), cfg["proprio_std_floor"]) if proprio else None
    plan = steps_of(cfg, protocol)
    meta = {
        "protocol": protocol,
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
        "steps": plan,
        "profile": cfg.get("profile"),
    }
    train_seed = cfg["seed_offset"] + seed
    # seed before building: the head's (and scratch backbone's) initial weights must not depend on
    # which job this worker process ran before (the pool hands jobs out in completion order)
    torch.manual_seed(train_seed)
    if method == IDM_METHOD:
        tensors, meta = _train_idm(cfg, eps, proprio, a_stats, p_stats, ckpts, train_seed, meta, curves)
        losses, info = meta["losses"], {"steps": len(meta["losses"]), "stopped": "max_steps"}
    else:
        policy, init_meta = build_policy(spec, protocol, build, ckpts / "robogpt")
        if init_meta is not None:
            init_meta["checkpoint"] = portable_path(init_meta["checkpoint"])
        features = None
        if frozen and policy.needs_images:
            features = cached_features(job, spec, [e.index for e in eps], policy)
        frames = np.concatenate([e.frames for e in eps]) if needs_frames else None
        y = normalise(actions, a_stats).numpy()
        p = normalise(np.concatenate(proprio), p_stats).numpy() if proprio else None
        if frozen and not policy.needs_images:  # proprioception only: one zero-width "feature" copy
            features = torch.zeros(1, len(y), 0)
        run = BCTraining(
            plan["max"],
            cfg["batch_size"],
            cfg["lr"],
            cfg["weight_decay"],
            cfg["random_shift"],
            cfg["aug_copies"],
            train_seed,
            backbone_lr=cfg["backbone_lr"],
            schedule=cfg["lr_schedule"],
            desc=f"{protocol} {method} {task} {demos} demo(s)",
            curves=curves,
            block=int(plan["block"]),
            patience=int(plan["patience"]),
            min_delta=float(plan["min_delta"]),
        )
        losses, fit_info = train_bc(policy, frames, p, y, run, features=features)
        info = {"steps": fit_info.steps, "stopped": fit_info.stopped}
        tensors = policy.state_dict()
        meta.update(kind="bc", policy=policy.config_dict(), init=init_meta)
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


def uses_proprio(cfg: dict, spec: dict) -> bool:
    """Whether a method's policy reads proprioception: its own `proprio`, else the stage default."""
    return bool(spec.get("proprio", cfg["proprioception"]))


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
        steps_of(cfg, "frozen")["max"],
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
    log.info("bc: %d policies in %d worker(s)", len(jobs), workers)
    args = [(cfg, j, outputs.checkpoints, curves_root) for j in jobs]
    if workers == 1:
        _init(max(1, os.cpu_count() or 1))
        results = list(tqdm(map(train_job, args), total=len(jobs), desc="bc policies", unit="policy"))
    else:
        with spawn_pool(workers, initializer=_init, initargs=(1,)) as pool:
            it = pool.imap_unordered(train_job, args)
            results = list(tqdm(it, total=len(jobs), desc="bc policies", unit="policy"))
    results.sort(key=lambda r: (r["protocol"], r["demos"], r["method"], r["task"], r["seed"]))
    output.mkdir(parents=True, exist_ok=True)
    write_summary(curves_root)
    timings = {
        "seconds": round(time.time() - t0, 1),
        "workers": workers,
        "policy_seconds": {run_name(r): r.pop("seconds") for r in results if "seconds" in r},
    }
    stops = {}
    for r in results:
        stops.setdefault(r["protocol"], {}).setdefault(r["stopped"], 0)
        stops[r["protocol"]][r["stopped"]] += 1
    summary = {"policies": results, "stopped": stops}
    write_atomic(output / "train.json", json.dumps(summary, indent=2))
    log.info("bc: %d policies in %.0f s; stops %s", len(results), timings["seconds"], stops)
    return {**summary, "timings": timings}
