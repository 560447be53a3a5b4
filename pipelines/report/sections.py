"""The result sections of the offline report: SHERLock, Video2Skill, RoboGPT / behaviour cloning.

Each reads only what its upstream stage wrote (metrics JSON, CSV, figures, videos) and returns a
`Section` (HTML and a Markdown summary). A missing file says "not run"; a missing key shows as
`—`; nothing is computed that the stage did not measure. The paper's numbers come from
conf/report.yaml `paper_reference` and are always in their own, labelled columns or blocks.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipelines.report.bc_figures import ORDER as METHOD_ORDER
from pipelines.report.html import (
    Html,
    MediaBudget,
    dig,
    esc,
    figure_png,
    fmt,
    img,
    img_file,
    mapping,
    md_table,
    not_run,
    note,
    num,
    table,
    videos,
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


# -- SHERLock ---------------------------------------------------------------------------------
SHERLOCK_ROWS = [
    "uniform",
    "kmeans",
    "change_point",
    "best_unsupervised",
    "non_hierarchical",
    "non_hierarchical_with_comment",
    "sherlock_gru_without_comment",
    "sherlock_without_comment",
    "sherlock_with_comment",
    "gru_change_point",
    "gru_supervised_segments",
]
ABLATION_ROWS = [
    "sherlock_with_comment",
    "sherlock_without_l2",
    "sherlock_without_cross_decoding",
    "sherlock_single_level_decoding",
    "sherlock_without_low_align_loss",
    "sherlock_three_levels",
    "sherlock_with_comment_64_frames",
    "sherlock_with_comment_32_frames",
]
CORPUS_LABELS = {"human_corpus": "generated tutorials (human_corpus)", "chess_openings": "chess openings"}
PROTOCOL_TEXT = {
    "": "(b) K chosen on validation for every method (SHERLock: n_high)",
    "_k4": "(a) K = 4, the paper's",
    "_ksent": "(c) K = the number of commentary sentences (baselines only)",
}
GATE_MIN = {"oracle_minus_uniform": 5.0, "supervised_minus_uniform": 15.0}


def ci_html(e: Any, digits: int = 2) -> Html | None:
    if num(dig(e, "mean")) is None:
        return None
    n = dig(e, "n_seeds")
    return Html(esc(ci_text(e, digits)) + (f' <span class="n">n={esc(n)}</span>' if n is not None else ""))


def _best_text(e: Any, m: str) -> str:
    """An entry's 'mean [low, high]', with the method the best-unsupervised row stands for."""
    which = dig(e, "method") if m == "best_unsupervised" else None
    return ci_text(e, 2) + (f" ({which})" if which else "")


def _best_html(e: Any, m: str) -> Html | None:
    cell = ci_html(e)
    which = dig(e, "method") if m == "best_unsupervised" else None
    return Html(f"{cell} ({esc(which)})") if cell is not None and which else cell


def _gate_block(metrics: dict, md: list[str]) -> list[str | Html]:
    gate = mapping(dig(metrics, "corpus_gate"))
    if not gate:
        return [not_run("data gate", "no corpus_gate in metrics.json")]
    cols = [
        ("oracle_change_point", "change point, true K"),
        ("uniform_true_k", "uniform, true K"),
        ("oracle_minus_uniform", "difference (gate ≥ +5)"),
        ("supervised", "supervised GRU"),
        ("uniform", "uniform, K on validation"),
        ("supervised_minus_uniform", "difference (gate ≥ +15)"),
    ]
    rows, mrows = [], []
    for c in ordered(gate, list(CORPUS_LABELS)):
        g = mapping(gate[c])
        cells = [fmt(num(g.get(k)), 2) if num(g.get(k)) is not None else "—" for k, _ in cols]
        ok = all(num(g.get(k)) is not None and g[k] >= v for k, v in GATE_MIN.items())
        rows.append([CORPUS_LABELS.get(c, c), *cells, "holds" if ok else "fails"])
        mrows.append([c, *cells, "holds" if ok else "fails"])
    md += [
        "Data gate (TW-IoU ×100, test videos, mean over seeds):",
        "",
        md_table(["corpus", *[t for _, t in cols], "gate"], mrows),
    ]
    return [
        "<h3>Data gate: can the corpus's steps be found at all? (TW-IoU ×100, no SHERLock involved)</h3>",
        table(["corpus", *[t for _, t in cols], "gate"], rows),
        note(
            "The oracle is the exact least-squares change-point segmentation given each video's true number of "
            "steps; the supervised GRU is trained on the true segments and early-stopped on validation. The "
            "generator's settings were fixed from these figures alone."
        ),
    ]


