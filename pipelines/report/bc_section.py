"""The report's RoboGPT / behaviour-cloning section: RoboGPT against copy-last-frame, the
representation probe, BC success with paired differences, per-task tables, the evaluation benchmark."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

from pipelines.report.bc_figures import ORDER as METHOD_ORDER
from pipelines.report.bc_figures import PROTOCOL_LABELS, panels
from pipelines.report.html import (
    Html,
    MediaBudget,
    dig,
    esc,
    fmt,
    img,
    mapping,
    md_table,
    not_run,
    note,
    num,
    table,
    videos,
)
from pipelines.report.report_config import PaperPoint
from pipelines.report.section_common import (
    Section,
    ci_text,
    curve_figure,
    figures,
    load_json,
    ordered,
    seconds_note,
)

BC_METHODS = [*METHOD_ORDER, "expert"]  # the figures' order, the ceiling last


def _demos(name: str) -> int:
    m = re.fullmatch(r"demos_(\d+)", str(name))
    return int(m.group(1)) if m else 10**9


def bc_section(
    bc_eval: Path,
    robogpt: Path,
    eval_bench: Path,
    points: list[PaperPoint],
    budget: MediaBudget,
    max_videos: int,
    probe: Path | None = None,
    features: Path | None = None,
    gate: Path | None = None,
) -> Section:
    """The section from stage bc_eval's folder and the other stages' outputs; `points`: the paper's and
    peers' reference points (conf/report.yaml paper_reference.robogpt), shown apart from this run's."""
    body, md = [], ["## RoboGPT / behaviour cloning"]
    metrics, why = load_json(bc_eval / "metrics.json")
    success = dig(metrics, "bc_success")
    if not isinstance(success, dict) or not success:
        body.append(not_run("stage bc_eval", why or "no bc_success in metrics.json"))
        md.append(f"behaviour cloning: not run ({why or 'no bc_success'})")
    else:
        body += success_block(metrics, md)
        body.append(training_stops(bc_eval.parent / "bc" / "train.json", md))
        body.append(per_task_tables(bc_eval / "per_task.csv"))
        body.append(seconds_note(bc_eval))
    rollouts = sorted(
        (bc_eval / "videos").glob("*.mp4"), key=lambda p: (not p.name.startswith("expert"), p.name)
    )
    body += [
        figures(bc_eval, ("*.png", "*.gif")),
        videos(rollouts, budget, max_videos),
    ]  # expert's video first
    if gate is not None:
        body += ["<h3>Gate before rollouts: the heads on held-out demonstrations</h3>", gate_block(gate, md)]
    body += ["<h3>RoboGPT pretraining</h3>", robogpt_block(robogpt, md)]
    if probe is not None:
        body += ["<h3>Representation probe (linear, held-out demonstrations)</h3>", probe_block(probe, md)]
    if features is not None:
        body += ["<h3>Frozen features: how many directions they use</h3>", feature_rank_block(features, md)]
    body += ["<h3>Evaluation-harness throughput</h3>", eval_bench_block(eval_bench)]
    if points:
        body += [
            "<h3>Reference points from the paper and peers (not this run)</h3>",
            table(
                ["what", "reported", "source"],
                [[r.what, r.value, r.source] for r in points],
                left=3,
                col_class=["paper"] * 3,
            ),
        ]
    return Section("robot", "RoboGPT / behaviour cloning", "\n".join(body), "\n\n".join(x for x in md if x))


def _success_ci(e: Any) -> str | None:
    """'mean [low, high]' of a success entry in percent (one decimal), None without a mean."""
    m, lo, hi = (num(dig(e, k)) for k in ("mean", "ci95_low", "ci95_high"))
    if m is None:
        return None
    return f"{100 * m:.1f}" + (
        f" [{100 * lo:.1f}, {100 * hi:.1f}]" if lo is not None and hi is not None else ""
    )


def _row_label(row: str) -> str:
    return "random init (frozen: random, fine-tuned: scratch)" if row == "random" else row


class _Backbones:
    """The success table's rows: one per backbone, the fine-tuned protocol's random init ("scratch")
    beside the frozen "random"; the scripted expert (the ceiling) last."""

    def __init__(self, cols: list[tuple[str, str, str, dict]]):
        self.row_of = {
            (pr, m): ("random" if (pr, m) == ("finetuned", "scratch") else m)
            for pr, _, _, v in cols
            for m in v
        }
        methods = ordered({r: 1 for r in self.row_of.values()}, BC_METHODS)
        self.rows = [m for m in methods if m != "expert"] + (["expert"] if "expert" in methods else [])

    def cell(self, pr: str, vals: dict, row: str) -> Any:
        names = [m for (p2, m), r in self.row_of.items() if p2 == pr and r == row and m in vals]
        return vals[names[0]] if names else None


def success_block(metrics: dict, md: list[str]) -> list[str | Html]:
    """Success per backbone, frozen and fine-tuned side by side, then the paired differences."""
    cols = panels(metrics, "bc_success")
    backbones = _Backbones(cols)
    methods = backbones.rows
    rows = [
        [
            _row_label(m),
            *[
                x
                for pr, _, _, vals in cols
                for x in (
                    _success_ci(backbones.cell(pr, vals, m)),
                    dig(backbones.cell(pr, vals, m), "n_episodes"),
                )
            ],
        ]
        for m in methods
    ]
    head = ["method", *[x for _ in cols for x in ("success % [95% CI]", "episodes")]]
    tasks = dig(metrics, "protocol", "tasks") or []
    body: list[str | Html] = [
        "<h3>Success rate, aggregated over tasks (95% interval): frozen and fine-tuned side by side</h3>",
        table(
            head,
            rows,
            groups=[("", 1, ""), *[(lab, 2, "") for _, _, lab, _ in cols]],
            row_class=["ceiling" if m == "expert" else "" for m in methods],
        ),
        note(
            f"Frozen: the encoder frozen, a head trained on its cached features (stage bc_features); "
            f"fine-tuned: the encoder's last stages trained with the head; both stop at the training-loss "
            f"plateau. {len(tasks)} tasks ({', '.join(map(str, tasks))}), "
            f"seeds {dig(metrics, 'protocol', 'seeds')}, {dig(metrics, 'protocol', 'episodes_per_policy')} "
            "placements per task and seed. Last row: the scripted expert on the same placements and step "
            "limits (the ceiling). " + str(dig(metrics, "protocol", "ci") or "")
        ),
    ]
    md += [
        "Behaviour-cloning success % [95% CI] (this run):",
        "",
        md_table(
            ["method", *[lab for _, _, lab, _ in cols]],
            [
                [_row_label(m), *[_success_ci(backbones.cell(pr, vals, m)) or "—" for pr, _, _, vals in cols]]
                for m in methods
            ],
        ),
    ]
    return body + success_diff_block(metrics, md)


def success_diff_block(metrics: dict, md: list[str]) -> list[str | Html]:
    """The paired differences of success (metrics bc_success_diff), per protocol and demo count."""
    diff_rows = [
        [
            lab,
            name.replace("_vs_", " − "),
            _success_ci(e),
            num(dig(e, "half_width")),
            num(dig(e, "agreement")),
        ]
        for _, _, lab, diffs in panels(metrics, "bc_success_diff")
        for name, e in mapping(diffs).items()
    ]
    if not diff_rows:
        return []
    md += [
        "",
        "Paired differences a − b, success points [95% CI] (half-width):",
        "",
        md_table(
            ["protocol, demos", "a − b", "difference [95% CI]", "half-width"],
            [r[:4] for r in diff_rows],
        ),
    ]
    return [
        "<h3>Paired differences of success (percentage points, 95% interval)</h3>",
        table(
            ["protocol, demos", "a − b", "difference [95% CI]", "half-width", "same outcome"],
            diff_rows,
        ),
        note(
            "Paired by training seed and placement; an interval above zero means a beats b. "
            "'same outcome': the share of (task, seed, placement) where a and b both succeed or both fail."
        ),
    ]


def training_stops(path: Path, md: list[str]) -> Html:
    """Per protocol: how many policies stopped at the training-loss plateau, and their steps."""
    data, why = load_json(path)
    policies = dig(data, "policies")
    if not isinstance(policies, list) or not policies:
        return not_run("BC training summary", why or f"no policies in {path}")
    rows = []
    for protocol in sorted({str(p.get("protocol")) for p in policies}):
        mine = [p for p in policies if str(p.get("protocol")) == protocol and num(p.get("steps")) is not None]
        if not mine:
            continue
        steps = sorted(int(p["steps"]) for p in mine)
        plateau = sum(p.get("stopped") == "plateau" for p in mine)
        rows.append(
            [
                PROTOCOL_LABELS.get(protocol, protocol),
                len(mine),
                plateau,
                steps[0],
                steps[len(steps) // 2],
                steps[-1],
            ]
        )
    md += [
        "",
        "BC training: " + "; ".join(f"{r[0]} {r[2]} of {r[1]} policies stopped at the plateau" for r in rows),
    ]
    return Html(
        "<h3>Behaviour-cloning training: where each fit stopped</h3>"
        + table(
            ["protocol", "policies", "stopped at the plateau", "min steps", "median steps", "max steps"], rows
        )
        + note(
            "The rest reached the step budget (conf/bc.yaml steps.<protocol>.max); reports/bc/train.json per policy."
        )
    )


def per_task_tables(path: Path) -> Html:
    """Per protocol and demos count: task × method mean success % over training seeds, from per_task.csv."""
    if not path.is_file():
        return not_run("per-task success", f"no {path}")
    cells: dict[tuple[str, str, str, str], list[float]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            try:
                # a per_task.csv of before the frozen protocol has no protocol column: fine-tuned
                key = (r.get("protocol") or "finetuned", r["demos"], r["method"], r["task"])
                cells.setdefault(key, []).append(float(r["success"]))
            except (KeyError, TypeError, ValueError):
                continue  # a malformed row shows as a missing cell, the rest still renders
    expert = {t: v for (_, _, m, t), v in cells.items() if m == "expert"}
    out = []
    groups = sorted(
        {(p, d) for p, d, m, _ in cells if m != "expert"},
        key=lambda g: (g[0] != "frozen", _demos(f"demos_{g[1]}")),
    )
    for pr, d in groups:
        mine = {(m, t): v for (p2, dd, m, t), v in cells.items() if (p2, dd) == (pr, d)}
        methods = ordered({m: 1 for m, _ in mine}, BC_METHODS)
        tasks = sorted({t for _, t in mine})
        rows = [[t, *[mine.get((m, t)) for m in methods], expert.get(t)] for t in tasks]
        rows = [
            [
                r[0],
                *[
                    (f"{100 * sum(v) / len(v):.0f}" + (f" (n={len(v)})" if len(v) > 1 else "")) if v else None
                    for v in r[1:]
                ],
            ]
            for r in rows
        ]
        out += [
            f"<h3>Success % per task, {esc(PROTOCOL_LABELS.get(pr, pr))}, {esc(d)} demo(s) "
            "(mean over training seeds)</h3>",
            table(["task", *methods, "expert"], rows, col_class=[""] * (len(methods) + 1) + ["expert"]),
        ]
    return Html("\n".join(out) if out else not_run("per-task success", "per_task.csv has no rows"))


def probe_block(folder: Path, md: list[str]) -> Html:
    """R² [95% CI] of the linear probes per frozen backbone and the paired differences to random init."""
    metrics, why = load_json(folder / "metrics.json")
    r2, diff = dig(metrics, "probe_r2"), dig(metrics, "probe_r2_diff")
    if not isinstance(r2, dict):
        md.append(f"Representation probe: not run ({why})")
        return not_run("stage representation_probe", why or "no probe_r2 in metrics.json")

    targets = ["hand_pos", "action"]
    rows = [[b, *[ci_text(dig(r2, b, t)) for t in targets]] for b in r2]
    rows += [
        [f"Δ {k.replace('_vs_', ' − ')}", *[ci_text(dig(diff, k, t)) for t in targets]] for k in (diff or {})
    ]
    p = dig(metrics, "protocol") or {}
    md += [
        "",
        "Linear-probe R² [95% CI] on held-out demonstrations:",
        "",
        md_table(["backbone", *targets], rows),
    ]
    return Html(
        table(["backbone", "hand position R²", "next action R²"], rows)
        + note(
            f"{p.get('episodes', '?')} demonstrations ({p.get('frames', '?')} frames) of the BC tasks, "
            f"{p.get('folds', '?')} folds by episode; {p.get('ci', '')}"
        )
    )


def gate_block(folder: Path, md: list[str]) -> Html:
    """Stage bc_gate: held-out-demo action error of each frozen backbone's head, paired differences,
    the placement probe and the effective rank."""
    data, why = load_json(folder / "metrics.json")
    mse = dig(data, "heldout_action_mse")
    if not isinstance(mse, dict) or not mse:
        return not_run("stage bc_gate", why or "no heldout_action_mse in metrics.json")
    targets = sorted({t for m in mse for t in mapping(dig(data, "probe_r2", m))})
    rows = [
        [
            m,
            fmt(num(mse[m]), 3),
            *[fmt(num(dig(data, "probe_r2", m, t)), 2) for t in targets],
            fmt(num(dig(data, "effective_rank", m)), 1),
        ]
        for m in ordered(mse, BC_METHODS)
    ]
    head = ["backbone", "held-out action MSE", *[f"{t} probe R²" for t in targets], "effective rank"]

    def ci(e: Any) -> str:
        m, lo, hi = (num(dig(e, k)) for k in ("mean", "ci95_low", "ci95_high"))
        return "—" if m is None else f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}]"

    diffs = [
        [k.replace("_vs_", " − "), ci(e)] for k, e in mapping(dig(data, "heldout_action_mse_diff")).items()
    ]
    p = dig(data, "protocol") or {}
    md += [
        "",
        f"Gate (stage bc_gate, {p.get('demos', '?')}-demo heads on held-out demonstrations):",
        "",
        md_table(head, rows),
        "",
        md_table(["a − b", "held-out MSE difference [95% CI]"], diffs),
    ]
    return Html(
        table(head, rows)
        + table(
            ["a − b", "held-out MSE difference [95% CI] (below 0: a's features serve the head better)"], diffs
        )
        + note(
            f"Each task's {p.get('demos', '?')}-demo frozen heads (stage bc, seeds {p.get('seeds', '?')}) scored on "
            f"its {p.get('heldout_episodes_per_task', '?')} held-out demonstrations (other placements), in the "
            "normalised action units the head was fitted in; paired by task, seed and episode (hierarchical "
            "bootstrap). Probe: ridge from a frame's features to the object / goal position, within a task, "
            "one placement held out at a time (R² > 0: better than the mean of the placements seen)."
        )
    )


def feature_rank_block(path: Path, md: list[str]) -> Html:
    """Per frozen backbone: the effective rank of its features over a task's demo frames (stage bc_features)."""
    data, why = load_json(path)
    per = dig(data, "features")
    if not isinstance(per, dict) or not any(
        isinstance(t, dict) and "effective_rank" in t
        for m in per.values()
        if isinstance(m, dict)
        for t in m.values()
    ):
        return not_run("feature statistics of stage bc_features", why or f"no effective_rank in {path}")
    tasks = sorted({t for m in per.values() for t in m})
    rows = []
    for m in ordered(per, BC_METHODS):
        ranks = [dig(per, m, t, "effective_rank") for t in tasks]
        top5 = [v for t in tasks for v in (dig(per, m, t, "top5_variance") or [])]
        cells = [fmt(sum(r) / len(r), 1) if isinstance(r, list) and r else "—" for r in ranks]
        dim = next((dig(per, m, t, "dim") for t in tasks if dig(per, m, t, "dim")), "?")
        rows.append([m, dim, *cells, fmt(sum(top5) / len(top5), 2) if top5 else "—"])
    md += [
        "",
        "Frozen features, effective rank over a task's demo frames (mean over initialisations):",
        "",
        md_table(["backbone", "dim", *tasks, "top-5 variance share"], rows),
    ]
    return Html(
        table(["backbone", "dim", *tasks, "top-5 variance share"], rows)
        + note(
            "Effective rank: exp(entropy of the centred features' normalised spectrum) over the unshifted frames "
            "of the task's demonstrations (1 = one direction). Features that vary along a handful of directions "
            "can tell a head little beyond proprioception."
        )
    )


