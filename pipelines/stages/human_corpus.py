"""DVC stage `human_corpus`: the human video + commentary corpus into a LeRobot dataset.

Needs: conf/human_corpus.yaml (`input` says what to ingest). Writes: datasets/human_corpus.
    efm stage human_corpus
By default the input is the procedural tutorial corpus written by stage `procedural_corpus`
(YouCook2 format), so the main job exercises the real YouCook2 ingestion path. To run the
pipeline on real data, point `input` at YouCook2 or Something-Something-v2 files on disk.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from pipelines.config import ConfigError, Outputs, as_outputs, project_root
from pipelines.ingest.sharded import ingest_sharded, ingester

log = logging.getLogger(__name__)


def _path(value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else project_root() / p


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    output = outputs.main
    src = cfg["input"]
    fmt = src.get("format")
    size = tuple(cfg["image_size"])
    common = dict(image_size=size, skip_bad=cfg["skip_bad"], vcodec=cfg["vcodec"])
    if fmt == "youcook2":
        kwargs = dict(
            annotations=str(_path(src["annotations"])),
            video_dir=str(_path(src["video_dir"])),
            n_frames=None if cfg["fps"] else cfg["n_frames"],
            fps=cfg["fps"],
            subset=cfg["subset"],
            dataset_fps=cfg["dataset_fps"],
            generated=src.get("generated", False),
            **common,
        )
    elif fmt == "ssv2":
        kwargs = dict(
            labels=str(_path(src["labels"])),
            video_dir=str(_path(src["video_dir"])),
            fps=int(cfg["fps"] or 12),
            **common,
        )
    else:
        raise ConfigError(f"conf/human_corpus.yaml: input.format must be youcook2 or ssv2, not {fmt!r}")
    shards = int(cfg.get("shards") or 1)
    if shards > 1:  # N workers write N LeRobot datasets, merged with LeRobot's aggregation (same result)
        summary = ingest_sharded(fmt, kwargs, output, shards, cfg.get("workers", 0))
    else:
        summary = ingester(fmt)(output=output, **kwargs)
    log.info("human_corpus: %s", {k: v for k, v in summary.items() if k != "skipped"})
    return summary
