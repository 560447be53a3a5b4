"""DVC stage `report`: one self-contained offline HTML report of every stage's results.

Needs: nothing; it reads whatever the other stages wrote (datasets/*, reports/*, dvc.lock) and says
"not run" for what is missing. Settings: conf/report.yaml (paper reference numbers included).
Writes reports/report/index.html (images and videos embedded as data URIs; no network, no scripts)
and reports/report/summary.md, each atomically.
    efm stage report
    efm report compare reports_run_a/ reports_run_b/     # two runs side by side (pipelines/report_compare.py)
"""

from __future__ import annotations

import logging
import os
import platform
import subprocess
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from models.atomic_io import write_atomic
from pipelines.config import CONF_DIR, REPO_ROOT, Outputs, as_outputs, stage_output
from pipelines.report.html import (
    Html,
    MediaBudget,
    esc,
    fmt,
    img,
    mapping,
    md_table,
    not_run,
    note,
    page,
    table,
)
from pipelines.report.sections import (
    Section,
    bc_section,
    dig,
    load_json,
    sherlock_section,
    video2skill_section,
)

log = logging.getLogger(__name__)


@dataclass
class ReportInputs:
    """Where the report reads from: every path comes from conf/paths.yaml under one project root."""

    root: Path                # project root: dvc.lock, conf/profile.yaml, the git checkout
    datasets: dict[str, Path]  # dataset name -> LeRobot dataset folder
    sherlock: Path
    soft_dtw_bench: Path
    video2skill: Path
    bc_eval: Path
    bc: Path
    robogpt: Path
    eval_bench: Path

    @classmethod
    def under(cls, root: Path, datasets: list[str], conf_dir: Path = CONF_DIR) -> ReportInputs:
        out = {k: stage_output(k, conf_dir, root) for k in ("sherlock", "soft_dtw_bench", "video2skill", "bc_eval",
                                                           "bc", "robogpt", "eval_bench")}
        return cls(root=root, datasets={d: stage_output(d, conf_dir, root) for d in datasets}, **out)


