"""LeRobot's own dataset edits (split, merge, delete-episodes) with the efm sidecar carried over.

    efm dataset delete-episodes datasets/metaworld_demos /tmp/demos_pruned --episodes 3 7
    efm dataset split datasets/metaworld_demos /tmp/demos_split --splits '{"train": 0.8, "val": 0.2}'
    efm dataset merge /tmp/demos_merged /tmp/demos_split/train /tmp/demos_split/val

The edit itself is LeRobot's (`lerobot.datasets.dataset_tools.{split_dataset, merge_datasets,
delete_episodes}`, what `lerobot-edit-dataset` runs); those drop `meta/efm/`. Here the sidecar follows
the episodes with their new indices, the way LeRobot numbers them (delete: the kept episodes in order;
split: each split's episodes sorted; merge: the sources' episodes one after the other):
  * meta/efm/episodes.parquet: the rows of the kept episodes, every column as it was (whatever
    columns a writer added), `episode_index` renumbered, `fingerprint` carried (it is content-only);
  * meta/efm/segments.parquet: the segments of the kept episodes, renumbered;
  * meta/efm/subsets.json: each subset's episodes renumbered, in their order; episodes that left are
    dropped from it, tasks and subsets left empty are dropped; the card lists what was reduced;
  * meta/efm/card.json: the first source's card with the edit appended to `edits` (no time stamps).
Each source's sidecar must match its data (same episodes, same fingerprints), and after the edit every
output episode's data must still give its fingerprint; otherwise EditError and nothing is written.
Each output is built in a hidden sibling folder and renamed into place (replacing an earlier output
whole), so a path holds the old dataset or the new one, never half of one; a split's outputs are
renamed one after the other. A dataset without meta/efm/ (a LeRobot-written one) is edited as
LeRobot would and gets no sidecar.
"""

from __future__ import annotations

import json
import logging
import shutil
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

from models.core.atomic_io import partial_dir, replace_dir
from pipelines.config import EfmError
from pipelines.data.lerobot_writer import (
    EFM_META,
    _quiet_libraries,
    canonical_metadata,
    dataset_fingerprints,
    read_card,
)

log = logging.getLogger(__name__)


class EditError(EfmError):
    """A dataset edit was refused or failed; nothing was written. The message says why."""


@dataclass
class _Source:
    """One input dataset and its sidecar (episodes None: no meta/efm/, a foreign dataset)."""

    root: Path
    n_episodes: int
    fingerprints: dict[int, str]
    episodes: pd.DataFrame | None = None
    segments: pd.DataFrame | None = None
    subsets: dict[str, Any] = field(default_factory=dict)
    card: dict[str, Any] = field(default_factory=dict)


def _read_source(root: Path) -> _Source:
    info_path = root / "meta" / "info.json"
    if not info_path.exists():
        raise EditError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    n = int(json.loads(info_path.read_text())["total_episodes"])
    src = _Source(root, n, dataset_fingerprints(root))
    meta = root / EFM_META
    if not meta.is_dir():
        return src
    stale = f"{root}: its efm sidecar does not match its data (see `efm inspect validate {root}`)"
    if not (meta / "episodes.parquet").exists():
        raise EditError(f"{stale}: meta/efm/episodes.parquet is missing")
    src.episodes = pd.read_parquet(meta / "episodes.parquet")
    listed = sorted(src.episodes["episode_index"].astype(int)) if "episode_index" in src.episodes else []
    if listed != list(range(n)):
        raise EditError(
            f"{stale}: meta/efm/episodes.parquet lists other episodes than the dataset's 0..{n - 1}"
        )
    if "fingerprint" in src.episodes.columns:
        bad = [
            int(e)
            for e, f in zip(src.episodes["episode_index"], src.episodes["fingerprint"], strict=True)
            if src.fingerprints.get(int(e)) != f
        ]
        if bad:
            raise EditError(f"{stale}: the fingerprints of episodes {bad[:10]} differ from their data")
    if (meta / "segments.parquet").exists():
        src.segments = pd.read_parquet(meta / "segments.parquet")
    if (meta / "subsets.json").exists():
        src.subsets = json.loads((meta / "subsets.json").read_text())
    src.card = read_card(root)
    return src


