"""DVC stage `soft_dtw_bench`: soft-DTW forward and backward on the CPU against public implementations.

    efm stage soft_dtw_bench          # writes reports/soft_dtw_bench.json (a DVC metrics file)
    python benchmarks/soft_dtw_bench.py [--profile smoke] [--json out.json]

What is measured and how: pipelines/evaluation/soft_dtw_timing.py. Cases, thread counts and
repeats: conf/soft_dtw_bench.yaml.
"""

from __future__ import annotations

import json
from pathlib import Path

from models.core.atomic_io import write_atomic
from pipelines.config import Outputs, as_outputs
from pipelines.evaluation.soft_dtw_timing import BenchConfig, measure


class Config(BenchConfig):
    """conf/soft_dtw_bench.yaml."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict:
    """Time every case; write the figures as JSON to `outputs` (its main path); returns them."""
    out = measure(cfg)
    write_atomic(as_outputs(outputs).main, json.dumps(out, indent=2))
    return out
