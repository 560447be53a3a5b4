"""`efm ingest d4rl FILE.hdf5 OUTPUT_DIR`: a D4RL HDF5 file into a LeRobot dataset.

Layout read: `observations` (N, obs_dim), `actions` (N, act_dim), `rewards` (N,), `terminals` (N,),
`timeouts` (N,) (optional in old files), optional `infos/<key>` (N, ...) numeric arrays, and
optional images: (N, H, W, 3) uint8 arrays at the top level or under `images/`.
Episodes end at every row where `terminals | timeouts`; rows after the last end form a final,
unterminated episode (metadata `ended=False`). Franka Kitchen files (obs 60, action 9) get named
state dimensions: 9 robot joint positions, 21 object positions, 30 goal values.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipelines.data.lerobot_writer import vector_feature, video_feature
from pipelines.data.provenance import source
from pipelines.ingest.common import Episode, IngestError, Shard, write_episodes

REQUIRED = ("observations", "actions", "rewards", "terminals")

# Franka Kitchen (D4RL kitchen-*-v0): obs[0:9] robot qpos, obs[9:30] object qpos, obs[30:60] goal.
_KITCHEN_OBJECTS = [
    "knob_1_a",
    "knob_1_b",
    "bottom_burner_a",
    "bottom_burner_b",
    "knob_3_a",
    "knob_3_b",
    "top_burner_a",
    "top_burner_b",
    "light_switch_a",
    "light_switch_b",
    "slide_cabinet",
    "hinge_cabinet_a",
    "hinge_cabinet_b",
    "microwave",
    "kettle_x",
    "kettle_y",
    "kettle_z",
    "kettle_qw",
    "kettle_qx",
    "kettle_qy",
    "kettle_qz",
]
_KITCHEN_ROBOT = [f"robot_joint_{i}" for i in range(1, 8)] + ["gripper_finger_1", "gripper_finger_2"]
KITCHEN_STATE_NAMES = (
    _KITCHEN_ROBOT + _KITCHEN_OBJECTS + [f"goal_{n}" for n in _KITCHEN_ROBOT + _KITCHEN_OBJECTS]
)
KITCHEN_ACTION_NAMES = [f"joint_velocity_{i}" for i in range(1, 8)] + [
    "gripper_velocity_1",
    "gripper_velocity_2",
]


def _open(path: Path):
    import h5py

    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        return h5py.File(path, "r")
    except OSError as e:
        raise IngestError(f"{path}: not a readable HDF5 file (truncated or corrupt?): {e}") from e


def _read(f, path: Path, key: str) -> np.ndarray:
    try:
        return np.asarray(f[key][()])
    except (OSError, KeyError, RuntimeError) as e:
        raise IngestError(f"{path}: key {key!r}: cannot read data (truncated or corrupt?): {e}") from e


def _image_keys(f) -> dict[str, str]:
    """camera name -> HDF5 key, for (N, H, W, 3) uint8 datasets at the top level or under images/."""
    import h5py

    found = {}
    for key, name in [(k, k) for k in f.keys()] + [
        (f"images/{k}", k) for k in (f["images"].keys() if "images" in f else [])
    ]:
        obj = f[key]
        if isinstance(obj, h5py.Dataset) and obj.dtype == np.uint8 and obj.ndim == 4 and obj.shape[-1] == 3:
            found[name] = key
    return found


def episode_bounds(terminals: np.ndarray, timeouts: np.ndarray) -> list[tuple[int, int, bool]]:
    """(start, stop, ended) row ranges of episodes split on `terminals | timeouts`."""
    ends = np.flatnonzero(np.logical_or(terminals, timeouts))
    bounds, start = [], 0
    for e in ends:
        bounds.append((start, int(e) + 1, True))
        start = int(e) + 1
    if start < len(terminals):
        bounds.append((start, len(terminals), False))
    return bounds


def _read_arrays(f, path: Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, str], int]:
    """(the required arrays and timeouts, numeric infos, camera -> image key, rows), checked to have
    one row per observation (IngestError naming the file and key otherwise)."""
    missing = [k for k in REQUIRED if k not in f]
    if missing:
        raise IngestError(f"{path}: missing required key(s) {missing}; found {sorted(f.keys())}")
    data = {k: _read(f, path, k) for k in REQUIRED}
    n = len(data["observations"])
    if n == 0:
        raise IngestError(f"{path}: 'observations' is empty: no episodes to write")
    data["timeouts"] = _read(f, path, "timeouts") if "timeouts" in f else np.zeros(n, dtype=bool)
    infos = {}
    if "infos" in f:
        for k in f["infos"].keys():
            arr = _read(f, path, f"infos/{k}")
            if np.issubdtype(arr.dtype, np.number) or arr.dtype == bool:
                infos[k] = arr
    cameras = _image_keys(f)
    for key, arr in [*data.items(), *((f"infos/{k}", v) for k, v in infos.items())]:
        if len(arr) != n:
            raise IngestError(f"{path}: key {key!r} has {len(arr)} rows but 'observations' has {n}")
    for key in cameras.values():
        if len(f[key]) != n:
            raise IngestError(f"{path}: image key {key!r} has {len(f[key])} rows but 'observations' has {n}")
    return data, infos, cameras, n


def is_kitchen(obs: np.ndarray, act: np.ndarray) -> bool:
    """Franka Kitchen's shapes: 60 observation and 9 action dimensions."""
    return obs.shape[1] == 60 and act.shape[1] == 9


