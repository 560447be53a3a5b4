"""The training and prediction jobs of the SHERLock stages (sherlock, sherlock_ablations).

A job trains (or fits) one method for one seed on one corpus and returns its PREDICTIONS (end frames)
on the validation and test videos under each K it can be asked for; scoring and every choice of K
happen afterwards (pipelines/evaluation/sherlock_scoring.py, segmentation_eval.py), on the validation
videos only. Splits: pipelines.data.event_data.split_videos (the YouCook2 "validation" subset is the
test split, the same for every seed; a seeded share of the training subset is the validation split).
The methods, by name: pipelines/evaluation/segmentation_methods.py.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pydantic
from tqdm import tqdm

from models.core.train_curves import CurveLog
from models.sherlock.event_alignment import change_point_ends_all
from models.sherlock.event_video import EventVideo
from models.sherlock.model import SherlockConfig
from models.sherlock.training import SherlockSegmentation
from pipelines.config import StageConfig
from pipelines.data.event_data import load_event_videos, split_videos
from pipelines.evaluation.segmentation_methods import GRU_BASELINES, SHERLOCK_METHODS, check_names
from pipelines.shared_config import SherlockCorpus, SherlockSetup


class SherlockStageConfig(StageConfig):
    """What stage sherlock runs: conf/sherlock.yaml (the methods, the baselines' settings, the paired
    comparisons) and conf/shared.yaml `sherlock_setup` (`setup`: corpora, seeds, SHERLock's training)."""

    SHARED = {"setup": "sherlock_setup"}
    methods: list[str]
    gru_baselines: list[str]
    workers: int
    kmeans_time_weight: float
    change_point_min_len: int
    gru_epochs: int
    gru_patience: int
    gru_lr: float
    comparisons: list[tuple[str, str]]
    setup: SherlockSetup

    @pydantic.field_validator("methods")
    @classmethod
    def _known_methods(cls, v: list[str]) -> list[str]:
        return check_names(v, SHERLOCK_METHODS, "SHERLock methods")

    @pydantic.field_validator("gru_baselines")
    @classmethod
    def _known_baselines(cls, v: list[str]) -> list[str]:
        return check_names(v, GRU_BASELINES, "GRU baselines")


_VIDEOS: dict[tuple, list] = {}  # (dataset, frame_key, centre) -> loaded videos, per process


def init_worker(threads: int) -> None:
    """A job process of the SHERLock stages: `threads` threads for torch, numba and numpy's BLAS alike
    (no oversubscribed cores)."""
    import numba
    import threadpoolctl
    import torch

    torch.set_num_threads(threads)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    threadpoolctl.threadpool_limits(threads)


def corpus_videos(
    ccfg: SherlockCorpus, corpus: str, centre: bool
) -> tuple[list[EventVideo], list[EventVideo]]:
    """(all loaded videos, those with the scored level and >= 8 frames) of a corpus, loaded once per
    process; `centre` removes each video's mean frame embedding (for every method alike)."""
    from pipelines.config import stage_output

    key = (corpus, ccfg.frame_key, centre)
    if key not in _VIDEOS:
        videos = load_event_videos(
            stage_output(corpus), stage_output("embeddings") / corpus, frame_key=ccfg.frame_key
        )
        if centre:
            for v in videos:
                v.frames = v.frames - v.frames.mean(0, keepdims=True)
        _VIDEOS[key] = videos
    level = ccfg.level
    return _VIDEOS[key], [v for v in _VIDEOS[key] if level in v.gt_ends and v.length >= 8]


def k_options(video: EventVideo, level: int, ks) -> dict[str, int]:
    """The K a baseline is run with on a video: each fixed K in ks ("k3" ...), the number of commentary
    sentences ("sentences") and the true K ("true", for the data gate's oracle)."""
    return {
        **{f"k{k}": int(k) for k in ks},
        "sentences": max(1, int(video.meta.get("n_sentences", 1))),
        "true": len(video.gt_ends[level]),
    }


def baseline_job(cfg: SherlockStageConfig, corpus: str, seed: int) -> dict[str, Any]:
    """uniform, kmeans and change_point on the validation and test videos under every K option:
    {"preds": {method: {option: {"val": [...], "test": [...]}}}}."""
    from models.segmentation import baselines as sb

    setup = cfg.setup
    ccfg = setup.corpora[corpus]
    level = ccfg.level
    _, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
    train, val, test = split_videos(videos, seed)
    cp = sb.ChangePointSegmentation(4, pca_dim=setup.pca_dim, min_len=cfg.change_point_min_len)
    cp.fit(train, val, level, seed)
    km = sb.KMeansSegmentation(4, cfg.kmeans_time_weight)
    km.seed = seed
    preds: dict[str, dict] = {"uniform": {}, "kmeans": {}, "change_point": {}}
    for split, vids in (("val", val), ("test", test)):
        for v in vids:
            opts = {
                o: k for o, k in k_options(v, level, setup.ks).items() if not (o == "true" and split == "val")
            }
            cps = change_point_ends_all(cp.features(v), opts.values(), cp.min_len)  # one programme, every K
            x = km._features(v.frames)  # once per video
            for opt, k in opts.items():
                for name, ends in (
                    ("uniform", sb.UniformSegmentation(k).predict_ends(v)),
                    ("kmeans", km.segment(x, k)),
                    ("change_point", cps[k]),
                ):
                    preds[name].setdefault(opt, {"val": [], "test": []})[split].append(ends)
    if ccfg.family_median:
        fm = family_median(train, level)
        preds["family_median"] = {
            o: {"val": [fm(v) for v in val], "test": [fm(v) for v in test]} for o in preds["uniform"]
        }
    return {"preds": preds}


def family_median(train: list[EventVideo], level: int):
    """A video -> ends predictor that knows only the video's label (a chess opening's family): the
    median of each inner boundary (in frames) over the training videos of that label with the most
    common number of events (all training videos for an unseen label)."""

    def medians(vids: list[EventVideo]) -> list[int]:
        counts = [len(v.gt_ends[level]) for v in vids]
        m = max(sorted(set(counts)), key=counts.count)
        inner = np.array([v.gt_ends[level][:-1] for v, c in zip(vids, counts, strict=True) if c == m])
        return [int(x) for x in np.median(inner, 0).round()] if m > 1 else []

    by_label: dict[str, list[EventVideo]] = {}
    for v in train:
        by_label.setdefault(v.label, []).append(v)
    table = {label: medians(vids) for label, vids in sorted(by_label.items())}
    overall = medians(train)

    def predict(video: EventVideo) -> list[int]:
        from models.sherlock.event_alignment import finish_ends

        return finish_ends(table.get(video.label, overall), video.length)

    return predict


def gru_job(
    cfg: SherlockStageConfig, corpus: str, name: str, seed: int, curves: CurveLog | None
) -> dict[str, Any]:
    """A supervised GRU baseline trained to convergence (early stopping on the validation loss), on
    PCA-reduced frames with their frame-to-frame change: {"preds": {name: {"own": {"val": [...],
    "test": [...]}, "k4": ...}}, "info": ...} ("own": its own K; gru_change_point also at every K)."""
    from models.segmentation import baselines as sb

    setup = cfg.setup
    ccfg = setup.corpora[corpus]
    level = ccfg.level
    _, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
    train, val, test = split_videos(videos, seed)
    classes = dict(zip(GRU_BASELINES, (sb.GRUChangePoint, sb.GRUSupervisedSegments), strict=True))
    model = classes[name](
        epochs=cfg.gru_epochs,
        lr=cfg.gru_lr,
        patience=cfg.gru_patience,
        pca_dim=setup.pca_dim,
        diff_features=True,
    )
    model.curves = curves
    info = model.fit(train, val, level, seed)
    out = {
        "own": {
            split: [model.predict_ends(v) for v in vids] for split, vids in (("val", val), ("test", test))
        }
    }
    if name == "gru_change_point":  # its peaks can be cut at any K: every K of the protocols
        for k in sorted({4, *setup.ks}):
            model.k = k
            out[f"k{k}"] = {
                split: [model.predict_ends(v) for v in vids] for split, vids in (("val", val), ("test", test))
            }
        out["sentences"] = {}
        for split, vids in (("val", val), ("test", test)):
            out["sentences"][split] = []
            for v in vids:
                model.k = v.n_sentences
                out["sentences"][split].append(model.predict_ends(v))
    return {"preds": {name: out}, "info": {k: info[k] for k in ("epochs_run", "best_epoch")}}


def build_sherlock(
    setup: SherlockSetup,
    overrides: dict[str, Any],
    batch_size: int | None = None,
    n_frames: int | None = None,
    ckpt_dir: Path | None = None,
    curves: CurveLog | None = None,
    name: str = "sherlock",
) -> SherlockSegmentation:
    """A SherlockSegmentation with sherlock_setup's training settings and model, changed by a method's
    (or an ablation's) `overrides` (segmentation_methods.py: SherlockConfig fields, `transcript_only`);
    `batch_size` None: sherlock_setup's."""
    model = dict(overrides)
    transcript_only = model.pop("transcript_only", False)
    return SherlockSegmentation(
        model=SherlockConfig(**{**setup.model.model_dump(), **model}),
        transcript_only=transcript_only,
        lows_per_high=setup.lows_per_high,
        epochs=setup.epochs,
        patience=setup.patience,
        batch_size=setup.batch_size if batch_size is None else batch_size,
        lr=setup.lr,
        pca_dim=setup.pca_dim,
        centre=setup.centre_frames,
        n_frames=n_frames,
        ckpt_dir=ckpt_dir,
        curves=curves,
        name=name,
    )


def sherlock_job(
    setup: SherlockSetup,
    corpus: str,
    name: str,
    seed: int,
    overrides: dict,
    ckpt_dir: Path,
    curves: CurveLog | None,
    n_frames: int | None = None,
) -> dict[str, Any]:
    """Train one SHERLock model (SherlockSegmentation, early stopping on the validation frame loss)
    and predict its high-level events under every K option: {"preds": {name: {"sentences" | "k4" |
    ...: {"val": [...], "test": [...]}}}, "info": {..., "alpha_test": mean readout alpha on the test
    videos}}. One model serves every K: "sentences" is its own readout, "k<K>" the least-squares
    grouping of its low-level events into K."""
    ccfg = setup.corpora[corpus]
    _, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
    train, val, test = split_videos(videos, seed)
    method = build_sherlock(setup, overrides, ccfg.batch_size, n_frames, ckpt_dir, curves, name)
    info = method.fit(train, val, ccfg.level, seed)
    ks = sorted({4, *setup.ks})
    preds: dict[str, dict[str, list]] = {"sentences": {}, **{f"k{k}": {} for k in ks}}
    alphas = []
    for split, vids in (("val", val), ("test", test)):
        out = [method.predict(v, ks) for v in vids]
        preds["sentences"][split] = [o["high"] for o in out]
        for k in ks:
            preds[f"k{k}"][split] = [o[k] for o in out]
        if split == "test":
            alphas = [o["alpha"] for o in out]
    info["alpha_test"] = round(float(np.mean(alphas)), 4)
    return {"preds": {name: preds}, "info": info}


def stage_jobs(cfg: SherlockStageConfig) -> list[dict[str, Any]]:
    """Every fit of stage sherlock: baselines per (corpus, seed), supervised GRUs and SHERLock runs per
    (corpus, method, seed) (one model serves every K); the longest (SHERLock on the tutorial corpus)
    first."""
    setup = cfg.setup
    jobs = []
    for corpus in setup.corpora:
        for method in cfg.methods:
            for seed in range(setup.seeds):
                jobs.append(dict(kind="sherlock", corpus=corpus, name=method, seed=seed))
        for name in cfg.gru_baselines:
            for seed in range(setup.seeds):
                jobs.append(dict(kind="gru", corpus=corpus, name=name, seed=seed))
        for seed in range(setup.seeds):
            jobs.append(dict(kind="baselines", corpus=corpus, name="unsupervised", seed=seed))
    order = {"sherlock": 0, "gru": 1, "baselines": 2}
    return sorted(jobs, key=lambda j: (order[j["kind"]], list(setup.corpora).index(j["corpus"])))


def run_stage_job(args: tuple[SherlockStageConfig, dict, Path, Path]) -> dict[str, Any]:
    """One job of stage_jobs (checkpoints under ckpt_root, curves under curves_root): the job, its
    predictions and info, and its seconds."""
    cfg, job, ckpt_root, curves_root = args
    t0 = time.time()
    corpus, name, seed = job["corpus"], job["name"], job["seed"]
    if job["kind"] == "baselines":
        out = baseline_job(cfg, corpus, seed)
    elif job["kind"] == "gru":
        out = gru_job(cfg, corpus, name, seed, CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"))
    else:
        out = sherlock_job(
            cfg.setup,
            corpus,
            name,
            seed,
            SHERLOCK_METHODS[name],
            ckpt_root / corpus / name / f"seed_{seed}",
            CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"),
        )
    return {**job, **out, "seconds": round(time.time() - t0, 1)}


def ablation_jobs(ablations: list[str], frame_ablation: list[int], seeds: int) -> list[dict[str, Any]]:
    """Every run of stage sherlock_ablations: each ablation, then each frame count, per seed."""
    from pipelines.evaluation.segmentation_methods import ABLATIONS, frame_ablation_name

    jobs = [dict(name=a, overrides=ABLATIONS[a], n_frames=None) for a in ablations]
    jobs += [dict(name=frame_ablation_name(n), overrides={}, n_frames=int(n)) for n in frame_ablation]
    return [dict(j, seed=s) for j in jobs for s in range(seeds)]


def run_ablation_job(args: tuple[SherlockSetup, str, dict, Path, Path]) -> dict[str, Any]:
    """One run of ablation_jobs on `corpus`: the job, its predictions and info, and its seconds."""
    setup, corpus, job, ckpt_root, curves_root = args
    t0 = time.time()
    name, seed = job["name"], job["seed"]
    out = sherlock_job(
        setup,
        corpus,
        name,
        seed,
        job["overrides"],
        ckpt_root / corpus / name / f"seed_{seed}",
        CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"),
        job["n_frames"],
    )
    return {**job, **out, "seconds": round(time.time() - t0, 1)}


def map_jobs(fn: Callable[[Any], dict], args: list, workers: int, desc: str, unit: str) -> list[dict]:
    """`fn` over `args` in `workers` processes (one thread each when several: init_worker); results in
    the order of `args`. Results do not depend on the number of workers: each job is seeded on its own."""
    from pipelines.job_pool import spawn_pool

    if workers == 1:
        return [fn(a) for a in tqdm(args, desc=desc, unit=unit)]
    with spawn_pool(workers, initializer=init_worker, initargs=(1,)) as pool:
        return list(tqdm(pool.imap(fn, args), total=len(args), desc=desc, unit=unit))


def run_rows(results: list[dict], keys: tuple[str, ...]) -> list[dict]:
    """runs.json's rows: `keys` of each job result, without the wall-clock training times (those go
    to reports/timings), so the file holds only what the config and seeds determine."""
    rows = [{k: r[k] for k in keys if k in r} for r in results]
    for r in rows:
        info = r.get("info", {})
        info.pop("train_seconds", None)
        if isinstance(info.get("transcript"), dict):
            info["transcript"].pop("train_seconds", None)
    return rows