def _diff_block(metrics: dict, corpora: list[str], md: list[str]) -> list[str | Html]:
    rows, mrows = [], []
    for suffix in ("", "_k4"):
        block = mapping(dig(metrics, f"tw_iou{suffix}_diff"))
        for c in corpora:
            best = dig(metrics, "best_unsupervised", c, "val" if suffix == "" else "k4")
            for name, e in mapping(block.get(c)).items():
                label = name.replace("_vs_", " − ").replace(
                    "best_unsupervised", f"best unsupervised [{best}]"
                )
                text = ci_text(e, 2)
                rows.append(
                    [
                        PROTOCOL_TEXT[suffix][:3],
                        CORPUS_LABELS.get(c, c),
                        label,
                        text,
                        fmt(num(dig(e, "a_better")), 2),
                    ]
                )
                mrows.append([PROTOCOL_TEXT[suffix][:3], c, label, text])
    if not rows:
        return []
    md += [
        "Paired differences, TW-IoU points [95% CI]:",
        "",
        md_table(["K", "corpus", "a − b", "difference"], mrows),
    ]
    return [
        "<h3>Paired differences, TW-IoU points [95% interval: bootstrap over seeds, then test videos]</h3>",
        table(["K protocol", "corpus", "a − b", "difference", "share of videos a > b"], rows),
        note(
            "The best unsupervised baseline (of uniform, k-means, change point and uniform with K = the number "
            "of sentences) is chosen on validation TW-IoU, never on the test videos."
        ),
    ]


