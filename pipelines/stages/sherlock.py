"""DVC stage `sherlock`: SHERLock and its baselines under three K protocols, with the data gate.

Needs: datasets human_corpus and chess_openings with their embeddings; conf/sherlock.yaml. Writes
reports/sherlock/: metrics.json (DVC metrics, below), per_video.csv (every method, protocol, seed and
test video), runs.json (epochs and seconds of each trained run), timelines_<corpus>.png,
tsne_low_events_<corpus>.png, curves/ (DVC plots per trained run), and checkpoints/sherlock/.
    efm stage sherlock
metrics.json, per corpus (x100; intervals: paired bootstrap over seeds, then test videos):
  corpus_gate.<corpus>        oracle change point at the true K - uniform at the true K, and the
                              supervised GRU - uniform (K chosen on validation); `holds` when both reach
                              segmentation_eval.GATE_MIN: claims only there (claim_corpora)
  <metric>_ksent.<corpus>.<method>  the headline, protocol (c): K = the video's commentary sentences
                              for every method: {mean, std, ci95_low, ci95_high, n_seeds, k_protocol};
                              <metric> protocol (b), K chosen on validation; <metric>_k4 protocol (a)
  <metric>[_k4|_ksent]_diff.<corpus>.<a>_vs_<b>  paired differences, e.g.
                              sherlock_with_comment_vs_best_unsupervised (the best of uniform, k-means
                              and change point at the same protocol, chosen on VALIDATION TW-IoU)
  boundary_spread.<corpus>    input dependence: how far boundaries move between test videos
  readout_alpha.<corpus>      SHERLock's decoded share of the frames' variation (models/sherlock.py)
Metrics and protocols: pipelines/evaluation/segmentation_eval.py. Nothing is chosen on the test split.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from models.atomic_io import write_atomic
from models.train_curves import CurveLog, write_summary
from pipelines.config import Outputs, as_outputs
from pipelines.data.event_data import split_videos
from pipelines.evaluation import segmentation_eval as se
from pipelines.evaluation import segmentation_jobs as sj

log = logging.getLogger(__name__)


def jobs_of(cfg: dict) -> list[dict[str, Any]]:
    """Every fit of the stage: baselines per (corpus, seed), supervised GRUs and SHERLock runs per
    (corpus, method, seed) (one model serves every K); the longest (SHERLock on the tutorial corpus)
    first."""
    jobs = []
    for corpus in cfg["corpora"]:
        for method in cfg["methods"]:
            for seed in range(cfg["seeds"]):
                jobs.append(dict(kind="sherlock", corpus=corpus, name=method, seed=seed))
        for name in cfg["gru_baselines"]:
            for seed in range(cfg["seeds"]):
                jobs.append(dict(kind="gru", corpus=corpus, name=name, seed=seed))
        for seed in range(cfg["seeds"]):
            jobs.append(dict(kind="baselines", corpus=corpus, name="unsupervised", seed=seed))
    order = {"sherlock": 0, "gru": 1, "baselines": 2}
    return sorted(jobs, key=lambda j: (order[j["kind"]], list(cfg["corpora"]).index(j["corpus"])))


def run_job(args: tuple[dict, dict, Path, Path]) -> dict[str, Any]:
    cfg, job, ckpt_root, curves_root = args
    t0 = time.time()
    corpus, name, seed = job["corpus"], job["name"], job["seed"]
    if job["kind"] == "baselines":
        out = sj.baseline_job(cfg, corpus, seed)
    elif job["kind"] == "gru":
        out = sj.gru_job(cfg, corpus, name, seed, CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"))
    else:
        out = sj.sherlock_job(
            cfg,
            corpus,
            name,
            seed,
            sj.SHERLOCK_METHODS[name],
            ckpt_root / corpus / name / f"seed_{seed}",
            CurveLog(curves_root, f"{corpus}/{name}/seed_{seed}"),
        )
    return {**job, **out, "seconds": round(time.time() - t0, 1)}


def run_jobs(jobs: list[dict], cfg: dict, ckpt_root: Path, curves_root: Path, desc: str) -> list[dict]:
    """run_job over `cfg["workers"]` processes (one thread each when several); results in job order.
    Results do not depend on the number of workers: each job is seeded on its own."""
    from pipelines.job_pool import n_workers, spawn_pool

    workers = min(n_workers(cfg["workers"]), len(jobs))
    log.info("%s: %d jobs over %d worker(s)", desc, len(jobs), workers)
    args = [(cfg, j, ckpt_root, curves_root) for j in jobs]
    if workers == 1:
        return [run_job(a) for a in tqdm(args, desc=desc, unit="job")]
    with spawn_pool(workers, initializer=sj.init_worker, initargs=(1,)) as pool:
        return list(tqdm(pool.imap(run_job, args), total=len(args), desc=desc, unit="job"))


class CorpusResults:
    """The predictions of every job on one corpus, scored on its validation and test videos."""

    def __init__(self, cfg: dict, corpus: str, results: list[dict]):
        ccfg = cfg["corpora"][corpus]
        self.level = ccfg["level"]
        _, videos = sj.corpus_videos(ccfg, corpus, cfg["centre_frames"])
        self.seeds = list(range(cfg["seeds"]))
        self.val = {s: split_videos(videos, s)[1] for s in self.seeds}
        self.test = split_videos(videos, 0)[2]  # the same videos for every seed
        self.preds: dict[str, dict[str, dict[int, dict]]] = {}  # method -> option -> seed -> split -> ends
        for r in results:
            if r["corpus"] != corpus:
                continue
            for method, opts in r["preds"].items():
                for opt, by_split in opts.items():
                    self.preds.setdefault(method, {}).setdefault(opt, {})[r["seed"]] = by_split
        self._cache: dict[tuple, dict] = {}

    def scores(self, method: str, opt: str, seed: int, split: str) -> dict[str, np.ndarray]:
        key = (method, opt, seed, split)
        if key not in self._cache:
            by_seed = self.preds[method][opt]
            p = by_seed[seed] if seed in by_seed else next(iter(by_seed.values()))
            vids = self.test if split == "test" else self.val[seed]
            self._cache[key] = se.score_all(p[split], vids, self.level)
        return self._cache[key]

    def val_tw(self, method: str, opt: str, seed: int) -> float:
        return float(self.scores(method, opt, seed, "val")["tw_iou"].mean())

    def choose(self, method: str, options: list[str], seed: int) -> str:
        """The option with the best validation TW-IoU (ties: the first, i.e. the smaller K)."""
        vals = [self.val_tw(method, o, seed) for o in options]
        return options[int(np.argmax(vals))]

    def test_matrix(self, method: str, opts: list[str]) -> dict[str, np.ndarray]:
        """{metric: (S, V)} test scores with option opts[s] for seed s."""
        per = [self.scores(method, o, s, "test") for s, o in zip(self.seeds, opts, strict=True)]
        return {m: np.stack([p[m] for p in per]) for m in se.METRICS}


def protocol_rows(cfg: dict, cr: CorpusResults) -> tuple[dict, dict, dict]:
    """({protocol: {method: option per seed}}, {protocol: best unsupervised row}, chosen K per method
    under protocol (b)). Every method is run under every protocol: (a) K = 4, (b) K chosen on the
    validation videos from `ks`, (c) K = the video's number of commentary sentences."""
    fixed = [f"k{k}" for k in cfg["ks"]]
    S = len(cr.seeds)
    rows: dict[str, dict[str, list[str]]] = {"k4": {}, "val": {}, "sentences": {}}
    cutters = [*se.UNSUPERVISED, *cfg["methods"]]  # methods that cut at any K
    if "gru_change_point" in cfg["gru_baselines"]:
        cutters.append("gru_change_point")
    for m in cutters:
        rows["k4"][m] = ["k4"] * S
        rows["val"][m] = [cr.choose(m, fixed, s) for s in cr.seeds]
        rows["sentences"][m] = ["sentences"] * S
    for m in cfg["gru_baselines"]:
        if m != "gru_change_point":  # decodes its own number of segments
            for p in rows:
                rows[p][m] = ["own"] * S
    for m in se.REPORTED_ONLY:  # the same ends under every protocol
        if m in cr.preds:
            for p in rows:
                rows[p][m] = ["sentences"] * S
    best = {}
    for p in rows:
        cands = [(m, rows[p][m]) for m in se.UNSUPERVISED]
        if p != "sentences":  # uniform at the sentences' K is a candidate of the other protocols too
            cands.append(("uniform", rows["sentences"]["uniform"]))
        val_of = [
            np.mean([cr.val_tw(m, o, s) for s, o in zip(cr.seeds, opts, strict=True)]) for m, opts in cands
        ]
        k = int(np.argmax(val_of))
        best[p] = {
            "method": cands[k][0],
            "opts": cands[k][1],
            "label": f"{cands[k][0]} ({'sentences' if k == len(se.UNSUPERVISED) else p})",
        }
    chosen = {m: [int(re.sub(r"\D", "", o)) for o in rows["val"][m]] for m in cutters}
    return rows, best, chosen


