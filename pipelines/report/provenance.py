"""The report's Provenance section: the git commit and whether the tree is dirty, the configuration
profile, dvc.lock's md5s per stage, each stage's last recorded wall time (reports/timings/,
pipelines/run_timings.py), package versions and the machine. These vary from run to run by nature;
the result sections never depend on them."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from pipelines.report.html import Html, dig, esc, fmt, mapping, md_table, not_run, note, table
from pipelines.report.section_common import Section


def git_state(root: Path) -> dict[str, Any]:
    """HEAD and whether the tree is dirty; {'error': ...} without git or outside a checkout."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=20
        )
        if head.returncode != 0:
            return {"error": head.stderr.strip() or "not a git checkout"}
        status = subprocess.run(
            ["git", "--no-optional-locks", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=60,
        )
    except (FileNotFoundError, subprocess.TimeoutExpired) as e:
        return {"error": f"git unavailable: {e}"}
    changed = [line for line in status.stdout.splitlines() if line.strip()]
    return {"commit": head.stdout.strip(), "dirty": bool(changed), "changed_files": len(changed)}


def _short_md5s(items: Any) -> Html:
    """The paths of a dvc.lock deps/outs list, each with the first 8 hex digits of its md5."""
    parts = [
        f"<code>{esc(d.get('path'))}</code> {esc(str(d.get('md5', '?'))[:8])}"
        for d in (items if isinstance(items, list) else [])
        if isinstance(d, dict)
    ]
    return Html("<br>".join(parts) or "—")


def dvc_lock_rows(path: Path, own: str = "report") -> list[list[Any]]:
    """Per stage in dvc.lock: deps count with a short md5 each, outs with theirs. The `own` stage (the
    one writing this table) is left out: its lock entry describes the previous run, whose output this
    run replaces, so listing it would make every rerun's bytes differ."""
    if not path.is_file():
        return []
    try:
        lock = mapping(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as e:
        return [["(dvc.lock)", f"unreadable: {e}", ""]]
    rows = []
    for stage, entry in mapping(lock.get("stages")).items():
        if stage == own:
            continue
        deps = mapping(entry).get("deps") or []
        rows.append(
            [
                stage,
                Html(f"<details><summary>{len(deps)} deps</summary>{_short_md5s(deps)}</details>"),
                _short_md5s(mapping(entry).get("outs")),
            ]
        )
    return rows


def stage_seconds(root: Path, budget_min: float | None = None) -> list[list[Any]]:
    """The wall time of each stage's last run as `efm stage` recorded it (<root>/reports/timings/, see
    pipelines/run_timings.py), with the profile, the cores and the worker processes it had; a last row
    sums them and says whether the sum is within `budget_min` (conf/report.yaml pipeline_budget_min)."""
    from pipelines.run_timings import read_timings

    rows, total = [], 0.0
    for name, r in read_timings(root / "reports" / "timings").items():
        workers = dig(r, "details", "workers")
        total += float(r.get("wall_s") or 0.0)
        rows.append(
            [
                name,
                f"{fmt(r.get('wall_s'), 1)} s",
                r.get("profile"),
                r.get("cpus"),
                workers if workers is not None else "",
            ]
        )
    if not rows:
        return [["(none recorded)", "", "", "", ""]]
    verdict = (
        ""
        if budget_min is None
        else f" ({'within' if total <= 60 * budget_min else 'over'} {budget_min:g} min)"
    )
    return [
        *rows,
        [f"sum of {len(rows)} (the report not timed)", f"{fmt(total / 60, 1)} min{verdict}", "", "", ""],
    ]


def machine() -> list[list[Any]]:
    mem = "unknown"
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem = f"{int(line.split()[1]) / 2**20:.1f} GiB"
    except OSError:
        pass
    return [
        ["platform", platform.platform()],
        ["python", platform.python_version()],
        ["CPU cores", os.cpu_count()],
        ["RAM", mem],
        ["processor", platform.processor() or platform.machine()],
    ]


def _git_block(root: Path) -> tuple[Html, str]:
    """The commit and the working tree's state: (HTML, Markdown line)."""
    git = git_state(root)
    if "error" in git:
        return note(f"No git commit recorded: {git['error']}"), f"git: {git['error']}"
    dirty = f"dirty ({git['changed_files']} tracked files changed)" if git["dirty"] else "clean"
    git_html = table(
        ["", ""],
        left=2,
        rows=[["commit", Html(f"<code>{esc(git['commit'])}</code>")], ["working tree", dirty]],
    )
    return git_html, f"git {git['commit']} ({dirty})"


def _package_versions(packages: list[str]) -> list[list[str]]:
    versions = []
    for p in packages:
        try:
            versions.append([p, metadata.version(p)])
        except metadata.PackageNotFoundError:
            versions.append([p, "not installed"])
    return versions


def provenance_section(
    root: Path, profile: str, packages: list[str], budget_min: float | None = None
) -> Section:
    """Provenance of the project at `root` rendered under the active `profile`: the versions of
    `packages`, the stage times against `budget_min` (minutes)."""
    git_html, git_md = _git_block(root)
    try:
        conf_profile = yaml.safe_load((root / "conf" / "profile.yaml").read_text())
    except (OSError, yaml.YAMLError):
        conf_profile = None
    versions = _package_versions(packages)
    lock = dvc_lock_rows(root / "dvc.lock")
    times = stage_seconds(root, budget_min)
    body = [
        "<h3>Code</h3>",
        git_html,
        "<h3>Configuration profile</h3>",
        table(
            ["", ""],
            left=2,
            rows=[
                ["active (this run)", profile],
                [
                    "conf/profile.yaml",
                    (conf_profile or {}).get("profile") if isinstance(conf_profile, dict) else "not found",
                ],
            ],
        ),
        "<h3>dvc.lock (md5 of each stage's dependencies and outputs, first 8 hex digits)</h3>",
        table(["stage", "deps", "outs"], lock)
        if lock
        else not_run("dvc.lock", "no dvc.lock (no `dvc repro` yet)"),
        "<h3>Stage wall times (last run of each, as `efm stage` recorded it in reports/timings/)</h3>",
        table(["stage", "wall time", "profile", "CPU cores", "workers"], times),
        "<h3>Packages</h3>",
        table(["package", "version"], versions),
        "<h3>Machine</h3>",
        table(["", ""], machine(), left=2),
    ]
    md = "\n\n".join(
        [
            "## Provenance",
            git_md,
            f"profile: {profile}",
            md_table(["stage", "wall time", "profile", "CPU cores", "workers"], times),
            md_table(["package", "version"], versions),
        ]
    )
    return Section("provenance", "Provenance", "\n".join(body), md)