def sherlock_section(
    sherlock_dir: Path, bench_path: Path, paper: dict, ablations_dir: Path | None = None
) -> Section:
    metrics, why = load_json(sherlock_dir / "metrics.json")
    body, md = [], ["## SHERLock"]
    if metrics is None:
        body.append(not_run("stage sherlock", why or ""))
        md.append(f"not run ({why})")
    else:
        body += _gate_block(metrics, md)
        tw = mapping(dig(metrics, "tw_iou"))
        corpora = ordered(tw, list(CORPUS_LABELS))
        ref, vqa = mapping(dig(paper, "table_5_1")), mapping(dig(paper, "table_5_3"))
        for suffix in ("", "_k4", "_ksent"):
            block = mapping(dig(metrics, f"tw_iou{suffix}"))
            methods = ordered({m: 1 for c in corpora for m in mapping(block.get(c))}, SHERLOCK_ROWS)
            if not methods:
                continue
            rows, mrows = [], []
            for m in methods:
                label = m if m != "best_unsupervised" else "best unsupervised (chosen on validation)"
                cells = [_best_html(dig(block, c, m), m) for c in corpora]
                paper_cells = (
                    [dig(ref, m, "row"), paper_pm(dig(ref, m, "tw_iou")), paper_pm(dig(vqa, m, "tw_iou"))]
                    if suffix == ""
                    else []
                )
                rows.append([Html(f"<code>{esc(label)}</code>"), *cells, *paper_cells])
                mrows.append([label, *[_best_text(dig(block, c, m), m) for c in corpora]])
            n = len(corpora)
            head = ["method", *[CORPUS_LABELS.get(c, c) for c in corpora]]
            if suffix == "":
                body += [
                    f"<h3>Table 5.1 shape, {esc(PROTOCOL_TEXT[suffix])}: TW-IoU ×100, mean [95% interval]</h3>",
                    table(
                        [*head, "paper's row", "YouCook2", "TutorialVQA"],
                        rows,
                        groups=[
                            ("", 1, ""),
                            ("this run", n, ""),
                            ("paper, reported (not this run)", 3, "paper"),
                        ],
                        col_class=[""] * (n + 1) + ["paper l", "paper", "paper"],
                    ),
                    note(dig(paper, "note") or ""),
                ]
            else:
                body += [f"<h3>TW-IoU ×100 under {esc(PROTOCOL_TEXT[suffix])}</h3>", table(head, rows)]
            md += [f"TW-IoU ×100, {PROTOCOL_TEXT[suffix]}:", "", md_table(["method", *corpora], mrows)]
        body += _diff_block(metrics, corpora, md)
        others = [
            ("mof", "MoF (per video)"),
            ("f1_boundary", "boundary F1 (±5%)"),
            ("f1_at_50", "F1@50"),
            ("edit", "edit"),
            ("tw_iou_public", "TW-IoU, public code"),
        ]
        other = []
        methods = ordered({m: 1 for c in corpora for m in mapping(tw.get(c))}, SHERLOCK_ROWS)
        for m in methods:
            vals = [ci_html(dig(metrics, k, c, m)) for k, _ in others for c in corpora]
            if any(vals):
                other.append([Html(f"<code>{esc(m)}</code>"), *vals])
        if other:
            body += [
                "<h3>Other metrics ×100, protocol (b), mean [95% interval]</h3>",
                table(
                    ["method", *[CORPUS_LABELS.get(c, c) for _ in others for c in corpora]],
                    other,
                    groups=[("", 1, ""), *[(t, len(corpora), "") for _, t in others]],
                ),
            ]
        spread = mapping(dig(metrics, "boundary_spread"))
        if spread:
            body.append(
                note(
                    "Input dependence (boundary spread: mean distance between two test videos' boundaries, "
                    "fraction of length; 0 = the same relative times in every video): "
                    + "; ".join(
                        f"{c}: " + ", ".join(f"{m} {fmt(num(v), 3)}" for m, v in mapping(spread[c]).items())
                        for c in corpora
                        if c in spread
                    )
                )
            )
        k = mapping(dig(metrics, "chosen_k"))
        if k:
            body.append(
                note(
                    "K (SHERLock: n_high) chosen on validation, per seed: "
                    + "; ".join(
                        f"{c}: " + ", ".join(f"{m} {v}" for m, v in mapping(k[c]).items())
                        for c in corpora
                        if c in k
                    )
                )
            )
        body.append(seconds_note(sherlock_dir))
        if ablations_dir is not None:
            body += _ablation_block(ablations_dir, mapping(dig(paper, "table_5_2")), md)
        figs = figures(sherlock_dir, ("timelines_*.png", "tsne_*.png"))
        body += [
            "<h3>Timelines and t-SNE of decoded low-level events</h3>",
            figs or not_run("figures", "no PNG files"),
        ]
    body += ["<h3>Soft-DTW benchmark (forward + backward, CPU)</h3>", soft_dtw_table(bench_path, md)]
    return Section("sherlock", "SHERLock", "\n".join(body), "\n\n".join(x for x in md if x))


def _ablation_block(folder: Path, ref: dict, md: list[str]) -> list[str | Html]:
    metrics, why = load_json(folder / "metrics.json")
    if metrics is None:
        return [not_run("stage sherlock_ablations", why or "")]
    tw, diff = mapping(dig(metrics, "tw_iou")), mapping(dig(metrics, "tw_iou_diff"))
    rows, mrows = [], []
    for c in ordered(tw, list(CORPUS_LABELS)):
        for m in ordered(mapping(tw[c]), ABLATION_ROWS):
            d = dig(diff, c, f"{m}_vs_sherlock_with_comment")
            rows.append(
                [
                    Html(f"<code>{esc(m)}</code>"),
                    ci_html(dig(tw, c, m)),
                    ci_text(d, 2) if d else "—",
                    dig(ref, m, "row"),
                    paper_pm(dig(ref, m, "tw_iou")),
                ]
            )
            mrows.append([m, ci_text(dig(tw, c, m), 2), ci_text(d, 2) if d else "—"])
    md += [
        "Table 5.2 ablations (K = 4), TW-IoU ×100:",
        "",
        md_table(["variant", "TW-IoU", "− full model"], mrows),
    ]
    return [
        "<h3>Table 5.2 shape: ablations of SHERLock with comment at K = 4, TW-IoU ×100 [95% interval]</h3>",
        table(
            ["variant", "this run", "− full model (paired)", "paper's row", "YouCook2"],
            rows,
            groups=[("", 1, ""), ("this run", 2, ""), ("paper, reported (not this run)", 2, "paper")],
            col_class=["", "", "", "paper l", "paper"],
        ),
        note(
            "The paper's rows name the variant it ablated (w/o comment for most); this run ablates the with-comment model."
        ),
        seconds_note(folder),
    ]


