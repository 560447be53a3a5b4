"""The report's Datasets section: one card per configured LeRobot dataset (counts, source, cameras,
subsets, size, provenance and fidelity, a contact sheet of decoded frames), read with
pipelines/inspect; a dataset that is missing or unreadable says so."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipelines.report.html import Html, esc, fmt, img, md_table, not_run, note, table
from pipelines.report.report_config import ContactSheet
from pipelines.report.section_common import Section


def datasets_section(datasets: dict[str, Path], sheet: ContactSheet) -> Section:
    cards, rows = [], []
    for name, root in datasets.items():
        card, row = dataset_card(name, root, sheet)
        cards.append(card)
        rows.append(row)
    md = "## Datasets\n\n" + md_table(["dataset", "episodes", "frames", "tasks", "generated", "source"], rows)
    return Section("datasets", "Datasets", Html('<div class="cards">' + "".join(cards) + "</div>"), md)


def dataset_card(name: str, root: Path, sheet: ContactSheet) -> tuple[str, list[Any]]:
    from pipelines.data.v3_layout import LayoutError
    from pipelines.inspect.summary import dataset_info

    head = f'<div class="card"><h3>{esc(name)}</h3>'
    if not (root / "meta" / "info.json").is_file():
        return head + not_run(f"dataset {name}", f"no {root}") + "</div>", [name, "not run", "", "", "", ""]
    try:
        info = dataset_info(root)
    except (LayoutError, OSError, KeyError, ValueError) as e:
        return head + not_run(f"dataset {name}", f"unreadable: {e}") + "</div>", [
            name,
            "unreadable",
            "",
            "",
            "",
            "",
        ]
    generated = info.get("generated")
    tasks = info.get("tasks") or []
    try:
        sheet_png = contact_sheet(root, sheet.episodes, sheet.frames_per_episode, sheet.thumb_height)
        pic = (
            img(sheet_png, f"{name} contact sheet", "rows: episodes; columns: first … last frame")
            if sheet_png
            else note("no camera to show")
        )
    except (LayoutError, OSError, KeyError, ValueError) as e:  # av's decode errors are OSErrors
        pic = not_run("contact sheet", f"frames did not decode: {e}")
    md_row = [
        name,
        info.get("episodes"),
        info.get("frames"),
        len(tasks),
        "yes" if generated else "no",
        str(info.get("source") or "unknown")[:80],
    ]
    return head + table(["", ""], card_rows(info), left=2) + pic + "</div>", md_row


def card_rows(info: dict[str, Any]) -> list[list[Any]]:
    """The card's table: what `efm inspect info` says of the dataset (pipelines/inspect/summary.py)."""
    generated = info.get("generated")
    tasks = info.get("tasks") or []
    return [
        ["episodes", info.get("episodes")],
        ["frames", info.get("frames")],
        ["fps", fmt(info.get("fps"), 1)],
        ["duration", f"{fmt(info.get('duration_s'), 1)} s"],
        ["tasks", len(tasks)],
        ["first tasks", "; ".join(str(t["task"])[:60] for t in tasks[:3]) + (" …" if len(tasks) > 3 else "")],
        ["source", info.get("source") or "unknown (not written by efm)"],
        [
            "generated",
            generated if isinstance(generated, str) else ("yes" if generated else "no (real data)"),
        ],
        [
            "cameras",
            ", ".join(f"{k} {v.get('resolution')}" for k, v in (info.get("videos") or {}).items()) or "none",
        ],
        [
            "subsets",
            ", ".join(f"{k} ({v['episodes']} ep.)" for k, v in (info.get("subsets") or {}).items()) or "none",
        ],
        ["size", f"{fmt(info.get('size_on_disk_mb'), 1)} MiB"],
        ["provenance / fidelity", provenance_line(info.get("provenance"))],
    ]


def provenance_line(s: dict | None) -> str:
    """One line of the dataset's provenance and fidelity summary (pipelines/inspect/provenance_checks.py)."""
    if not s:
        return "not recorded (no efm sidecar)"
    text = f"{s['with_provenance']}/{s['episodes']} episodes with a source record"
    if not s.get("with_fidelity"):
        return text + "; fidelity not measured"
    errs = [v for v in (s.get("max_abs_err") or {}).values() if v is not None]
    worst = max(errs, default=None)
    vid = {k: v for k, v in (s.get("video_sample_mean_abs_err") or {}).items() if v is not None}
    return (
        text + f"; re-read: {s['frame_count_mismatches']} frame-count mismatches, timestamp drift ≤ "
        f"{s['worst_ts_drift_s']:.2g} s"
        + (f", numeric error ≤ {worst:.2g}" if worst is not None else "")
        + (f", video mean error ≤ {max(vid.values()):.2g}/255 (sampled frames)" if vid else "")
    )


def contact_sheet(root: Path, episodes: int, frames: int, height: int) -> bytes | None:
    """A PNG grid of a few decoded frames (rows: evenly spread episodes; columns: first … last frame)
    of the dataset's first camera; at most 8 frames. None when the dataset has no video feature."""
    from PIL import Image

    from pipelines.data.v3_layout import V3Dataset
    from pipelines.report.html import png_of_array

    ds = V3Dataset(root)
    if not ds.video_keys:
        return None
    key = ds.video_keys[0]
    frames = max(1, min(frames, 8))
    episodes = max(1, min(episodes, 8 // frames))
    eps = ds.episodes.sort_values("episode_index")
    picks = eps.iloc[np.unique(np.linspace(0, len(eps) - 1, min(episodes, len(eps))).round().astype(int))]
    grid = []
    for ep, length in zip(picks["episode_index"], picks["length"], strict=True):
        want = sorted({int(i) for i in np.linspace(0, int(length) - 1, frames).round()})
        got = []
        for f in ds.episode_frames(key, int(ep), want):
            got.append(f)
            if len(got) == len(want):
                break
        if got:
            grid.append(got)
    if not grid:
        return None
    h0, w0 = grid[0][0].shape[:2]
    tw = max(1, round(height * w0 / h0))
    pad = 2
    sheet = Image.new("RGB", (frames * (tw + pad) + pad, len(grid) * (height + pad) + pad), "white")
    for r, row in enumerate(grid):
        for c, f in enumerate(row):
            sheet.paste(
                Image.fromarray(f).resize((tw, height)), (pad + c * (tw + pad), pad + r * (height + pad))
            )
    return png_of_array(np.asarray(sheet))
