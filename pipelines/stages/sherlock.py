"""DVC stage `sherlock`: train SHERLock, its baselines and ablations; TW-IoU on held-out videos.

Needs: datasets human_corpus and chess_openings with their embeddings; conf/sherlock.yaml.
Writes reports/sherlock/: metrics.json (DVC metrics: tw_iou.<corpus>.<method> = {mean, std,
n_seeds}, plus mof / boundary_f1), per_video.csv, tsne_low_events.png,
timelines_<corpus>.png, curves/ (DVC plots: plots/metrics/<corpus>/<method>/seed_<k>/{train_loss,
val_loss}.tsv per SHERLock run, and the GRU baselines'; curves/metrics.json the last epochs), and
checkpoints/sherlock/<corpus>/<method>/seed_<k>/.
    efm stage sherlock
Splits: the YouCook2 "validation" subset (or a seeded 20%) is the test split; a seeded share of
the training videos is the validation split used for checkpoint selection and for choosing the
best K of k-means. Nothing is tuned on the test split.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.segmentation_metrics import boundary_f1, labels_from_ends, mean_over_frames, tw_iou
from models.sherlock import SherlockConfig
from models.sherlock_training import FrameSpace, SherlockTraining, predict_ends, train_sherlock
from models.train_curves import CurveLog, write_summary
from pipelines.config import Outputs, as_outputs
from pipelines.data.event_data import load_event_videos, split_videos

log = logging.getLogger(__name__)

# Method name (as in the paper's tables, snake_case) -> SherlockConfig overrides.
SHERLOCK_METHODS: dict[str, dict[str, Any]] = {
    "sherlock_with_comment": {},
    "sherlock_without_comment": {"with_comment": False},
    "sherlock_gru_without_comment": {"with_comment": False, "backbone": "gru"},
    "non_hierarchical": {"with_comment": False, "n_levels": 1},
    "non_hierarchical_with_comment": {"n_levels": 1},
}
# Table 5.2's ablations (on the with-comment model here; the paper ablates w/o comment for some).
ABLATIONS: dict[str, dict[str, Any]] = {
    "sherlock_without_l2": {"use_l2": False},
    "sherlock_without_cross_decoding": {"cross_decoding": False},
    "sherlock_single_level_decoding": {"single_level_decoding": True},
    "sherlock_without_low_align_loss": {"use_low_align": False},
    "sherlock_three_levels": {"n_mid": 8, "n_levels": 3},
}


def _score(pred: list[int], gt: list[int], length: int) -> dict[str, float]:
    tol = max(1.0, 0.05 * length)
    return {
        "tw_iou": tw_iou(pred, gt),
        "boundary_f1": boundary_f1(pred, gt, tol)["f1"],
        "mof": mean_over_frames(labels_from_ends(pred, length), labels_from_ends(gt, length)),
    }


def _aggregate(per_seed: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    out = {}
    for metric in per_seed[0]:
        vals = np.array([s[metric] for s in per_seed]) * 100.0
        out[metric] = {
            "mean": round(float(vals.mean()), 2),
            "std": round(float(vals.std()), 2),
            "n_seeds": len(vals),
        }
    return out


def evaluate_sherlock(
    cfg: dict,
    corpus: str,
    videos,
    seed: int,
    name: str,
    overrides: dict,
    ckpt_root: Path,
    n_frames: int | None,
    level: int,
    curves: CurveLog | None = None,
):
    train, val, test = split_videos(videos, seed)
    space = FrameSpace(train, cfg["pca_dim"], seed)
    mcfg = replace(
        SherlockConfig(**cfg["model"]),
        frame_dim=space.components.shape[0],
        word_dim=videos[0].words.shape[1],
        **overrides,
    )
    model, hist = train_sherlock(
        mcfg,
        train,
        val,
        space,
        ckpt_root / corpus / name / f"seed_{seed}",
        SherlockTraining(
            cfg["epochs"],
            cfg["batch_size"],
            cfg["lr"],
            seed,
            n_frames,
            desc=f"{corpus}/{name}/{seed}",
            curves=curves,
        ),
    )
    scores, preds = [], {}
    for v in test:
        ends = predict_ends(model, v, space, n_frames)
        preds[v.episode_index] = ends
        scores.append(_score(ends["high"], v.gt_ends[level], v.length))
    mean = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
    return mean, preds, model, space, hist


def evaluate_baseline(baseline, videos, seed: int, level: int):
    """A baseline's test scores; a trained baseline with a `curves` attribute (the GRUs) logs there."""
    train, val, test = split_videos(videos, seed)
    info = baseline.fit(train, val, level, seed)
    scores = [_score(baseline.predict_ends(v), v.gt_ends[level], v.length) for v in test]
    return {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}, info


