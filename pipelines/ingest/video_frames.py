"""Streaming video decoding with resampling and resizing (any container FFmpeg decodes).

`resampled_frames` yields (source_time_s, frame) pairs one at a time: memory holds one decoded
frame and one candidate, never the whole video, so an hour-long video costs what a clip costs.
Target times are either a fixed fps grid or a fixed number of frames spread over the duration;
each target takes the latest decoded frame at or before it (nearest earlier).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pipelines.ingest.common import IngestError

VIDEO_EXTENSIONS = (".mp4", ".webm", ".mkv", ".avi", ".mov", ".m4v")
# A frame stamped up to this much after a target time still counts as "at" it: WebM/Matroska store
# millisecond timestamps, so frame 2 of a 12 fps clip is stamped 0.167 s for a true 0.1667 s.
TIMESTAMP_EPS_S = 0.002


def probe_duration(path: Path) -> float:
    """Duration in seconds from the container (IngestError for empty, unreadable or undecodable files)."""
    import av

    if not path.exists():
        raise IngestError(f"{path}: video file is missing")
    if path.stat().st_size == 0:
        raise IngestError(f"{path}: video file is empty (0 bytes)")
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise IngestError(f"{path}: no video stream")
            s = c.streams.video[0]
            if s.duration is not None:
                return float(s.duration * s.time_base)
            if c.duration is not None:
                return c.duration / 1e6
    except av.error.FFmpegError as e:
        raise IngestError(f"{path}: cannot open video (corrupt or unsupported container/codec): {e}") from e
    raise IngestError(f"{path}: container reports no duration")


def target_times(duration: float, fps: float | None = None, n_frames: int | None = None) -> np.ndarray:
    """Sample times: every 1/fps s from 0, or n_frames evenly spaced bin centres over the duration."""
    if (fps is None) == (n_frames is None):
        raise ValueError("give exactly one of fps and n_frames")
    if n_frames is not None:
        return (np.arange(n_frames) + 0.5) * duration / n_frames
    return np.arange(int(np.floor(duration * fps + 1e-6))) / fps


def _resize(img: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    if size is None or img.shape[:2] == tuple(size):
        return img
    import cv2

    h, w = size
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def resampled_frames(
    path: Path, times: np.ndarray, size: tuple[int, int] | None = None, slack_s: float = 0.5
) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (target time, RGB uint8 frame resized to `size`) for every target time, in order.

    Raises IngestError naming the file when decoding fails or the stream ends more than
    `slack_s` before the last target (a truncated video).
    """
    for t, _, img in timed_frames(path, times, size, slack_s):
        yield t, img


def timed_frames(
    path: Path, times: np.ndarray, size: tuple[int, int] | None = None, slack_s: float = 0.5
) -> Iterator[tuple[float, float, np.ndarray]]:
    """As `resampled_frames`, with the presentation time of the decoded frame used for each target:
    (target time, source frame time, frame)."""
    import av

    k, last_t, last_img = 0, None, None
    try:
        with av.open(str(path)) as c:
            stream = c.streams.video[0]
            stream.thread_type = "AUTO"
            for frame in c.decode(stream):
                if frame.pts is None:
                    continue
                t = float(frame.pts * stream.time_base)
                while k < len(times) and times[k] < t - TIMESTAMP_EPS_S and last_img is not None:
                    yield float(times[k]), last_t, last_img
                    k += 1
                if k >= len(times):
                    return
                last_t, last_img = t, _resize(frame.to_ndarray(format="rgb24"), size)
    except av.error.FFmpegError as e:
        raise IngestError(
            f"{path}: video decoding failed at frame {k} (corrupt or unsupported codec?): {e}"
        ) from e
    if last_img is None:
        raise IngestError(f"{path}: no decodable video frames")
    if k < len(times) and times[-1] - last_t > slack_s:
        raise IngestError(
            f"{path}: truncated video: frames end at {last_t:.2f} s, expected up to {times[-1]:.2f} s"
        )
    while k < len(times):  # the last frame covers the final fraction of a frame interval
        yield float(times[k]), last_t, last_img
        k += 1


def index_videos(video_dir: Path) -> dict[str, Path]:
    """video id (file stem) -> path, for every video file under `video_dir` (recursively)."""
    if not video_dir.is_dir():
        raise FileNotFoundError(f"{video_dir}: no such video folder")
    found: dict[str, Path] = {}
    for p in sorted(video_dir.rglob("*")):
        if p.suffix.lower() in VIDEO_EXTENSIONS and p.is_file():
            found.setdefault(p.stem, p)
    return found


def safe_id(video_id: str, where: str) -> str:
    """The id itself, or IngestError when it could escape the video folder."""
    if not video_id or "/" in video_id or "\\" in video_id or ".." in video_id or video_id.startswith("."):
        raise IngestError(
            f"{where}: video id {video_id!r} is not a plain name (path separators and '..' are rejected)"
        )
    return video_id
