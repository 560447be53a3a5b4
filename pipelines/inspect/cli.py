"""`efm inspect info|validate|show|view|stats DATASET` for any LeRobot v3.0 dataset on disk."""

from __future__ import annotations

import json
from pathlib import Path


def _info(args) -> int:
    from pipelines.inspect.summary import dataset_info, format_info

    info = dataset_info(args.dataset)
    print(json.dumps(info, indent=2, default=str) if args.json else format_info(info))
    return 0


def _validate(args) -> int:
    from pipelines.inspect.validate import failed, report, to_json, validate

    checks = validate(args.dataset, tolerance_s=args.tolerance_s, require_sidecar=args.require_sidecar)
    print(
        to_json(args.dataset, checks, args.tolerance_s, args.fail_on)
        if args.json
        else report(args.dataset, checks)
    )
    return 1 if failed(checks, args.fail_on) else 0


def _show(args) -> int:
    from pipelines.inspect.show import show_episode

    out = Path(args.out or f"{Path(args.dataset).name}_episode{args.episode}.png")
    mp4 = out.with_suffix(".mp4") if args.mp4 else None
    show_episode(args.dataset, args.episode, out, n_frames=args.frames, out_mp4=mp4)
    print(f"wrote {out}" + (f" and {mp4}" if mp4 else ""))
    return 0


def _view(args) -> int:
    from pipelines.inspect.show import view_episode

    rrd = view_episode(args.dataset, args.episode, args.rrd)
    if rrd is not None:
        print(f"wrote {rrd}")
    return 0


def _stats(args) -> int:
    from pipelines.inspect.summary import feature_stats, format_stats

    stats = feature_stats(args.dataset)
    print(json.dumps(stats, indent=2) if args.json else format_stats(stats))
    return 0


def add_parsers(sub) -> None:
    inspect = sub.add_parser("inspect", help="look at a LeRobot v3.0 dataset on disk")
    cmd = inspect.add_subparsers(dest="inspect_command", required=True)

    p = cmd.add_parser("info", help="episodes, frames, fps, features, tasks, videos, size, subsets")
    p.add_argument("dataset")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_info)

    p = cmd.add_parser(
        "validate", help="integrity checks with stable finding codes; exits 1 on errors (see --fail-on)"
    )
    p.add_argument("dataset")
    p.add_argument(
        "--tolerance-s", type=float, default=1e-4, help="allowed timestamp deviation from the fps grid"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="machine-readable findings on stdout (format: pipelines/inspect/validate.py)",
    )
    p.add_argument(
        "--fail-on",
        choices=("error", "warning"),
        default="error",
        help="exit 1 when any finding is at or above this severity (default: error)",
    )
    p.add_argument(
        "--require-sidecar", action="store_true", help="a dataset without meta/efm/ is an error (EFM-SD001)"
    )
    p.set_defaults(func=_validate)

    p = cmd.add_parser(
        "show", help="contact sheet + state/action plots of one episode (PNG; --mp4 for video)"
    )
    p.add_argument("dataset")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--frames", type=int, default=8, help="frames on the contact sheet")
    p.add_argument("--out", help="PNG path (default: <dataset>_episode<N>.png)")
    p.add_argument("--mp4", action="store_true", help="also write the first camera as mp4 beside the PNG")
    p.set_defaults(func=_show)

    p = cmd.add_parser("view", help="one episode in LeRobot's viewer (Rerun; needs the viz extra)")
    p.add_argument("dataset")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--rrd", metavar="DIR", help="write a .rrd recording to DIR instead of opening the viewer")
    p.set_defaults(func=_view)

    p = cmd.add_parser("stats", help="per-feature statistics (count, mean, std, min, max per dimension)")
    p.add_argument("dataset")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_stats)
