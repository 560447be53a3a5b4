"""The one place that writes LeRobot v3.0 datasets.

`EpisodeWriter` wraps LeRobot's own `LeRobotDataset.create -> add_frame -> save_episode ->
finalize` and adds what conversions need:
  * atomic output: everything is written into a hidden sibling folder and moved into place
    only after `finalize()`; an exception or interrupt removes it, so the output path holds
    either the previous complete dataset or the new complete one, never a half-written one;
  * reruns start clean: a stale partial folder from a crashed run is removed first, and an
    existing output is replaced whole (never appended to), so episodes are never duplicated;
  * validation of every episode before any frame reaches LeRobot (lengths, NaN/Inf, empty);
  * project metadata beside LeRobot's (`meta/efm/`): per-episode records with each episode's
    provenance (`pipelines.data.provenance`: source file, record, start/end), named demo subsets,
    and a provenance card; each record carries the episode's content `fingerprint`
    (`episode_fingerprints`), so a sidecar that no longer belongs to its data is found by
    `efm inspect validate` (EFM-SD008) even where the episode counts still agree;
  * fidelity, as part of writing: after `finalize()` and before the move into place, every episode
    is re-read and compared with what was handed in (`pipelines.data.fidelity`: max abs error per
    feature, frames written vs source, timestamp drift), stored beside its provenance.
Video frames are encoded while they arrive (LeRobot's streaming encoder), so memory does not
grow with the number of episodes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import shutil
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from models.core.atomic_io import partial_dir, replace_dir
from pipelines.config import EfmError
from pipelines.data import fidelity

log = logging.getLogger(__name__)
EFM_META = Path("meta") / "efm"


def canonical_stats(root: str | Path) -> None:
    """Rewrite `root`/meta/stats.json (in LeRobot's own JSON layout) with its features in info.json's
    order. LeRobot aggregates per-episode stats over a *set* of feature names, so the file's key
    order, and with it its bytes and DVC's hash of the dataset, otherwise changes from one Python
    process to the next (string hashing is salted per process)."""
    from lerobot.utils.io_utils import write_json

    root = Path(root)
    path = root / "meta" / "stats.json"
    if not path.exists():
        return
    stats = json.loads(path.read_text())
    order = {k: i for i, k in enumerate(json.loads((root / "meta" / "info.json").read_text())["features"])}
    write_json({k: stats[k] for k in sorted(stats, key=lambda k: (order.get(k, len(order)), k))}, path)


def canonical_episode_tasks(root: str | Path) -> None:
    """Rewrite the `tasks` lists of `root`/meta/episodes/*/*.parquet in task-index order. LeRobot
    stores each episode's tasks as list(set(...)), whose order changes from one process to the next
    (string hashing is salted per process)."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(root)
    tasks = pd.read_parquet(root / "meta" / "tasks.parquet")
    if "task" not in tasks.columns:
        tasks = tasks.reset_index()
    index = dict(zip(tasks["task"].astype(str), tasks["task_index"].astype(int), strict=True))
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        table = pq.read_table(path)
        if "tasks" not in table.column_names:
            continue
        given = table.column("tasks").to_pylist()
        if all(len(t) <= 1 for t in given):
            continue  # nothing to order (a file is rewritten on its content alone, never on an order)
        lists = [sorted(t, key=lambda x: (index.get(x, len(index)), x)) for t in given]
        i = table.column_names.index("tasks")
        table = table.set_column(i, table.schema.field(i), pa.array(lists, type=table.schema.field(i).type))
        pq.write_table(table, path)


def canonical_metadata(root: str | Path) -> None:
    """LeRobot's metadata files of `root` in an order that does not depend on the process: stats.json
    keys (canonical_stats) and each episode's task list (canonical_episode_tasks)."""
    canonical_stats(root)
    if (Path(root) / "meta" / "tasks.parquet").exists():
        canonical_episode_tasks(root)


class EpisodeError(EfmError, ValueError):
    """An episode's data is invalid; the message names the record and what is wrong."""


def _quiet_libraries() -> None:
    import av

    import datasets

    datasets.disable_progress_bars()  # one bar per save_episode otherwise; ours shows episodes

    # LeRobot restores FFmpeg's own terminal logger after each encode; its level is libav's.
    av.logging.set_libav_level(av.logging.ERROR)


def vector_feature(dim: int, names: Sequence[str] | None = None, dtype: str = "float32") -> dict:
    if names is not None and len(names) != dim:
        raise ValueError(f"{len(names)} names for a feature of size {dim}")
    return {"dtype": dtype, "shape": (dim,), "names": list(names) if names is not None else None}


def video_feature(height: int, width: int) -> dict:
    return {"dtype": "video", "shape": (height, width, 3), "names": ["height", "width", "channels"]}


def check_episode(frames: Mapping[str, np.ndarray], features: Mapping[str, dict], record: str) -> int:
    """Validate one episode's arrays against `features`; returns its length.

    Raises EpisodeError naming `record` and the key for: a missing or unexpected key, an empty
    episode, lengths that differ between keys, a wrong per-frame shape, NaN/Inf in numbers.
    """
    missing = sorted(set(features) - set(frames))
    extra = sorted(set(frames) - set(features))
    if missing or extra:
        raise EpisodeError(f"{record}: missing keys {missing}, unexpected keys {extra}")
    lengths = {k: len(v) for k, v in frames.items()}
    if set(lengths.values()) == {0}:
        raise EpisodeError(f"{record}: empty episode (0 frames)")
    if len(set(lengths.values())) != 1:
        raise EpisodeError(f"{record}: keys have different numbers of frames: {lengths}")
    n = next(iter(lengths.values()))
    for key, spec in features.items():
        arr = frames[key]
        want = tuple(spec["shape"])
        if tuple(arr.shape[1:]) != want:
            raise EpisodeError(f"{record}: {key}: per-frame shape {tuple(arr.shape[1:])}, expected {want}")
        if spec["dtype"] in ("float32", "float64") and not np.isfinite(arr).all():
            bad = np.argwhere(~np.isfinite(arr.reshape(n, -1)))[0]
            raise EpisodeError(
                f"{record}: {key}: non-finite value {arr.reshape(n, -1)[tuple(bad)]} at frame {bad[0]}"
            )
    return n


class EpisodeWriter:
    """Write episodes into a new LeRobot dataset at `output_dir`, atomically.

    Use as a context manager; the dataset appears at `output_dir` when the block exits
    without an exception.
    """

    def __init__(
        self,
        output_dir: str | Path,
        fps: int,
        features: dict[str, dict],
        repo_id: str | None = None,
        robot_type: str | None = None,
        vcodec: str = "h264",
        crf: int = 18,
        card: dict[str, Any] | None = None,
    ):
        self.output_dir = Path(output_dir).absolute()
        self.stage_dir = partial_dir(self.output_dir)
        self.fps, self.features = int(fps), features
        self.repo_id = repo_id or f"efm/{self.output_dir.name}"
        self.robot_type, self.vcodec, self.crf = robot_type, vcodec, crf
        self.card = dict(card or {})
        self.episodes: list[dict[str, Any]] = []
        self.subsets: dict[str, Any] = {}
        self.segments: list[dict[str, Any]] = []
        self._sources: list[dict[str, Any]] = []  # per episode: source frame count and timestamp drift
        self._ds = None
        self._ref_dir: Path | None = None  # temporary (outside the output): fidelity references

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> EpisodeWriter:
        from lerobot.configs.video import RGBEncoderConfig
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        _quiet_libraries()
        if self.stage_dir.exists():
            log.info("removing partial output of an earlier, interrupted run: %s", self.stage_dir)
            shutil.rmtree(self.stage_dir)
        self.output_dir.parent.mkdir(parents=True, exist_ok=True)
        has_video = any(f["dtype"] == "video" for f in self.features.values())
        self._ds = LeRobotDataset.create(
            repo_id=self.repo_id,
            fps=self.fps,
            features=self.features,
            root=self.stage_dir,
            robot_type=self.robot_type,
            use_videos=True,
            rgb_encoder=RGBEncoderConfig(vcodec=self.vcodec, crf=self.crf),
            streaming_encoding=has_video,
        )
        self._ref_dir = Path(tempfile.mkdtemp(prefix="efm-fidelity-"))
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self._abort()
            return
        try:
            self._ds.finalize()
            canonical_metadata(self.stage_dir)
            self._measure_fidelity()
            self._write_efm_meta()
        except BaseException:
            self._abort()
            raise
        finally:
            self._drop_references()
        self._move_into_place()

    def _measure_fidelity(self) -> None:
        """Re-read the finalized episodes and add their fidelity columns (pipelines.data.fidelity);
        a frame count that differs from the source's is logged (and reported by `efm inspect validate`)."""
        for row, fid in zip(
            self.episodes, fidelity.measure(self.stage_dir, self._ref_dir, self._sources), strict=True
        ):
            row.update(fid)
            if fid["fidelity_frames_written"] != fid["fidelity_frames_source"]:
                log.warning(
                    "%s: %d frames written, the source has %d",
                    row["record"],
                    fid["fidelity_frames_written"],
                    fid["fidelity_frames_source"],
                )

    def _drop_references(self) -> None:
        if self._ref_dir is not None:
            shutil.rmtree(self._ref_dir, ignore_errors=True)

    def _abort(self) -> None:
        # LeRobot's writer finalizes itself on garbage collection, which would write metadata into
        # (and so recreate) the removed folder later; finalize it now, then remove everything.
        try:
            if self._ds is not None:
                self._ds.writer.cancel_pending_videos()
                with contextlib.suppress(Exception):
                    self._ds.finalize()
        finally:
            shutil.rmtree(self.stage_dir, ignore_errors=True)
            self._drop_references()

    def _move_into_place(self) -> None:
        replace_dir(self.stage_dir, self.output_dir)
        log.info("wrote %d episodes to %s", len(self.episodes), self.output_dir)

    # -- writing ---------------------------------------------------------------------------
    def add_episode(
        self,
        frames: Mapping[str, np.ndarray],
        task: str | Sequence[str],
        record: str,
        metadata: Mapping[str, Any] | None = None,
        segments: Sequence[Mapping[str, Any]] = (),
        provenance: Mapping[str, Any] | None = None,
    ) -> int:
        """Validate and write one episode held in memory; returns its episode index.

        `frames` maps every feature to an array of shape (T, *feature_shape); `task` is one
        instruction for the whole episode or one per frame. Invalid data raises EpisodeError
        before anything is written. `segments` are rows of the episode's segment table
        (e.g. {"level": 0, "start_s": ..., "end_s": ..., "sentence": ...}). `provenance`: where the
        episode came from, made by `pipelines.data.provenance.source` (stored as sidecar columns).
        Fidelity is measured against `frames` as given (before the cast to the feature dtypes).
        """
        n = check_episode(frames, self.features, record)
        tasks = [task] * n if isinstance(task, str) else list(task)
        if len(tasks) != n or not all(isinstance(t, str) and t for t in tasks):
            raise EpisodeError(f"{record}: need one non-empty task string per frame ({n}), got {len(tasks)}")
        casted = {
            k: np.asarray(
                v, dtype=np.uint8 if self.features[k]["dtype"] == "video" else self.features[k]["dtype"]
            )
            for k, v in frames.items()
        }
        stream = ({**{k: v[i] for k, v in casted.items()}, "task": tasks[i]} for i in range(n))
        ref = fidelity.EpisodeReference(self.features)
        for i in range(n):
            ref.add({k: v[i] for k, v in frames.items()})
        return self.add_episode_stream(
            stream, record, metadata, segments, validated=True, provenance=provenance, reference=ref
        )

    def add_episode_stream(
        self,
        frames: Iterable[Mapping[str, Any]],
        record: str,
        metadata: Mapping[str, Any] | None = None,
        segments: Sequence[Mapping[str, Any]] = (),
        validated: bool = False,
        provenance: Mapping[str, Any] | None = None,
        reference: fidelity.EpisodeReference | None = None,
    ) -> int:
        """Write one episode from an iterator of per-frame dicts (every feature plus "task", and
        optionally `fidelity.SOURCE_DRIFT_KEY`, which is not written); `provenance` as in add_episode.
        (`validated`: the frames were already checked whole, by add_episode, which also hands in
        the fidelity `reference` of the source frames.)

        Memory stays at one frame (videos are encoded as frames arrive), so an episode may be
        longer than memory. A frame that fails validation, or an exception raised by the
        iterator, discards the whole episode (nothing of it is written) and propagates.
        """
        index = len(self.episodes)
        n = 0
        tasks: dict[str, None] = {}  # the episode's tasks in order of first appearance
        own_ref = reference is None
        ref = fidelity.EpisodeReference(self.features) if own_ref else reference
        try:
            for n, frame in enumerate(frames, start=1):
                if not validated:
                    self._check_frame(frame, record, n - 1)
                if own_ref:
                    ref.add(frame)
                self._wait_for_encoder()
                tasks.setdefault(frame["task"])
                self._ds.add_frame({k: v for k, v in frame.items() if k != fidelity.SOURCE_DRIFT_KEY})
            if n == 0:
                raise EpisodeError(f"{record}: empty episode (0 frames)")
            if n == 1 and any(f["dtype"] == "video" for f in self.features.values()):
                # LeRobot 0.6.1 fails at finalize (stats shapes / video concatenation) on these.
                raise EpisodeError(
                    f"{record}: a 1-frame episode with video is not supported by LeRobot 0.6.1"
                )
            dropped = dict(getattr(self._encoder, "_dropped_frames", {}) or {})
            if dropped:
                raise EpisodeError(
                    f"{record}: the video encoder dropped frames {dropped}; nothing was written"
                )
        except BaseException:
            if n:
                self._ds.writer.clear_episode_buffer()
            raise
        prov = dict(provenance or {})
        source_frames, drift = prov.pop("source_frames", n), prov.pop("source_ts_drift_s", None)
        self._register_tasks(list(tasks))
        self._ds.save_episode()
        ref.save(self._ref_dir / f"{index}.npz")
        self._sources.append(
            {"frames": source_frames, "ts_drift_s": drift if drift is not None else ref.source_drift}
        )
        self.episodes.append(
            {"episode_index": index, "record": record, "length": n, **(metadata or {}), **prov}
        )
        self.segments.extend({"episode_index": index, **seg} for seg in segments)
        return index

    def _register_tasks(self, tasks: list[str]) -> None:
        """Give the episode's new tasks their task indices in order of first appearance (in episode
        order, then frame order). LeRobot's save_episode registers them from a *set*, whose order
        changes with the process's string-hash seed, and with it meta/tasks.parquet and every
        task_index; registered here first, they are already known when it does."""
        meta = self._ds.meta
        new = [t for t in tasks if meta.tasks is None or meta.get_task_index(t) is None]
        if new:
            meta.save_episode_tasks(new)

    def _check_frame(self, frame: Mapping[str, Any], record: str, i: int) -> None:
        task = frame.get("task")
        if not isinstance(task, str) or not task:
            raise EpisodeError(f"{record}: frame {i}: needs a non-empty 'task' string, got {task!r}")
        for key, spec in self.features.items():
            if key not in frame:
                raise EpisodeError(f"{record}: frame {i}: missing key {key!r}")
            v = frame[key]
            if spec["dtype"] == "video":
                if getattr(v, "shape", None) != tuple(spec["shape"]):
                    raise EpisodeError(
                        f"{record}: frame {i}: {key}: image shape {getattr(v, 'shape', None)}, "
                        f"expected {tuple(spec['shape'])}"
                    )
            elif spec["dtype"] in ("float32", "float64") and not np.isfinite(v).all():
                raise EpisodeError(f"{record}: {key}: non-finite value at frame {i}")

    @property
    def _encoder(self):
        return getattr(self._ds.writer, "_streaming_encoder", None)

    def _wait_for_encoder(self) -> None:
        """Backpressure: LeRobot's streaming encoder drops a frame when its queue is full (made
        for live recording); offline conversion instead waits until the encoder has room."""
        enc = self._encoder
        queues = getattr(enc, "_frame_queues", None) or {}
        while any(q.full() for q in queues.values()):
            time.sleep(0.002)

    def set_subsets(self, subsets: dict[str, Any]) -> None:
        self.subsets = subsets

    def _write_efm_meta(self) -> None:
        import pandas as pd

        meta = self.stage_dir / EFM_META
        meta.mkdir(parents=True, exist_ok=True)
        prints = dataset_fingerprints(self.stage_dir)  # from the files LeRobot wrote, as validate reads them
        for row in self.episodes:
            row["fingerprint"] = prints[row["episode_index"]]
        pd.DataFrame(self.episodes).to_parquet(meta / "episodes.parquet", index=False)
        if self.segments:
            pd.DataFrame(self.segments).to_parquet(meta / "segments.parquet", index=False)
        (meta / "subsets.json").write_text(json.dumps(self.subsets, indent=2, sort_keys=True))
        (meta / "card.json").write_text(json.dumps(self.card, indent=2, sort_keys=True, default=str))


# Columns a LeRobot edit renumbers (episode_index, index, task_index) or that follow from the length
# (frame_index, timestamp): left out of the fingerprint, which must survive split/merge/delete.
_BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def episode_fingerprints(data, tasks, features: Mapping[str, dict]) -> dict[int, str]:
    """episode_index -> 16 hex digits of sha256 over the episode's length, its frames' task strings and
    the values of every non-video feature, in frame order.

    Content only: LeRobot's split, merge and delete-episodes renumber episodes, frames and tasks but
    copy values, so an episode keeps its fingerprint across them; an edited or reordered dataset next
    to an old sidecar does not. `data`: the frames (columns episode_index, frame_index, task_index and
    the features), `tasks`: meta/tasks.parquet as columns task, task_index. Datasets whose only
    features are videos are fingerprinted by length and tasks alone (their pixels are not hashed).
    """
    keys = sorted(
        k
        for k, f in features.items()
        if f["dtype"] not in ("video", "image") and k not in _BOOKKEEPING and k in data.columns
    )
    task_of = dict(zip(tasks["task_index"].astype(int), tasks["task"].astype(str), strict=True))
    data = data.sort_values(["episode_index", "frame_index"], kind="stable")
    episode = data["episode_index"].to_numpy()
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])  # first row of each episode
    ends = np.r_[starts[1:], len(episode)]
    values = {k: _feature_values(data[k], features[k]["dtype"]) for k in keys}
    task_names = np.array(
        [task_of.get(int(t), f"<task_index {int(t)}>") for t in data["task_index"]], dtype=object
    )
    out = {}
    for a, b in zip(starts, ends, strict=True):
        h = hashlib.sha256(f"length {b - a}\n".encode())
        h.update("\x1f".join(task_names[a:b]).encode())
        for k in keys:
            h.update(f"\n{k}\n".encode())
            h.update(np.ascontiguousarray(values[k][a:b]).tobytes())
        out[int(episode[a])] = h.hexdigest()[:16]
    return out


def _feature_values(column, dtype: str) -> np.ndarray:
    """One feature's values as an array (frames, *shape); a dtype numpy lacks (e.g. string) as text."""
    try:
        np_dtype = np.dtype(dtype)
    except TypeError:
        return np.array([str(v) for v in column], dtype=np.str_)
    if column.dtype == object:  # list-valued features: one array per frame
        return np.asarray(column.tolist(), dtype=np_dtype)
    return column.to_numpy(dtype=np_dtype)


def dataset_fingerprints(root: str | Path) -> dict[int, str]:
    """`episode_fingerprints` of the dataset at `root`, read from its data files and task table."""
    import pandas as pd

    root = Path(root)
    features = json.loads((root / "meta" / "info.json").read_text())["features"]
    keys = [k for k, f in features.items() if f["dtype"] not in ("video", "image")]
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    data = pd.concat([pd.read_parquet(f, columns=keys) for f in files], ignore_index=True)
    tasks = pd.read_parquet(root / "meta" / "tasks.parquet")
    if "task" not in tasks.columns:
        tasks = tasks.reset_index()
    return episode_fingerprints(data, tasks, features)


def read_efm_episodes(root: str | Path):
    """The per-episode records written beside a dataset (a DataFrame), or None for foreign datasets."""
    import pandas as pd

    path = Path(root) / EFM_META / "episodes.parquet"
    return pd.read_parquet(path) if path.exists() else None


def read_segments(root: str | Path):
    """The segment table beside a dataset (episode_index, level, start_s, end_s, sentence, ...) or None."""
    import pandas as pd

    path = Path(root) / EFM_META / "segments.parquet"
    return pd.read_parquet(path) if path.exists() else None


def read_card(root: str | Path) -> dict[str, Any]:
    path = Path(root) / EFM_META / "card.json"
    return json.loads(path.read_text()) if path.exists() else {}