def run(cfg: dict, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Render the report of the project at REPO_ROOT into `output` (a folder)."""
    outputs = as_outputs(outputs)
    output = outputs.main
    return build_report(cfg, Path(output), ReportInputs.under(REPO_ROOT, list(cfg["datasets"])))


def build_report(cfg: dict, output: Path, inputs: ReportInputs) -> dict[str, Any]:
    t0 = time.perf_counter()
    paper = cfg.get("paper_reference") or {}
    media = cfg.get("media") or {}
    budget = MediaBudget(float(media.get("max_video_mb", 9.0)))
    n_vid = int(media.get("max_videos_per_section", 4))
    sections = [datasets_section(inputs.datasets, cfg.get("contact_sheet") or {}),
                sherlock_section(inputs.sherlock, inputs.soft_dtw_bench, paper.get("sherlock") or {}),
                video2skill_section(inputs.video2skill, paper.get("video2skill") or {}, budget, n_vid),
                bc_section(inputs.bc_eval, inputs.robogpt, inputs.eval_bench, paper.get("robogpt") or {}, budget, n_vid)]
    sections.append(provenance_section(cfg, inputs))
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    subtitle = (f"Generated {stamp} by `efm stage report` (profile {cfg.get('profile', '?')}). Every number is read "
                "from the stages' own output files; paper numbers sit in separate, labelled columns.")
    title = cfg.get("title", "efm offline evaluation report")
    html_text = page(title, subtitle, [(s.id, s.title, s.html) for s in sections])
    seconds = time.perf_counter() - t0
    md = "\n\n".join([f"# {title}", subtitle, *[s.md for s in sections],
                      f"Report built in {seconds:.1f} s; full report: index.html (self-contained, opens offline)."])
    output.mkdir(parents=True, exist_ok=True)
    write_atomic(output / "index.html", html_text)
    write_atomic(output / "summary.md", md + "\n")
    log.info("report: wrote %s (%.1f MiB) in %.1f s", output / "index.html", len(html_text) / 2**20, seconds)
    return {"index": str(output / "index.html"), "summary": str(output / "summary.md"), "seconds": round(seconds, 2),
            "bytes": len(html_text)}


# -- datasets ---------------------------------------------------------------------------------
def datasets_section(datasets: dict[str, Path], sheet: dict) -> Section:
    cards, rows = [], []
    for name, root in datasets.items():
        card, row = dataset_card(name, root, sheet)
        cards.append(card)
        rows.append(row)
    md = "## Datasets\n\n" + md_table(["dataset", "episodes", "frames", "tasks", "generated", "source"], rows)
    return Section("datasets", "Datasets", Html('<div class="cards">' + "".join(cards) + "</div>"), md)


def dataset_card(name: str, root: Path, sheet: dict) -> tuple[str, list[Any]]:
    from pipelines.data.v3_layout import LayoutError
    from pipelines.inspect.summary import dataset_info

    head = f'<div class="card"><h3>{esc(name)}</h3>'
    if not (root / "meta" / "info.json").is_file():
        return head + not_run(f"dataset {name}", f"no {root}") + "</div>", [name, "not run", "", "", "", ""]
    try:
        info = dataset_info(root)
    except (LayoutError, OSError, KeyError, ValueError) as e:
        return head + not_run(f"dataset {name}", f"unreadable: {e}") + "</div>", [name, "unreadable", "", "", "", ""]
    card = load_json(root / "meta" / "efm" / "card.json")[0] or {}
    generated = info.get("generated")
    tasks = info.get("tasks") or []
    rows = [["episodes", info.get("episodes")], ["frames", info.get("frames")], ["fps", fmt(info.get("fps"), 1)],
            ["duration", f"{fmt(info.get('duration_s'), 1)} s"], ["tasks", len(tasks)],
            ["first tasks", "; ".join(str(t["task"])[:60] for t in tasks[:3]) + (" …" if len(tasks) > 3 else "")],
            ["source", info.get("source") or "unknown (not written by efm)"],
            ["generated", generated if isinstance(generated, str) else ("yes" if generated else "no (real data)")],
            ["cameras", ", ".join(f"{k} {v.get('resolution')}" for k, v in (info.get("videos") or {}).items()) or "none"],
            ["subsets", ", ".join(f"{k} ({v['episodes']} ep.)" for k, v in (info.get("subsets") or {}).items()) or "none"],
            ["size", f"{fmt(info.get('size_on_disk_mb'), 1)} MiB"],
            ["recording time", f"{fmt(dig(card, 'recording', 'seconds'), 1)} s" if dig(card, "recording", "seconds")
             is not None else "not recorded"]]
    try:
        sheet_png = contact_sheet(root, int(sheet.get("episodes", 4)), int(sheet.get("frames_per_episode", 2)),
                                  int(sheet.get("thumb_height", 80)))
        pic = img(sheet_png, f"{name} contact sheet", "rows: episodes; columns: first … last frame") if sheet_png \
            else note("no camera to show")
    except (LayoutError, OSError, KeyError, ValueError) as e:  # av's decode errors are OSErrors
        pic = not_run("contact sheet", f"frames did not decode: {e}")
    md_row = [name, info.get("episodes"), info.get("frames"), len(tasks),
              "yes" if generated else "no", str(info.get("source") or "unknown")[:80]]
    return head + table(["", ""], rows, left=2) + pic + "</div>", md_row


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
            sheet.paste(Image.fromarray(f).resize((tw, height)), (pad + c * (tw + pad), pad + r * (height + pad)))
    return png_of_array(np.asarray(sheet))


# -- provenance -------------------------------------------------------------------------------
def git_state(root: Path) -> dict[str, Any]:
    """HEAD and whether the tree is dirty; {'error': ...} without git or outside a checkout."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=20)
        if head.returncode != 0:
            return {"error": head.stderr.strip() or "not a git checkout"}
        status = subprocess.run(["git", "--no-optional-locks", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                capture_output=True, text=True, timeout=60)
    except (FileNotFoundError, subprocess.TimeoutExpired) as e:
        return {"error": f"git unavailable: {e}"}
    changed = [line for line in status.stdout.splitlines() if line.strip()]
    return {"commit": head.stdout.strip(), "dirty": bool(changed), "changed_files": len(changed)}


def dvc_lock_rows(path: Path) -> list[list[Any]]:
    """Per stage in dvc.lock: deps count with a short md5 each, outs with theirs."""
    if not path.is_file():
        return []
    try:
        lock = mapping(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as e:
        return [["(dvc.lock)", f"unreadable: {e}", ""]]
    rows = []
    for stage, entry in mapping(lock.get("stages")).items():
        def short(items: Any) -> Html:
            parts = [f"<code>{esc(d.get('path'))}</code> {esc(str(d.get('md5', '?'))[:8])}"
                     for d in (items if isinstance(items, list) else []) if isinstance(d, dict)]
            return Html("<br>".join(parts) or "—")
        deps = mapping(entry).get("deps") or []
        rows.append([stage, Html(f"<details><summary>{len(deps)} deps</summary>{short(deps)}</details>"),
                     short(mapping(entry).get("outs"))])
    return rows


def stage_seconds(inputs: ReportInputs) -> list[list[Any]]:
    """Wall times the stages recorded (`seconds` / `wall_s` at the top of their metrics, or one level
    down; `recording.seconds` in dataset cards); 'not recorded' otherwise."""
    files = {"sherlock": inputs.sherlock / "metrics.json", "video2skill": inputs.video2skill / "metrics.json",
             "bc": inputs.bc / "train.json", "bc_eval": inputs.bc_eval / "metrics.json",
             "robogpt": inputs.robogpt / "metrics.json", "eval_bench": inputs.eval_bench,
             "soft_dtw_bench": inputs.soft_dtw_bench}
    rows = []
    for name, root in inputs.datasets.items():
        s = dig(load_json(root / "meta" / "efm" / "card.json")[0], "recording", "seconds")
        rows.append([name, f"{fmt(s, 1)} s" if isinstance(s, int | float) else "not recorded"])
    for name, path in files.items():
        data = load_json(path)[0]
        found = _find_seconds(data)
        if found is None and isinstance(data, dict):
            found = next((f for v in data.values() if (f := _find_seconds(v)) is not None), None)
        rows.append([name, found if found is not None else ("not recorded" if data is not None else "not run")])
    return rows


def _find_seconds(data: Any) -> str | None:
    for key in ("seconds", "wall_s"):
        v = dig(data, key)
        if isinstance(v, int | float) and not isinstance(v, bool):
            return f"{v:.1f} s"
        if isinstance(v, dict) and v and all(isinstance(x, int | float) for x in v.values()):
            return ", ".join(f"{k} {x:.1f} s" for k, x in v.items())
    return None


def machine() -> list[list[Any]]:
    mem = "unknown"
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem = f"{int(line.split()[1]) / 2**20:.1f} GiB"
    except OSError:
        pass
    return [["platform", platform.platform()], ["python", platform.python_version()],
            ["CPU cores", os.cpu_count()], ["RAM", mem], ["processor", platform.processor() or platform.machine()]]


def provenance_section(cfg: dict, inputs: ReportInputs) -> Section:
    git = git_state(inputs.root)
    if "error" in git:
        git_html, git_md = note(f"No git commit recorded: {git['error']}"), f"git: {git['error']}"
    else:
        dirty = f"dirty ({git['changed_files']} tracked files changed)" if git["dirty"] else "clean"
        git_html = table(["", ""], left=2, rows=[["commit", Html(f"<code>{esc(git['commit'])}</code>")], ["working tree", dirty]])
        git_md = f"git {git['commit']} ({dirty})"
    try:
        profile = yaml.safe_load((inputs.root / "conf" / "profile.yaml").read_text())
    except (OSError, yaml.YAMLError):
        profile = None
    versions = []
    for p in cfg.get("packages") or []:
        try:
            versions.append([p, metadata.version(p)])
        except metadata.PackageNotFoundError:
            versions.append([p, "not installed"])
    lock = dvc_lock_rows(inputs.root / "dvc.lock")
    times = stage_seconds(inputs)
    body = ["<h3>Code</h3>", git_html,
            "<h3>Configuration profile</h3>",
            table(["", ""], left=2, rows=[["active (this run)", cfg.get("profile")],
                             ["conf/profile.yaml", (profile or {}).get("profile") if isinstance(profile, dict)
                              else "not found"]]),
            "<h3>dvc.lock (md5 of each stage's dependencies and outputs, first 8 hex digits)</h3>",
            table(["stage", "deps", "outs"], lock) if lock else not_run("dvc.lock", "no dvc.lock (no `dvc repro` yet)"),
            "<h3>Stage wall times (as each stage recorded them)</h3>", table(["stage", "wall time"], times),
            "<h3>Packages</h3>", table(["package", "version"], versions),
            "<h3>Machine</h3>", table(["", ""], machine(), left=2)]
    md = "\n\n".join(["## Provenance", git_md, f"profile: {cfg.get('profile')}",
                      md_table(["stage", "wall time"], times),
                      md_table(["package", "version"], versions)])
    return Section("provenance", "Provenance", "\n".join(body), md)
