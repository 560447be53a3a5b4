"""Wall-clock records of stage runs, kept apart from the stages' outputs.

A stage's DVC outputs (datasets, embeddings, checkpoints, metrics) hold only what its config and
seed determine, so a rerun gives the same bytes. How long a run took, and with how many worker
processes on which machine, varies from run to run: `efm stage NAME` writes it here instead, as
`reports/timings/<stage>[.<item>].json` (git-tracked, not a DVC output):

    {"stage": ..., "item": ..., "profile": ..., "wall_s": 812.4, "cpus": 2, "cpu_model": ...,
     "details": {...}}        # details: the `timings` a stage's run() returned (per part, workers)

The report's provenance section reads them; nothing else does.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

from models.core.atomic_io import write_atomic
from pipelines.config import REPO_ROOT

TIMINGS_DIR = REPO_ROOT / "reports" / "timings"


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def available_cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def write_timing(
    stage: str,
    wall_s: float,
    profile: str | None,
    details: dict[str, Any] | None = None,
    item: str | None = None,
    folder: Path | None = None,
) -> Path:
    """Write (atomically, replacing the previous run's) the timing record of one stage run into `folder`
    (default TIMINGS_DIR); returns its path."""
    folder = TIMINGS_DIR if folder is None else folder
    record = {
        "stage": stage,
        "item": item,
        "profile": profile,
        "wall_s": round(float(wall_s), 1),
        "cpus": available_cpus(),
        "cpu_model": cpu_model(),
        "details": details or {},
    }
    path = Path(folder) / (f"{stage}.{item}.json" if item else f"{stage}.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(record, indent=2, sort_keys=True, default=str) + "\n")
    return path


def read_timings(folder: Path | None = None) -> dict[str, dict[str, Any]]:
    """Every record in `folder` (default TIMINGS_DIR), keyed by file stem (e.g. "embeddings.human_corpus");
    unreadable files skipped."""
    folder = TIMINGS_DIR if folder is None else folder
    out = {}
    for path in sorted(Path(folder).glob("*.json")):
        try:
            out[path.stem] = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
    return out