def summarise(cfg: dict, corpus: str, results: list[dict]) -> tuple[dict, list[dict]]:
    """The corpus's metrics (the stage's metrics.json entries) and per-video rows."""
    cr = CorpusResults(cfg, corpus, results)
    rows, best, chosen = protocol_rows(cfg, cr)
    out: dict[str, Any] = {}
    per_video: list[dict] = []
    suffix = {"val": "", "k4": "_k4", "sentences": "_ksent"}
    for p, methods in rows.items():
        mats = {m: cr.test_matrix(m, opts) for m, opts in methods.items()}
        if p in best:
            mats["best_unsupervised"] = cr.test_matrix(best[p]["method"], best[p]["opts"])
        for metric in se.METRICS:
            scores = {m: mats[m][metric] for m in mats}
            table, boots, names = se.panel(scores, cfg["bootstrap"], cfg["bootstrap_seed"])
            for m, entry in table.items():
                entry.update(n_seeds=len(cr.seeds), k_protocol=p)
                if m == "best_unsupervised":
                    entry["method"] = best[p]["label"]
            out.setdefault(f"{metric}{suffix[p]}", {})[corpus] = table
            if p in best:  # every protocol has its best unsupervised row
                diffs = {}
                for a, b in cfg["comparisons"]:
                    if a in scores and b in scores:
                        diffs[f"{a}_vs_{b}"] = se.paired_difference(boots, names, scores, a, b)
                out.setdefault(f"{metric}{suffix[p]}_diff", {})[corpus] = diffs
        for m, mat in mats.items():
            for s in cr.seeds:
                for vi, v in enumerate(cr.test):
                    per_video.append(
                        dict(
                            corpus=corpus,
                            method=m,
                            protocol=p,
                            seed=s,
                            episode_index=v.episode_index,
                            **{k: round(float(mat[k][s, vi]), 6) for k in se.METRICS},
                        )
                    )
    if cfg["gru_baselines"]:
        # the supervised reference: of the supervised GRUs (protocol b), the one with the better
        # validation TW-IoU
        sup_val = {
            m: np.mean([cr.val_tw(m, o, s) for s, o in zip(cr.seeds, rows["val"][m], strict=True)])
            for m in cfg["gru_baselines"]
        }
        sup = max(sup_val, key=sup_val.get)
        out["corpus_gate"] = {
            corpus: {
                **se.gate(
                    cr.test_matrix("change_point", ["true"] * len(cr.seeds))["tw_iou"],
                    cr.test_matrix("uniform", ["true"] * len(cr.seeds))["tw_iou"],
                    cr.test_matrix(sup, rows["val"][sup])["tw_iou"],
                    cr.test_matrix("uniform", rows["val"]["uniform"])["tw_iou"],
                ),
                "supervised_method": sup,
            }
        }
    spread = {
        "truth": round(
            se.boundary_spread([v.gt_ends[cr.level] for v in cr.test], [v.length for v in cr.test]), 4
        )
    }
    for m, opts in rows["val"].items():
        vals = []
        for s, o in zip(cr.seeds, opts, strict=True):
            by_seed = cr.preds[m][o]
            p = by_seed[s] if s in by_seed else next(iter(by_seed.values()))
            vals.append(se.boundary_spread(p["test"], [v.length for v in cr.test]))
        spread[m] = round(float(np.mean(vals)), 4)
    out["boundary_spread"] = {corpus: spread}
    alpha = {}  # the readout's alpha (models/sherlock.py), test videos
    for m in cfg["methods"]:
        vals = [
            r["info"]["alpha_test"]
            for r in results
            if r["corpus"] == corpus and r["kind"] == "sherlock" and r["name"] == m
        ]
        alpha[m] = round(float(np.mean(vals)), 4)
    out["readout_alpha"] = {corpus: alpha}
    out["chosen_k"] = {corpus: chosen}
    out["best_unsupervised"] = {corpus: {p: b["label"] for p, b in best.items()}}
    return out, per_video


