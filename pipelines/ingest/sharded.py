"""Sharded ingestion: N workers each write one LeRobot dataset, merged by LeRobot's own aggregation.

    ingest_sharded("youcook2", {"annotations": ..., "video_dir": ...}, "datasets/yc2", shards=8, workers=2)
    # or, on a cluster, one array task per shard, then one merge:
    efm ingest youcook2 ANN VIDEOS out/shard-003-of-008 --shard 3/8    # task 3 of an array job
    efm ingest merge datasets/yc2 out/shard-*-of-008

Order rule: shard k holds the k-th contiguous block of the source's records in the reader's own
order (sorted video ids, label-file order, sorted file names, HDF5 row order, Minari ids, the
selected chess lines); the merge concatenates shards in index order, so the merged episodes are in
exactly the order of a single-process ingestion, with the same indices, tasks and statistics
(`lerobot.datasets.aggregate.aggregate_datasets` re-indexes episodes and tasks and aggregates the
per-shard statistics, as the single-process writer aggregates per-episode ones).

Resumption: every shard is written atomically (it exists whole or not at all) under
`.NAME.shards/`, with the request's fingerprint; a rerun of the same request reruns only the shards
that are missing (crashed), a different request starts clean. The merged dataset replaces the
output atomically; the shards are removed after a successful merge.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import shutil
from pathlib import Path
from typing import Any

from models.core.atomic_io import building, partial_dir, replace_dir
from pipelines.data.lerobot_writer import EFM_META
from pipelines.ingest.common import IngestError, NoEpisodes, Shard, check_output_dir

log = logging.getLogger(__name__)

INGESTERS = {  # format -> "module:function"; each takes output= and shard= keyword arguments
    "d4rl": "pipelines.ingest.d4rl:ingest_d4rl",
    "minari": "pipelines.ingest.minari_dir:ingest_minari",
    "mcap": "pipelines.ingest.mcap_logs:ingest_mcap",
    "youcook2": "pipelines.ingest.youcook2:ingest_youcook2",
    "ssv2": "pipelines.ingest.ssv2:ingest_ssv2",
    "chess-openings": "pipelines.ingest.chess_openings:ingest_chess_openings",
}


def ingester(fmt: str):
    if fmt not in INGESTERS:
        raise ValueError(f"unknown format {fmt!r} (known: {sorted(INGESTERS)})")
    module, fn = INGESTERS[fmt].split(":")
    return getattr(importlib.import_module(module), fn)


def shards_root(output: Path) -> Path:
    return output.parent / f".{output.name}.shards"


def shard_path(root: Path, shard: Shard) -> Path:
    return root / f"shard-{shard.index:03d}-of-{shard.count:03d}"


EMPTY = "empty_shard.json"  # the marker of a shard with no episodes (more shards than records, all bad)


def _is_dataset(path: Path) -> bool:
    return (path / "meta" / "info.json").exists() and (path / EFM_META / "card.json").exists()


def _complete(path: Path) -> bool:
    return _is_dataset(path) or (path / EMPTY).exists()


def _run_shard(args: tuple[str, dict, str, int, int]) -> dict[str, Any]:
    fmt, kwargs, path, k, n = args
    from pipelines.data.lerobot_writer import _quiet_libraries

    _quiet_libraries()
    try:
        summary = ingester(fmt)(output=path, shard=Shard(k, n), **kwargs)
    except NoEpisodes as e:  # not an error for one shard; the merge fails if every shard is empty
        with building(Path(path)) as tmp:
            (tmp / EMPTY).write_text(json.dumps({"shard": {"index": k, "count": n}, "reason": str(e)}))
        summary = {"episodes": 0, "frames": 0, "skipped": []}
    return {"shard": k, **summary}


def _input_stamp(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Size and modification time of every existing file or folder named in the arguments (and of
    a folder's entries), so that shards of changed inputs are not reused."""
    stamp = {}
    for key, value in kwargs.items():
        if not isinstance(value, (str, Path)) or not Path(value).exists():
            continue
        p = Path(value)
        entries = sorted(p.rglob("*")) if p.is_dir() else [p]
        stamp[key] = [
            (str(e.relative_to(p)) if p.is_dir() else e.name, e.stat().st_size, e.stat().st_mtime_ns)
            for e in entries
            if e.is_file()
        ]
    return stamp


