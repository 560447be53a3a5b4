"""Whole episodes of a LeRobot dataset as in-memory arrays (frames resized once), for training.

eps = load_episodes("datasets/metaworld_demos", camera="observation.images.corner", size=64,
                    episodes=load_subset(root, "3_demos", ["drawer-open-v3"]))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pipelines.data.lerobot_writer import read_efm_episodes
from pipelines.data.v3_layout import V3Dataset


@dataclass
class EpisodeArrays:
    index: int  # LeRobot episode_index
    task: str  # the instruction sentence
    frames: np.ndarray  # (T, S, S, 3) uint8
    state: np.ndarray | None  # (T, D) float32, or None for video-only datasets
    action: np.ndarray | None  # (T, A) float32
    meta: dict = field(default_factory=dict)  # efm per-episode record (task name, placement, ...)


def resize_frames(frames: np.ndarray, size: int) -> np.ndarray:
    """(T, H, W, 3) uint8 -> (T, size, size, 3) uint8 (area interpolation; the policy's own resize)."""
    if frames.shape[1:3] == (size, size):
        return frames
    return np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in frames])


def default_camera(ds: V3Dataset) -> str:
    if not ds.video_keys:
        raise ValueError(f"{ds.root}: no video feature to train on")
    return ds.video_keys[0]


def load_episodes(
    root: str | Path,
    camera: str | None = None,
    size: int = 64,
    episodes: list[int] | None = None,
    desc: str = "decoding episodes",
) -> list[EpisodeArrays]:
    """Episodes (all, or the given indices in that order) with frames decoded and resized to `size`.

    Raises ValueError naming the dataset and episode when the video and parquet frame counts differ."""
    ds = V3Dataset(root)
    camera = camera or default_camera(ds)
    if camera not in ds.video_keys:
        raise ValueError(f"{ds.root}: no video feature {camera!r} (has {ds.video_keys})")
    tasks = ds.tasks()
    task_of = dict(zip(tasks["task_index"], tasks["task"], strict=True))
    efm = read_efm_episodes(root)
    meta_of = {} if efm is None else {int(r["episode_index"]): r for r in efm.to_dict("records")}
    data = ds.data
    wanted = sorted(data["episode_index"].unique()) if episodes is None else list(episodes)
    out = []
    for ep in tqdm(wanted, desc=desc, unit="ep", leave=False):
        rows = data[data["episode_index"] == ep].sort_values("frame_index")
        if rows.empty:
            raise ValueError(f"{ds.root}: episode {ep} not in the dataset")
        frames = resize_frames(np.stack(list(ds.episode_frames(camera, int(ep)))), size)
        if len(frames) != len(rows):
            raise ValueError(
                f"{ds.root}: episode {ep}: {len(frames)} decoded frames of {camera}, "
                f"{len(rows)} rows in the data parquet"
            )
        state = (
            ds.column("observation.state", rows).astype(np.float32) if "observation.state" in rows else None
        )
        action = ds.column("action", rows).astype(np.float32) if "action" in rows else None
        out.append(
            EpisodeArrays(
                int(ep),
                task_of[int(rows["task_index"].iloc[0])],
                frames,
                state,
                action,
                dict(meta_of.get(int(ep), {})),
            )
        )
    return out
