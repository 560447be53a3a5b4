"""DVC stage `sherlock`: SHERLock and its baselines under three K protocols, with the data gate.

Needs: datasets human_corpus and chess_openings with their embeddings; conf/sherlock.yaml and
conf/shared.yaml sherlock_setup (corpora, seeds, SHERLock's training, the bootstrap). Writes
reports/sherlock/: metrics.json (DVC metrics, below), per_video.csv (every method, protocol, seed and
test video), runs.json (epochs and stopping of each trained run; its seconds go to reports/timings), timelines_<corpus>.png,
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
  readout_alpha.<corpus>      SHERLock's decoded share of the frames' variation (models/sherlock/model.py)
The jobs: pipelines/evaluation/segmentation_jobs.py; their scoring: pipelines/evaluation/sherlock_scoring.py
(metrics and protocols: segmentation_eval.py). Nothing is chosen on the test split.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

from models.core.atomic_io import write_atomic
from models.core.train_curves import write_summary
from pipelines.config import Outputs, as_outputs
from pipelines.evaluation import segmentation_jobs as sj
from pipelines.evaluation.sherlock_scoring import stage_metrics
from pipelines.job_pool import n_workers
from pipelines.report.sherlock_figures import stage_figures

log = logging.getLogger(__name__)


class Config(sj.SherlockStageConfig):
    """conf/sherlock.yaml, with conf/shared.yaml sherlock_setup as `setup`."""


def _per_video_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Every job, then the metrics, per-video scores, run summaries and figures."""
    outputs = as_outputs(outputs)
    t_start = time.time()
    out = Path(outputs.main)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a run this configuration no longer has
    jobs = sj.stage_jobs(cfg)
    workers = min(n_workers(cfg.workers), len(jobs))
    log.info("%s: %d jobs over %d worker(s)", "sherlock jobs", len(jobs), workers)
    args = [(cfg, j, outputs.checkpoints, curves_root) for j in jobs]
    results = sj.map_jobs(sj.run_stage_job, args, workers, "sherlock jobs", "job")
    metrics, per_video = stage_metrics(cfg, results)
    runs = sj.run_rows(results, ("corpus", "name", "seed", "info"))
    stage_figures(cfg.setup, cfg.methods, results, outputs.checkpoints, out)
    write_summary(curves_root)
    write_atomic(out / "per_video.csv", _per_video_csv(per_video))
    write_atomic(out / "runs.json", json.dumps(runs, indent=1))
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    timings = {
        "job_seconds": {
            c: round(sum(r["seconds"] for r in results if r["corpus"] == c), 1) for c in cfg.setup.corpora
        },
        "run_seconds": {f"{r['corpus']}/{r['name']}/{r['seed']}": r["seconds"] for r in results},
        "seconds": round(time.time() - t_start, 1),
        "workers": workers,
    }
    log.info(
        "sherlock: gate %s; tw_iou diffs %s (%s)",
        metrics.get("corpus_gate"),
        metrics.get("tw_iou_diff"),
        timings,
    )
    return {**metrics, "timings": timings}
