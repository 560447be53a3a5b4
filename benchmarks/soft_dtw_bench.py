"""Soft-DTW forward/backward speed and peak memory against pysdtw and tslearn (see pipelines/evaluation/soft_dtw_timing.py).

./run.sh shell python benchmarks/soft_dtw_bench.py [--profile smoke] [--json out.json]
"""

import argparse
import json
from pathlib import Path

from pipelines.config import load_config
from pipelines.evaluation.soft_dtw_timing import BenchConfig, measure

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", default="default")
    ap.add_argument("--json", default="/tmp/soft_dtw_bench.json")
    args = ap.parse_args()
    Path(args.json).write_text(
        json.dumps(measure(load_config(BenchConfig, "soft_dtw_bench", profile=args.profile)), indent=2)
    )
