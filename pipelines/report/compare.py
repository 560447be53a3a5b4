"""`efm report compare RUN_A RUN_B`: two runs' metrics side by side, differences highlighted.

    efm report compare /runs/a /runs/b                 # folders: a copy of reports/, or a checkout root
    efm report compare --rev HEAD~1 HEAD --out /tmp/compare.html   # git revisions of this checkout
The metrics files compared are conf/report.yaml `compare_files` (relative to reports/). Every JSON
file is flattened to dotted keys (list items by index); the page shows A, B and B − A per key and
highlights changed, added and removed values. Self-contained HTML, like the report.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from models.core.atomic_io import write_atomic
from pipelines.config import UserError
from pipelines.report.html import Html, esc, fmt, num, page, table

Metrics = dict[str, Any]  # file (relative to reports/) -> parsed JSON


def flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts/lists as {dotted.key: scalar}; list items are keyed by their index."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, list):
        items = enumerate(data)
    else:
        return {prefix or "(value)": data}
    out: dict[str, Any] = {}
    for k, v in items:
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict | list) and v:
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


def _parse(text: str, where: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        return {"(unreadable JSON)": f"{where}: {e}"}


def read_folder(folder: Path, files: list[str]) -> Metrics:
    """The metrics files of a run folder: a reports/ copy, or a checkout root that holds reports/."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder")
    base = folder / "reports" if (folder / "reports").is_dir() else folder
    return {rel: _parse((base / rel).read_text(), str(base / rel)) for rel in files if (base / rel).is_file()}


