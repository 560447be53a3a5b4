"""The report's SHERLock section (the data gate, every K protocol, paired differences, ablations) and
the soft-DTW benchmark table."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pipelines.evaluation.segmentation_methods import (
    ABLATIONS,
    BEST_UNSUPERVISED,
    FULL_MODEL,
    GRU_BASELINES,
    REPORTED_ONLY,
    SHERLOCK_METHODS,
    UNSUPERVISED,
    frames_of_ablation,
)
from pipelines.report.html import (
    Html,
    dig,
    esc,
    fmt,
    mapping,
    md_table,
    not_run,
    note,
    num,
    table,
)
from pipelines.report.section_common import (
    Section,
    ci_html,
    ci_text,
    figures,
    load_json,
    ordered,
    paper_pm,
    seconds_note,
)

# the table rows in order: the baselines, then SHERLock's variants weakest first, then the references
SHERLOCK_ROWS = [
    *UNSUPERVISED,
    BEST_UNSUPERVISED,
    *SHERLOCK_METHODS,
    *GRU_BASELINES,
    *REPORTED_ONLY,
]
ABLATION_ROWS = [FULL_MODEL, *ABLATIONS]  # then the frame-count ablations, the most frames first
CORPUS_LABELS = {"human_corpus": "generated tutorials (human_corpus)", "chess_openings": "chess openings"}
PROTOCOL_TEXT = {
    "_ksent": "(c) K = the video's number of commentary sentences, for every method (the headline)",
    "": "(b) K chosen on validation for every method",
    "_k4": "(a) K = 4, the paper's",
}
BEST_KEY = {"_ksent": "sentences", "": "val", "_k4": "k4"}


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
        ok = g.get("holds") is True  # the stage's rule (segmentation_eval.GATE_MIN)
        verdict = "holds: claims made" if ok else "fails: reported only"
        rows.append([CORPUS_LABELS.get(c, c), *cells, verdict])
        mrows.append([c, *cells, verdict])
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
    for metric, suffix in (("tw_iou", "_ksent"), ("mof", "_ksent"), ("tw_iou", ""), ("tw_iou", "_k4")):
        block = mapping(dig(metrics, f"{metric}{suffix}_diff"))
        for c in corpora:
            best = dig(metrics, "best_unsupervised", c, BEST_KEY[suffix])
            for name, e in mapping(block.get(c)).items():
                label = name.replace("_vs_", " − ").replace(
                    "best_unsupervised", f"best unsupervised [{best}]"
                )
                text = ci_text(e, 2)
                rows.append(
                    [
                        PROTOCOL_TEXT[suffix][:3],
                        metric,
                        CORPUS_LABELS.get(c, c),
                        label,
                        text,
                        fmt(num(dig(e, "a_better")), 2),
                    ]
                )
                mrows.append([PROTOCOL_TEXT[suffix][:3], metric, c, label, text])
    if not rows:
        return []
    md += [
        "Paired differences, points ×100 [95% CI]:",
        "",
        md_table(["K", "metric", "corpus", "a − b", "difference"], mrows),
    ]
    return [
        "<h3>Paired differences, points ×100 [95% interval: bootstrap over seeds, then test videos]</h3>",
        table(["K protocol", "metric", "corpus", "a − b", "difference", "share of videos a > b"], rows),
        note(
            "The best unsupervised baseline (of uniform, k-means and change point at the same protocol; under "
            "(a) and (b) also uniform with K = the number of sentences) is chosen on validation TW-IoU, never on "
            "the test videos. Claims are made only on corpora whose data gate holds."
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
        body += _sherlock_body(metrics, sherlock_dir, paper, ablations_dir, md)
    body += ["<h3>Soft-DTW benchmark (forward + backward, CPU)</h3>", soft_dtw_table(bench_path, md)]
    return Section("sherlock", "SHERLock", "\n".join(body), "\n\n".join(x for x in md if x))


def _sherlock_body(
    metrics: dict, sherlock_dir: Path, paper: dict, ablations_dir: Path | None, md: list[str]
) -> list[str | Html]:
    """Stage sherlock's part of the section: the gate, the tables of every K protocol, the paired
    differences, the other metrics, notes, the ablations and the figures."""
    body = [*_gate_block(metrics, md)]
    tw = mapping(dig(metrics, "tw_iou_ksent")) or mapping(dig(metrics, "tw_iou"))
    corpora = ordered(tw, list(CORPUS_LABELS))
    for suffix in ("_ksent", "", "_k4"):
        body += _protocol_table(metrics, corpora, suffix, paper, md)
    body += _diff_block(metrics, corpora, md)
    body += _other_metrics(metrics, corpora, tw)
    body += _notes(metrics, corpora)
    body.append(seconds_note(sherlock_dir))
    if ablations_dir is not None:
        body += _ablation_block(ablations_dir, mapping(dig(paper, "table_5_2")), md)
    figs = figures(sherlock_dir, ("timelines_*.png", "tsne_*.png"))
    body += [
        "<h3>Timelines and t-SNE of decoded low-level events</h3>",
        figs or not_run("figures", "no PNG files"),
    ]
    return body


def _protocol_table(
    metrics: dict, corpora: list[str], suffix: str, paper: dict, md: list[str]
) -> list[str | Html]:
    """TW-IoU of every method under one K protocol (metrics key tw_iou<suffix>); the headline (_ksent)
    beside the paper's Table 5.1 and 5.3 rows."""
    ref, vqa = mapping(dig(paper, "table_5_1")), mapping(dig(paper, "table_5_3"))
    block = mapping(dig(metrics, f"tw_iou{suffix}"))
    methods = ordered({m: 1 for c in corpora for m in mapping(block.get(c))}, SHERLOCK_ROWS)
    if not methods:
        return []
    rows, mrows = [], []
    for m in methods:
        label = m if m != BEST_UNSUPERVISED else "best unsupervised (chosen on validation)"
        cells = [_best_html(dig(block, c, m), m) for c in corpora]
        paper_cells = (
            [dig(ref, m, "row"), paper_pm(dig(ref, m, "tw_iou")), paper_pm(dig(vqa, m, "tw_iou"))]
            if suffix == "_ksent"
            else []
        )
        rows.append([Html(f"<code>{esc(label)}</code>"), *cells, *paper_cells])
        mrows.append([label, *[_best_text(dig(block, c, m), m) for c in corpora]])
    md += [f"TW-IoU ×100, {PROTOCOL_TEXT[suffix]}:", "", md_table(["method", *corpora], mrows)]
    n = len(corpora)
    head = ["method", *[CORPUS_LABELS.get(c, c) for c in corpora]]
    if suffix != "_ksent":
        return [f"<h3>TW-IoU ×100 under {esc(PROTOCOL_TEXT[suffix])}</h3>", table(head, rows)]
    return [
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


OTHER_METRICS = [
    ("mof", "MoF (per video)"),
    ("f1_boundary", "boundary F1 (±5%)"),
    ("f1_at_50", "F1@50"),
    ("edit", "edit"),
    ("f1_at_10", "F1@10"),
    ("f1_at_25", "F1@25"),
    ("tw_iou_public", "TW-IoU, public code"),
]


def _other_metrics(metrics: dict, corpora: list[str], tw: dict) -> list[str | Html]:
    """The other metrics of every method under protocol (c)."""
    other = []
    methods = ordered({m: 1 for c in corpora for m in mapping(tw.get(c))}, SHERLOCK_ROWS)
    for m in methods:
        vals = [ci_html(dig(metrics, f"{k}_ksent", c, m)) for k, _ in OTHER_METRICS for c in corpora]
        if any(vals):
            other.append([Html(f"<code>{esc(m)}</code>"), *vals])
    if not other:
        return []
    return [
        "<h3>Other metrics ×100, protocol (c), mean [95% interval]</h3>",
        table(
            ["method", *[CORPUS_LABELS.get(c, c) for _ in OTHER_METRICS for c in corpora]],
            other,
            groups=[("", 1, ""), *[(t, len(corpora), "") for _, t in OTHER_METRICS]],
        ),
    ]


def _notes(metrics: dict, corpora: list[str]) -> list[Html]:
    """Notes: boundary spread and readout alpha per corpus and method, and the K chosen under (b)."""
    out = []
    for key, text in (
        (
            "boundary_spread",
            "Input dependence (boundary spread: mean distance between two test videos' boundaries, "
            "fraction of length; 0 = the same relative times in every video): ",
        ),
        (
            "readout_alpha",
            "Readout alpha (the decoded prototypes' share of the frames' variation, test videos): ",
        ),
    ):
        per = mapping(dig(metrics, key))
        if per:
            out.append(
                note(
                    text
                    + "; ".join(
                        f"{c}: " + ", ".join(f"{m} {fmt(num(v), 3)}" for m, v in mapping(per[c]).items())
                        for c in corpora
                        if c in per
                    )
                )
            )
    k = mapping(dig(metrics, "chosen_k"))
    if k:
        out.append(
            note(
                "K chosen on validation under protocol (b), per seed: "
                + "; ".join(
                    f"{c}: " + ", ".join(f"{m} {v}" for m, v in mapping(k[c]).items())
                    for c in corpora
                    if c in k
                )
            )
        )
    return out


def _ablation_rows(found: dict) -> list[str]:
    """The ablations found, in ABLATION_ROWS order, then the frame-count ablations (the most frames
    first), then the rest sorted."""
    frames = sorted((m for m in found if frames_of_ablation(m) is not None), key=frames_of_ablation)
    return ordered(found, [*ABLATION_ROWS, *reversed(frames)])


def _ablation_block(folder: Path, ref: dict, md: list[str]) -> list[str | Html]:
    metrics, why = load_json(folder / "metrics.json")
    if metrics is None:
        return [not_run("stage sherlock_ablations", why or "")]
    tw, diff = mapping(dig(metrics, "tw_iou")), mapping(dig(metrics, "tw_iou_diff"))
    rows, mrows = [], []
    for c in ordered(tw, list(CORPUS_LABELS)):
        for m in _ablation_rows(mapping(tw[c])):
            d = dig(diff, c, f"{m}_vs_{FULL_MODEL}")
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
        "Table 5.2 ablations (K = the sentences), TW-IoU ×100:",
        "",
        md_table(["variant", "TW-IoU", "− full model"], mrows),
    ]
    return [
        "<h3>Table 5.2 shape: ablations of SHERLock with comment at K = the sentences, TW-IoU ×100 [95% interval]</h3>",
        table(
            ["variant", "this run", "− full model (paired)", "paper's row", "YouCook2"],
            rows,
            groups=[("", 1, ""), ("this run", 2, ""), ("paper, reported (not this run)", 2, "paper")],
            col_class=["", "", "", "paper l", "paper"],
        ),
        note(
            "The paper's rows name the variant it ablated (w/o comment for most); this run ablates the with-comment "
            "model. The hierarchical, discriminative and NN-Viterbi rows vary the transcript expert alone: read them "
            "against sherlock_transcript_only."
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
