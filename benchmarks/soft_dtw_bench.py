"""Soft-DTW forward + backward on the CPU against public implementations, in one process.

    ./run.sh shell python benchmarks/soft_dtw_bench.py [--json reports/soft_dtw_bench.json]

Cases (float32, squared L2, gamma = 1, gradient to x): batch 32 x 200x200 x dim 64 and batch
8 x 1000x1000 x dim 32. Baselines, where they import: tslearn's `SoftDTWLossPyTorch` and pysdtw
(CPU). Each timing is the median of 5 runs after a warm-up; the ratio is baseline time / ours.
Neither baseline is a dependency of the project: install them beside it to compare
(`pip install --no-deps --target /tmp/bench_libs tslearn pysdtw`, then PYTHONPATH=/tmp/bench_libs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import torch

from models.soft_dtw import soft_dtw

CASES = [(32, 200, 200, 64), (8, 1000, 1000, 32)]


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", help="also write the figures to this JSON file")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    others = baselines()
    results = {"threads": torch.get_num_threads(), "cases": []}
    for B, N, M, d in CASES:
        g = torch.Generator().manual_seed(0)
        x, y = torch.randn(B, N, d, generator=g), torch.randn(B, M, d, generator=g)
        case = {"batch": B, "n": N, "m": M, "dim": d, "seconds": {}}
        case["seconds"]["efm"] = _time(lambda a, b: soft_dtw(a, b, 1.0), x, y, args.repeat)
        for name, fn in others.items():
            case["seconds"][name] = _time(fn, x, y, args.repeat)
        ours = case["seconds"]["efm"]
        case["speedup_vs"] = {k: v / ours for k, v in case["seconds"].items() if k != "efm"}
        results["cases"].append(case)
        line = ", ".join(f"{k} {v:.3f} s" for k, v in case["seconds"].items())
        ratios = ", ".join(f"{k} {v:.2f}x" for k, v in case["speedup_vs"].items())
        print(f"B={B} {N}x{M} d={d}: {line}; efm faster than: {ratios or 'no baseline installed'}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