def horizon_table(block: dict, variants: list[str]) -> Html:
    """Validation pixel MSE per prediction horizon, model against copy-last-frame (selected horizons)."""
    rows = []
    for v in variants:
        per_h = dig(block, v, "val_mse_by_horizon")
        if not isinstance(per_h, dict) or not per_h:
            continue
        hs = sorted(per_h, key=lambda h: int(h) if str(h).isdigit() else 0)
        shown = [h for i, h in enumerate(hs) if i in {0, len(hs) - 1} or int(h) % 6 == 0]
        rows += [
            [
                v,
                h,
                fmt(dig(per_h, h, "model"), 6),
                fmt(dig(per_h, h, "copy_last_frame"), 6),
                fmt(dig(per_h, h, "ratio"), 3),
            ]
            for h in shown
        ]
    if not rows:
        return Html("")
    return Html(
        table(["variant", "horizon (frames ahead)", "model MSE", "copy-last-frame MSE", "ratio"], rows)
        + note(
            "validation windows of the best checkpoint; ratio < 1: the model beats copying the last input frame"
        )
    )


def robogpt_block(folder: Path, md: list[str]) -> Html:
    metrics, why = load_json(folder / "metrics.json")
    block = dig(metrics, "robogpt")
    curves = sorted(folder.glob("curve_*.csv")) if folder.is_dir() else []
    if not isinstance(block, dict) and not curves:
        md.append(f"RoboGPT pretraining: not run ({why})")
        return not_run("stage robogpt", why or "")
    out = []
    if isinstance(block, dict):
        variants = [k for k, v in block.items() if isinstance(v, dict)]
        cols = [
            "best_val_mse",
            "copy_last_frame_val_mse",
            "worst_horizon_ratio",
            "gate_below_copy_last_frame_every_horizon",
            "best_epoch",
            "final_train_mse",
            "epochs",
            "n_future",
        ]
        rows = [
            [
                v,
                *[
                    fmt(dig(block, v, c), 5) if isinstance(dig(block, v, c), float) else dig(block, v, c)
                    for c in cols
                ],
            ]
            for v in variants
        ]
        out.append(table(["variant", *cols], rows))
        out.append(horizon_table(block, variants))
        if "dataset" in block:
            out.append(
                note(
                    f"pretrained on dataset {block.get('dataset')}: {block.get('n_train_episodes', '?')} "
                    f"training / {block.get('n_val_episodes', '?')} validation episodes"
                )
            )
        out.append(seconds_note(folder))
        md += [
            "",
            "RoboGPT best validation MSE (copy-last-frame on the same windows): "
            + ", ".join(
                f"{v} {fmt(dig(block, v, 'best_val_mse'), 5)} ({fmt(dig(block, v, 'copy_last_frame_val_mse'), 5)}); "
                f"below copy at every horizon: {dig(block, v, 'gate_below_copy_last_frame_every_horizon')}"
                for v in variants
            ),
        ]
    if curves:
        out.append(
            img(curve_figure(curves), "pretraining curves", "train / validation MSE per epoch (curve_*.csv)")
        )
    out.append(figures(folder, ("*.png",)))
    return Html("\n".join(out))


def eval_bench_block(path: Path) -> Html:
    data, why = load_json(path)
    block = dig(data, "eval_bench")
    if not isinstance(block, dict):
        return not_run("stage eval_bench", why or "no eval_bench key")
    rows = [
        [k, fmt(v, 3) if isinstance(v, float) else json.dumps(v) if isinstance(v, list | dict) else v]
        for k, v in block.items()
    ]
    return Html(table(["measure", "value"], rows))
