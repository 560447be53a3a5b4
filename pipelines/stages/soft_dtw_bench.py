"""DVC stage `soft_dtw_bench`: soft-DTW forward + backward on the CPU against public implementations.

    efm stage soft_dtw_bench          # writes reports/soft_dtw_bench.json (a DVC metrics file)
    python benchmarks/soft_dtw_bench.py

Cases (conf/soft_dtw_bench.yaml; float32, squared L2, gamma = 1, gradient to x): by default batch
32 x 200x200 x dim 64 and batch 8 x 1000x1000 x dim 32, all in one process. Baselines, where they
import (the `bench` extra): tslearn's `SoftDTWLossPyTorch` and pysdtw (CPU). Each timing is the
median of `repeat` runs after a warm-up; a ratio is baseline time / ours.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import torch

from models.soft_dtw import soft_dtw
from pipelines.config import Outputs, as_outputs


def _time(fn, x, y, repeat: int = 5) -> float:
    def once():
        xx = x.clone().requires_grad_(True)
        fn(xx, y).sum().backward()

    once()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        once()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def baselines() -> dict:
    out = {}
    try:
        from tslearn.metrics import SoftDTWLossPyTorch

        loss = SoftDTWLossPyTorch(gamma=1.0)
        out["tslearn"] = lambda x, y: loss(x, y)
    except ImportError:
        pass
    try:
        import pysdtw

        sd = pysdtw.SoftDTW(gamma=1.0, use_cuda=False)
        out["pysdtw"] = lambda x, y: sd(x, y)
    except ImportError:
        pass
    return out


def run(cfg: dict, outputs: Outputs | str | Path) -> dict:
    """Time every case; write the figures as JSON to `outputs` (its main path); returns them."""
    output = as_outputs(outputs).main
    others = baselines()
    results = {"threads": torch.get_num_threads(), "baselines_installed": sorted(others), "cases": []}
    for B, N, M, d in cfg["cases"]:
        g = torch.Generator().manual_seed(0)
        x, y = torch.randn(B, N, d, generator=g), torch.randn(B, M, d, generator=g)
        case = {"batch": B, "n": N, "m": M, "dim": d, "seconds": {}}
        case["seconds"]["efm"] = _time(lambda a, b: soft_dtw(a, b, 1.0), x, y, cfg["repeat"])
        for name, fn in others.items():
            case["seconds"][name] = _time(fn, x, y, cfg["repeat"])
        ours = case["seconds"]["efm"]
        case["speedup_vs"] = {k: v / ours for k, v in case["seconds"].items() if k != "efm"}
        results["cases"].append(case)
        line = ", ".join(f"{k} {v:.3f} s" for k, v in case["seconds"].items())
        ratios = ", ".join(f"{k} {v:.2f}x" for k, v in case["speedup_vs"].items())
        print(f"B={B} {N}x{M} d={d}: {line}; efm faster than: {ratios or 'no baseline installed'}")
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    Path(output).write_text(json.dumps(results, indent=2))
    return results