def _features(f, obs: np.ndarray, act: np.ndarray, infos: dict, cameras: dict[str, str]) -> dict[str, dict]:
    """The dataset's features; Franka Kitchen files get named state and action dimensions."""
    kitchen = is_kitchen(obs, act)
    feats = {
        "observation.state": vector_feature(obs.shape[1], KITCHEN_STATE_NAMES if kitchen else None),
        "action": vector_feature(act.shape[1], KITCHEN_ACTION_NAMES if kitchen else None),
        "next.reward": vector_feature(1, ["reward"]),
        "next.done": vector_feature(1, ["done"], dtype="bool"),
    }
    for k, v in infos.items():
        feats[f"info.{k}"] = vector_feature(int(np.prod(v.shape[1:], dtype=int)), dtype="float32")
    for cam, key in cameras.items():
        feats[f"observation.images.{cam}"] = video_feature(*f[key].shape[1:3])
    return feats


def _episodes(f, path: Path, bounds: list, arrays: tuple, cameras: dict[str, str], task: str):
    """An Episode per (number, (start, stop, ended)) row range, or the IngestError of one whose
    images cannot be read."""
    obs, act, rewards, infos = arrays
    for i, (a, b, ended) in bounds:
        done = np.zeros((b - a, 1), dtype=bool)
        done[-1] = ended
        frames = {
            "observation.state": obs[a:b],
            "action": act[a:b],
            "next.reward": rewards[a:b].reshape(-1, 1),
            "next.done": done,
            **{f"info.{k}": v[a:b].reshape(b - a, -1) for k, v in infos.items()},
        }
        try:
            for cam, key in cameras.items():
                frames[f"observation.images.{cam}"] = f[key][a:b]
        except OSError as e:
            yield IngestError(f"{path}: episode {i} (rows {a}-{b - 1}): cannot read images: {e}")
            continue
        yield Episode(
            f"{path.name}: episode {i} (rows {a}-{b - 1})",
            frames,
            task,
            {"source_file": path.name, "source_rows": [a, b], "ended": ended},
            provenance=source(path.name, f"episode {i}", a, b, "row", b - a),
        )


def ingest_d4rl(
    input_path: str | Path,
    output: str | Path,
    fps: int = 30,
    task: str | None = None,
    skip_bad: bool = False,
    vcodec: str = "h264",
    shard: Shard | None = None,
) -> dict[str, Any]:
    """Convert one D4RL HDF5 file; returns the write summary. Bad input raises IngestError.
    `shard` keeps only that contiguous block of the file's episodes (episode numbers stay global)."""
    path = Path(input_path)
    with _open(path) as f:
        data, infos, cameras, n = _read_arrays(f, path)
        obs = data["observations"].reshape(n, -1)
        act = data["actions"].reshape(n, -1)
        feats = _features(f, obs, act, infos, cameras)
        task = task or str(f.attrs.get("env_name", path.stem))
        bounds = list(enumerate(episode_bounds(data["terminals"], data["timeouts"])))
        n_all = len(bounds)
        if shard is not None:
            bounds = shard.select(bounds)
        card = {
            "source": f"D4RL HDF5 file {path.name}",
            "format": "d4rl",
            "franka_kitchen": is_kitchen(obs, act),
            "generated": False,
        }
        if shard is not None:
            card["shard"] = shard.card(n_all)
        episodes = _episodes(f, path, bounds, (obs, act, data["rewards"], infos), cameras, task)
        return write_episodes(
            episodes, output, fps, feats, card, skip_bad=skip_bad, vcodec=vcodec, total=len(bounds)
        )
