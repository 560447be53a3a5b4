"""`efm ingest youcook2 ANNOTATIONS VIDEO_DIR OUTPUT_DIR`: YouCook2-format corpora into LeRobot.

ANNOTATIONS is YouCook2's `youcookii_annotations_trainval.json` (or a file in its format):
    {"database": {"<id>": {"duration": s, "subset": "training"|"validation", "recipe_type": ...,
                           "annotations": [{"segment": [start_s, end_s], "sentence": ...}, ...],
                           "low_level_annotations": [...]   # optional second, finer level}}}
VIDEO_DIR holds `<id>.<ext>` (mp4, webm, mkv, avi, mov), at any depth (YouCook2's raw_videos tree).

Each video becomes an episode: frames resampled to a fixed count (`--frames 200`, the paper's) or
a fixed fps (`--fps`), resized, decoded as a stream. Kept: `source_time` per frame (seconds in the
original video), per-frame language (`task`: the sentence of the annotation covering the frame,
else the recipe type), the segment table (`meta/efm/segments.parquet`: level 0 = `annotations`,
level 1 = `low_level_annotations`, with start/end seconds and frame indices), and the recipe type
as the episode's high-level label (metadata).

Overlapping segments (they occur in YouCook2) are kept as given in the table; for per-frame
language the segment that started last among those covering the frame wins.
"""

from __future__ import annotations

import json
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

LEVELS = (("annotations", "step"), ("low_level_annotations", "primitive"))
DURATION_SLACK_S = 0.5  # a segment may end this much after the stated duration (rounding in the files)


