"""Scoring the SHERLock stages' predictions: every method under the three K protocols, the corpus's data
gate, boundary spread and readout alpha (stage sherlock), and the ablations paired with the full model
(stage sherlock_ablations). Metrics, protocols and the paired panel: segmentation_eval.py; the jobs
whose predictions are scored: segmentation_jobs.py. Nothing is chosen on the test split.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.config import ConfigError
from pipelines.data.event_data import split_videos
from pipelines.evaluation import segmentation_eval as se
from pipelines.evaluation.segmentation_jobs import SherlockStageConfig, corpus_videos
from pipelines.evaluation.segmentation_methods import (
    BEST_UNSUPERVISED,
    FULL_MODEL,
    REPORTED_ONLY,
    UNSUPERVISED,
)
from pipelines.shared_config import SherlockSetup

SUFFIX = {"val": "", "k4": "_k4", "sentences": "_ksent"}  # protocol -> metrics.json key suffix
SENTENCES = "sentences"  # protocol (c): K = the video's commentary sentences (the headline)


class CorpusResults:
    """The predictions of every job on one corpus, scored on its validation and test videos."""

    def __init__(self, setup: SherlockSetup, corpus: str, results: list[dict]):
        ccfg = setup.corpora[corpus]
        self.level = ccfg.level
        _, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
        self.seeds = list(range(setup.seeds))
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

    def ends(self, method: str, opt: str, seed: int) -> dict:
        """{split: ends} of a method's option for a seed (a method fitted once serves every seed)."""
        by_seed = self.preds[method][opt]
        return by_seed[seed] if seed in by_seed else next(iter(by_seed.values()))

    def scores(self, method: str, opt: str, seed: int, split: str) -> dict[str, np.ndarray]:
        key = (method, opt, seed, split)
        if key not in self._cache:
            vids = self.test if split == "test" else self.val[seed]
            self._cache[key] = se.score_all(self.ends(method, opt, seed)[split], vids, self.level)
        return self._cache[key]

    def val_tw(self, method: str, opt: str, seed: int) -> float:
        return float(self.scores(method, opt, seed, "val")["tw_iou"].mean())

    def mean_val_tw(self, method: str, opts: list[str]) -> float:
        """The validation TW-IoU over seeds, with option opts[s] for seed s."""
        return np.mean([self.val_tw(method, o, s) for s, o in zip(self.seeds, opts, strict=True)])

    def choose(self, method: str, options: list[str], seed: int) -> str:
        """The option with the best validation TW-IoU (ties: the first, i.e. the smaller K)."""
        vals = [self.val_tw(method, o, seed) for o in options]
        return options[int(np.argmax(vals))]

    def test_matrix(self, method: str, opts: list[str]) -> dict[str, np.ndarray]:
        """{metric: (S, V)} test scores with option opts[s] for seed s."""
        per = [self.scores(method, o, s, "test") for s, o in zip(self.seeds, opts, strict=True)]
        return {m: np.stack([p[m] for p in per]) for m in se.METRICS}


def protocol_rows(cfg: SherlockStageConfig, cr: CorpusResults) -> tuple[dict, dict, dict]:
    """({protocol: {method: option per seed}}, {protocol: best unsupervised row}, chosen K per method
    under protocol (b)). Every method is run under every protocol: (a) K = 4, (b) K chosen on the
    validation videos from `ks`, (c) K = the video's number of commentary sentences."""
    fixed = [f"k{k}" for k in cfg.setup.ks]
    S = len(cr.seeds)
    rows: dict[str, dict[str, list[str]]] = {"k4": {}, "val": {}, SENTENCES: {}}
    cutters = [*UNSUPERVISED, *cfg.methods]  # methods that cut at any K
    if "gru_change_point" in cfg.gru_baselines:
        cutters.append("gru_change_point")
    for m in cutters:
        rows["k4"][m] = ["k4"] * S
        rows["val"][m] = [cr.choose(m, fixed, s) for s in cr.seeds]
        rows[SENTENCES][m] = [SENTENCES] * S
    for m in cfg.gru_baselines:
        if m != "gru_change_point":  # decodes its own number of segments
            for p in rows:
                rows[p][m] = ["own"] * S
    for m in REPORTED_ONLY:  # the same ends under every protocol
        if m in cr.preds:
            for p in rows:
                rows[p][m] = [SENTENCES] * S
    best = {p: _best_unsupervised(cr, rows, p) for p in rows}
    chosen = {m: [int(re.sub(r"\D", "", o)) for o in rows["val"][m]] for m in cutters}
    return rows, best, chosen