def soft_dtw_table(path: Path, md: list[str]) -> Html:
    bench, why = load_json(path)
    cases = [
        k
        for k, v in mapping(bench).items()
        if re.fullmatch(r"b\d+_n\d+_m\d+_d\d+", k) and isinstance(v, dict)
    ]
    if not cases:
        return not_run("stage soft_dtw_bench", why or "no cases")
    impls = ordered(
        {
            k: 1
            for c in cases
            for k, v in mapping(bench[c]).items()
            if isinstance(v, dict) and not k.startswith("threads_")
        },
        ["efm", "pysdtw", "tslearn"],
    )
    low = [k for c in cases for k in mapping(bench[c]) if k.startswith("threads_")]
    rows = []
    for c in cases:
        entry = bench[c]
        for i in impls:
            cell = mapping(dig(entry, i))
            small = mapping(dig(entry, low[0], i)) if low else {}
            rows.append(
                [
                    c if i == impls[0] else "",
                    i,
                    *[
                        fmt(num(cell.get(k)), 4) if num(cell.get(k)) is not None else None
                        for k in ("fwd_s", "bwd_s", "total_s")
                    ],
                    fmt(num(small.get("total_s")), 4) if num(small.get("total_s")) is not None else None,
                    fmt(num(cell.get("peak_mb")), 1) if num(cell.get("peak_mb")) is not None else None,
                ]
            )
        up = num(dig(entry, "speedup_vs_fastest_peer"))
        up_low = num(dig(entry, low[0], "speedup_vs_fastest_peer")) if low else None
        rows.append(
            [
                "",
                "speed-up vs fastest peer",
                None,
                None,
                (fmt(up, 2) + "×") if up else None,
                (fmt(up_low, 2) + "×") if up_low else None,
                None,
            ]
        )
    threads = dig(bench, "threads")
    top = max(threads) if isinstance(threads, list) and threads else "?"
    head = [
        "case",
        "implementation",
        "fwd s",
        "bwd s",
        f"total s ({top} threads)",
        f"total s ({low[0].split('_')[1]} thread)" if low else "total s (1 thread)",
        "peak MB",
    ]
    md += ["", "Soft-DTW benchmark (median seconds, float32, gamma 1):", "", md_table(head, rows)]
    missing = "; ".join(f"{k}: {v}" for k, v in mapping(dig(bench, "peers_missing")).items())
    return Html(
        table(head, rows, left=2)
        + note(
            f"One process, runs interleaved; CPU {dig(bench, 'cpu')}; speed-up = fastest peer's total / efm's."
            + (f" Not compared: {missing}." if missing else "")
        )
    )


# -- Video2Skill ------------------------------------------------------------------------------
V2S_METHODS = [
    "pnn",
    "dnn",
    "de",
    "pe",
    "video2skill",
    "video2skill_random_backbone",
    "no_backbone",
    "causal",
]
HORIZONS = ["step_2", "step_5", "full"]


def _epochs(name: str) -> int:
    m = re.fullmatch(r"epochs_(\d+)", name)
    return int(m.group(1)) if m else 10**9


