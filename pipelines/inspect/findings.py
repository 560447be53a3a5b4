"""What the validator's checks share: a `Finding`, and the dataset's tables read without trusting them.

`read_tables` reads every parquet file on its own, so that one half-written file (no footer, the
writer crashed before `finalize()`) is a finding naming that file instead of a traceback.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from pipelines.data.v3_layout import V3Dataset


@dataclass
class Finding:
    code: str  # stable, e.g. "EFM-TS001"; the table in pipelines/inspect/validate.py says what it means
    severity: str  # "error" | "warning"
    check: str  # the name of the check that found it
    message: str  # names the file / episode / frame

    def as_dict(self) -> dict[str, str]:
        return asdict(self)


@dataclass
class Tables:
    """One dataset as read for validation (a table is None when it could not be read)."""

    ds: V3Dataset  # info.json, features, fps, video decoding
    data: pd.DataFrame | None  # every frame's non-video columns, in file order
    episodes: pd.DataFrame | None  # meta/episodes
    tasks: pd.DataFrame | None  # meta/tasks.parquet with columns task, task_index
    stats: dict[str, Any] | None  # meta/stats.json (None: missing or unreadable)
    stats_missing: bool
    tolerance_s: float  # allowed timestamp deviation from the fps grid
    require_sidecar: bool  # a dataset without meta/efm/ is an error

    @property
    def root(self) -> Path:
        return self.ds.root

    def rel(self, path: Path) -> str:
        return str(Path(path).relative_to(self.root))


def _error(out: list[Finding], code: str, message: str) -> None:
    out.append(Finding(code, "error", "layout", message))


def read_parquet(
    path: Path, out: list[Finding], code: str = "EFM-LY003", check: str = "layout"
) -> pd.DataFrame | None:
    try:
        return pd.read_parquet(path)
    except (pa.ArrowException, OSError) as e:
        out.append(
            Finding(
                code,
                "error",
                check,
                f"{path}: cannot be read ({type(e).__name__}: {e}); "
                "a parquet file without its footer is what a writer leaves when it crashes before finalize()",
            )
        )
        return None


def _read_all(root: Path, pattern: str, what: str, out: list[Finding]) -> pd.DataFrame | None:
    files = sorted(root.glob(pattern))
    if not files:
        _error(out, "EFM-LY004", f"{root}: no {pattern} ({what} missing: the dataset is incomplete)")
        return None
    frames = [read_parquet(f, out) for f in files]
    if any(f is None for f in frames):
        return None
    return pd.concat(frames, ignore_index=True)


def read_tables(root, out: list[Finding], tolerance_s: float = 1e-4, require_sidecar: bool = False) -> Tables:
    """Read what can be read; raises LayoutError only when meta/info.json is missing or not JSON."""
    ds = V3Dataset(root)
    data = _read_all(ds.root, "data/chunk-*/file-*.parquet", "frame data", out)
    episodes = _read_all(ds.root, "meta/episodes/chunk-*/file-*.parquet", "episode metadata", out)
    tasks_path = ds.root / "meta" / "tasks.parquet"
    tasks = None
    if not tasks_path.exists():
        _error(out, "EFM-LY004", f"{tasks_path}: missing (the task table)")
    else:
        tasks = read_parquet(tasks_path, out)
        if tasks is not None and "task" not in tasks.columns:
            tasks = tasks.reset_index()
    stats_path = ds.root / "meta" / "stats.json"
    stats = None
    if stats_path.exists():
        try:
            stats = json.loads(stats_path.read_text())
        except json.JSONDecodeError as e:
            _error(
                out, "EFM-LY002", f"{stats_path}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"
            )
    return Tables(ds, data, episodes, tasks, stats, not stats_path.exists(), tolerance_s, require_sidecar)
