"""DVC stage `robogpt`: pretrain RoboGPT's future predictors ("2 in 1 out", "2 in 18 out").

Needs: a video dataset (conf/robogpt.yaml `dataset`; the default is the action-free
datasets/metaworld_videos, whose tasks are disjoint from the behaviour-cloning tasks) and the
packaged MiniLM text encoder. Writes checkpoints/robogpt/<variant>/{best,last}/ and
reports/robogpt/: metrics.json (per variant: best validation MSE, and per horizon next to copying the
last input frame on the same windows, with the gate "below copy-last-frame at every horizon"), curve_<variant>.csv (epoch, train_mse, val_mse),
curves/ (DVC plots: plots/metrics/<variant>/{train_mse,val_mse}.tsv; curves/metrics.json the last
epochs), samples_<variant>.png (input, predicted and true frames of validation windows).
    efm stage robogpt
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from models.encoders import TextEncoder, TextEncoderConfig
from models.robogpt import RoboGPT, RoboGPTConfig
from models.robogpt_training import (
    RoboGPTTraining,
    WindowSampler,
    horizon_mse,
    load_robogpt,
    train_robogpt,
    validation_picks,
)
from models.train_curves import CurveLog, write_summary
from models.train_engine import is_main_process, launched
from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config, stage_output
from pipelines.data.episode_arrays import load_episodes
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)


def split_episodes(n: int, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Seeded split of episode positions into (train, val); val has at least one episode."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(n * val_fraction)))
    return sorted(order[n_val:].tolist()), sorted(order[:n_val].tolist())


def check_no_bc_tasks(tasks: set[str], profile: str | None) -> None:
    from pipelines.evaluation.metaworld_env import task_sentences

    bc = load_stage_config("bc", profile)
    sentences = task_sentences()
    bc_sentences = {sentences[t] for t in [*bc["tasks_1_demo"], *bc["tasks_3_demos"]]}
    leaked = sorted(tasks & bc_sentences)
    if leaked:
        raise ConfigError(
            f"conf/robogpt.yaml: the pretraining dataset holds behaviour-cloning tasks {leaked}"
        )


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    output = outputs.main
    t_start = time.time()
    torch.set_num_threads(cfg["threads"] or torch.get_num_threads())
    output = Path(output)
    root = stage_output(cfg["dataset"])
    size = cfg["model"]["image_size"]
    episodes = load_episodes(root, cfg["camera"], size, desc=f"decoding {cfg['dataset']}")
    check_no_bc_tasks({e.task for e in episodes}, cfg.get("profile"))
    texts = TextEncoder(TextEncoderConfig(name=cfg["text_encoder"])).encode(
        sorted({e.task for e in episodes})
    )
    text_of = dict(zip(sorted({e.task for e in episodes}), texts["pooled"].numpy(), strict=True))
    tr, va = split_episodes(len(episodes), cfg["val_fraction"], cfg["seed"])
    log.info(
        "robogpt: %d train / %d validation episodes of %s (%d frames at %dx%d)",
        len(tr),
        len(va),
        root,
        sum(len(e.frames) for e in episodes),
        size,
        size,
    )
    ckpt_root = outputs.checkpoints
    main = is_main_process()  # under `accelerate launch` every process trains, the main one writes
    if main:
        output.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(output / "curves", ignore_errors=True)  # no curve of a variant no longer configured
    metrics: dict[str, Any] = {
        "dataset": cfg["dataset"],
        "n_train_episodes": len(tr),
        "n_val_episodes": len(va),
    }
    samplers, jobs = {}, []
    for name, overrides in cfg["variants"].items():
        mcfg = RoboGPTConfig(**{**cfg["model"], **overrides, "text_dim": texts["pooled"].shape[1]})
        train = WindowSampler(
            [episodes[i].frames for i in tr],
            [text_of[episodes[i].task] for i in tr],
            mcfg.n_past,
            mcfg.n_future,
            cfg["frame_stride"],
        )
        val = WindowSampler(
            [episodes[i].frames for i in va],
            [text_of[episodes[i].task] for i in va],
            mcfg.n_past,
            mcfg.n_future,
            cfg["frame_stride"],
        )
        samplers[name] = val
        jobs.append((name, mcfg, train, val, str(ckpt_root / name), cfg, str(output / "curves")))
    # the variants are independent: one process each (one torch thread), unless launched data-parallel
    workers = 1 if launched() else min(n_workers(cfg.get("workers", 0)), len(jobs))
    if workers > 1:
        with spawn_pool(workers) as pool:
            results = dict(pool.map(_train_variant, jobs))
    else:
        results = dict(map(_train_variant, jobs))
    train_seconds: dict[str, float] = {}
    for name, mcfg, *_ in jobs:
        result = results[name]
        hist = result["history"]
        if main:
            with open(output / f"curve_{name}.csv", "w", newline="") as f:
                fields = ["epoch", "train_mse", "val_mse", *(["val_align"] if "val_align" in hist[0] else [])]
                w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
                w.writeheader()
                w.writerows(hist)
        monitor = result["monitor"]  # None: every epoch, the last kept (the latent loss)
        best_epoch = int(np.argmin([h[monitor] for h in hist])) + 1 if monitor else len(hist)
        metrics[name] = {
            "monitor": monitor or "none (last epoch kept)",
            "best_val_mse": round(hist[best_epoch - 1]["val_mse"], 6),  # of the kept epoch
            "best_epoch": best_epoch,
            "final_train_mse": round(hist[-1]["train_mse"], 6),
            "epochs": len(hist),
            "stopped_early": len(hist) < cfg["epochs"],
            "n_future": mcfg.n_future,
            "loss": mcfg.loss,
            "target": mcfg.target,
            "frame_stride": cfg["frame_stride"],
            "horizon_weighting": cfg["horizon_weighting"],
        }
        best, _ = load_robogpt(ckpt_root / name / "best")
        metrics[name].update(copy_gate(best, samplers[name], cfg))
        train_seconds[name] = round(sum(h.get("seconds", 0.0) for h in hist), 1)
        if main:
            sample_figure(best, samplers[name], output / f"samples_{name}.png", cfg["seed"])
    log.info("robogpt: %d variant(s) trained in %d process(es)", len(jobs), workers)
    timings = {"seconds": round(time.time() - t_start, 1), "train_seconds": train_seconds, "workers": workers}
    if main:
        write_summary(output / "curves")
        (output / "metrics.json").write_text(json.dumps({"robogpt": metrics}, indent=2))
    log.info("robogpt: %s %s", metrics, timings)
    return {**metrics, "timings": timings}


def copy_gate(model: RoboGPT, val: WindowSampler, cfg: dict[str, Any]) -> dict[str, Any]:
    """The model's validation pixel MSE per horizon next to copying the last input frame on the same
    windows, and the gate: below copy-last-frame at every horizon."""
    per_h = horizon_mse(model, val, validation_picks(val, cfg["seed"], cfg["val_windows"]), cfg["batch_size"])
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
    torch.set_num_threads(cfg["threads"] or torch.get_num_threads())
    run = RoboGPTTraining(
        cfg["epochs"],
        cfg["steps_per_epoch"],
        cfg["batch_size"],
        cfg["lr"],
        cfg["weight_decay"],
        cfg["max_decoded_frames"],
        cfg["val_windows"],
        cfg["seed"],
        patience=cfg.get("patience"),
        horizon_weighting=cfg["horizon_weighting"],
        shift=int(cfg["random_shift"]),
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
            "dataset": str(cfg["dataset"]),
            "camera": cfg["camera"],
            "text_encoder": cfg["text_encoder"],
        },
    )


def sample_figure(model: RoboGPT, val: WindowSampler, path: Path, seed: int, n: int = 4) -> None:
    """Rows of validation windows: the K inputs, then predicted | true for up to 6 future frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed + 7)
    b = val.batch(rng, n)
    with torch.no_grad():
        pred = model.frames(model.predict(b["past"], b["text"]), b["past"][:, -1])  # (B, H, 3, S, S)
    shown = np.unique(np.linspace(0, b["future"].shape[1] - 1, min(6, b["future"].shape[1])).astype(int))
    cols = b["past"].shape[1] + 2 * len(shown)
    fig, axes = plt.subplots(n, cols, figsize=(1.3 * cols, 1.4 * n), squeeze=False)
    for r in range(n):
        k_in, s = b["past"].shape[1], val.stride
        images = [(b["past"][r, k], f"in t-{(k_in - 1 - k) * s}") for k in range(k_in)]
        for j in shown:
            images += [(pred[r, j], f"pred t+{(j + 1) * s}"), (b["future"][r, j], f"true t+{(j + 1) * s}")]
        for c, (img, title) in enumerate(images):
            axes[r, c].imshow(img.permute(1, 2, 0).clamp(0, 1).numpy())
            axes[r, c].set_axis_off()
            if r == 0:
                axes[r, c].set_title(title, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
