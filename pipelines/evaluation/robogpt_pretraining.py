"""RoboGPT pretraining (stage `robogpt`): its typed settings (`PretrainingConfig`,
conf/robogpt.yaml with conf/shared.yaml robogpt_model), the seeded episode split, one training run
per variant (a process each, or one after another), and the copy-last-frame gate per horizon.

    pretrain(cfg, "reports/robogpt", "checkpoints/robogpt")   # metrics per variant, with timings

The pretraining video must hold no behaviour-cloning task (conf/shared.yaml bc_tasks): checked on
the decoded episodes' instructions before anything trains.
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from models.core.train_curves import CurveLog, write_summary
from models.core.train_engine import is_main_process, launched
from models.encoders import TextEncoder, TextEncoderConfig
from models.robogpt.model import RoboGPT, RoboGPTConfig
from models.robogpt.training import (
    RoboGPTTraining,
    WindowSampler,
    horizon_mse,
    load_robogpt,
    train_robogpt,
    validation_picks,
)
from pipelines.config import ConfigError, ConfigSection, StageConfig, stage_output
from pipelines.data.episode_arrays import EpisodeArrays, load_episodes
from pipelines.job_pool import n_workers, spawn_pool
from pipelines.report.robogpt_figures import sample_figure
from pipelines.shared_config import BcTasks, RobogptModel

log = logging.getLogger(__name__)


class RobogptVariant(ConfigSection):
    """One pretrained variant: its horizon and any other RoboGPTConfig fields it changes from
    conf/shared.yaml robogpt_model (unset = the shared value)."""

    n_future: int
    emb_dim: int | None = None
    width: int | None = None
    n_past: int | None = None
    d_model: int | None = None
    n_heads: int | None = None
    n_layers: int | None = None
    dropout: float | None = None
    loss: Literal["pixel", "embedding", "latent"] | None = None
    ema: float | None = None
    var_weight: float | None = None
    cov_weight: float | None = None
    target: Literal["frame", "residual"] | None = None

    def model_config_of(self, base: RobogptModel, text_dim: int) -> RoboGPTConfig:
        """The variant's RoboGPTConfig: `base` with this variant's fields and the text encoder's size."""
        return RoboGPTConfig(
            **{**base.model_dump(), **self.model_dump(exclude_none=True), "text_dim": text_dim}
        )


class PretrainingConfig(StageConfig):
    """conf/robogpt.yaml, the shared RoboGPT architecture, and the BC tasks pretraining keeps clear of."""

    SHARED = {"robogpt_model": "robogpt_model", "bc_tasks": "bc_tasks"}
    dataset: str
    camera: str | None
    text_encoder: str
    variants: dict[str, RobogptVariant]
    random_shift: int
    frame_stride: int
    horizon_weighting: Literal["copy_last"] | None
    epochs: int
    patience: int | None
    steps_per_epoch: int
    batch_size: int
    lr: float
    weight_decay: float
    max_decoded_frames: int | None
    val_fraction: float
    val_windows: int
    seed: int
    threads: int
    workers: int
    robogpt_model: RobogptModel
    bc_tasks: BcTasks