def _sources(roots: list[Path]) -> list[_Source]:
    sources = [_read_source(r) for r in roots]
    with_sidecar = [s.episodes is not None for s in sources]
    if any(with_sidecar) and not all(with_sidecar):
        foreign = [str(s.root) for s, w in zip(sources, with_sidecar, strict=True) if not w]
        raise EditError(
            f"{', '.join(foreign)}: no efm sidecar (meta/efm/) while the other inputs have one; "
            "the merged sidecar would lack their episodes"
        )
    return sources


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"efm/{root.name}", root=root)


def _lerobot_edit(fn, *args, **kwargs):
    """Run one of LeRobot's edit functions; its refusals (ValueError) become EditError."""
    try:
        return fn(*args, **kwargs)
    except ValueError as e:
        raise EditError(f"lerobot {fn.__name__}: {e}") from e


# -- carrying the sidecar ----------------------------------------------------------------------------
def _carry(sources: list[_Source], origin: list[tuple[int, int]], out: Path, edit: dict[str, Any]) -> None:
    """Write meta/efm/ into the edited dataset `out`, whose episode `new` is episode `origin[new][1]`
    of `sources[origin[new][0]]`; then check every output episode's data against its fingerprint."""
    if sources[0].episodes is None:
        return  # foreign inputs: LeRobot's result as it is
    new_of = {so: new for new, so in enumerate(origin)}
    episodes, segments = [], []
    for s, src in enumerate(sources):
        renumber = {old: new_of[(s, old)] for old in range(src.n_episodes) if (s, old) in new_of}
        rows = src.episodes[src.episodes["episode_index"].astype(int).isin(renumber)].copy()
        rows["fingerprint"] = [src.fingerprints[int(e)] for e in rows["episode_index"]]
        rows["episode_index"] = rows["episode_index"].astype(int).map(renumber)
        episodes.append(rows)
        if src.segments is not None:
            seg = src.segments[src.segments["episode_index"].astype(int).isin(renumber)].copy()
            seg["episode_index"] = seg["episode_index"].astype(int).map(renumber)
            segments.append(seg)
    table = pd.concat(episodes, ignore_index=True).sort_values(
        "episode_index", kind="stable", ignore_index=True
    )
    have = dataset_fingerprints(out)
    moved = [
        int(e)
        for e, f in zip(table["episode_index"], table["fingerprint"], strict=True)
        if have.get(int(e)) != f
    ]
    if moved or len(have) != len(origin):
        raise EditError(
            f"lerobot {edit['op']}: the edited data of episodes {moved[:10]} differs from the source "
            f"episodes it should copy ({len(have)} episodes for {len(origin)} kept); nothing was written"
        )
    subsets, note = _carry_subsets(sources, new_of)
    edit = {**edit, **({"subsets": note} if note else {})}
    card = dict(sources[0].card)
    card["edits"] = [*card.get("edits", []), edit]
    meta = out / EFM_META
    meta.mkdir(parents=True, exist_ok=True)
    table.to_parquet(meta / "episodes.parquet", index=False)
    if segments:
        seg = pd.concat(segments, ignore_index=True).sort_values(
            "episode_index", kind="stable", ignore_index=True
        )
        seg.to_parquet(meta / "segments.parquet", index=False)
    (meta / "subsets.json").write_text(json.dumps(subsets, indent=2, sort_keys=True))
    (meta / "card.json").write_text(json.dumps(card, indent=2, sort_keys=True, default=str))


def _carry_subsets(sources: list[_Source], new_of: dict[tuple[int, int], int]) -> tuple[dict, dict]:
    """Renumbered subsets and a note of what changed: {"reduced": {subset: {task: episodes lost}},
    "dropped": [subsets left empty], "joined": {subset: [tasks found in more than one source]}}."""
    subsets: dict[str, Any] = {}
    reduced: dict[str, dict[str, int]] = {}
    joined: dict[str, list[str]] = {}
    for s, src in enumerate(sources):
        for name, sub in src.subsets.items():
            merged = subsets.setdefault(
                name, {**{k: v for k, v in sub.items() if k != "episodes"}, "episodes": {}}
            )
            for task, eps in sub.get("episodes", {}).items():
                kept = [new_of[(s, int(e))] for e in eps if (s, int(e)) in new_of]
                if len(kept) < len(eps):
                    reduced.setdefault(name, {})[task] = (
                        reduced.get(name, {}).get(task, 0) + len(eps) - len(kept)
                    )
                if kept and task in merged["episodes"]:
                    joined.setdefault(name, []).append(task)
                if kept:
                    merged["episodes"][task] = [*merged["episodes"].get(task, []), *kept]
    dropped = sorted(n for n, sub in subsets.items() if not sub["episodes"])
    for name in dropped:
        del subsets[name]
    note = {k: v for k, v in (("reduced", reduced), ("dropped", dropped), ("joined", joined)) if v}
    for name, tasks in reduced.items():
        log.warning(
            "subset %r lost episodes in the edit (tasks: %s)%s",
            name,
            sorted(tasks),
            " and is dropped" if name in dropped else "",
        )
    return subsets, note


