"""`efm ingest ssv2 LABELS_JSON VIDEO_DIR OUTPUT_DIR`: Something-Something-v2 clips into LeRobot.

LABELS_JSON is `something-something-v2-{train,validation}.json`: a list of
`{"id": "78687", "label": "holding potato next to vicks vaporub bottle", "template":
"Holding [something] next to [something]", "placeholders": [...]}`; VIDEO_DIR holds `<id>.webm`.
Each clip is an episode whose every frame carries the label as its caption (`task`); the
template and placeholders go into the episode metadata and a one-row segment table (level 0).
Frames are resampled to `fps` (SSv2 is 12 fps) and resized.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipelines.config import portable_path
from pipelines.data.fidelity import SOURCE_DRIFT_KEY
from pipelines.data.lerobot_writer import vector_feature, video_feature
from pipelines.data.provenance import relative_to_root, source
from pipelines.ingest.common import Episode, IngestError, Shard, write_episodes
from pipelines.ingest.video_frames import (
    index_videos,
    probe_duration,
    safe_id,
    target_times,
    timed_frames,
)
from pipelines.ingest.youcook2 import load_json


def _check_record(
    entry: Any, j: int, labels_path: Path, videos: dict[str, Path], video_dir: Path, fps: int
) -> tuple[str, str, str, Path, float, np.ndarray]:
    """One label record, checked: (where, video id, label, clip file, duration, sample times);
    IngestError naming the file and record otherwise."""
    where = f"{portable_path(labels_path)}: record {j}"
    if not isinstance(entry, dict) or "id" not in entry:
        raise IngestError(f"{where}: needs an 'id'")
    vid = safe_id(str(entry["id"]), where)
    where = f"{portable_path(labels_path)}: record {j} (id {vid})"
    label = entry.get("label")
    if not isinstance(label, str) or not label.strip():
        raise IngestError(f"{where}: label missing for this clip")
    if vid not in videos:
        raise IngestError(f"{where}: no video file {vid}.webm under {video_dir}")
    path = videos[vid]
    duration = probe_duration(path)
    times = target_times(duration, fps=fps)
    if len(times) == 0:
        raise IngestError(f"{where}: clip of {duration:.3f} s gives no frames at {fps} fps")
    return where, vid, label, path, duration, times


def _frame_stream(path: Path, times: np.ndarray, size: tuple[int, int], label: str):
    """The clip's frames at `times` as the writer's per-frame dicts (each captioned with the label)."""
    for t, pts, img in timed_frames(path, times, size):
        yield {
            "observation.images.frame": img,
            "source_time": np.array([t], np.float32),
            "task": label,
            SOURCE_DRIFT_KEY: abs(pts - t),
        }


def _clip_episode(entry: dict, j: int, checked: tuple, video_dir: Path, size: tuple[int, int]) -> Episode:
    where, vid, label, path, duration, times = checked
    seg = [
        {
            "level": 0,
            "level_name": "clip",
            "start_s": 0.0,
            "end_s": float(duration),
            "start_frame": 0,
            "end_frame": len(times),
            "sentence": label,
        }
    ]
    meta = {
        "video_id": vid,
        "template": str(entry.get("template", "")),
        "placeholders": [str(p) for p in entry.get("placeholders", [])],
        "duration_s": duration,
    }
    prov = source(
        relative_to_root(path, video_dir),
        f"record {j} (id {vid})",
        0.0,
        float(duration),
        "s",
        len(times),
    )
    stream = _frame_stream(path, times, size, label)
    return Episode(f"{where} ({path.name})", None, None, meta, seg, stream=stream, provenance=prov)


def ingest_ssv2(
    labels: str | Path,
    video_dir: str | Path,
    output: str | Path,
    fps: int = 12,
    image_size: tuple[int, int] = (96, 96),
    skip_bad: bool = False,
    vcodec: str = "h264",
    shard: Shard | None = None,
) -> dict[str, Any]:
    """Convert SSv2-format clips; returns the write summary (bad input raises IngestError).
    `shard` keeps only that contiguous block of the label records (record numbers stay global)."""
    labels_path, video_dir = Path(labels), Path(video_dir)
    entries = load_json(labels_path)
    if not isinstance(entries, list):
        raise IngestError(f"{labels_path}: expected a list of {{id, label, template, placeholders}} records")
    videos = index_videos(video_dir)
    n_all = len(entries)
    first = shard.bounds(n_all)[0] if shard is not None else 0
    chosen = shard.select(entries) if shard is not None else entries
    h, w = image_size
    feats = {"observation.images.frame": video_feature(h, w), "source_time": vector_feature(1, ["seconds"])}

    def episodes():
        for j, entry in enumerate(chosen, start=first):
            try:
                checked = _check_record(entry, j, labels_path, videos, video_dir, fps)
            except IngestError as e:
                yield e
                continue
            yield _clip_episode(entry, j, checked, video_dir, (h, w))

    card = {
        "source": f"Something-Something-v2-format labels {labels_path.name} with clips from {portable_path(video_dir)}",
        "format": "ssv2",
        "generated": False,
        "sampling": {"fps": fps, "image_size": [h, w]},
    }
    if shard is not None:
        card["shard"] = shard.card(n_all)
    return write_episodes(
        episodes(), output, fps, feats, card, skip_bad=skip_bad, vcodec=vcodec, total=len(chosen)
    )