def _best_unsupervised(cr: CorpusResults, rows: dict, p: str) -> dict[str, Any]:
    """Protocol p's best unsupervised method on validation TW-IoU: {method, opts, label}."""
    cands = [(m, rows[p][m]) for m in UNSUPERVISED]
    if p != SENTENCES:  # uniform at the sentences' K is a candidate of the other protocols too
        cands.append(("uniform", rows[SENTENCES]["uniform"]))
    val_of = [cr.mean_val_tw(m, opts) for m, opts in cands]
    k = int(np.argmax(val_of))
    return {
        "method": cands[k][0],
        "opts": cands[k][1],
        "label": f"{cands[k][0]} ({SENTENCES if k == len(UNSUPERVISED) else p})",
    }


def _protocol_metrics(
    cfg: SherlockStageConfig, cr: CorpusResults, corpus: str, p: str, mats: dict, best: dict, out: dict
) -> None:
    """Protocol p's panel of every metric into `out` (<metric><suffix>.<corpus>) with the paired
    comparisons (<metric><suffix>_diff.<corpus>)."""
    for metric in se.METRICS:
        scores = {m: mats[m][metric] for m in mats}
        table, boots, names = se.panel(scores, cfg.setup.bootstrap, cfg.setup.bootstrap_seed)
        for m, entry in table.items():
            entry.update(n_seeds=len(cr.seeds), k_protocol=p)
            if m == BEST_UNSUPERVISED:
                entry["method"] = best["label"]
        out.setdefault(f"{metric}{SUFFIX[p]}", {})[corpus] = table
        diffs = {}
        for a, b in cfg.comparisons:
            if a in scores and b in scores:
                diffs[f"{a}_vs_{b}"] = se.paired_difference(boots, names, scores, a, b)
        out.setdefault(f"{metric}{SUFFIX[p]}_diff", {})[corpus] = diffs


def _per_video_rows(cr: CorpusResults, corpus: str, p: str, mats: dict) -> list[dict]:
    """One row per (method, seed, test video) of protocol p: every metric, rounded."""
    return [
        dict(
            corpus=corpus,
            method=m,
            protocol=p,
            seed=s,
            episode_index=v.episode_index,
            **{k: round(float(mat[k][s, vi]), 6) for k in se.METRICS},
        )
        for m, mat in mats.items()
        for s in cr.seeds
        for vi, v in enumerate(cr.test)
    ]


def _corpus_gate(cfg: SherlockStageConfig, cr: CorpusResults, rows: dict) -> dict[str, Any]:
    """The data gate (segmentation_eval.gate) with the supervised reference: of the supervised GRUs
    (protocol b), the one with the better validation TW-IoU."""
    sup_val = {m: cr.mean_val_tw(m, rows["val"][m]) for m in cfg.gru_baselines}
    sup = max(sup_val, key=sup_val.get)
    true_k = ["true"] * len(cr.seeds)
    return {
        **se.gate(
            cr.test_matrix("change_point", true_k)["tw_iou"],
            cr.test_matrix("uniform", true_k)["tw_iou"],
            cr.test_matrix(sup, rows["val"][sup])["tw_iou"],
            cr.test_matrix("uniform", rows["val"]["uniform"])["tw_iou"],
        ),
        "supervised_method": sup,
    }


def _boundary_spread(cr: CorpusResults, rows: dict) -> dict[str, float]:
    """The truth's and each method's (protocol b, mean over seeds) boundary spread on the test videos."""
    lengths = [v.length for v in cr.test]
    spread = {"truth": round(se.boundary_spread([v.gt_ends[cr.level] for v in cr.test], lengths), 4)}
    for m, opts in rows["val"].items():
        vals = [
            se.boundary_spread(cr.ends(m, o, s)["test"], lengths) for s, o in zip(cr.seeds, opts, strict=True)
        ]
        spread[m] = round(float(np.mean(vals)), 4)
    return spread


def _readout_alpha(cfg: SherlockStageConfig, corpus: str, results: list[dict]) -> dict[str, float]:
    """Each SHERLock method's readout alpha (models/sherlock/model.py) on the test videos, mean over seeds."""
    alpha = {}
    for m in cfg.methods:
        vals = [
            r["info"]["alpha_test"]
            for r in results
            if r["corpus"] == corpus and r["kind"] == "sherlock" and r["name"] == m
        ]
        alpha[m] = round(float(np.mean(vals)), 4)
    return alpha


