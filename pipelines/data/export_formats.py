"""`efm export d4rl|mcap DATASET OUT`: a LeRobot dataset written out as D4RL HDF5 or MCAP logs.

Written with each format's real writer (h5py; mcap / mcap-ros2-support), so that the ingesters
are exercised on real files and users can hand data to tools that read those formats.
MCAP layout written (and the matching ingest mapping returned by `mcap_mapping`):
  /robot/state {position: float64[]}, /robot/action {data: float64[]}, /task {data: string},
  /camera/<name> raw rgb8 images (sensor_msgs/Image in ROS 2; {width, height, encoding, step,
  data: base64} in JSON); one file per episode, message times on the fps grid minus optional jitter.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np

from models.core.atomic_io import atomic_file
from pipelines.data.v3_layout import V3Dataset

ROS2_IMAGE = """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
ROS2_STATE = "float64[] position\n"
ROS2_ARRAY = "float64[] data\n"
ROS2_STRING = "string data\n"
T0_NS = 1_700_000_000 * 10**9  # an arbitrary wall-clock origin for log times


def _episode_arrays(ds: V3Dataset, episode: int) -> dict[str, Any]:
    rows = ds.episode_rows(episode)
    out = {k: ds.column(k, rows) for k in ("observation.state", "action") if k in ds.features}
    for k in ("next.reward", "next.done", "next.success"):
        if k in ds.features:
            out[k] = ds.column(k, rows)[:, 0]
    tasks = ds.tasks().set_index("task_index")["task"]
    out["task"] = [tasks[int(i)] for i in rows["task_index"]]
    out["images"] = {
        k.removeprefix("observation.images."): np.stack(list(ds.episode_frames(k, episode)))
        for k in ds.video_keys
    }
    return out


def export_d4rl(dataset: str | Path, out_path: str | Path, episodes: list[int] | None = None) -> Path:
    """Write the dataset's episodes as one D4RL HDF5 file (terminals on success ends, timeouts otherwise)."""
    import h5py

    ds = V3Dataset(dataset)
    episodes = list(range(len(ds.episodes))) if episodes is None else episodes
    parts = [_episode_arrays(ds, e) for e in episodes]
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(out_path) as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset(
            "observations", data=np.concatenate([p["observation.state"] for p in parts]).astype(np.float32)
        )
        f.create_dataset("actions", data=np.concatenate([p["action"] for p in parts]).astype(np.float32))
        f.create_dataset(
            "rewards",
            data=np.concatenate([p.get("next.reward", np.zeros(len(p["action"]))) for p in parts]).astype(
                np.float32
            ),
        )
        terminals, timeouts = [], []
        for p in parts:
            n = len(p["action"])
            success = bool(p.get("next.success", np.zeros(n))[-1])
            t, o = np.zeros(n, bool), np.zeros(n, bool)
            (t if success else o)[-1] = True
            terminals.append(t)
            timeouts.append(o)
        f.create_dataset("terminals", data=np.concatenate(terminals))
        f.create_dataset("timeouts", data=np.concatenate(timeouts))
        if "next.success" in parts[0]:
            f.create_dataset(
                "infos/success", data=np.concatenate([p["next.success"] for p in parts]).astype(bool)
            )
        for cam in parts[0]["images"]:
            f.create_dataset(
                f"images/{cam}",
                data=np.concatenate([p["images"][cam] for p in parts]),
                compression="gzip",
                compression_opts=1,
            )
        f.attrs["env_name"] = parts[0]["task"][0]
    return out_path


def mcap_mapping(fps: float, cameras: list[str], tolerance_s: float | None = None) -> dict[str, Any]:
    """The `efm ingest mcap` mapping that reads back what `export_mcap` writes."""
    return {
        "fps": int(fps),
        "tolerance_s": tolerance_s if tolerance_s is not None else 0.5 / fps,
        "state": {"topic": "/robot/state", "field": "position"},
        "action": {"topic": "/robot/action", "field": "data"},
        "cameras": {c: {"topic": f"/camera/{c}"} for c in cameras},
        "task": {"topic": "/task", "field": "data"},
    }


