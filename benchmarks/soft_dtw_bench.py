"""Soft-DTW speed against tslearn and pysdtw (see pipelines/soft_dtw_bench.py).

    ./run.sh shell python benchmarks/soft_dtw_bench.py [--profile smoke] [--json out.json]
"""

import argparse

from pipelines.config import load_stage_config
from pipelines.stages.soft_dtw_bench import run

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", default="default")
    ap.add_argument("--json", default="/tmp/soft_dtw_bench.json")
    args = ap.parse_args()
    run(load_stage_config("soft_dtw_bench", profile=args.profile), args.json)
