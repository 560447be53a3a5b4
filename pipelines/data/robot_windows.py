"""Fixed-length state/action windows from any robot LeRobot v3.0 dataset, split by episode.

    from pipelines.data.robot_windows import load_robot_episodes, make_windows, split_episodes, Normaliser
    eps = load_robot_episodes("datasets/metaworld_demos")          # list of RobotEpisode
    train_ids, test_ids = split_episodes([e.episode for e in eps], seed=0, test_fraction=0.1)
    win = make_windows([e for e in eps if e.episode in train_ids], length=32, stride=8)
    win.states (N, T, ds), win.actions (N, T-1, da): action t is taken in state t (LeRobot rows)

A window of T states holds the T-1 actions between them (the paper's public code: 180 x 60 states,
179 x 9 actions). Episodes shorter than T give no window. The split is by EPISODE, seeded, so a
test window never overlaps a training window.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class RobotEpisode:
    episode: int
    task: str
    states: np.ndarray  # (L, ds) float32
    actions: np.ndarray  # (L, da) float32
    meta: dict


@dataclass
class RobotWindows:
    states: np.ndarray  # (N, T, ds)
    actions: np.ndarray  # (N, T-1, da)
    episode: np.ndarray  # (N,) episode index
    start: np.ndarray  # (N,) first frame of the window in its episode
    task: np.ndarray  # (N,) task name (str)

    def __len__(self) -> int:
        return len(self.states)


def load_robot_episodes(
    root: str | Path,
    state_key: str = "observation.state",
    action_key: str = "action",
    episodes: list[int] | None = None,
) -> list[RobotEpisode]:
    """Every episode (or the listed ones) of a LeRobot dataset, in episode order. The task is the
    efm per-episode metadata's `task` when present, else the dataset's task sentence."""
    from pipelines.data.lerobot_writer import read_efm_episodes
    from pipelines.data.v3_layout import V3Dataset

    ds = V3Dataset(root)
    data = ds.data
    S, A = ds.column(state_key).astype(np.float32), ds.column(action_key).astype(np.float32)
    ep, fr = data["episode_index"].to_numpy(), data["frame_index"].to_numpy()
    tasks = ds.tasks()
    task_of_index = {int(i): str(t) for t, i in zip(tasks["task"], tasks["task_index"], strict=True)}
    meta = read_efm_episodes(root)
    meta = meta.set_index("episode_index") if meta is not None else None
    out = []
    for e in sorted(set(ep.tolist()) if episodes is None else episodes):
        rows = np.flatnonzero(ep == e)
        if not len(rows):
            raise ValueError(f"{root}: episode {e} not in the dataset")
        rows = rows[np.argsort(fr[rows])]
        m = meta.loc[e].to_dict() if meta is not None and e in meta.index else {}
        task = str(m.get("task", task_of_index.get(int(data["task_index"].iloc[rows[0]]), "")))
        out.append(
            RobotEpisode(
                int(e),
                task,
                S[rows],
                A[rows],
                {k: v for k, v in m.items() if isinstance(v, str | int | float | bool)},
            )
        )
    return out


def make_windows(episodes: list[RobotEpisode], length: int, stride: int) -> RobotWindows:
    """Windows of `length` states (and length-1 actions) every `stride` frames of each episode."""
    if length < 2 or stride < 1:
        raise ValueError(f"need length >= 2 and stride >= 1, got {length}, {stride}")
    S, A, E, T0, K = [], [], [], [], []
    for e in episodes:
        for t in range(0, len(e.states) - length + 1, stride):
            S.append(e.states[t : t + length])
            A.append(e.actions[t : t + length - 1])
            E.append(e.episode), T0.append(t), K.append(e.task)
    if not S:
        raise ValueError(f"no episode has {length} frames")
    return RobotWindows(np.stack(S), np.stack(A), np.array(E), np.array(T0), np.array(K))


def split_episodes(
    episode_ids: list[int], seed: int, test_fraction: float = 0.1
) -> tuple[list[int], list[int]]:
    """(train, test) episode indices: a seeded `test_fraction` of the episodes (at least 1) is held out."""
    ids = sorted(episode_ids)
    perm = np.random.default_rng(seed).permutation(len(ids))
    n_test = max(1, int(round(test_fraction * len(ids))))
    return sorted(ids[i] for i in perm[n_test:]), sorted(ids[i] for i in perm[:n_test])


class Normaliser:
    """Per-dimension standardisation with training statistics; constant dimensions keep scale 1."""

    def __init__(self, mean: np.ndarray, std: np.ndarray):
        self.mean, self.std = np.asarray(mean, np.float32), np.asarray(std, np.float32)

    @classmethod
    def fit(cls, x: np.ndarray) -> Normaliser:
        x = x.reshape(-1, x.shape[-1]).astype(np.float64)
        std = x.std(0)
        return cls(x.mean(0), np.where(std > 1e-6, std, 1.0))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean) / self.std).astype(np.float32)

    def inverse(self, x: np.ndarray) -> np.ndarray:
        return (x * self.std + self.mean).astype(np.float32)

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Normaliser:
        return cls(np.array(d["mean"]), np.array(d["std"]))