def ingest_sharded(
    fmt: str, kwargs: dict[str, Any], output: str | Path, shards: int, workers: int = 0
) -> dict:
    """Ingest in `shards` shards over `workers` processes (0 = one per core), then merge into
    `output`. Returns the merged summary (episodes, frames, skipped, shards, reused_shards)."""
    from pipelines.job_pool import n_workers, spawn_pool

    output = Path(output).absolute()
    check_output_dir(output)
    root = shards_root(output)
    spec = {
        "format": fmt,
        "kwargs": {k: str(v) if isinstance(v, Path) else v for k, v in kwargs.items()},
        "shards": shards,
    }
    fingerprint = hashlib.sha256(
        json.dumps({**spec, "inputs": _input_stamp(kwargs)}, sort_keys=True, default=str).encode()
    ).hexdigest()[:16]
    spec_file = root / "request.json"
    if root.exists() and (
        not spec_file.exists() or json.loads(spec_file.read_text()).get("fingerprint") != fingerprint
    ):
        log.info("removing shards of a different request: %s", root)
        shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)
    spec_file.write_text(json.dumps({**spec, "fingerprint": fingerprint}, indent=2, default=str))
    paths = [shard_path(root, Shard(k, shards)) for k in range(shards)]
    todo = [k for k, p in enumerate(paths) if not _complete(p)]
    if len(todo) < shards:
        log.info("reusing %d complete shard(s) of an earlier run", shards - len(todo))
    jobs = [(fmt, kwargs, str(paths[k]), k, shards) for k in todo]
    w = min(n_workers(workers), max(1, len(jobs)))
    summaries: list[dict] = []
    if w == 1:
        for j in jobs:
            summaries.append(_run_shard(j))
    elif jobs:
        with spawn_pool(w) as pool:
            for res in pool.imap_unordered(_run_shard, jobs):
                log.info("shard %d/%d: %d episodes", res["shard"], shards, res["episodes"])
                summaries.append(res)
    if not any(_is_dataset(p) for p in paths):
        raise NoEpisodes(f"{output}: no episodes to write in any of the {shards} shards")
    merged = merge_shards(paths, output)
    shutil.rmtree(root, ignore_errors=True)
    return {**merged, "shards": shards, "reused_shards": shards - len(todo)}


def _efm_tables(path: Path):
    import pandas as pd

    eps = path / EFM_META / "episodes.parquet"
    seg = path / EFM_META / "segments.parquet"
    return (pd.read_parquet(eps) if eps.exists() else None), (pd.read_parquet(seg) if seg.exists() else None)


def _checked_shard_set(dirs: list[Path]) -> list[Path]:
    """The shard datasets in shard-index order (empty shards dropped), after checking that they are
    complete and form one whole set 0..N-1 of the same request (shards record K/N in their card)."""
    found: dict[int, Path] = {}
    count = None
    for d in dirs:
        if (d / EMPTY).exists():
            info = json.loads((d / EMPTY).read_text())["shard"]
        elif _is_dataset(d):
            info = json.loads((d / EFM_META / "card.json").read_text()).get("shard")
        else:
            raise IngestError(
                f"{d}: not a complete efm shard (no meta/info.json + {EFM_META}/card.json, no {EMPTY})"
            )
        if info is None:
            raise IngestError(
                f"{d}: not written as a shard (its card has no 'shard'; ingest with --shard K/N)"
            )
        if count is not None and info["count"] != count:
            raise IngestError(
                f"{d}: shard {info['index']}/{info['count']} does not belong to a set of {count}"
            )
        count = info["count"]
        if info["index"] in found:
            raise IngestError(f"{d}: shard {info['index']} given twice (also {found[info['index']]})")
        found[info["index"]] = d
    missing = sorted(set(range(count or 0)) - set(found))
    if missing:
        raise IngestError(
            f"shards {missing} of {count} are missing (a crashed array task?); rerun them first"
        )
    kept = [found[k] for k in range(count) if _is_dataset(found[k])]
    if not kept:
        raise NoEpisodes(f"all {count} shards are empty")
    return kept


INDEX_KEYS = ("index", "episode_index", "frame_index", "task_index")


