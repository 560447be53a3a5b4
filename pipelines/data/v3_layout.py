"""Read a LeRobot v3.0 dataset's files directly (info, episodes, tasks, data, video frames).

Deliberately independent of `LeRobotDataset`, so that `efm inspect` can look at a dataset that
LeRobot itself refuses to load (which is what a validator is for).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipelines.config import EfmError


class LayoutError(EfmError, ValueError):
    """The folder is not a readable LeRobot v3.0 dataset; the message names the file."""


class V3Dataset:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        info_path = self.root / "meta" / "info.json"
        if not info_path.exists():
            raise LayoutError(f"{self.root}: not a LeRobot dataset (no meta/info.json)")
        try:
            self.info: dict[str, Any] = json.loads(info_path.read_text())
        except json.JSONDecodeError as e:
            raise LayoutError(
                f"{info_path}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"
            ) from e
        self.features: dict[str, dict] = self.info.get("features", {})
        self.fps = float(self.info.get("fps", 0))
        self._episodes: pd.DataFrame | None = None
        self._data: pd.DataFrame | None = None

    # -- metadata --------------------------------------------------------------------------
    @property
    def video_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f.get("dtype") == "video"]

    @property
    def image_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f.get("dtype") == "image"]

    @property
    def episodes(self) -> pd.DataFrame:
        if self._episodes is None:
            files = sorted((self.root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
            if not files:
                raise LayoutError(f"{self.root}: no meta/episodes/chunk-*/file-*.parquet")
            self._episodes = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
        return self._episodes

    def tasks(self) -> pd.DataFrame:
        path = self.root / "meta" / "tasks.parquet"
        if not path.exists():
            raise LayoutError(f"{path}: missing")
        df = pd.read_parquet(path)
        return df.reset_index() if "task" not in df.columns else df

    def data_files(self) -> list[Path]:
        return sorted((self.root / "data").glob("chunk-*/file-*.parquet"))

    @property
    def data(self) -> pd.DataFrame:
        """All frames' non-video columns (one row per frame)."""
        if self._data is None:
            files = self.data_files()
            if not files:
                raise LayoutError(f"{self.root}: no data/chunk-*/file-*.parquet")
            self._data = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
        return self._data

    def column(self, key: str, rows: pd.DataFrame | None = None) -> np.ndarray:
        """A numeric feature as an (n, dim) float64 array."""
        values = (self.data if rows is None else rows)[key].to_numpy()
        if len(values) and isinstance(values[0], np.ndarray | list):
            arr = np.stack([np.asarray(v, dtype=np.float64).reshape(-1) for v in values])
        else:
            arr = values.astype(np.float64).reshape(-1, 1)
        return arr

    def episode_rows(self, episode: int) -> pd.DataFrame:
        d = self.data
        return d[d["episode_index"] == episode].sort_values("frame_index")

    def size_on_disk(self) -> int:
        return sum(p.stat().st_size for p in self.root.rglob("*") if p.is_file())

    # -- videos ----------------------------------------------------------------------------
    def video_file(self, key: str, episode: int) -> tuple[Path, float, float]:
        """(mp4 path, from_timestamp, to_timestamp) of one episode's segment of camera `key`."""
        ep = self.episodes.set_index("episode_index").loc[episode]
        chunk, file = int(ep[f"videos/{key}/chunk_index"]), int(ep[f"videos/{key}/file_index"])
        rel = self.info["video_path"].format(video_key=key, chunk_index=chunk, file_index=file)
        return (
            self.root / rel,
            float(ep[f"videos/{key}/from_timestamp"]),
            float(ep[f"videos/{key}/to_timestamp"]),
        )

    def frame_times(self, path: Path) -> np.ndarray:
        """Presentation times (s) of every decodable frame of a video file."""
        import av

        times = []
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            for frame in container.decode(stream):
                times.append(float(frame.pts * stream.time_base) if frame.pts is not None else np.nan)
        return np.asarray(times)

    def indexed_frames(
        self, key: str, episode: int, indices: list[int] | None = None
    ) -> Iterator[tuple[int, np.ndarray]]:
        """(frame index, decoded (H, W, 3) uint8 frame) of one episode's segment of camera `key`:
        every frame, or only the given indices (decoding stops after the last of them)."""
        import av

        path, start, stop = self.video_file(key, episode)
        tol = 0.5 / self.fps
        wanted = None if indices is None else set(indices)
        last = None if indices is None else max(indices, default=-1)
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            container.seek(int(max(start - 1.0, 0) / stream.time_base), stream=stream, backward=True)
            for frame in container.decode(stream):
                t = float(frame.pts * stream.time_base)
                if t < start - tol:
                    continue
                i = int(round((t - start) * self.fps))
                if t >= stop - tol or (last is not None and i > last):
                    break
                if wanted is None or i in wanted:
                    yield i, frame.to_ndarray(format="rgb24")

    def episode_frames(
        self, key: str, episode: int, indices: list[int] | None = None
    ) -> Iterator[np.ndarray]:
        """Decoded (H, W, 3) uint8 frames of one episode (all, or only the given frame indices)."""
        for _, img in self.indexed_frames(key, episode, indices):
            yield img
