"""Figures of stage bc_eval (PNG): success per backbone with 95% intervals (like Fig. 7.5/7.6), one
group of bars per protocol and demo count, and per-task success."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ORDER = [
    "proprio_only",
    "random",
    "scratch",
    "imagenet",
    "imagenet_frozen",
    "imagenet_finetuned",
    "robogpt_2to1",
    "robogpt_2to18",
    "robogpt_2to18_noproprio",
    "robogpt_idm",
]
PROTOCOL_LABELS = {"frozen": "frozen", "finetuned": "fine-tuned"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def panels(metrics: dict, key: str) -> list[tuple[str, str, str, dict]]:
    """[(protocol, group, label, {method: entry})] of metrics[key]: the frozen protocol's groups
    (metrics[key]["frozen"]["demos_<n>"]) first, then the fine-tuned protocol's (metrics[key]["demos_<n>"])."""
    table = metrics.get(key) or {}
    out = []
    for protocol, groups in (("frozen", table.get("frozen") or {}), ("finetuned", table)):
        for group in sorted(g for g in groups if g.startswith("demos_")):
            n = group.replace("demos_", "")
            label = f"{PROTOCOL_LABELS[protocol]}, {n} demo" + ("" if n == "1" else "s")
            out.append((protocol, group, label, groups[group]))
    return out


def _methods(metrics: dict) -> list[str]:
    seen = {m for *_, vals in panels(metrics, "bc_success") for m in vals if m != "expert"}
    return [m for m in ORDER if m in seen] + sorted(seen - set(ORDER))


def success_figure(metrics: dict, path: Path) -> None:
    plt = _plt()
    methods, groups = _methods(metrics), panels(metrics, "bc_success")
    fig, ax = plt.subplots(figsize=(1.3 * len(methods) + 2, 3.6))
    width = 0.8 / max(len(groups), 1)
    for g, (_, _, label, vals) in enumerate(groups):
        x = np.arange(len(methods)) + (g - (len(groups) - 1) / 2) * width
        mean = np.array([vals[m]["mean"] if m in vals else np.nan for m in methods])
        lo = np.array([vals[m]["ci95_low"] if m in vals else np.nan for m in methods])
        hi = np.array([vals[m]["ci95_high"] if m in vals else np.nan for m in methods])
        ax.bar(x, 100 * mean, width, yerr=100 * np.vstack([mean - lo, hi - mean]), capsize=3, label=label)
    expert = next((vals["expert"]["mean"] for *_, vals in groups if "expert" in vals), None)
    if expert is not None:
        ax.axhline(100 * expert, ls="--", lw=1, color="k", alpha=0.5)
    ax.set_xticks(np.arange(len(methods)), methods, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    n_tasks = next((next(iter(vals.values()))["n_tasks"] for *_, vals in groups), 0)
    ax.set_title(
        f"Metaworld BC success, mean over {n_tasks} tasks, 95% CI; dashed: scripted expert", fontsize=8
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def per_task_figure(metrics: dict, path: Path) -> None:
    plt = _plt()
    groups = panels(metrics, "per_task")
    fig, axes = plt.subplots(1, len(groups), figsize=(4.8 * len(groups), 3.4), squeeze=False)
    for ax, (_, _, label, table) in zip(axes[0], groups, strict=True):
        methods = [m for m in _methods(metrics) if m in table] + ["expert"]
        tasks = sorted(next(iter(table.values())))
        grid = np.array([[table.get(m, {}).get(t, np.nan) for t in tasks] for m in methods])
        ax.imshow(100 * grid, vmin=0, vmax=100, cmap="viridis", aspect="auto")
        for i in range(len(methods)):
            for j in range(len(tasks)):
                if not np.isnan(grid[i, j]):
                    ax.text(
                        j,
                        i,
                        f"{100 * grid[i, j]:.0f}",
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="w" if grid[i, j] < 0.6 else "k",
                    )
        ax.set_xticks(
            range(len(tasks)), [t.replace("-v3", "") for t in tasks], rotation=35, ha="right", fontsize=7
        )
        ax.set_yticks(range(len(methods)), methods, fontsize=7)
        ax.set_title(f"success (%) per task, {label}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