def baselines_for(cfg: dict) -> dict[str, Any]:
    from models import segmentation_baselines as sb

    k = cfg["n_events"]
    return {
        "uniform": lambda: sb.UniformSegmentation(k),
        f"kmeans_k{k}": lambda: sb.KMeansSegmentation(k, cfg["kmeans_time_weight"]),
        "gru_change_point": lambda: sb.GRUChangePoint(epochs=cfg["gru_epochs"]),
        "gru_supervised_segments": lambda: sb.GRUSupervisedSegments(epochs=cfg["gru_epochs"]),
    }


_VIDEOS: dict[str, list] = {}  # corpus -> loaded videos, per process


def _videos(cfg: dict, corpus: str) -> tuple[list, list]:
    """(all loaded videos, those with the scored level) of a corpus, loaded once per process."""
    from pipelines.config import stage_output

    if corpus not in _VIDEOS:
        ccfg = cfg["corpora"][corpus]
        _VIDEOS[corpus] = load_event_videos(
            stage_output(corpus), stage_output("embeddings") / corpus, frame_key=ccfg.get("frame_key")
        )
    level = cfg["corpora"][corpus]["level"]
    return _VIDEOS[corpus], [v for v in _VIDEOS[corpus] if level in v.gt_ends and v.length >= 8]


def jobs_of(cfg: dict) -> list[dict[str, Any]]:
    """Every training/evaluation run of the stage: (corpus, method, seed, overrides, n_frames)."""
    jobs = []
    for corpus, ccfg in cfg["corpora"].items():
        methods = dict(SHERLOCK_METHODS)
        ablations = list(ABLATIONS) if ccfg.get("ablations") else []
        methods.update(ABLATIONS if ablations else {})
        for name in cfg["methods"] + ablations:
            for seed in range(cfg["ablation_seeds"] if name in ablations else cfg["seeds"]):
                jobs.append(dict(corpus=corpus, name=name, seed=seed, overrides=methods[name], n_frames=None))
        if ccfg.get("ablations"):
            for n_frames in cfg["frame_ablation"]:
                for seed in range(cfg["ablation_seeds"]):
                    jobs.append(
                        dict(
                            corpus=corpus,
                            name=f"sherlock_with_comment_{n_frames}_frames",
                            seed=seed,
                            overrides={},
                            n_frames=n_frames,
                        )
                    )
        for name in baselines_for(cfg):
            for seed in range(cfg["seeds"]):
                jobs.append(dict(corpus=corpus, name=name, seed=seed, baseline=True))
        for seed in range(cfg["seeds"]):
            jobs.append(dict(corpus=corpus, name="kmeans_best", seed=seed, baseline=True))
    return jobs