def video2skill_section(folder: Path, paper: dict, budget: MediaBudget, max_videos: int) -> Section:
    metrics, why = load_json(folder / "metrics.json")
    md = ["## Video2Skill"]
    if metrics is None:
        md.append(f"not run ({why})")
        return Section(
            "video2skill",
            "Video2Skill",
            not_run("stage video2skill", why or ""),
            "\n\n".join(x for x in md if x),
        )
    body = []
    rmse = mapping(dig(metrics, "dynamics_rmse"))
    horizons = ordered(rmse, HORIZONS)
    methods = ordered({m: 1 for h in horizons for m in mapping(rmse.get(h))}, V2S_METHODS)
    ref = mapping(dig(paper, "table_6_1"))
    ours_epochs = {e for h in horizons for m in methods for e in (mapping(dig(rmse, h, m)))}
    # ties (converged, equal_updates) by name: a set's order changes with the process's hash seed
    epochs = sorted(
        ours_epochs | {e for m in ref for e in (mapping(dig(ref, m)))}, key=lambda e: (_epochs(e), e)
    )
    rows, mrows = [], []
    for m in ordered({k: 1 for k in [*methods, *ref]}, V2S_METHODS):
        for e in epochs:
            if dig(ref, m, e) is None and not any(dig(rmse, h, m, e) for h in horizons):
                continue
            ours = [pm_html(dig(rmse, h, m, e), err="se", digits=4) for h in horizons]
            theirs = [paper_pm(dig(ref, m, e, h), 4) for h in HORIZONS]
            rows.append([Html(f"<code>{esc(m)}</code>"), e.replace("epochs_", ""), *ours, *theirs])
            if e in ours_epochs:
                mrows.append(
                    [m, e, *[pm_text(dig(rmse, h, m, e), err="se", digits=4) or "—" for h in horizons]]
                )
    if rows:
        body += [
            "<h3>Table 6.1 shape: long-horizon dynamics RMSE, mean ± standard error over seeds (lower is better)</h3>",
            table(
                ["method", "epochs", *horizons, "2-step", "5-step", "full (180)"],
                rows,
                groups=[
                    ("", 2, ""),
                    ("this run", len(horizons), ""),
                    ("paper, reported (not this run; Franka Kitchen)", 3, "paper"),
                ],
                left=2,
                col_class=[""] * (2 + len(horizons)) + ["paper"] * 3,
            ),
            note(
                f"RMSE space here: {dig(metrics, 'rmse_space') or 'not recorded'}. "
                + (dig(paper, "note") or "")
            ),
        ]
        md += ["Dynamics RMSE (this run):", "", md_table(["method", "epochs", *horizons], mrows)]
    else:
        body.append(not_run("dynamics RMSE", "no dynamics_rmse entries"))
    body.append(v2s_gate_block(metrics, md))
    body.append(v2s_diff_block(metrics, horizons, md))
    for key, title in (
        ("analogy_score", "Unsupervised analogies"),
        ("zero_shot_dtw", "Zero-shot skills (DTW to experts)"),
    ):
        block = dig(metrics, key)
        if not isinstance(block, dict):
            body += [f"<h3>{esc(title)}</h3>", not_run(key, "not in metrics.json")]
            continue
        flat = flatten_numbers(block)
        body += [
            f"<h3>{esc(title)}</h3>",
            table(["entry", "value"], [[k, fmt(v, 4)] for k, v in flat]),
            note(str(block.get("measures", ""))),
        ]
    body.append(note(dig(paper, "zero_shot") or ""))
    body.append(seconds_note(folder))
    body += [
        "<h3>Figures and videos</h3>",
        figures(folder),
        videos(sorted(folder.rglob("*.mp4")), budget, max_videos),
    ]
    return Section("video2skill", "Video2Skill", "\n".join(body), "\n\n".join(x for x in md if x))


def ci_text(e: Any, digits: int = 3) -> str:
    """'mean [low, high]' of a {mean, ci95_low, ci95_high} entry ('—' without a mean)."""
    m, lo, hi = (num(dig(e, k)) for k in ("mean", "ci95_low", "ci95_high"))
    if m is None:
        return "—"
    return fmt(m, digits) + (
        f" [{fmt(lo, digits)}, {fmt(hi, digits)}]" if lo is not None and hi is not None else ""
    )


def v2s_gate_block(metrics: dict, md: list[str]) -> Html:
    """The backbone probe gate: step / primitive accuracy per feature set and the paired differences."""
    probe = dig(metrics, "backbone_probe")
    if not isinstance(probe, dict):
        return not_run("backbone probe", "no backbone_probe in metrics.json")
    sets = [
        k
        for k in ("pretrained", "random", "position", "frames", "majority")
        if isinstance(probe.get(k), dict)
    ]
    rows = [[k, *[ci_text(dig(probe, k, t)) for t in ("step", "primitive")]] for k in sets]
    rows += [
        [f"Δ {k.replace('_vs_', ' − ')}", *[ci_text(dig(probe, "diff", k, t)) for t in ("step", "primitive")]]
        for k in mapping(dig(probe, "diff"))
    ]
    holds = dig(metrics, "backbone_gate_holds")
    g = mapping(dig(metrics, "backbone_gamma"))
    md += [
        "",
        f"Backbone probe gate (holds: {holds}); accuracy [95% CI] on held-out human videos:",
        "",
        md_table(["features", "step", "primitive"], rows),
    ]
    return Html(
        f"<h3>Backbone gate: probe accuracy on held-out human videos (holds: {esc(holds)})</h3>"
        + table(["features", "step accuracy", "primitive accuracy"], rows)
        + note(
            f"{dig(probe, 'measures') or ''}; {dig(probe, 'n_test_videos')} test videos. Gate: the pretrained "
            f"backbone's interval against the random backbone's above zero for both targets. Soft-DTW gamma "
            f"{g.get('gamma', '?')} = {g.get('relative', '?')} x frame cost scale {g.get('frame_cost_scale', '?')}."
        )
    )


