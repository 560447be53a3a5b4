"""DVC stage `sherlock_ablations`: Table 5.2's ablations of SHERLock with comment, paired with the full model.

Needs: the sherlock stage's reports/sherlock/per_video.csv (the full model's per-video scores of the
same seeds), the dataset and embeddings of conf/sherlock_ablations.yaml's corpus, conf/shared.yaml
sherlock_setup (the training settings, as stage sherlock's). Writes reports/sherlock_ablations/: metrics.json
  <metric>.<corpus>.<ablation>   {mean, std, ci95_low, ci95_high, n_seeds} x100 at K = the video's
                                 commentary sentences (protocol c, the headline)
  <metric>_diff.<corpus>.<ablation>_vs_sherlock_with_comment   paired difference (bootstrap over
                                 seeds, then test videos)
per_video.csv, runs.json, curves/ and checkpoints/sherlock_ablations/.
    efm stage sherlock_ablations
The runs: pipelines/evaluation/segmentation_jobs.py; their scoring: pipelines/evaluation/sherlock_scoring.py.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pydantic

from models.core.atomic_io import write_atomic
from models.core.train_curves import write_summary
from pipelines.config import ConfigError, Outputs, StageConfig, as_outputs, stage_output
from pipelines.evaluation import segmentation_jobs as sj
from pipelines.evaluation.segmentation_methods import ABLATIONS, FULL_MODEL, check_names
from pipelines.evaluation.sherlock_scoring import ablation_metrics
from pipelines.job_pool import n_workers
from pipelines.shared_config import SherlockSetup

log = logging.getLogger(__name__)


class Config(StageConfig):
    """conf/sherlock_ablations.yaml, with conf/shared.yaml sherlock_setup as `setup`."""

    SHARED = {"setup": "sherlock_setup"}
    corpus: str
    seeds: int
    ablations: list[str]
    frame_ablation: list[int]
    workers: int
    setup: SherlockSetup

    @pydantic.field_validator("ablations")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        return check_names(v, ABLATIONS, "ablations")


def _check(cfg: Config) -> None:
    if cfg.corpus not in cfg.setup.corpora:
        raise ConfigError(
            f"conf/sherlock_ablations.yaml: corpus {cfg.corpus!r} is not in conf/shared.yaml "
            f"sherlock_setup.corpora ({list(cfg.setup.corpora)})"
        )
    if cfg.seeds > cfg.setup.seeds:
        raise ConfigError(
            f"conf/sherlock_ablations.yaml: seeds {cfg.seeds} needs the sherlock stage to train {FULL_MODEL} "
            f"for at least as many seeds (sherlock_setup.seeds is {cfg.setup.seeds})"
        )


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Every ablation run, then the metrics paired with the full model, per-video scores and run summaries."""
    _check(cfg)
    outputs = as_outputs(outputs)
    t_start = time.time()
    out = Path(outputs.main)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)
    jobs = sj.ablation_jobs(cfg.ablations, cfg.frame_ablation, cfg.seeds)
    workers = min(n_workers(cfg.workers), len(jobs))
    args = [(cfg.setup, cfg.corpus, j, outputs.checkpoints, curves_root) for j in jobs]
    log.info("sherlock_ablations: %d jobs over %d worker(s)", len(jobs), workers)
    results = sj.map_jobs(sj.run_ablation_job, args, workers, "ablation runs", "run")
    metrics, rows = ablation_metrics(
        cfg.setup, cfg.corpus, cfg.seeds, results, stage_output("sherlock") / "per_video.csv"
    )
    runs = sj.run_rows(results, ("name", "seed", "info"))
    write_summary(curves_root)
    write_atomic(out / "per_video.csv", pd.DataFrame(rows).to_csv(index=False, lineterminator="\n"))
    write_atomic(out / "runs.json", json.dumps(runs, indent=1))
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    timings = {
        "run_seconds": {f"{r['name']}/{r['seed']}": r["seconds"] for r in results},
        "seconds": round(time.time() - t_start, 1),
    }
    log.info("sherlock_ablations: tw_iou diffs %s (%s)", metrics["tw_iou_diff"][cfg.corpus], timings)
    return {**metrics, "timings": timings}
