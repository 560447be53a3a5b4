"""`efm ingest minari DATASET_DIR OUTPUT_DIR`: a local Minari dataset into a LeRobot dataset.

DATASET_DIR is a Minari dataset folder (holding `data/`) or its `data/` folder. Minari stores
N+1 observations per episode of N steps: frame t gets observation t and action t; the final
observation is kept in the metadata only as `final_observation` length (it has no action).
Dict observations are flattened into named features: Box leaves become `observation.<path>`,
image-like uint8 (H, W, 3) leaves become `observation.images.<path>`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipelines.config import portable_path
from pipelines.data.lerobot_writer import vector_feature, video_feature
from pipelines.data.provenance import relative_to_root, source
from pipelines.ingest.common import Episode, IngestError, Shard, write_episodes


def _data_dir(path: Path) -> Path:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such Minari dataset folder")
    for cand in (path, path / "data"):
        if (cand / "metadata.json").exists():
            return cand
    raise IngestError(f"{path}: not a Minari dataset (no metadata.json here or in data/)")


def _leaves(space, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted path, Box space) for every leaf of a (possibly nested) Dict space."""
    import gymnasium as gym

    if isinstance(space, gym.spaces.Dict):
        return [leaf for k, sub in space.spaces.items() for leaf in _leaves(sub, f"{prefix}{k}.")]
    if isinstance(space, gym.spaces.Box):
        return [(prefix[:-1], space)]
    if isinstance(space, gym.spaces.Discrete):
        return [(prefix[:-1], space)]
    raise IngestError(
        f"unsupported observation/action space {type(space).__name__} at {prefix[:-1] or 'root'!r}"
    )


def _pick(value, dotted: str):
    for part in filter(None, dotted.split(".")):
        value = value[part]
    return np.asarray(value)


def _is_image(space) -> bool:
    return getattr(space, "dtype", None) == np.uint8 and len(space.shape) == 3 and space.shape[-1] == 3


def _feature_name(kind: str, dotted: str, image: bool) -> str:
    if image:
        return f"observation.images.{dotted or 'image'}"
    return f"{kind}.{dotted}" if dotted else ("observation.state" if kind == "observation" else "action")


def _features(ds) -> tuple[dict[str, dict], list[tuple[str, str, str]]]:
    """The dataset's features and how each is read: (feature, "observation" | "action", dotted path)."""
    feats: dict[str, dict] = {}
    mapping: list[tuple[str, str, str]] = []  # (feature, kind, dotted)
    for kind, leaves in (
        ("observation", _leaves(ds.observation_space)),
        ("action", _leaves(ds.action_space)),
    ):
        for dotted, space in leaves:
            image = kind == "observation" and _is_image(space)
            name = _feature_name(kind, dotted, image)
            if image:
                feats[name] = video_feature(*space.shape[:2])
            else:
                dim = int(np.prod(space.shape, dtype=int)) if space.shape else 1
                feats[name] = vector_feature(dim)
            mapping.append((name, kind, dotted))
    feats["next.reward"] = vector_feature(1, ["reward"])
    feats["next.done"] = vector_feature(1, ["done"], dtype="bool")
    return feats, mapping


def _frames(ep, record: str, feats: dict, mapping: list) -> dict[str, np.ndarray]:
    """One episode's frames (observation t and action t for each of its N steps); IngestError naming
    the episode when an observation does not have N + 1 entries."""
    n = len(ep.rewards)
    frames: dict[str, np.ndarray] = {}
    for name, kind, dotted in mapping:
        arr = _pick(ep.observations if kind == "observation" else ep.actions, dotted)
        if kind == "observation":
            if len(arr) != n + 1:
                raise IngestError(
                    f"{record}: observation {dotted or 'root'!r} has {len(arr)} entries, expected {n + 1} (N+1)"
                )
            arr = arr[:n]
        frames[name] = arr if feats[name]["dtype"] == "video" else arr.reshape(len(arr), -1)
    return frames


def _episodes(ds, ids: list[int], feats: dict, mapping: list, data_dir: Path, data_file: str, task: str):
    """An Episode per Minari episode id, or the IngestError of one that cannot be read."""
    for ep in ds.iterate_episodes(episode_indices=ids):
        record = f"{portable_path(data_dir)}: episode {ep.id}"
        n = len(ep.rewards)
        try:
            frames = _frames(ep, record, feats, mapping)
        except (KeyError, IndexError) as e:
            yield IngestError(f"{record}: cannot read {e}")
            continue
        except IngestError as e:
            yield e
            continue
        frames["next.reward"] = np.asarray(ep.rewards).reshape(-1, 1)
        done = np.logical_or(ep.terminations, ep.truncations).reshape(-1, 1)
        frames["next.done"] = done
        yield Episode(
            record,
            frames,
            task,
            {
                "source_episode": int(ep.id),
                "terminated": bool(np.asarray(ep.terminations)[-1]) if n else False,
            },
            provenance=source(data_file, f"episode {int(ep.id)}", 0, n, "step", n),
        )


def ingest_minari(
    input_path: str | Path,
    output: str | Path,
    fps: int = 30,
    task: str | None = None,
    skip_bad: bool = False,
    vcodec: str = "h264",
    shard: Shard | None = None,
) -> dict[str, Any]:
    """Convert a local Minari dataset; returns the write summary. `shard` keeps only that
    contiguous block of its episodes (in id order)."""
    from minari import MinariDataset

    data_dir = _data_dir(Path(input_path))
    try:
        ds = MinariDataset(data_dir)
    except (OSError, ValueError, KeyError) as e:
        raise IngestError(f"{data_dir}: cannot open Minari dataset: {e}") from e
    feats, mapping = _features(ds)
    task = task or ds.spec.dataset_id
    ids = [int(i) for i in ds.episode_indices]
    # the episodes' file (Minari's HDF5 backend: data/main_data.hdf5), relative to the folder given
    main = data_dir / "main_data.hdf5"
    data_file = relative_to_root(main if main.exists() else data_dir, input_path) or data_dir.name
    if shard is not None:
        ids = shard.select(ids)
    card = {"source": f"Minari dataset {ds.spec.dataset_id}", "format": "minari", "generated": False}
    if shard is not None:
        card["shard"] = shard.card(ds.total_episodes)
    episodes = _episodes(ds, ids, feats, mapping, data_dir, data_file, task)
    return write_episodes(
        episodes, output, fps, feats, card, skip_bad=skip_bad, vcodec=vcodec, total=len(ids)
    )