def _merge(into: dict, part: dict) -> None:
    for key, by_corpus in part.items():
        into.setdefault(key, {}).update(by_corpus)


def _per_video_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _figures(cfg: dict, results: list[dict], outputs: Outputs, out: Path) -> None:
    """Timelines (K = the sentences) and the t-SNE of the with-comment model's seed-0 run."""
    from models.sherlock_training import FrameSpace, load_sherlock
    from pipelines.report.sherlock_figures import timelines, tsne_low_events

    method = "sherlock_with_comment" if "sherlock_with_comment" in cfg["methods"] else cfg["methods"][0]
    for corpus, ccfg in cfg["corpora"].items():
        cr = CorpusResults(cfg, corpus, results)
        tag = "sentences"
        loaded, videos = sj.corpus_videos(ccfg, corpus, cfg["centre_frames"])
        preds = {
            v.episode_index: {"high": e}
            for v, e in zip(cr.test, cr.preds[method][tag][0]["test"], strict=True)
        }
        timelines(
            loaded, preds, ccfg["level"], out / f"timelines_{corpus}.png", f"{corpus} ({method}, {tag})"
        )
        train = split_videos(videos, 0)[0]
        space = FrameSpace(train, cfg["pca_dim"], 0, cfg["centre_frames"])
        run = outputs.checkpoints / corpus / method / "seed_0"
        model = load_sherlock(run / "transcript" / "best" if (run / "transcript").is_dir() else run / "best")
        tsne_low_events(model, space, cr.test, out / f"tsne_low_events_{corpus}.png", corpus)


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    """Every job, then the metrics, per-video scores, run summaries and figures."""
    outputs = as_outputs(outputs)
    t_start = time.time()
    out = Path(outputs.main)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a run this configuration no longer has
    from pipelines.job_pool import n_workers

    jobs = jobs_of(cfg)
    results = run_jobs(jobs, cfg, outputs.checkpoints, curves_root, "sherlock jobs")
    metrics: dict[str, Any] = {}
    per_video: list[dict] = []
    for corpus in cfg["corpora"]:
        part, rows = summarise(cfg, corpus, results)
        _merge(metrics, part)
        per_video += rows
    gates = metrics.get("corpus_gate", {})
    metrics["claim_corpora"] = [c for c in cfg["corpora"] if gates.get(c, {}).get("holds", False)]
    runs = [{k: r[k] for k in ("corpus", "name", "seed", "info") if k in r} for r in results]
    for r in runs:
        r.get("info", {}).pop("train_seconds", None)  # run times vary: they go to reports/timings
    _figures(cfg, results, outputs, out)
    write_summary(curves_root)
    write_atomic(out / "per_video.csv", _per_video_csv(per_video))
    write_atomic(out / "runs.json", json.dumps(runs, indent=1))
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    timings = {
        "job_seconds": {
            c: round(sum(r["seconds"] for r in results if r["corpus"] == c), 1) for c in cfg["corpora"]
        },
        "run_seconds": {f"{r['corpus']}/{r['name']}/{r['seed']}": r["seconds"] for r in results},
        "seconds": round(time.time() - t_start, 1),
        "workers": min(n_workers(cfg["workers"]), len(jobs)),
    }
    log.info(
        "sherlock: gate %s; tw_iou diffs %s (%s)",
        metrics.get("corpus_gate"),
        metrics.get("tw_iou_diff"),
        timings,
    )
    return {**metrics, "timings": timings}
