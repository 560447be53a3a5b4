"""Where each episode came from: the provenance columns of `meta/efm/episodes.parquet`.

Every ingester hands the writer, per episode, a dict made by `source(...)`; the writer stores it as
these sidecar columns (one row per episode), next to the fidelity columns it measures itself
(`pipelines.data.fidelity`):

| column          | type      | meaning |
|-----------------|-----------|---------|
| `source_file`   | str       | the file read, relative to the input root given to the ingester (never an absolute path); for generated sources the generator, e.g. `metaworld/reach-v3` |
| `source_record` | str       | the record inside it: `episode 3`, a Minari `episode 12`, MCAP topics, a video id, an ECO row, a Metaworld seed + placement |
| `source_start`  | int/float | where the episode starts in the source, in `source_unit` |
| `source_end`    | int/float | where it ends: exclusive for index units (`row`, `step`, `position`, `frame`), the last covered time for time units (`ns`, `s`) |
| `source_unit`   | str       | one of UNITS |

Index units are int64, time units are int64 (`ns`) or float64 (`s`); one dataset has one unit.
"""

from __future__ import annotations

from pathlib import PurePosixPath, PureWindowsPath
from typing import Any

PROVENANCE_COLUMNS = ("source_file", "source_record", "source_start", "source_end", "source_unit")
INDEX_UNITS = ("row", "step", "position", "frame")  # half-open [start, end)
TIME_UNITS = ("ns", "s")  # the covered interval [start, end]
UNITS = INDEX_UNITS + TIME_UNITS


def source(
    file: str, record: str, start: float, end: float, unit: str, frames: int, ts_drift_s: float | None = None
) -> dict[str, Any]:
    """The provenance of one episode, for `EpisodeWriter.add_episode(..., provenance=...)`.

    `frames`: how many frames the source gives for this episode (the writer compares it with the
    frames it re-reads); `ts_drift_s`: for sources with their own timestamps, the largest
    |source sample time - the frame's time| (None when the source has no timestamps, or when a
    stream reports it per frame, see `fidelity.SOURCE_DRIFT_KEY`). Raises ValueError for an absolute
    `file` (outputs must not depend on where the inputs lie), an unknown unit, or end < start.
    """
    if not file or PurePosixPath(file).is_absolute() or PureWindowsPath(file).is_absolute():
        raise ValueError(f"source file {file!r}: give a path relative to the input root")
    if unit not in UNITS:
        raise ValueError(f"source unit {unit!r}: one of {UNITS}")
    if end < start:
        raise ValueError(f"source range {start}..{end}: end before start")
    cast = float if unit == "s" else int
    return {
        "source_file": str(file),
        "source_record": str(record),
        "source_start": cast(start),
        "source_end": cast(end),
        "source_unit": unit,
        "source_frames": int(frames),
        "source_ts_drift_s": None if ts_drift_s is None else float(ts_drift_s),
    }


def relative_to_root(path, root) -> str:
    """`path` relative to the input `root` (POSIX), or its name when it does not lie under it."""
    from pathlib import Path

    path, root = Path(path).absolute(), Path(root).absolute()
    if root.is_file():
        root = root.parent
    try:
        rel = path.relative_to(root).as_posix()
    except ValueError:
        return path.name
    return path.name if rel == "." else rel
