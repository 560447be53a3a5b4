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

from pipelines.config import ConfigError, project_root

log = logging.getLogger(__name__)


def _path(value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else project_root() / p


def run(cfg: dict[str, Any], output: str | Path) -> dict[str, Any]:
    src = cfg["input"]
    fmt = src.get("format")
    size = tuple(cfg["image_size"])
    if fmt == "youcook2":
        from pipelines.ingest.youcook2 import ingest_youcook2

        summary = ingest_youcook2(_path(src["annotations"]), _path(src["video_dir"]), output,
                                  n_frames=None if cfg["fps"] else cfg["n_frames"], fps=cfg["fps"], image_size=size,
                                  subset=cfg["subset"], dataset_fps=cfg["dataset_fps"], skip_bad=cfg["skip_bad"],
                                  vcodec=cfg["vcodec"], generated=src.get("generated", False))
    elif fmt == "ssv2":
        from pipelines.ingest.ssv2 import ingest_ssv2

        summary = ingest_ssv2(_path(src["labels"]), _path(src["video_dir"]), output, fps=int(cfg["fps"] or 12),
                              image_size=size, skip_bad=cfg["skip_bad"], vcodec=cfg["vcodec"])
    else:
        raise ConfigError(f"conf/human_corpus.yaml: input.format must be youcook2 or ssv2, not {fmt!r}")
    log.info("human_corpus: %s", {k: v for k, v in summary.items() if k != "skipped"})
    return summary
