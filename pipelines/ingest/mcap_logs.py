"""`efm ingest mcap INPUT OUTPUT_DIR --mapping MAP.yaml`: MCAP robot logs into a LeRobot dataset.

INPUT is one `.mcap` file or a folder of them; each file is one episode. Messages may be JSON
or ROS 2 (CDR, decoded with mcap-ros2-support). The mapping says where things are:

    fps: 10               # the dataset's frame rate: streams are resampled onto this grid
    tolerance_s: 0.05     # largest allowed age of the sample used for a grid time
    state:  {topic: /robot/joint_states, field: position}
    action: {topic: /robot/command, field: data}
    cameras:              # optional: sensor_msgs/Image (rgb8, bgr8) or CompressedImage (jpeg/png);
      front: {topic: /camera/front}   # in JSON: {width, height, encoding, data: base64} or {format, data}
    task: "pick up the block"         # a literal, or {topic: /task, field: data} (latest at each frame)

Resampling: the grid runs in steps of 1/fps from the latest first message over the mapped streams
to the earliest last message plus the tolerance; each stream contributes its nearest *earlier*
(or same-time) sample. A sample older than `tolerance_s` at some grid time is an error naming the topic and time.
"""

from __future__ import annotations

import base64
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pipelines.config import portable_path
from pipelines.data.lerobot_writer import vector_feature, video_feature
from pipelines.data.provenance import relative_to_root, source
from pipelines.ingest.common import Episode, IngestError, NoEpisodes, Shard, write_episodes


@dataclass
class Stream:
    topic: str
    field: str | None
    times: np.ndarray  # (n,) int64 nanoseconds, sorted
    values: list[Any]  # decoded field values (numbers/arrays) or raw image messages