def read_revision(rev: str, files: list[str], repo: Path, reports: str = "reports") -> Metrics:
    """The metrics files as committed at git revision `rev` (`git show REV:reports/<file>`)."""
    try:
        ok = subprocess.run(
            ["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=30,
        )
    except FileNotFoundError as e:
        raise UserError("git is not installed; compare folders instead of --rev") from e
    if ok.returncode != 0:
        raise UserError(f"{rev!r} is not a git revision of {repo}")
    out = {}
    for rel in files:
        shown = subprocess.run(
            ["git", "show", f"{rev}:{reports}/{rel}"], cwd=repo, capture_output=True, text=True, timeout=60
        )
        if shown.returncode == 0:
            out[rel] = _parse(shown.stdout, f"{rev}:{reports}/{rel}")
    return out


@dataclass
class Row:
    file: str
    key: str
    a: Any
    b: Any
    status: str  # same | changed | added | removed

    @property
    def delta(self) -> float | None:
        x, y = num(self.a), num(self.b)
        return None if x is None or y is None else y - x


def compare(a: Metrics, b: Metrics, rtol: float = 0.0) -> list[Row]:
    """Every flattened key of either run, with its status. Numbers within `rtol` (relative) are the same."""
    rows = []
    for file in sorted(set(a) | set(b)):
        fa, fb = flatten(a.get(file, {})), flatten(b.get(file, {}))
        for key in list(fa) + [k for k in fb if k not in fa]:
            va, vb = fa.get(key), fb.get(key)
            if key not in fb:
                status = "removed"
            elif key not in fa:
                status = "added"
            else:
                x, y = num(va), num(vb)
                same = (
                    math.isclose(x, y, rel_tol=rtol, abs_tol=0.0)
                    if x is not None and y is not None
                    else va == vb
                )
                status = "same" if same else "changed"
            rows.append(Row(file, key, va, vb, status))
    return rows


def _value(v: Any) -> str:
    if isinstance(v, float):
        return fmt(v, 4)
    return json.dumps(v) if isinstance(v, dict | list) else str(v)


def _rows_table(rows: list[Row], with_file: bool = False) -> Html:
    return table(
        [*(["file"] if with_file else []), "key", "A", "B", "B − A", "B / A − 1"],
        [
            [
                *([r.file] if with_file else []),
                r.key,
                _value(r.a) if r.status != "added" else "",
                _value(r.b) if r.status != "removed" else "",
                fmt(r.delta, 4) if r.delta is not None and r.status == "changed" else "",
                f"{100 * r.delta / num(r.a):+.1f}%" if r.delta and num(r.a) else "",
            ]
            for r in rows
        ],
        left=2 if with_file else 1,
        row_class=[r.status if r.status != "same" else "" for r in rows],
    )


def render(rows: list[Row], label_a: str, label_b: str, changed_only: bool = False) -> str:
    counts = {s: sum(r.status == s for r in rows) for s in ("changed", "added", "removed", "same")}
    summary = table(
        ["", "keys"],
        [[s, n] for s, n in counts.items()],
        row_class=[s if s != "same" else "" for s in counts],
    )
    sections = [
        (
            "summary",
            "Summary",
            Html(f"<p>A = <code>{esc(label_a)}</code><br>B = <code>{esc(label_b)}</code></p>" + summary),
        )
    ]
    diff = [r for r in rows if r.status != "same"]
    sections.append(
        (
            "differences",
            "Differences",
            _rows_table(diff, with_file=True) if diff else Html("<p>No differences.</p>"),
        )
    )
    for file in sorted({r.file for r in rows}):
        shown = [r for r in rows if r.file == file and (r.status != "same" or not changed_only)]
        if shown:
            sections.append((file.replace("/", "_"), file, _rows_table(shown)))
    return page(
        "efm report compare",
        f"{counts['changed']} changed, {counts['added']} added, "
        f"{counts['removed']} removed of {len(rows)} keys (highlighted)",
        sections,
    )


def compare_runs(
    run_a: str,
    run_b: str,
    files: list[str],
    out: Path,
    rev: bool = False,
    rtol: float = 0.0,
    changed_only: bool = False,
) -> tuple[int, int]:
    """Write the comparison page of two runs' metrics `files` (relative to reports/) to `out`; the runs
    are folders, or git revisions of this checkout when `rev`. Returns (keys that differ, keys)."""
    from pipelines.config import CONF_DIR, REPO_ROOT, read_yaml

    if rev:
        reports = read_yaml(CONF_DIR / "paths.yaml")["paths"]["reports"]
        a, b = (read_revision(r, files, REPO_ROOT, reports) for r in (run_a, run_b))
    else:
        a, b = (read_folder(Path(r), files) for r in (run_a, run_b))
    rows = compare(a, b, rtol)
    labels = [r if rev else str(Path(r).resolve()) for r in (run_a, run_b)]
    write_atomic(out, render(rows, *labels, changed_only))
    return sum(r.status != "same" for r in rows), len(rows)


def _compare_cmd(args: argparse.Namespace) -> None:
    from pipelines.config import load_config, stage_output
    from pipelines.report.report_config import ReportConfig

    files = load_config(ReportConfig, "report").compare_files
    out = Path(args.out) if args.out else stage_output("reports") / "compare.html"
    changed, n = compare_runs(args.run_a, args.run_b, files, out, args.rev, args.rtol, args.changed_only)
    print(f"wrote {out}: {changed} of {n} keys differ")


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "report", help="the offline report's tools (the report itself: efm stage report)"
    )
    sub = p.add_subparsers(dest="report_command", required=True)
    c = sub.add_parser("compare", help="two runs' metrics side by side, differences highlighted (HTML)")
    c.add_argument("run_a", help="folder (a reports/ copy or a checkout root), or a git revision with --rev")
    c.add_argument("run_b", help="the same for the second run")
    c.add_argument("--rev", action="store_true", help="RUN_A and RUN_B are git revisions of this checkout")
    c.add_argument("--out", help="HTML file to write (default: reports/compare.html)")
    c.add_argument(
        "--rtol", type=float, default=0.0, help="relative tolerance under which numbers count as equal"
    )
    c.add_argument("--changed-only", action="store_true", help="list only keys that differ")
    c.set_defaults(func=_compare_cmd)