def split_episodes(n: int, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Seeded split of episode positions into (train, val); val has at least one episode."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(n * val_fraction)))
    return sorted(order[n_val:].tolist()), sorted(order[:n_val].tolist())


def check_no_bc_tasks(tasks: set[str], bc_tasks: BcTasks) -> None:
    """Raise ConfigError if any instruction of the pretraining video is that of a BC task."""
    from pipelines.evaluation.metaworld_env import task_sentences

    sentences = task_sentences()
    bc_sentences = {sentences[t] for t in [*bc_tasks.tasks_1_demo, *bc_tasks.tasks_3_demos]}
    leaked = sorted(tasks & bc_sentences)
    if leaked:
        raise ConfigError(
            f"conf/robogpt.yaml: the pretraining dataset holds behaviour-cloning tasks {leaked}"
        )


def copy_gate(model: RoboGPT, val: WindowSampler, cfg: PretrainingConfig) -> dict[str, Any]:
    """The model's validation pixel MSE per horizon next to copying the last input frame on the same
    windows, and the gate: below copy-last-frame at every horizon."""
    per_h = horizon_mse(model, val, validation_picks(val, cfg.seed, cfg.val_windows), cfg.batch_size)
    ratio = per_h["model"] / np.maximum(per_h["copy_last_frame"], 1e-12)
    return {
        "copy_last_frame_val_mse": round(float(per_h["copy_last_frame"].mean()), 6),
        "val_mse_by_horizon": {
            str(h + 1): {
                "model": round(float(m), 6),
                "copy_last_frame": round(float(c), 6),
                "ratio": round(float(r), 4),
            }
            for h, (m, c, r) in enumerate(zip(per_h["model"], per_h["copy_last_frame"], ratio, strict=True))
        },
        "gate_below_copy_last_frame_every_horizon": bool((ratio < 1.0).all()),
        "worst_horizon_ratio": round(float(ratio.max()), 4),
    }


def _train_variant(job: tuple) -> tuple[str, dict]:
    name, mcfg, train, val, ckpt, cfg, curves_root = job
    torch.set_num_threads(cfg.threads or torch.get_num_threads())
    run = RoboGPTTraining(
        cfg.epochs,
        cfg.steps_per_epoch,
        cfg.batch_size,
        cfg.lr,
        cfg.weight_decay,
        cfg.max_decoded_frames,
        cfg.val_windows,
        cfg.seed,
        patience=cfg.patience,
        horizon_weighting=cfg.horizon_weighting,
        shift=int(cfg.random_shift),
        desc=name,
        curves=CurveLog(curves_root, name),
    )
    return name, train_robogpt(
        mcfg,
        train,
        val,
        ckpt,
        run,
        extra_meta={
            "variant": name,
            "dataset": str(cfg.dataset),
            "camera": cfg.camera,
            "text_encoder": cfg.text_encoder,
        },
    )


def _load_video(cfg: PretrainingConfig) -> tuple[Path, list[EpisodeArrays], dict[str, np.ndarray], int]:
    """The dataset's root, its decoded episodes, each instruction's text embedding and their size."""
    root = stage_output(cfg.dataset)
    size = cfg.robogpt_model.image_size
    episodes = load_episodes(root, cfg.camera, size, desc=f"decoding {cfg.dataset}")
    check_no_bc_tasks({e.task for e in episodes}, cfg.bc_tasks)
    texts = TextEncoder(TextEncoderConfig(name=cfg.text_encoder)).encode(sorted({e.task for e in episodes}))
    text_of = dict(zip(sorted({e.task for e in episodes}), texts["pooled"].numpy(), strict=True))
    return root, episodes, text_of, texts["pooled"].shape[1]


def _jobs(
    cfg: PretrainingConfig,
    episodes: list[EpisodeArrays],
    text_of: dict[str, np.ndarray],
    text_dim: int,
    split: tuple[list[int], list[int]],
    ckpt_root: Path,
    curves_root: Path,
) -> list[tuple]:
    """One training job per variant: (name, model config, train and validation windows, ...)."""

    def windows(ids: list[int], mcfg: RoboGPTConfig) -> WindowSampler:
        return WindowSampler(
            [episodes[i].frames for i in ids],
            [text_of[episodes[i].task] for i in ids],
            mcfg.n_past,
            mcfg.n_future,
            cfg.frame_stride,
        )

    jobs = []
    for name, variant in cfg.variants.items():
        mcfg = variant.model_config_of(cfg.robogpt_model, text_dim)
        train, val = windows(split[0], mcfg), windows(split[1], mcfg)
        jobs.append((name, mcfg, train, val, str(ckpt_root / name), cfg, str(curves_root)))
    return jobs


def _write_curve(path: Path, hist: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        fields = ["epoch", "train_mse", "val_mse", *(["val_align"] if "val_align" in hist[0] else [])]
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(hist)


def _variant_metrics(cfg: PretrainingConfig, mcfg: RoboGPTConfig, result: dict) -> dict[str, Any]:
    hist = result["history"]
    monitor = result["monitor"]  # None: every epoch, the last kept (the latent loss)
    best_epoch = int(np.argmin([h[monitor] for h in hist])) + 1 if monitor else len(hist)
    return {
        "monitor": monitor or "none (last epoch kept)",
        "best_val_mse": round(hist[best_epoch - 1]["val_mse"], 6),  # of the kept epoch
        "best_epoch": best_epoch,
        "final_train_mse": round(hist[-1]["train_mse"], 6),
        "epochs": len(hist),
        "stopped_early": len(hist) < cfg.epochs,
        "n_future": mcfg.n_future,
        "loss": mcfg.loss,
        "target": mcfg.target,
        "frame_stride": cfg.frame_stride,
        "horizon_weighting": cfg.horizon_weighting,
    }


def pretrain(cfg: PretrainingConfig, output: str | Path, ckpt_root: str | Path) -> dict[str, Any]:
    """Train every variant (checkpoints under `ckpt_root`/<variant>), write metrics.json, the curves
    and sample figures into `output`; returns the metrics with the run's timings."""
    t_start = time.time()
    torch.set_num_threads(cfg.threads or torch.get_num_threads())
    output, ckpt_root = Path(output), Path(ckpt_root)
    root, episodes, text_of, text_dim = _load_video(cfg)
    tr, va = split_episodes(len(episodes), cfg.val_fraction, cfg.seed)
    log.info(
        "robogpt: %d train / %d validation episodes of %s (%d frames at %dx%d)",
        len(tr),
        len(va),
        root,
        sum(len(e.frames) for e in episodes),
        cfg.robogpt_model.image_size,
        cfg.robogpt_model.image_size,
    )
    main = is_main_process()  # under `accelerate launch` every process trains, the main one writes
    if main:
        output.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(output / "curves", ignore_errors=True)  # no curve of a variant no longer configured
    metrics: dict[str, Any] = {"dataset": cfg.dataset, "n_train_episodes": len(tr), "n_val_episodes": len(va)}
    jobs = _jobs(cfg, episodes, text_of, text_dim, (tr, va), ckpt_root, output / "curves")
    # the variants are independent: one process each (one torch thread), unless launched data-parallel
    workers = 1 if launched() else min(n_workers(cfg.workers), len(jobs))
    if workers > 1:
        with spawn_pool(workers) as pool:
            results = dict(pool.map(_train_variant, jobs))
    else:
        results = dict(map(_train_variant, jobs))
    train_seconds: dict[str, float] = {}
    for name, mcfg, _, val, *_ in jobs:
        hist = results[name]["history"]
        if main:
            _write_curve(output / f"curve_{name}.csv", hist)
        metrics[name] = _variant_metrics(cfg, mcfg, results[name])
        best, _ = load_robogpt(ckpt_root / name / "best")
        metrics[name].update(copy_gate(best, val, cfg))
        train_seconds[name] = round(sum(h.get("seconds", 0.0) for h in hist), 1)
        if main:
            sample_figure(best, val, output / f"samples_{name}.png", cfg.seed)
    log.info("robogpt: %d variant(s) trained in %d process(es)", len(jobs), workers)
    timings = {"seconds": round(time.time() - t_start, 1), "train_seconds": train_seconds, "workers": workers}
    if main:
        write_summary(output / "curves")
        (output / "metrics.json").write_text(json.dumps({"robogpt": metrics}, indent=2))
    log.info("robogpt: %s %s", metrics, timings)
    return {**metrics, "timings": timings}
