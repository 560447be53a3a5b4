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
from typing import Annotated, Any, Literal

import pydantic

from pipelines.config import ConfigSection, Outputs, StageConfig, as_outputs, project_root
from pipelines.ingest.sharded import ingest_sharded, ingester

log = logging.getLogger(__name__)


class YouCook2Input(ConfigSection):
    """A YouCook2-format corpus: the annotation file and the folder of videos."""

    format: Literal["youcook2"]
    annotations: str
    video_dir: str
    generated: str | bool = False  # a description for the dataset card when it is not human video


class Ssv2Input(ConfigSection):
    """Something-Something-v2 clips: the labels file and the folder of videos."""

    format: Literal["ssv2"]
    labels: str
    video_dir: str


class Config(StageConfig):
    """conf/human_corpus.yaml."""

    input: Annotated[YouCook2Input | Ssv2Input, pydantic.Field(discriminator="format")]
    n_frames: int | None
    fps: int | float | None
    dataset_fps: int
    image_size: tuple[int, int]
    subset: str | None
    skip_bad: bool
    vcodec: str
    shards: int
    workers: int


def _path(value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else project_root() / p


def ingest_arguments(cfg: Config) -> dict[str, Any]:
    """The keyword arguments of the configured format's ingester (all but `output`)."""
    src = cfg.input
    common = dict(image_size=tuple(cfg.image_size), skip_bad=cfg.skip_bad, vcodec=cfg.vcodec)
    if isinstance(src, YouCook2Input):
        return dict(
            annotations=str(_path(src.annotations)),
            video_dir=str(_path(src.video_dir)),
            n_frames=None if cfg.fps else cfg.n_frames,
            fps=cfg.fps,
            subset=cfg.subset,
            dataset_fps=cfg.dataset_fps,
            generated=src.generated,
            **common,
        )
    return dict(
        labels=str(_path(src.labels)),
        video_dir=str(_path(src.video_dir)),
        fps=int(cfg.fps or 12),
        **common,
    )


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    output = as_outputs(outputs).main
    fmt, kwargs = cfg.input.format, ingest_arguments(cfg)
    if cfg.shards > 1:  # N workers write N LeRobot datasets, merged with LeRobot's aggregation (same result)
        summary = ingest_sharded(fmt, kwargs, output, cfg.shards, cfg.workers)
    else:
        summary = ingester(fmt)(output=output, **kwargs)
    log.info("human_corpus: %s", {k: v for k, v in summary.items() if k != "skipped"})
    return summary