def _edit_record(op: str, fn: str, **details: Any) -> dict[str, Any]:
    return {
        "op": op,
        "with": f"lerobot.datasets.dataset_tools.{fn}",
        "lerobot": metadata.version("lerobot"),
        **details,
    }


# -- the three edits -----------------------------------------------------------------------------------
def delete_episodes(source: str | Path, episodes: list[int], output: str | Path) -> Path:
    """`source` without `episodes`, written to `output` (which may be `source` itself)."""
    from lerobot.datasets.dataset_tools import delete_episodes as lerobot_delete

    _quiet_libraries()
    source, output = Path(source).absolute(), Path(output).absolute()
    (src,) = _sources([source])
    gone = sorted(set(int(e) for e in episodes))
    origin = [(0, e) for e in range(src.n_episodes) if e not in gone]
    staging = partial_dir(output)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        _lerobot_edit(lerobot_delete, _load(source), gone, output_dir=staging, repo_id=f"efm/{output.name}")
        canonical_metadata(staging)
        _carry(
            [src],
            origin,
            staging,
            _edit_record("delete_episodes", "delete_episodes", source=source.name, deleted=gone),
        )
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    replace_dir(staging, output)
    log.info("deleted %d episodes: %s (%d episodes)", len(gone), output, len(origin))
    return output


def split(source: str | Path, splits: dict[str, float | list[int]], output: str | Path) -> dict[str, Path]:
    """Split `source` into `output/<name>` for each split: a list of episode indices, or a fraction of
    the episodes (all values fractions, taken in order as LeRobot does)."""
    from lerobot.datasets.dataset_tools import _fractions_to_episode_indices, split_dataset

    _quiet_libraries()
    source, output = Path(source).absolute(), Path(output).absolute()
    (src,) = _sources([source])
    if splits and all(isinstance(v, float) for v in splits.values()):
        splits = _lerobot_edit(_fractions_to_episode_indices, src.n_episodes, splits)
    splits = {name: [int(e) for e in eps] for name, eps in splits.items()}
    staging = partial_dir(output)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        _lerobot_edit(split_dataset, _load(source), splits, output_dir=staging)
        for name, eps in splits.items():
            canonical_metadata(staging / name)
            _carry(
                [src],
                [(0, e) for e in sorted(eps)],
                staging / name,
                _edit_record("split", "split_dataset", source=source.name, split=name, episodes=sorted(eps)),
            )
        output.mkdir(parents=True, exist_ok=True)
        for name in splits:
            replace_dir(staging / name, output / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log.info("split %s into %s", source, ", ".join(f"{n} ({len(e)} episodes)" for n, e in splits.items()))
    return {name: output / name for name in splits}


def merge(sources: list[str | Path], output: str | Path) -> Path:
    """The episodes of `sources`, one source after the other, written to `output`."""
    from lerobot.datasets.dataset_tools import merge_datasets

    _quiet_libraries()
    roots, output = [Path(s).absolute() for s in sources], Path(output).absolute()
    if len(roots) < 2:
        raise EditError("merge needs at least two datasets")
    srcs = _sources(roots)
    origin = [(s, e) for s, src in enumerate(srcs) for e in range(src.n_episodes)]
    staging = partial_dir(output)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        _lerobot_edit(merge_datasets, [_load(r) for r in roots], f"efm/{output.name}", output_dir=staging)
        canonical_metadata(staging)
        parts = [
            {
                "name": s.root.name,
                "episodes": s.n_episodes,
                **({"card": s.card} if s.card != srcs[0].card else {}),
            }
            for s in srcs
        ]
        _carry(srcs, origin, staging, _edit_record("merge", "merge_datasets", sources=parts))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    replace_dir(staging, output)
    log.info("merged %d datasets into %s (%d episodes)", len(roots), output, len(origin))
    return output
