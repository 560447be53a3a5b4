"""The validator's checks of the efm sidecar (`meta/efm/`: per-episode records, demo subsets, segments,
card) against the dataset's episodes. A sidecar that disagrees is a finding, never silently OK: counts
and lengths first, then each episode's content fingerprint (written by the efm writer, carried over by
`efm dataset split|merge|delete-episodes`), which also catches a sidecar left next to an edited or
reordered dataset with as many episodes as before.
A dataset without meta/efm/ is a foreign (LeRobot-written) dataset and passes, unless
`require_sidecar` (then EFM-SD001)."""

from __future__ import annotations

import json

from pipelines.data.lerobot_writer import episode_fingerprints
from pipelines.inspect.findings import Finding, Tables, read_parquet
from pipelines.inspect.integrity import err, warn

SIDECAR_FILES = ("episodes.parquet", "subsets.json", "card.json")  # what the efm writer always writes


def sidecar(t: Tables, out: list[Finding]) -> None:
    meta = t.root / "meta" / "efm"
    if not meta.is_dir():
        if t.require_sidecar:
            err(
                out,
                "EFM-SD001",
                "meta/efm/ is missing (required): the efm sidecar was dropped, e.g. by a LeRobot edit tool",
            )
        return
    for name in SIDECAR_FILES:
        if not (meta / name).exists():
            err(out, "EFM-SD001", f"meta/efm/{name} is missing (the rest of the efm sidecar is there)")
    lengths = dict(
        zip(t.episodes["episode_index"].astype(int), t.episodes["length"].astype(int), strict=True)
    )
    side = (
        read_parquet(meta / "episodes.parquet", out, "EFM-SD002")
        if (meta / "episodes.parquet").exists()
        else None
    )
    if side is not None:
        _episodes(side, lengths, out)
        _fingerprints(t, side, out)
    if (meta / "subsets.json").exists():
        try:
            subsets = json.loads((meta / "subsets.json").read_text())
        except json.JSONDecodeError as e:
            err(out, "EFM-SD002", f"meta/efm/subsets.json: invalid JSON at line {e.lineno}: {e.msg}")
        else:
            _subsets(subsets, lengths, side, out)
    if (meta / "card.json").exists():
        try:
            json.loads((meta / "card.json").read_text())
        except json.JSONDecodeError as e:
            err(out, "EFM-SD002", f"meta/efm/card.json: invalid JSON at line {e.lineno}: {e.msg}")
    if (meta / "segments.parquet").exists():
        seg = read_parquet(meta / "segments.parquet", out, "EFM-SD002")
        if seg is not None:
            _segments(seg, lengths, out)


def _episodes(side, lengths: dict[int, int], out: list[Finding]) -> None:
    if "episode_index" not in side.columns:
        err(out, "EFM-SD003", "meta/efm/episodes.parquet has no episode_index column")
        return
    eps = side["episode_index"].astype(int)
    dup = sorted(set(eps[eps.duplicated()].tolist()))
    if dup:
        err(out, "EFM-SD003", f"meta/efm/episodes.parquet lists episodes {dup[:10]} more than once")
    missing, extra = sorted(set(lengths) - set(eps)), sorted(set(eps) - set(lengths))
    if missing:
        err(
            out,
            "EFM-SD003",
            f"meta/efm/episodes.parquet lacks dataset episodes {missing[:10]}"
            f"{' ...' if len(missing) > 10 else ''} ({len(missing)} of {len(lengths)})",
        )
    if extra:
        err(
            out,
            "EFM-SD003",
            f"meta/efm/episodes.parquet lists episodes {extra[:10]}{' ...' if len(extra) > 10 else ''} "
            "that the dataset does not have",
        )
    if "length" in side.columns:
        for e, n in zip(eps, side["length"].astype(int), strict=True):
            if e in lengths and lengths[e] != n:
                err(
                    out,
                    "EFM-SD004",
                    f"episode {e}: meta/efm/episodes.parquet length {n}, meta/episodes length {lengths[e]}",
                )


def _fingerprints(t: Tables, side, out: list[Finding]) -> None:
    if "episode_index" not in side.columns:
        return  # EFM-SD003 says so
    if "fingerprint" not in side.columns:
        warn(
            out,
            "EFM-SD009",
            "meta/efm/episodes.parquet has no fingerprint column (written before fingerprints): "
            "a sidecar left next to an edited dataset is only caught by counts and lengths",
        )
        return
    have = episode_fingerprints(t.data, t.tasks, t.ds.features)
    want = dict(zip(side["episode_index"].astype(int), side["fingerprint"].astype(str), strict=True))
    bad = sorted(e for e in want.keys() & have.keys() if want[e] != have[e])
    if bad:
        err(
            out,
            "EFM-SD008",
            f"meta/efm/episodes.parquet: the fingerprints of episodes {bad[:10]}"
            f"{' ...' if len(bad) > 10 else ''} ({len(bad)} of {len(have)}) differ from those "
            "episodes' data: the sidecar belongs to another version or order of the data (the "
            "dataset was edited, e.g. by lerobot-edit-dataset, and meta/efm copied along)",
        )


def _subsets(subsets: dict, lengths: dict[int, int], side, out: list[Finding]) -> None:
    task_of = (
        dict(zip(side["episode_index"].astype(int), side["task"], strict=True))
        if side is not None and {"episode_index", "task"} <= set(side.columns)
        else {}
    )
    for name, sub in subsets.items():
        by_task = sub.get("episodes") if isinstance(sub, dict) else None
        if not isinstance(by_task, dict):
            err(
                out,
                "EFM-SD002",
                f"meta/efm/subsets.json: subset {name!r} has no 'episodes' mapping of task -> indices",
            )
            continue
        for task, eps in by_task.items():
            for e in eps:
                if int(e) not in lengths:
                    err(
                        out,
                        "EFM-SD005",
                        f"meta/efm/subsets.json: subset {name!r} task {task!r} names episode {e}, "
                        "which the dataset does not have",
                    )
                elif task_of and int(e) in task_of and str(task_of[int(e)]) != str(task):
                    err(
                        out,
                        "EFM-SD006",
                        f"meta/efm/subsets.json: subset {name!r} lists episode {e} under task "
                        f"{task!r}; meta/efm/episodes.parquet says its task is {task_of[int(e)]!r}",
                    )


def _segments(seg, lengths: dict[int, int], out: list[Finding]) -> None:
    if "episode_index" not in seg.columns:
        err(out, "EFM-SD007", "meta/efm/segments.parquet has no episode_index column")
        return
    missing = sorted(set(seg["episode_index"].astype(int)) - set(lengths))
    if missing:
        err(
            out,
            "EFM-SD007",
            f"meta/efm/segments.parquet has segments of episodes {missing[:10]}, "
            "which the dataset does not have",
        )
    if {"start_frame", "end_frame"} <= set(seg.columns):
        for i, r in seg.iterrows():
            e = int(r["episode_index"])
            if e in lengths and not 0 <= int(r["start_frame"]) <= int(r["end_frame"]) <= lengths[e]:
                err(
                    out,
                    "EFM-SD007",
                    f"meta/efm/segments.parquet row {i}: episode {e} frames "
                    f"{int(r['start_frame'])}..{int(r['end_frame'])} lie outside its {lengths[e]} frames",
                )