def v2s_diff_block(metrics: dict, horizons: list[str], md: list[str]) -> Html:
    """Paired differences (Video2Skill minus each control), per budget and horizon, 95% intervals over seeds."""
    out, mrows = [], []
    for key, label in (
        ("dynamics_rmse_diff", "converged, expert windows"),
        ("dynamics_rmse_diff_equal_updates", "equal updates, expert windows"),
        ("dynamics_rmse_diff_perturbed", "converged, perturbed (non-expert) windows"),
    ):
        block = mapping(dig(metrics, key))
        if not block:
            continue
        pairs = list(mapping(block.get(horizons[-1] if horizons else "full")))
        rows = [[p.replace("_vs_", " − "), *[ci_text(dig(block, h, p), 4) for h in horizons]] for p in pairs]
        out += [
            f"<h3>RMSE difference, Video2Skill − control ({esc(label)}); &lt; 0: Video2Skill better</h3>",
            table(["pair", *horizons], rows),
        ]
        mrows += [[label, *r] for r in rows]
    if not out:
        return Html("")
    best = dig(metrics, "best_pets")
    ratio = dig(metrics, "best_pets_full_rmse_ratio")
    md += [
        "",
        "Paired RMSE differences (mean [95% CI] over seeds):",
        "",
        md_table(["budget", "pair", *horizons], mrows),
        "",
        f"Best PETS model (chosen on validation): {best}; its full-horizon RMSE / Video2Skill's: {ratio}",
    ]
    return Html(
        "\n".join(out)
        + note(
            f"Student-t intervals of the per-seed paired differences. best_pets = {esc(best)} (chosen on the "
            f"validation windows); best PETS full RMSE / Video2Skill's = {esc(ratio)} (paper: 6.6x)."
        )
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


# -- RoboGPT / behaviour cloning --------------------------------------------------------------
BC_METHODS = [*METHOD_ORDER, "expert"]  # the figures' order, the ceiling last


def _demos(name: str) -> int:
    m = re.fullmatch(r"demos_(\d+)", str(name))
    return int(m.group(1)) if m else 10**9


def bc_section(
    bc_eval: Path,
    robogpt: Path,
    eval_bench: Path,
    paper: dict,
    budget: MediaBudget,
    max_videos: int,
    probe: Path | None = None,
) -> Section:
    body, md = [], ["## RoboGPT / behaviour cloning"]
    metrics, why = load_json(bc_eval / "metrics.json")
    success = dig(metrics, "bc_success")
    if not isinstance(success, dict) or not success:
        body.append(not_run("stage bc_eval", why or "no bc_success in metrics.json"))
        md.append(f"behaviour cloning: not run ({why or 'no bc_success'})")
    else:
        groups = sorted(success, key=_demos)
        methods = ordered({m: 1 for g in groups for m in mapping(success.get(g))}, BC_METHODS)
        methods = [m for m in methods if m != "expert"] + (["expert"] if "expert" in methods else [])

        def ci(e: Any) -> str | None:
            m, lo, hi = (num(dig(e, k)) for k in ("mean", "ci95_low", "ci95_high"))
            if m is None:
                return None
            return f"{100 * m:.1f}" + (
                f" [{100 * lo:.1f}, {100 * hi:.1f}]" if lo is not None and hi is not None else ""
            )

        rows = [
            [
                m,
                *[
                    x
                    for g in groups
                    for x in (
                        ci(dig(success, g, m)),
                        dig(success, g, m, "n_tasks"),
                        dig(success, g, m, "n_seeds"),
                        dig(success, g, m, "n_episodes"),
                    )
                ],
            ]
            for m in methods
        ]
        head = ["method", *[x for _ in groups for x in ("success % [95% CI]", "tasks", "seeds", "episodes")]]
        body += [
            "<h3>Success rate, aggregated over tasks (95% interval)</h3>",
            table(
                head,
                rows,
                groups=[("", 1, ""), *[(g.replace("_", " "), 4, "") for g in groups]],
                row_class=["ceiling" if m == "expert" else "" for m in methods],
            ),
            note(
                "Last row: the scripted expert on the same placements and step limits (the ceiling). "
                + str(dig(metrics, "protocol", "ci") or "")
            ),
        ]
        diffs = mapping(dig(metrics, "bc_success_diff"))
        diff_rows = [
            [g.replace("_", " "), name.replace("_vs_", " − "), ci(e), num(dig(e, "agreement"))]
            for g in sorted(diffs, key=_demos)
            for name, e in mapping(diffs.get(g)).items()
        ]
        if diff_rows:
            body += [
                "<h3>Paired differences of success (percentage points, 95% interval)</h3>",
                table(["demos", "a − b", "difference [95% CI]", "same outcome"], diff_rows),
                note(
                    "Paired by training seed and placement; an interval above zero means a beats b. "
                    "'same outcome': the share of (task, seed, placement) where a and b both succeed or both fail."
                ),
            ]
        md += [
            "Behaviour-cloning success % [95% CI] (this run):",
            "",
            md_table(
                ["method", *groups], [[m, *[ci(dig(success, g, m)) or "—" for g in groups]] for m in methods]
            ),
        ]
        if diff_rows:
            md += [
                "",
                "Paired differences a − b, success points [95% CI]:",
                "",
                md_table(["demos", "a − b", "difference [95% CI]"], [r[:3] for r in diff_rows]),
            ]
        body.append(per_task_tables(bc_eval / "per_task.csv"))
        body.append(seconds_note(bc_eval))
    rollouts = sorted(
        (bc_eval / "videos").glob("*.mp4"), key=lambda p: (not p.name.startswith("expert"), p.name)
    )
    body += [
        figures(bc_eval, ("*.png", "*.gif")),
        videos(rollouts, budget, max_videos),
    ]  # expert's video first
    body += ["<h3>RoboGPT pretraining</h3>", robogpt_block(robogpt, md)]
    if probe is not None:
        body += ["<h3>Representation probe (linear, held-out demonstrations)</h3>", probe_block(probe, md)]
    body += ["<h3>Evaluation-harness throughput</h3>", eval_bench_block(eval_bench)]
    refs = dig(paper, "points") or []
    if refs:
        body += [
            "<h3>Reference points from the paper and peers (not this run)</h3>",
            table(
                ["what", "reported", "source"],
                [[dig(r, "what"), dig(r, "value"), dig(r, "source")] for r in refs],
                left=3,
                col_class=["paper"] * 3,
            ),
        ]
    return Section("robot", "RoboGPT / behaviour cloning", "\n".join(body), "\n\n".join(x for x in md if x))


def per_task_tables(path: Path) -> Html:
    """Per demos count: task × method mean success % over training seeds, from per_task.csv."""
    if not path.is_file():
        return not_run("per-task success", f"no {path}")
    cells: dict[tuple[str, str, str], list[float]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            try:
                cells.setdefault((r["demos"], r["method"], r["task"]), []).append(float(r["success"]))
            except (KeyError, TypeError, ValueError):
                continue  # a malformed row shows as a missing cell, the rest still renders
    expert = {t: v for (d, m, t), v in cells.items() if m == "expert"}
    out = []
    for d in sorted(
        {d for d, m, _ in cells if m != "expert"}, key=lambda x: int(x) if x.isdigit() else 10**9
    ):
        methods = ordered({m: 1 for dd, m, _ in cells if dd == d and m != "expert"}, BC_METHODS)
        tasks = sorted({t for dd, m, t in cells if dd == d and m != "expert"})
        rows = [[t, *[cells.get((d, m, t)) for m in methods], expert.get(t)] for t in tasks]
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
            f"<h3>Success % per task, {esc(d)} demo(s) (mean over training seeds)</h3>",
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
