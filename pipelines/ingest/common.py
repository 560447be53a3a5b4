"""What every ingester shares: output safety, bad-episode policy, and the write loop."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pipelines.config import EfmError
from pipelines.data.heap_zeroing import zeroed_allocations
from pipelines.data.lerobot_writer import EpisodeError, EpisodeWriter
from pipelines.data.shards import Shard  # noqa: F401 (the ingesters' shard argument)

log = logging.getLogger(__name__)


class IngestError(EfmError, ValueError):
    """Bad input: the message names the file, the key/topic and the record."""


class NoEpisodes(IngestError):
    """Nothing to write: no records (e.g. an empty shard), or every one skipped as bad."""


@dataclass
class Episode:
    """One episode read from a source, before writing: arrays of shape (T, ...) per feature."""

    record: str  # e.g. "kitchen.hdf5: episode 3 (rows 560-839)"
    frames: dict[str, np.ndarray] | None  # None when `stream` carries the frames
    task: str | list[str] | None
    metadata: dict[str, Any] = field(default_factory=dict)
    segments: list[dict[str, Any]] = field(default_factory=list)
    stream: Iterator[dict[str, Any]] | None = None  # per-frame dicts (features + "task"), for long videos
    provenance: dict[str, Any] | None = None  # where it came from: pipelines.data.provenance.source(...)


def check_output_dir(output: Path) -> None:
    """Refuse to replace a non-empty folder that is not a LeRobot dataset."""
    if output.exists() and any(output.iterdir()) and not (output / "meta" / "info.json").exists():
        raise IngestError(
            f"{output}: exists, is not empty and is not a LeRobot dataset; refusing to replace it"
        )


def write_episodes(
    episodes: Iterable[Episode | IngestError],
    output: str | Path,
    fps: int,
    features: dict[str, dict],
    card: dict[str, Any],
    skip_bad: bool = False,
    robot_type: str | None = None,
    vcodec: str = "h264",
    total: int | None = None,
) -> dict[str, Any]:
    """Write `episodes` into a new dataset at `output` (atomically); returns a summary.

    Readers yield an IngestError in place of an episode they could not read, so that reading
    can go on. A bad episode (unreadable, or failing validation) aborts the
    whole conversion, leaving nothing at `output`, unless `skip_bad`: then it is reported and
    dropped. The summary lists skipped records.
    """
    output = Path(output)
    check_output_dir(output)
    skipped: list[str] = []
    frames = 0
    with (
        zeroed_allocations(),  # video bytes that depend on the frames alone
        EpisodeWriter(output, fps, features, robot_type=robot_type, vcodec=vcodec, card=card) as writer,
    ):
        bar = tqdm(total=total, desc=f"ingest {output.name}", unit="ep")
        for ep in episodes:
            try:
                if isinstance(ep, Exception):
                    raise ep
                if ep.stream is not None:
                    writer.add_episode_stream(
                        ep.stream, ep.record, ep.metadata, ep.segments, provenance=ep.provenance
                    )
                else:
                    writer.add_episode(
                        ep.frames, ep.task, ep.record, ep.metadata, ep.segments, provenance=ep.provenance
                    )
                frames += writer.episodes[-1]["length"]
            except (EpisodeError, IngestError) as e:
                if not skip_bad:
                    raise
                skipped.append(str(e))
                log.warning("skipped bad episode: %s", e)
            bar.update(1)
            bar.set_postfix(frames=frames)
        bar.close()
        if not writer.episodes:
            raise NoEpisodes(f"{output}: no episodes to write (skipped {len(skipped)})")
        summary = {"episodes": len(writer.episodes), "frames": frames, "skipped": skipped}
        writer.card["ingest"] = summary
    return summary
