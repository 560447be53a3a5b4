"""What every result section of the offline report shares: the `Section` it returns, reading a
stage's JSON, and the number formats (mean +- err, 95% intervals, the paper's values)."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipelines.report.html import (
    Html,
    dig,
    esc,
    figure_png,
    fmt,
    img_file,
    note,
    num,
)


@dataclass
class Section:
    id: str
    title: str
    html: str
    md: str


def load_json(path: Path) -> tuple[Any, str | None]:
    """(data, None), or (None, why) when the file is missing or not valid JSON."""
    if not path.is_file():
        return None, f"no {path}"
    try:
        return json.loads(path.read_text()), None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        return None, f"{path}: unreadable JSON ({e})"


def pm_text(entry: Any, err: str = "std", scale: float = 1.0, digits: int = 2) -> str | None:
    """'mean ± err' of a {mean, err, ...} entry, or None when it has no numeric mean."""
    m = num(dig(entry, "mean"))
    if m is None:
        return None
    e = num(dig(entry, err)) if dig(entry, "n_seeds") != 1 else None  # one seed has no spread
    return fmt(m * scale, digits) + (f" ± {fmt(e * scale, digits)}" if e is not None else "")


def pm_html(entry: Any, err: str = "std", scale: float = 1.0, digits: int = 2) -> Html | None:
    text = pm_text(entry, err, scale, digits)
    if text is None:
        return None
    n = dig(entry, "n_seeds")
    return Html(esc(text) + (f' <span class="n">n={esc(n)}</span>' if n is not None else ""))


def paper_pm(value: Any, digits: int = 2) -> str | None:
    """A paper value from conf/report.yaml: a number, or [mean, std/se]."""
    if isinstance(value, list | tuple) and value and num(value[0]) is not None:
        return fmt(float(value[0]), digits) + (f" ± {fmt(float(value[1]), digits)}" if len(value) > 1 else "")
    return fmt(float(value), digits) if num(value) is not None else None


def ordered(found: Any, preferred: list[str]) -> list[str]:
    """Keys of `found` (a dict) in `preferred` order, the rest after them sorted."""
    keys = list(found) if isinstance(found, dict) else []
    return [k for k in preferred if k in keys] + sorted(k for k in keys if k not in preferred)


def figures(
    folder: Path, patterns: tuple[str, ...] = ("*.png", "*.gif", "*.jpg"), width: int | None = 620
) -> Html:
    paths = sorted({p for pat in patterns for p in folder.rglob(pat) if p.is_file()})
    return Html("".join(img_file(p, caption=str(p.relative_to(folder)), width=width) for p in paths))


def seconds_note(stage_dir: Path) -> Html:
    """The stage's last recorded wall time: `<reports>/timings/<stage>.json` beside its report folder
    (pipelines/run_timings.py; run times are kept out of the stage's own outputs)."""
    record = load_json(stage_dir.parent / "timings" / f"{stage_dir.name}.json")[0]
    if not isinstance(record, dict) or num(record.get("wall_s")) is None:
        return Html("")
    details = record.get("details") or {}
    parts = [
        f"{k} {fmt(num(v), 1)} s"
        for k, v in details.items()
        if k != "seconds" and k.endswith("seconds") and num(v) is not None
    ]
    extra = f" ({', '.join(parts)})" if parts else ""
    return note(
        f"Stage wall time of the last run: {fmt(num(record['wall_s']), 1)} s on {record.get('cpus', '?')} "
        f"CPU core(s){extra}"
    )


def ci_html(e: Any, digits: int = 2) -> Html | None:
    if num(dig(e, "mean")) is None:
        return None
    n = dig(e, "n_seeds")
    return Html(esc(ci_text(e, digits)) + (f' <span class="n">n={esc(n)}</span>' if n is not None else ""))


def ci_text(e: Any, digits: int = 3) -> str:
    """'mean [low, high]' of a {mean, ci95_low, ci95_high} entry ('—' without a mean)."""
    m, lo, hi = (num(dig(e, k)) for k in ("mean", "ci95_low", "ci95_high"))
    if m is None:
        return "—"
    return fmt(m, digits) + (
        f" [{fmt(lo, digits)}, {fmt(hi, digits)}]" if lo is not None and hi is not None else ""
    )


def flatten_numbers(data: Any, prefix: str = "", limit: int = 60) -> list[tuple[str, float]]:
    """Dotted keys of the numeric leaves of nested dicts (lists are skipped), at most `limit`."""
    out: list[tuple[str, float]] = []
    if isinstance(data, dict):
        for k, v in data.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if num(v) is not None:
                out.append((key, float(v)))
            elif isinstance(v, dict):
                out += flatten_numbers(v, key, limit)
    return out[:limit]


def curve_figure(paths: list[Path]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3), sharex=True)
    for p in paths:
        with open(p, newline="") as f:
            rows = list(csv.DictReader(f))
        name = p.stem.removeprefix("curve_")
        for ax, col in zip(axes, ("train_mse", "val_mse"), strict=True):
            pts = [(float(r["epoch"]), float(r[col])) for r in rows if r.get(col) not in (None, "")]
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", ms=3, label=name)
    for ax, title in zip(axes, ("training MSE", "validation MSE"), strict=True):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8)
    return figure_png(fig)