def _message_times(n: int, fps: float, jitter_s: float, rng: np.random.Generator) -> np.ndarray:
    grid = T0_NS + np.round(np.arange(n) * 1e9 / fps).astype(np.int64)
    if jitter_s > 0:
        grid = grid - rng.uniform(0, jitter_s * 1e9, size=n).astype(np.int64)
        grid[0] = T0_NS  # keep the first sample on the grid origin
    return grid


def export_mcap(
    dataset: str | Path,
    out_dir: str | Path,
    encoding: str = "json",
    jitter_s: float = 0.0,
    episodes: list[int] | None = None,
    seed: int = 0,
) -> list[Path]:
    """One MCAP file per episode in `out_dir`, JSON or ROS 2 (`encoding="ros2"`)."""
    if encoding not in ("json", "ros2"):
        raise ValueError(f"encoding must be 'json' or 'ros2', not {encoding!r}")
    ds = V3Dataset(dataset)
    episodes = list(range(len(ds.episodes))) if episodes is None else episodes
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for e in episodes:
        ep = _episode_arrays(ds, e)
        path = out_dir / f"episode_{e:06d}.mcap"
        with open(path, "wb") as f:
            (_write_ros2 if encoding == "ros2" else _write_json)(f, ep, ds.fps, jitter_s, rng)
        paths.append(path)
    return paths


def _write_json(f, ep: dict[str, Any], fps: float, jitter_s: float, rng) -> None:
    from mcap.writer import CompressionType, Writer

    w = Writer(f, compression=CompressionType.ZSTD)
    w.start(profile="", library="efm")
    schema = w.register_schema(name="json", encoding="jsonschema", data=b"{}")
    ch = {
        t: w.register_channel(topic=t, message_encoding="json", schema_id=schema)
        for t in ["/robot/state", "/robot/action", "/task", *(f"/camera/{c}" for c in ep["images"])]
    }
    n = len(ep["action"])
    for topic, payload in _payloads(ep):
        times = _message_times(n, fps, jitter_s, rng)
        for i in range(n):
            w.add_message(
                channel_id=ch[topic],
                log_time=int(times[i]),
                publish_time=int(times[i]),
                data=json.dumps(payload(i, as_json=True)).encode(),
            )
    w.finish()


def _write_ros2(f, ep: dict[str, Any], fps: float, jitter_s: float, rng) -> None:
    from mcap_ros2.writer import Writer

    w = Writer(f)
    schemas = {
        "/robot/state": w.register_msgdef("efm_msgs/State", ROS2_STATE),
        "/robot/action": w.register_msgdef("efm_msgs/Array", ROS2_ARRAY),
        "/task": w.register_msgdef("std_msgs/String", ROS2_STRING),
    }
    for c in ep["images"]:
        schemas[f"/camera/{c}"] = w.register_msgdef("sensor_msgs/Image", ROS2_IMAGE)
    n = len(ep["action"])
    for topic, payload in _payloads(ep):
        times = _message_times(n, fps, jitter_s, rng)
        for i in range(n):
            msg = payload(i, as_json=False)
            if "height" in msg:
                msg["header"] = {
                    "stamp": {"sec": int(times[i] // 10**9), "nanosec": int(times[i] % 10**9)},
                    "frame_id": topic,
                }
            w.write_message(topic, schemas[topic], msg, log_time=int(times[i]), publish_time=int(times[i]))
    w.finish()


def _payloads(ep: dict[str, Any]):
    """(topic, i -> message dict) for every stream of an episode."""

    def image(img: np.ndarray):
        def make(i, as_json):
            data = np.ascontiguousarray(img[i]).tobytes()
            h, w = img.shape[1:3]
            return {
                "height": h,
                "width": w,
                "encoding": "rgb8",
                "is_bigendian": 0,
                "step": w * 3,
                "data": base64.b64encode(data).decode() if as_json else data,
            }

        return make

    yield "/robot/state", lambda i, as_json: {"position": ep["observation.state"][i].tolist()}
    yield "/robot/action", lambda i, as_json: {"data": ep["action"][i].tolist()}
    yield "/task", lambda i, as_json: {"data": ep["task"][i]}
    for cam, img in ep["images"].items():
        yield f"/camera/{cam}", image(img)