def load_json(path: Path) -> Any:
    """Parsed JSON, or IngestError naming the file, line and column."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such annotation file")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise IngestError(f"{path}: malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}") from e


def parse_segments(entry: dict, duration: float, where: str) -> list[dict[str, Any]]:
    """Validated segment rows of both levels (IngestError naming the record and segment)."""
    rows = []
    for level, (key, level_name) in enumerate(LEVELS):
        items = entry.get(key, [] if level else None)
        if items is None:
            raise IngestError(f"{where}: missing 'annotations'")
        if not isinstance(items, list):
            raise IngestError(f"{where}: '{key}' must be a list")
        for j, seg in enumerate(items):
            w = f"{where}: {key}[{j}]"
            try:
                start, end = (float(x) for x in seg["segment"])
                sentence = str(seg["sentence"])
            except (KeyError, TypeError, ValueError) as e:
                raise IngestError(f"{w}: needs 'segment': [start_s, end_s] and 'sentence' ({e})") from e
            if end <= start:
                raise IngestError(f"{w}: segment end {end} <= start {start}")
            if start < 0 or end > duration + DURATION_SLACK_S:
                raise IngestError(
                    f"{w}: segment [{start}, {end}] lies outside the video's duration {duration} s"
                )
            extra = {k: v for k, v in seg.items() if k not in ("segment", "sentence", "id")}
            rows.append(
                {
                    "level": level,
                    "level_name": level_name,
                    "start_s": start,
                    "end_s": min(end, duration),
                    "sentence": sentence,
                    **{k: str(v) for k, v in extra.items()},
                }
            )
    return rows


def frame_language(times: np.ndarray, rows: list[dict], default: str) -> list[str]:
    """Per-frame sentence: the level-0 segment covering t that started last, else `default`."""
    out = [default] * len(times)
    for seg in sorted((r for r in rows if r["level"] == 0), key=lambda r: r["start_s"]):
        cover = (times >= seg["start_s"]) & (times < seg["end_s"])
        for i in np.flatnonzero(cover):
            out[i] = seg["sentence"]
    return out


def add_frame_indices(rows: list[dict], times: np.ndarray) -> None:
    for r in rows:
        r["start_frame"] = int(np.searchsorted(times, r["start_s"], side="left"))
        r["end_frame"] = int(np.searchsorted(times, r["end_s"], side="left"))


def _check_entry(
    db: dict, vid: str, where: str, videos: dict[str, Path], video_dir: Path, fps, n_frames
) -> tuple[dict, float, list[dict], Path, np.ndarray, str, list[str]]:
    """One video's record, checked: (entry, duration, segment rows with frame indices, video file,
    sample times, recipe, per-frame language); IngestError naming the record otherwise."""
    entry = db[vid]
    safe_id(vid, where)
    if not isinstance(entry, dict):
        raise IngestError(f"{where}: expected an object")
    try:
        duration = float(entry["duration"])
    except (KeyError, TypeError, ValueError) as e:
        raise IngestError(f"{where}: needs a numeric 'duration'") from e
    rows = parse_segments(entry, duration, where)
    if vid not in videos:
        raise IngestError(f"{where}: no video file {vid}.<ext> under {video_dir}")
    path = videos[vid]
    probe_duration(path)
    times = target_times(duration, fps=fps, n_frames=None if fps else n_frames)
    if len(times) == 0:
        raise IngestError(f"{where}: duration {duration} s gives no frames")
    recipe = str(entry.get("recipe_type", "unknown"))
    language = frame_language(times, rows, recipe)
    add_frame_indices(rows, times)
    return entry, duration, rows, path, times, recipe, language


def _frame_stream(path: Path, times: np.ndarray, size: tuple[int, int], language: list[str]):
    """The video's frames at `times` as the writer's per-frame dicts (with each frame's sentence)."""
    for i, (t, pts, img) in enumerate(timed_frames(path, times, size)):
        yield {
            "observation.images.frame": img,
            "source_time": np.array([t], np.float32),
            "task": language[i],
            SOURCE_DRIFT_KEY: abs(pts - t),
        }


def _episodes(
    db: dict, ids: list[str], ann_path: Path, video_dir: Path, videos: dict[str, Path], fps, n_frames, size
):
    """An Episode per video id, or the IngestError of a bad record in its place."""
    for vid in ids:
        where = f"{portable_path(ann_path)}: database[{vid!r}]"
        try:
            entry, duration, rows, path, times, recipe, language = _check_entry(
                db, vid, where, videos, video_dir, fps, n_frames
            )
        except IngestError as e:
            yield e
            continue
        meta = {
            "video_id": vid,
            "video_file": path.name,
            "recipe_type": recipe,
            "subset": entry.get("subset"),
            "duration_s": duration,
        }
        prov = source(relative_to_root(path, video_dir), vid, 0.0, duration, "s", len(times))
        stream = _frame_stream(path, times, size, language)
        yield Episode(f"{where} ({path.name})", None, None, meta, rows, stream=stream, provenance=prov)


def ingest_youcook2(
    annotations: str | Path,
    video_dir: str | Path,
    output: str | Path,
    n_frames: int | None = 200,
    fps: float | None = None,
    image_size: tuple[int, int] = (128, 128),
    subset: str | None = None,
    dataset_fps: int = 10,
    skip_bad: bool = False,
    vcodec: str = "h264",
    generated: str | bool = False,
    shard: Shard | None = None,
) -> dict[str, Any]:
    """Convert a YouCook2-format corpus; returns the write summary (bad input raises IngestError).
    `generated` is recorded in the dataset card (a description when the corpus is not human video).
    `shard` keeps only that contiguous block of the (sorted) video ids."""
    ann_path, video_dir = Path(annotations), Path(video_dir)
    data = load_json(ann_path)
    db = data.get("database") if isinstance(data, dict) else None
    if not isinstance(db, dict):
        raise IngestError(f"{ann_path}: expected an object with a 'database' mapping of video ids")
    videos = index_videos(video_dir)
    ids = sorted(
        i for i, e in db.items() if subset is None or (isinstance(e, dict) and e.get("subset") == subset)
    )
    if not ids:
        raise IngestError(f"{ann_path}: no videos{f' in subset {subset!r}' if subset else ''}")
    n_all = len(ids)
    if shard is not None:
        ids = shard.select(ids)
    h, w = image_size
    feats = {"observation.images.frame": video_feature(h, w), "source_time": vector_feature(1, ["seconds"])}
    out_fps = int(round(fps)) if fps else int(dataset_fps)
    card = {
        "source": f"YouCook2-format annotations {ann_path.name} with videos from {portable_path(video_dir)}",
        "format": "youcook2",
        "generated": generated,
        "sampling": {"n_frames": None if fps else n_frames, "fps": fps, "image_size": [h, w]},
    }
    if shard is not None:
        card["shard"] = shard.card(n_all)
    episodes = _episodes(db, ids, ann_path, video_dir, videos, fps, n_frames, (h, w))
    return write_episodes(
        episodes, output, out_fps, feats, card, skip_bad=skip_bad, vcodec=vcodec, total=len(ids)
    )