def _recompute_index_stats(root: Path) -> None:
    """LeRobot's aggregation re-indexes `index`/`episode_index`/`task_index` but keeps each shard's
    statistics of them; recompute those from the merged frames as the writer does (per-episode
    statistics, then aggregate_stats), so they equal a single-process ingestion's."""
    import numpy as np
    import pandas as pd
    from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats
    from lerobot.datasets.io_utils import load_stats, write_stats

    info = json.loads((root / "meta" / "info.json").read_text())
    keys = [k for k in INDEX_KEYS if k in info["features"]]
    files = sorted((root / "data").glob("**/*.parquet"))
    data = pd.concat([pd.read_parquet(f, columns=keys) for f in files]).sort_values("index")
    per_episode = [
        compute_episode_stats({k: g[k].to_numpy() for k in keys}, {k: info["features"][k] for k in keys})
        for _, g in data.groupby("episode_index", sort=True)
    ]
    stats = load_stats(root) or {}
    stats.update(aggregate_stats(per_episode))
    write_stats({k: {s: np.asarray(v) for s, v in d.items()} for k, d in stats.items()}, root)


def merge_shards(shard_dirs: list[str | Path], output: str | Path) -> dict[str, Any]:
    """Merge shard datasets (in the given order) into `output` with LeRobot's aggregate_datasets;
    efm's sidecar tables (meta/efm: per-episode records, segments, card) are re-indexed the same way."""
    import pandas as pd
    from lerobot.datasets.aggregate import aggregate_datasets

    from pipelines.data.lerobot_writer import _quiet_libraries

    _quiet_libraries()
    output = Path(output).absolute()
    shard_dirs = _checked_shard_set([Path(d).absolute() for d in shard_dirs])
    check_output_dir(output)
    staging = partial_dir(output)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        aggregate_datasets(
            repo_ids=[f"efm/{d.name}" for d in shard_dirs],
            aggr_repo_id=f"efm/{output.name}",
            roots=shard_dirs,
            aggr_root=staging,
        )
        _recompute_index_stats(staging)
        episodes, segments, skipped, offset = [], [], [], 0
        cards = [json.loads((d / EFM_META / "card.json").read_text()) for d in shard_dirs]
        same = [{k: v for k, v in c.items() if k not in ("shard", "ingest")} for c in cards]
        for d, c in zip(shard_dirs[1:], same[1:], strict=True):
            if c != same[0]:
                raise IngestError(
                    f"{d}: written from another source or with other settings than {shard_dirs[0]}"
                )
        for d, card in zip(shard_dirs, cards, strict=True):
            eps, seg = _efm_tables(d)
            n = json.loads((d / "meta" / "info.json").read_text())["total_episodes"]
            if eps is not None:
                episodes.append(eps.assign(episode_index=eps["episode_index"] + offset))
            if seg is not None:
                segments.append(seg.assign(episode_index=seg["episode_index"] + offset))
            subsets = (
                json.loads((d / EFM_META / "subsets.json").read_text())
                if (d / EFM_META / "subsets.json").exists()
                else {}
            )
            if subsets:
                raise IngestError(f"{d}: has demo subsets; merging subset definitions is not supported")
            skipped += card.get("ingest", {}).get("skipped", [])
            offset += n
        meta = staging / EFM_META
        meta.mkdir(parents=True, exist_ok=True)
        if episodes:
            pd.concat(episodes, ignore_index=True).to_parquet(meta / "episodes.parquet", index=False)
        if segments:
            pd.concat(segments, ignore_index=True).to_parquet(meta / "segments.parquet", index=False)
        (meta / "subsets.json").write_text("{}")
        info = json.loads((staging / "meta" / "info.json").read_text())
        card = {k: v for k, v in cards[0].items() if k != "shard"}
        card["ingest"] = {
            "episodes": info["total_episodes"],
            "frames": info["total_frames"],
            "skipped": skipped,
        }
        card["merged_from"] = {
            "shards": len(shard_dirs),
            "with": "lerobot.datasets.aggregate.aggregate_datasets",
            "order": "shard index, then each shard's own order",
        }
        (meta / "card.json").write_text(json.dumps(card, indent=2, sort_keys=True, default=str))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    replace_dir(staging, output)
    log.info("merged %d shards into %s: %d episodes", len(shard_dirs), output, info["total_episodes"])
    return {"episodes": info["total_episodes"], "frames": info["total_frames"], "skipped": skipped}