def load_mapping(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        m = yaml.safe_load(path.read_text())
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{path}: no such mapping file") from e
    except yaml.YAMLError as e:
        raise IngestError(f"{path}: invalid YAML: {e}") from e
    if not isinstance(m, dict):
        raise IngestError(f"{path}: the mapping must be a YAML mapping")
    for key in ("fps", "state", "action"):
        if key not in m:
            raise IngestError(f"{path}: mapping needs {key!r}")
    for key in ("state", "action", *(f"cameras.{c}" for c in m.get("cameras", {}) or {})):
        spec = m[key] if "." not in key else m["cameras"][key.split(".", 1)[1]]
        if not isinstance(spec, dict) or "topic" not in spec:
            raise IngestError(f"{path}: {key} needs a 'topic'")
    m.setdefault("tolerance_s", 0.5 / float(m["fps"]))
    m.setdefault("cameras", {})
    m.setdefault("task", path.stem)
    return m


def _field(msg: Any, dotted: str | None, where: str) -> Any:
    value = msg
    for part in filter(None, (dotted or "").split(".")):
        if isinstance(value, dict):
            if part not in value:
                raise IngestError(f"{where}: no field {part!r} in message (fields: {sorted(value)})")
            value = value[part]
        elif hasattr(value, part):
            value = getattr(value, part)
        else:
            raise IngestError(f"{where}: no field {part!r} in message of type {type(value).__name__}")
    return value


def decode_image(msg: Any, where: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a raw or compressed image message (ROS 2 object or JSON dict)."""
    get = (
        (lambda k, d=None: msg.get(k, d)) if isinstance(msg, dict) else (lambda k, d=None: getattr(msg, k, d))
    )
    data = get("data")
    if isinstance(data, str):
        data = base64.b64decode(data)
    data = bytes(data) if not isinstance(data, bytes | bytearray) else data
    fmt = get("format")
    if fmt is not None:  # CompressedImage
        from PIL import Image

        try:
            return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
        except OSError as e:
            raise IngestError(f"{where}: cannot decode {fmt} image: {e}") from e
    enc, h, w = get("encoding"), int(get("height", 0)), int(get("width", 0))
    if enc not in ("rgb8", "bgr8"):
        raise IngestError(f"{where}: unsupported image encoding {enc!r} (rgb8, bgr8, or CompressedImage)")
    img = np.frombuffer(data, dtype=np.uint8)
    step = int(get("step", 0) or w * 3)
    if img.size != h * step:
        raise IngestError(f"{where}: image data has {img.size} bytes, expected {h}x{step}")
    img = img.reshape(h, step)[:, : w * 3].reshape(h, w, 3)
    return img[..., ::-1] if enc == "bgr8" else img


def read_streams(path: Path, wanted: dict[str, dict]) -> dict[str, Stream]:
    """name -> Stream for each mapping entry {topic, field}; raises IngestError for bad input."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics = {spec["topic"] for spec in wanted.values()}
    collected: dict[str, tuple[list[int], list[Any]]] = {t: ([], []) for t in topics}
    ros2 = DecoderFactory()
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            channels = {c.topic: c for c in summary.channels.values()} if summary else {}
            missing = sorted(topics - set(channels))
            if summary is not None and missing:
                raise IngestError(f"{path}: topic(s) {missing} not in the log; topics: {sorted(channels)}")
            decoders: dict[int, Any] = {}
            for schema, channel, message in reader.iter_messages(topics=sorted(topics)):
                dec = decoders.get(channel.id)
                if dec is None:
                    enc = channel.message_encoding
                    if enc == "json":
                        dec = json.loads
                    elif enc == "cdr":
                        dec = ros2.decoder_for(enc, schema)
                        if dec is None:
                            raise IngestError(
                                f"{path}: topic {channel.topic!r}: CDR messages without a ros2msg schema"
                            )
                    else:
                        raise IngestError(
                            f"{path}: topic {channel.topic!r}: unknown message encoding {enc!r} (json, cdr)"
                        )
                    decoders[channel.id] = dec
                try:
                    decoded = dec(message.data)
                except Exception as e:  # any decoder failure is bad input in this record
                    raise IngestError(
                        f"{path}: topic {channel.topic!r}: cannot decode message at "
                        f"{message.log_time / 1e9:.6f} s: {e}"
                    ) from e
                collected[channel.topic][0].append(message.log_time)
                collected[channel.topic][1].append(decoded)
    except McapError as e:
        raise IngestError(f"{path}: not a readable MCAP file (truncated or corrupt?): {e}") from e
    except (EOFError, ValueError, OSError) as e:
        if isinstance(e, IngestError):
            raise
        raise IngestError(f"{path}: not a readable MCAP file (truncated or corrupt?): {e}") from e
    streams = {}
    for name, spec in wanted.items():
        times, msgs = collected[spec["topic"]]
        if not times:
            raise IngestError(f"{path}: topic {spec['topic']!r} has no messages")
        order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
        streams[name] = Stream(
            spec["topic"],
            spec.get("field"),
            np.asarray(times, dtype=np.int64)[order],
            [msgs[i] for i in order],
        )
    return streams


def resample_indices(stream: Stream, grid_ns: np.ndarray, tolerance_s: float, path: Path) -> np.ndarray:
    """For each grid time, the index of the stream's latest sample at or before it."""
    idx = np.searchsorted(stream.times, grid_ns, side="right") - 1
    if (idx < 0).any():
        t = grid_ns[np.argmax(idx < 0)]
        raise IngestError(f"{path}: topic {stream.topic!r}: no sample at or before t={t / 1e9:.6f} s")
    age = (grid_ns - stream.times[idx]) / 1e9
    if (age > tolerance_s + 1e-9).any():
        k = int(np.argmax(age > tolerance_s + 1e-9))
        raise IngestError(
            f"{path}: topic {stream.topic!r}: gap of {age[k]:.3f} s before t={grid_ns[k] / 1e9:.6f} s "
            f"(last sample at {stream.times[idx[k]] / 1e9:.6f} s) exceeds the tolerance {tolerance_s} s"
        )
    return idx


def read_episode(
    path: Path, mapping: dict[str, Any], root: Path | None = None
) -> tuple[dict[str, np.ndarray], list[str], dict, dict]:
    """Resampled (frames, per-frame tasks, metadata, provenance) of one MCAP file. The provenance
    names the file relative to `root` (the input folder), the mapped topics and the log times (ns)
    of the first and last grid time; its drift is the oldest sample used (grid time - log time)."""
    wanted = {
        "state": mapping["state"],
        "action": mapping["action"],
        **{f"camera:{c}": spec for c, spec in mapping["cameras"].items()},
    }
    if isinstance(mapping["task"], dict):
        wanted["task"] = mapping["task"]
    streams = read_streams(path, wanted)
    fps, tol = float(mapping["fps"]), float(mapping["tolerance_s"])
    start = max(s.times[0] for s in streams.values() if s is not streams.get("task"))
    end = min(s.times[-1] for name, s in streams.items() if name != "task") + int(tol * 1e9)
    if end < start:
        raise IngestError(f"{path}: the mapped streams do not overlap in time")
    step_ns = 1e9 / fps
    grid = start + np.round(np.arange(int(np.floor((end - start) / step_ns)) + 1) * step_ns).astype(np.int64)
    frames: dict[str, np.ndarray] = {}
    age_ns = 0
    for name, s in streams.items():
        if name == "task":
            continue
        idx = resample_indices(s, grid, tol, path)
        age_ns = max(age_ns, int(np.max(grid - s.times[idx])))
        where = f"{path}: topic {s.topic!r}"
        if name.startswith("camera:"):
            frames[f"observation.images.{name.split(':', 1)[1]}"] = np.stack(
                [
                    decode_image(_field(s.values[i], s.field, where), f"{where} at {s.times[i] / 1e9:.6f} s")
                    for i in idx
                ]
            )
        else:
            key = "observation.state" if name == "state" else "action"
            try:
                frames[key] = np.stack(
                    [
                        np.asarray(_field(s.values[i], s.field, where), dtype=np.float64).reshape(-1)
                        for i in idx
                    ]
                )
            except ValueError as e:
                raise IngestError(f"{where}: field {s.field!r} is not a fixed-size numeric array: {e}") from e
    if "task" in streams:
        s = streams["task"]
        idx = np.searchsorted(s.times, grid, side="right") - 1
        first = str(_field(s.values[0], s.field, f"{path}: topic {s.topic!r}"))
        tasks = [
            str(_field(s.values[i], s.field, f"{path}: topic {s.topic!r}")) if i >= 0 else first for i in idx
        ]
    else:
        tasks = [str(mapping["task"])] * len(grid)
    topics = " ".join(f"{name}={s.topic}" for name, s in streams.items())
    prov = source(
        relative_to_root(path, root or path),
        topics,
        int(grid[0]),
        int(grid[-1]),
        "ns",
        len(grid),
        ts_drift_s=age_ns / 1e9,
    )
    return frames, tasks, {"source_file": path.name, "start_ns": int(start), "n_frames": len(grid)}, prov


def ingest_mcap(
    input_path: str | Path,
    output: str | Path,
    mapping_path: str | Path,
    skip_bad: bool = False,
    vcodec: str = "h264",
    shard: Shard | None = None,
) -> dict[str, Any]:
    """Convert one MCAP file or a folder of them (one episode each, in file-name order); returns the
    write summary. `shard` keeps only that contiguous block of the files."""
    src = Path(input_path)
    if not src.exists():
        raise FileNotFoundError(f"{src}: no such file or folder")
    files = sorted(src.glob("*.mcap")) if src.is_dir() else [src]
    if not files:
        raise IngestError(f"{src}: no .mcap files in this folder")
    n_all = len(files)
    mapping = load_mapping(mapping_path)
    # the schema comes from the first file of the whole folder, in every shard alike
    first_frames, first_tasks, first_meta, first_prov = read_episode(files[0], mapping, src)
    first_file = files[0]
    if shard is not None:
        files = shard.select(files)
        if not files:
            raise NoEpisodes(f"{src}: shard {shard.index}/{shard.count} of {n_all} file(s) is empty")
    feats = {
        "observation.state": vector_feature(
            first_frames["observation.state"].shape[1], mapping["state"].get("names")
        ),
        "action": vector_feature(first_frames["action"].shape[1], mapping["action"].get("names")),
    }
    for cam in mapping["cameras"]:
        feats[f"observation.images.{cam}"] = video_feature(
            *first_frames[f"observation.images.{cam}"].shape[1:3]
        )

    def episodes():
        for path in files:
            if path == first_file:
                yield Episode(
                    portable_path(path), first_frames, first_tasks, first_meta, provenance=first_prov
                )
                continue
            try:
                frames, tasks, meta, prov = read_episode(path, mapping, src)
            except IngestError as e:
                yield e
                continue
            yield Episode(portable_path(path), frames, tasks, meta, provenance=prov)

    card = {
        "source": f"MCAP logs {src.name}",
        "format": "mcap",
        "generated": False,
        "mapping": {k: v for k, v in mapping.items()},
    }
    if shard is not None:
        card["shard"] = shard.card(n_all)
    return write_episodes(
        episodes(),
        output,
        int(mapping["fps"]),
        feats,
        card,
        skip_bad=skip_bad,
        vcodec=vcodec,
        total=len(files),
    )
