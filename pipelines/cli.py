"""`efm`: the project's command line (stages, ingestion, export, dataset inspection).

    efm stage metaworld_demos                       # one DVC stage, as dvc repro runs it
    efm ingest d4rl kitchen.hdf5 datasets/kitchen    # a user's data into a LeRobot dataset
    efm inspect info datasets/metaworld_demos        # what a person checks first
    efm dataset split datasets/metaworld_demos /tmp/split --splits '{"train": 0.8, "val": 0.2}'
Each subcommand has --help.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import time

# Offline by construction: nothing downloads at run time.
for _var in ("HF_HUB_OFFLINE", "HF_DATASETS_OFFLINE", "TRANSFORMERS_OFFLINE"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")
log = logging.getLogger("efm")

STAGES = {
    "metaworld_demos": "pipelines.stages.metaworld_demos",
    "procedural_corpus": "pipelines.stages.procedural_corpus",
    "human_corpus": "pipelines.stages.human_corpus",
    "chess_openings": "pipelines.stages.chess_openings",
    "embeddings": "pipelines.stages.embeddings",
    "soft_dtw_bench": "pipelines.stages.soft_dtw_bench",
    "sherlock": "pipelines.stages.sherlock",
    "sherlock_ablations": "pipelines.stages.sherlock_ablations",
    "metaworld_videos": "pipelines.stages.metaworld_videos",
    "robogpt": "pipelines.stages.robogpt",
    "representation_probe": "pipelines.stages.representation_probe",
    "bc_features": "pipelines.stages.bc_features",
    "bc": "pipelines.stages.bc",
    "bc_gate": "pipelines.stages.bc_gate",
    "bc_eval": "pipelines.stages.bc_eval",
    "eval_bench": "pipelines.stages.eval_bench",
    "video2skill": "pipelines.stages.video2skill",
    "report": "pipelines.stages.report",
}
# Stages whose one large training loop runs data-parallel under `accelerate launch` (the others run
# many small independent jobs, which scale over their process pool instead).
DATA_PARALLEL_STAGES = ("robogpt",)
# Stages whose job grid can be split into --shard K/N runs (e.g. a cluster array job).
SHARDED_STAGES = ("bc_eval",)


def _stage(args: argparse.Namespace) -> None:
    from models.core.train_engine import is_main_process, launched
    from pipelines.config import Outputs, UserError, load_config, stage_output

    if launched() and args.name not in DATA_PARALLEL_STAGES:
        raise UserError(
            f"stage {args.name} is not data-parallel: it runs independent jobs over a process pool "
            f"(`workers` in conf/{args.name}.yaml) or none at all; run it without `accelerate launch`. "
            f"Data-parallel stages: {', '.join(DATA_PARALLEL_STAGES)}"
        )
    module = importlib.import_module(STAGES[args.name])
    cfg = load_config(module.Config, args.name, args.profile)  # typed and checked (pipelines.config)
    # --output redirects everything the stage writes (its checkpoints too: <output>/checkpoints)
    outputs = Outputs.under(args.output) if args.output else Outputs.default(args.name)
    t0 = time.monotonic()
    if args.shard:
        from pipelines.data.shards import Shard

        if args.name not in SHARDED_STAGES:
            raise UserError(
                f"stage {args.name} has no --shard (stages with one: {', '.join(SHARDED_STAGES)})"
            )
        result = module.run(cfg, outputs, shard=Shard.parse(args.shard))
    elif args.item:  # a per-dataset stage (e.g. embeddings): its output is a folder per item
        if not args.output:
            outputs = Outputs(stage_output(args.name) / args.item, outputs.checkpoints)
        result = module.run(cfg, outputs, item=args.item)
    else:
        result = module.run(cfg, outputs)
    wall = time.monotonic() - t0
    log.info("stage %s%s finished in %.1f s", args.name, f" ({args.item})" if args.item else "", wall)
    # Run times go beside the outputs, never into them (those stay byte-stable): pipelines/run_timings.py.
    # Not the report's own: it reads reports/timings/ as a dependency, which its own record would change.
    if not args.output and not args.shard and is_main_process() and args.name != "report":
        from pipelines.run_timings import write_timing

        details = result.get("timings") if isinstance(result, dict) else None
        write_timing(args.name, wall, cfg.profile, details, item=args.item)


def _export(args: argparse.Namespace) -> None:
    from pipelines.data import export_formats

    if args.format == "d4rl":
        print(f"wrote {export_formats.export_d4rl(args.dataset, args.out)}")
    else:
        paths = export_formats.export_mcap(args.dataset, args.out, encoding=args.encoding)
        print(f"wrote {len(paths)} MCAP files to {args.out}")


def _dataset(args: argparse.Namespace) -> None:
    import json

    from pipelines.config import UserError
    from pipelines.data import sidecar_edit

    if args.dataset_command == "delete-episodes":
        print(f"wrote {sidecar_edit.delete_episodes(args.source, args.episodes, args.output)}")
    elif args.dataset_command == "split":
        try:
            splits = json.loads(args.splits)
        except json.JSONDecodeError as e:
            raise UserError(f"--splits: not JSON ({e.msg}): {args.splits}") from e
        for name, path in sidecar_edit.split(args.source, splits, args.output).items():
            print(f"wrote {name}: {path}")
    else:
        print(f"wrote {sidecar_edit.merge(args.sources, args.output)}")


def _add_dataset_parsers(sub) -> None:
    dataset = sub.add_parser(
        "dataset",
        help="LeRobot's dataset edits (split, merge, delete-episodes) that "
        "carry the efm sidecar (meta/efm/) over",
    )
    cmd = dataset.add_subparsers(dest="dataset_command", required=True)
    p = cmd.add_parser("delete-episodes", help="a copy without some episodes (OUTPUT may be SOURCE)")
    p.add_argument("source")
    p.add_argument("output")
    p.add_argument("--episodes", type=int, nargs="+", required=True, help="episode indices to delete")
    p = cmd.add_parser("split", help="OUTPUT/<name> for each split")
    p.add_argument("source")
    p.add_argument("output", help="folder for the splits (each OUTPUT/<name> is replaced whole)")
    p.add_argument(
        "--splits", required=True, help='JSON: {"train": [0, 1, 2], "val": [3]} or {"train": 0.8, "val": 0.2}'
    )
    p = cmd.add_parser("merge", help="the sources' episodes one after the other")
    p.add_argument("output")
    p.add_argument("sources", nargs="+")
    for p in cmd.choices.values():
        p.set_defaults(func=_dataset)


def build_parser() -> argparse.ArgumentParser:
    from pipelines.ingest import cli as ingest_cli
    from pipelines.inspect import cli as inspect_cli
    from pipelines.report import compare as report_compare

    parser = argparse.ArgumentParser(
        prog="efm", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("stage", help="run one pipeline stage (what dvc repro calls)")
    p.add_argument("name", choices=sorted(STAGES))
    p.add_argument("--profile", choices=["default", "smoke", "paper"], help="override conf/profile.yaml")
    p.add_argument(
        "--output",
        help="write here instead of the paths in conf/paths.yaml (checkpoints go to OUTPUT/checkpoints)",
    )
    p.add_argument("--item", help="for per-dataset stages (embeddings): the dataset name in conf/paths.yaml")
    p.add_argument(
        "--shard",
        metavar="K/N",
        help=f"for {', '.join(SHARDED_STAGES)}: run only block K of N of the "
        "job grid (an array-job task); the unsharded run merges them",
    )
    p.set_defaults(func=_stage)

    p = sub.add_parser("export", help="write a LeRobot dataset out as D4RL HDF5 or MCAP logs")
    p.add_argument("format", choices=["d4rl", "mcap"])
    p.add_argument("dataset", help="a LeRobot v3.0 dataset folder")
    p.add_argument("out", help="the .hdf5 file (d4rl) or a folder for one .mcap per episode (mcap)")
    p.add_argument("--encoding", choices=["json", "ros2"], default="json", help="MCAP message encoding")
    p.set_defaults(func=_export)

    _add_dataset_parsers(sub)
    ingest_cli.add_parsers(sub)
    report_compare.add_parsers(sub)
    inspect_cli.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    from pipelines.config import EfmError

    try:
        result = args.func(args)
    except (EfmError, FileNotFoundError, KeyError, ImportError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"efm: error: {msg}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
