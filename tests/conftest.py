"""Shared fixtures: tiny datasets built in tmp folders; nothing is downloaded."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest


@pytest.fixture(scope="session")
def smoke_cfg():
    from pipelines.config import load_stage_config

    return load_stage_config("metaworld_demos", profile="smoke")


@pytest.fixture(scope="session")
def smoke_demos(tmp_path_factory, smoke_cfg):
    """The smoke profile's Metaworld demonstrations (2 tasks x 4 episodes, 2 cameras, 48x48)."""
    from pipelines.evaluation.expert_demos import record_dataset as run

    out = tmp_path_factory.mktemp("demos") / "metaworld_demos"
    summary = run(smoke_cfg, out)
    return out, summary


@pytest.fixture(scope="session")
def read_lerobot():
    return read_lerobot_dataset


def read_lerobot_dataset(root):
    """Every frame of a dataset through LeRobot's own reader: key -> stacked numpy array."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(f"efm/{root.name}", root=root)
    items = [ds[i] for i in range(len(ds))]
    out = {}
    for k in items[0]:
        vals = [it[k] for it in items]
        out[k] = vals if isinstance(vals[0], str) else np.stack([np.asarray(v) for v in vals])
    return out