def summarise(cfg: SherlockStageConfig, corpus: str, results: list[dict]) -> tuple[dict, list[dict]]:
    """The corpus's metrics (the stage's metrics.json entries) and per-video rows."""
    cr = CorpusResults(cfg.setup, corpus, results)
    rows, best, chosen = protocol_rows(cfg, cr)
    out: dict[str, Any] = {}
    per_video: list[dict] = []
    for p, methods in rows.items():
        mats = {m: cr.test_matrix(m, opts) for m, opts in methods.items()}
        mats[BEST_UNSUPERVISED] = cr.test_matrix(best[p]["method"], best[p]["opts"])
        _protocol_metrics(cfg, cr, corpus, p, mats, best[p], out)
        per_video += _per_video_rows(cr, corpus, p, mats)
    if cfg.gru_baselines:
        out["corpus_gate"] = {corpus: _corpus_gate(cfg, cr, rows)}
    out["boundary_spread"] = {corpus: _boundary_spread(cr, rows)}
    out["readout_alpha"] = {corpus: _readout_alpha(cfg, corpus, results)}
    out["chosen_k"] = {corpus: chosen}
    out["best_unsupervised"] = {corpus: {p: b["label"] for p, b in best.items()}}
    return out, per_video


def stage_metrics(cfg: SherlockStageConfig, results: list[dict]) -> tuple[dict[str, Any], list[dict]]:
    """Stage sherlock's metrics.json (every corpus's entries, then `claim_corpora`: the corpora whose
    data gate holds) and its per-video rows."""
    metrics: dict[str, Any] = {}
    per_video: list[dict] = []
    for corpus in cfg.setup.corpora:
        part, rows = summarise(cfg, corpus, results)
        for key, by_corpus in part.items():
            metrics.setdefault(key, {}).update(by_corpus)
        per_video += rows
    gates = metrics.get("corpus_gate", {})
    metrics["claim_corpora"] = [c for c in cfg.setup.corpora if gates.get(c, {}).get("holds", False)]
    return metrics, per_video


def full_model_scores(per_video: Path, corpus: str, seeds: int, episodes: list[int]) -> dict[str, np.ndarray]:
    """{metric: (S, V)} of the full model under protocol (c) from the sherlock stage's per-video
    scores, in the order of `episodes`; a clear error when a seed or a video is missing."""
    import pandas as pd

    if not per_video.is_file():
        raise ConfigError(f"{per_video}: missing; run the sherlock stage first (dvc repro sherlock)")
    df = pd.read_csv(per_video)
    df = df[(df["corpus"] == corpus) & (df["method"] == FULL_MODEL) & (df["protocol"] == SENTENCES)]
    out = {m: np.zeros((seeds, len(episodes))) for m in se.METRICS}
    for s in range(seeds):
        rows = df[df["seed"] == s].set_index("episode_index")
        missing = sorted(set(episodes) - set(rows.index))
        if missing:
            raise ConfigError(
                f"{per_video}: {FULL_MODEL} ({SENTENCES}) seed {s} has no scores for test episodes "
                f"{missing[:5]}; the sherlock stage needs at least as many seeds as the ablations"
            )
        for m in se.METRICS:
            out[m][s] = rows.loc[episodes, m].to_numpy()
    return out


def ablation_metrics(
    setup: SherlockSetup, corpus: str, seeds: int, results: list[dict], full_model: Path
) -> tuple[dict[str, Any], list[dict]]:
    """Stage sherlock_ablations' metrics.json and per-video rows: each ablation's runs (`results`, in
    job order) at protocol (c) on `corpus`'s test videos, paired with the full model's scores of the
    same seeds (the sherlock stage's per-video file `full_model`)."""
    ccfg = setup.corpora[corpus]
    _, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
    test = split_videos(videos, 0)[2]
    scores = {FULL_MODEL: full_model_scores(full_model, corpus, seeds, [v.episode_index for v in test])}
    for name in dict.fromkeys(r["name"] for r in results):
        per_seed = [next(r for r in results if r["name"] == name and r["seed"] == s) for s in range(seeds)]
        mats = [se.score_all(r["preds"][name][SENTENCES]["test"], test, ccfg.level) for r in per_seed]
        scores[name] = {m: np.stack([x[m] for x in mats]) for m in se.METRICS}
    metrics: dict[str, Any] = {}
    for metric in se.METRICS:
        by_method = {k: v[metric] for k, v in scores.items()}
        table, boots, names = se.panel(by_method, setup.bootstrap, setup.bootstrap_seed)
        for entry in table.values():
            entry.update(n_seeds=seeds, k_protocol=SENTENCES)
        metrics.setdefault(metric, {})[corpus] = table
        metrics.setdefault(f"{metric}_diff", {})[corpus] = {
            f"{n}_vs_{FULL_MODEL}": se.paired_difference(boots, names, by_method, n, FULL_MODEL)
            for n in names
            if n != FULL_MODEL
        }
    rows = [
        dict(
            method=n,
            seed=s,
            episode_index=v.episode_index,
            **{m: round(float(sc[m][s, i]), 6) for m in se.METRICS},
        )
        for n, sc in scores.items()
        for s in range(seeds)
        for i, v in enumerate(test)
    ]
    return metrics, rows
