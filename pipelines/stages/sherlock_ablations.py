"""DVC stage `sherlock_ablations`: Table 5.2's ablations of SHERLock with comment, paired with the full model.

Needs: the sherlock stage's reports/sherlock/per_video.csv (the full model's per-video scores of the
same seeds), the dataset and embeddings of conf/sherlock_ablations.yaml's corpus, conf/sherlock.yaml
(the training settings). Writes reports/sherlock_ablations/: metrics.json
  <metric>.<corpus>.<ablation>   {mean, std, ci95_low, ci95_high, n_seeds} x100 at K = the video's
                                 commentary sentences (protocol c, the headline)
  <metric>_diff.<corpus>.<ablation>_vs_sherlock_with_comment   paired difference (bootstrap over
                                 seeds, then test videos)
per_video.csv, runs.json, curves/ and checkpoints/sherlock_ablations/.
    efm stage sherlock_ablations
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.train_curves import CurveLog, write_summary
from pipelines.config import ConfigError, Outputs, as_outputs, load_stage_config, stage_output
from pipelines.data.event_data import split_videos
from pipelines.evaluation import segmentation_eval as se
from pipelines.evaluation import segmentation_jobs as sj

log = logging.getLogger(__name__)
FULL = "sherlock_with_comment"
PROTOCOL = "sentences"  # the sherlock stage's protocol (c): K = the video's commentary sentences


def jobs_of(cfg: dict) -> list[dict[str, Any]]:
    jobs = [dict(name=a, overrides=sj.ABLATIONS[a], n_frames=None) for a in cfg["ablations"]]
    jobs += [dict(name=f"{FULL}_{n}_frames", overrides={}, n_frames=int(n)) for n in cfg["frame_ablation"]]
    return [dict(j, seed=s) for j in jobs for s in range(cfg["seeds"])]


def run_job(args: tuple[dict, dict, dict, Path, Path]) -> dict[str, Any]:
    scfg, cfg, job, ckpt_root, curves_root = args
    t0 = time.time()
    corpus, name, seed = cfg["corpus"], job["name"], job["seed"]
    out = sj.sherlock_job(
        scfg,
        corpus,
        name,
        seed,
        job["overrides"],
        ckpt_root / corpus / name / f"seed_{seed}",
        CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"),
        job["n_frames"],
    )
    return {**job, **out, "seconds": round(time.time() - t0, 1)}


def full_model_scores(per_video: Path, corpus: str, seeds: int, episodes: list[int]) -> dict[str, np.ndarray]:
    """{metric: (S, V)} of the full model under protocol (c) from the sherlock stage's per-video
    scores, in the order of `episodes`; a clear error when a seed or a video is missing."""
    if not per_video.is_file():
        raise ConfigError(f"{per_video}: missing; run the sherlock stage first (dvc repro sherlock)")
    df = pd.read_csv(per_video)
    df = df[(df["corpus"] == corpus) & (df["method"] == FULL) & (df["protocol"] == PROTOCOL)]
    out = {m: np.zeros((seeds, len(episodes))) for m in se.METRICS}
    for s in range(seeds):
        rows = df[df["seed"] == s].set_index("episode_index")
        missing = sorted(set(episodes) - set(rows.index))
        if missing:
            raise ConfigError(
                f"{per_video}: {FULL} ({PROTOCOL}) seed {s} has no scores for test episodes {missing[:5]}; "
                "the sherlock stage needs at least as many seeds as the ablations"
            )
        for m in se.METRICS:
            out[m][s] = rows.loc[episodes, m].to_numpy()
    return out


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    from pipelines.job_pool import n_workers, spawn_pool

    outputs = as_outputs(outputs)
    t_start = time.time()
    out = Path(outputs.main)
    out.mkdir(parents=True, exist_ok=True)
    scfg = load_stage_config("sherlock", cfg.get("profile"))
    corpus = cfg["corpus"]
    if corpus not in scfg["corpora"]:
        raise ConfigError(
            f"conf/sherlock_ablations.yaml: corpus {corpus!r} is not in conf/sherlock.yaml corpora"
        )
    if cfg["seeds"] > scfg["seeds"] or FULL not in scfg["methods"]:
        raise ConfigError(
            f"conf/sherlock_ablations.yaml: seeds {cfg['seeds']} needs the sherlock stage to train {FULL} "
            f"for at least as many seeds (it has {scfg['seeds']}; methods {scfg['methods']})"
        )
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)
    jobs = jobs_of(cfg)
    workers = min(n_workers(cfg["workers"]), len(jobs))
    args = [(scfg, cfg, j, outputs.checkpoints, curves_root) for j in jobs]
    log.info("sherlock_ablations: %d jobs over %d worker(s)", len(jobs), workers)
    if workers == 1:
        results = [run_job(a) for a in tqdm(args, desc="ablation runs", unit="run")]
    else:
        with spawn_pool(workers, initializer=sj.init_worker, initargs=(1,)) as pool:
            results = list(tqdm(pool.imap(run_job, args), total=len(args), desc="ablation runs", unit="run"))
    ccfg = scfg["corpora"][corpus]
    _, videos = sj.corpus_videos(ccfg, corpus, scfg["centre_frames"])
    test = split_videos(videos, 0)[2]
    scores = {
        FULL: full_model_scores(
            stage_output("sherlock") / "per_video.csv", corpus, cfg["seeds"], [v.episode_index for v in test]
        )
    }
    for name in dict.fromkeys(j["name"] for j in jobs):
        per_seed = [
            next(r for r in results if r["name"] == name and r["seed"] == s) for s in range(cfg["seeds"])
        ]
        mats = [se.score_all(r["preds"][name][PROTOCOL]["test"], test, ccfg["level"]) for r in per_seed]
        scores[name] = {m: np.stack([x[m] for x in mats]) for m in se.METRICS}
    metrics: dict[str, Any] = {}
    for metric in se.METRICS:
        table, boots, names = se.panel(
            {k: v[metric] for k, v in scores.items()}, scfg["bootstrap"], scfg["bootstrap_seed"]
        )
        for entry in table.values():
            entry.update(n_seeds=cfg["seeds"], k_protocol=PROTOCOL)
        metrics.setdefault(metric, {})[corpus] = table
        metrics.setdefault(f"{metric}_diff", {})[corpus] = {
            f"{n}_vs_{FULL}": se.paired_difference(
                boots, names, {k: v[metric] for k, v in scores.items()}, n, FULL
            )
            for n in names
            if n != FULL
        }
    rows = [
        dict(
            method=n,
            seed=s,
            episode_index=v.episode_index,
            **{m: round(float(sc[m][s, i]), 6) for m in se.METRICS},
        )
        for n, sc in scores.items()
        for s in range(cfg["seeds"])
        for i, v in enumerate(test)
    ]
    runs = [{k: r[k] for k in ("name", "seed", "info")} for r in results]
    for r in runs:
        r["info"].pop("train_seconds", None)
    write_summary(curves_root)
    write_atomic(out / "per_video.csv", pd.DataFrame(rows).to_csv(index=False, lineterminator="\n"))
    write_atomic(out / "runs.json", json.dumps(runs, indent=1))
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    timings = {
        "run_seconds": {f"{r['name']}/{r['seed']}": r["seconds"] for r in results},
        "seconds": round(time.time() - t_start, 1),
    }
    log.info("sherlock_ablations: tw_iou diffs %s (%s)", metrics["tw_iou_diff"][corpus], timings)
    return {**metrics, "timings": timings}
