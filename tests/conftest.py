"""Shared fixtures: tiny datasets built in tmp folders; nothing is downloaded."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _normal_scheduling():
    """SVT-AV1 (LeRobot's default video encoder, used by the plain-LeRobot fixtures) run as root
    switches the calling thread to real-time SCHED_FIFO. Every process started after that inherits
    it, and real-time busy children (test_byte_stable.cpu_load) then starve everything else: the CI
    run that hung for 90 minutes. Put the test process back to normal scheduling after each test."""
    yield
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


@pytest.fixture(scope="session")
def smoke_cfg():
    from pipelines.config import load_config
    from pipelines.stages.metaworld_demos import Config

    return load_config(Config, "metaworld_demos", profile="smoke")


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


def _write_plain_lerobot(root):
    """LeRobot's own API only: 2 episodes x 20 frames at 10 fps, one 32x32 camera, tasks 'task 0'/'task 1'."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    feats = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": ["a", "b", "c"]},
        "action": {"dtype": "float32", "shape": (2,), "names": None},
        "observation.images.cam": {
            "dtype": "video",
            "shape": (32, 32, 3),
            "names": ["height", "width", "channels"],
        },
    }
    ds = LeRobotDataset.create("test/plain", fps=10, features=feats, root=root, use_videos=True)
    rng = np.random.default_rng(0)
    for e in range(2):
        for i in range(20):
            ds.add_frame(
                {
                    "observation.state": rng.normal(size=3).astype(np.float32),
                    "action": rng.normal(size=2).astype(np.float32),
                    "observation.images.cam": np.full((32, 32, 3), 10 * i, np.uint8),
                    "task": f"task {e}",
                }
            )
        ds.save_episode()
    ds.finalize()
    return root


@pytest.fixture(scope="session")
def write_plain_lerobot():
    """A function root -> root that writes a small dataset with LeRobot's own API only."""
    return _write_plain_lerobot


def check_provenance(root, unit, video_mean_tol=8.0):
    """Every episode of an efm dataset has provenance in `unit` and clean fidelity: frames written =
    source frames = length, no timestamp drift, numeric values equal to the source up to float32
    rounding, video samples close (lossy codec). Returns the sidecar table."""
    import json

    from pipelines.data.fidelity import FIDELITY_COLUMNS
    from pipelines.data.lerobot_writer import read_efm_episodes
    from pipelines.data.provenance import PROVENANCE_COLUMNS

    side = read_efm_episodes(root)
    assert set(PROVENANCE_COLUMNS) | set(FIDELITY_COLUMNS) <= set(side.columns)
    assert side[list(PROVENANCE_COLUMNS)].notna().all().all()
    assert (side["source_unit"] == unit).all()
    assert not any(str(f).startswith("/") for f in side["source_file"])
    assert (side["fidelity_frames_written"] == side["length"]).all()
    assert (side["fidelity_frames_source"] == side["length"]).all()
    assert (side["fidelity_ts_drift_s"] < 1e-4).all()
    for _, row in side.iterrows():
        for err in json.loads(row["fidelity_max_abs_err"]).values():
            assert err is not None and err < 1e-3
        for err in json.loads(row["fidelity_video_sample_mean_abs_err"]).values():
            assert err < video_mean_tol
    return side


@pytest.fixture(scope="session")
def provenance_ok():
    """check_provenance(root, unit): the provenance and fidelity columns of every episode are sound."""
    return check_provenance