def run_job(args: tuple[dict, dict, Path, Path]) -> dict[str, Any]:
    """One job's test-split scores (and, for the figure model, its predictions); SHERLock jobs write
    their checkpoints under `ckpt_root` (the stage's checkpoint folder), trained jobs their curves
    under `curves_root`."""
    from models import segmentation_baselines as sb

    cfg, job, ckpt_root, curves_root = args
    t0 = time.time()
    corpus, name, seed = job["corpus"], job["name"], job["seed"]
    level = cfg["corpora"][corpus]["level"]
    _, videos = _videos(cfg, corpus)
    out: dict[str, Any] = {**{k: job[k] for k in ("corpus", "name", "seed")}}
    curves = CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}")
    if name == "kmeans_best":
        train, val, test = split_videos(videos, seed)
        best, k = sb.best_k_kmeans(val, level=level)
        scores = [_score(best.predict_ends(v), v.gt_ends[level], v.length) for v in test]
        out.update(mean={m: float(np.mean([s[m] for s in scores])) for m in scores[0]}, k=int(k))
    elif job.get("baseline"):
        baseline = baselines_for(cfg)[name]()
        if hasattr(baseline, "curves"):
            baseline.curves = curves
        out["mean"] = evaluate_baseline(baseline, videos, seed, level)[0]
    else:
        mean, preds, *_ = evaluate_sherlock(
            cfg, corpus, videos, seed, name, job["overrides"], ckpt_root, job["n_frames"], level, curves
        )
        out["mean"] = mean
        if seed == 0 and name == "sherlock_with_comment":
            out["preds"] = preds
    out["seconds"] = round(time.time() - t0, 1)
    return out


def _init_worker(threads: int) -> None:
    torch.set_num_threads(threads)
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    """Every job over `workers` processes (one thread each when several), then metrics and figures.
    Results do not depend on the number of workers: each job is seeded on its own."""
    outputs = as_outputs(outputs)
    output = outputs.main

    from models.sherlock_training import load_sherlock
    from pipelines.job_pool import n_workers, spawn_pool

    t_start = time.time()
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a run this configuration no longer has
    jobs = jobs_of(cfg)
    workers = min(n_workers(cfg["workers"]), len(jobs))
    # the longest jobs first, so that the pool ends together
    order = sorted(
        range(len(jobs)), key=lambda i: (jobs[i].get("baseline", False), jobs[i]["corpus"] != "human_corpus")
    )
    log.info("sherlock: %d jobs over %d worker(s)", len(jobs), workers)
    args = [(cfg, jobs[i], outputs.checkpoints, curves_root) for i in order]
    if workers == 1:
        results = [run_job(a) for a in tqdm(args, desc="sherlock jobs", unit="job")]
    else:
        with spawn_pool(workers, initializer=_init_worker, initargs=(1,)) as pool:
            results = list(
                tqdm(pool.imap_unordered(run_job, args), total=len(args), desc="sherlock jobs", unit="job")
            )
    results.sort(key=lambda r: (list(cfg["corpora"]).index(r["corpus"]), r["name"], r["seed"]))
    metrics: dict[str, Any] = {"tw_iou": {}, "mof": {}, "boundary_f1": {}}
    timings: dict[str, float] = {}
    for corpus in cfg["corpora"]:
        rs = [r for r in results if r["corpus"] == corpus]
        names = list(dict.fromkeys(r["name"] for r in rs))
        for name in names:
            agg = _aggregate([r["mean"] for r in rs if r["name"] == name])
            for metric in ("tw_iou", "mof", "boundary_f1"):
                metrics[metric].setdefault(corpus, {})[name] = agg[metric]
        metrics.setdefault("kmeans_best_k", {})[corpus] = [r["k"] for r in rs if r["name"] == "kmeans_best"]
        timings[corpus] = round(sum(r["seconds"] for r in rs), 1)
    timings = {"job_seconds": timings, "seconds": round(time.time() - t_start, 1), "workers": workers}
    from pipelines.report.sherlock_figures import timelines, tsne_low_events

    for r in results:
        if "preds" not in r:
            continue
        corpus = r["corpus"]
        loaded, videos = _videos(cfg, corpus)
        train, _, _ = split_videos(videos, 0)
        space = FrameSpace(train, cfg["pca_dim"], 0)
        model = load_sherlock(outputs.checkpoints / corpus / r["name"] / "seed_0" / "best")
        timelines(
            loaded, r["preds"], cfg["corpora"][corpus]["level"], out / f"timelines_{corpus}.png", corpus
        )
        tsne_low_events(model, space, loaded, out / f"tsne_low_events_{corpus}.png", corpus)
    write_summary(curves_root)
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    log.info("sherlock: %s (%s)", json.dumps(metrics["tw_iou"]), timings)
    return {**metrics, "timings": timings}
