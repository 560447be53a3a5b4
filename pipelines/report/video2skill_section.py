"""The report's Video2Skill section: the backbone probe gate, dynamics RMSE per budget and horizon,
paired differences."""

from __future__ import annotations

import re
from pathlib import Path

from pipelines.report.html import (
    Html,
    MediaBudget,
    dig,
    esc,
    fmt,
    mapping,
    md_table,
    not_run,
    note,
    table,
    videos,
)
from pipelines.report.section_common import (
    Section,
    ci_text,
    figures,
    flatten_numbers,
    load_json,
    ordered,
    paper_pm,
    pm_html,
    pm_text,
    seconds_note,
)

V2S_METHODS = [
    "pnn",
    "dnn",
    "de",
    "pe",
    "video2skill",
    "video2skill_random_backbone",
    "no_backbone",
    "video2skill_noncausal",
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
    body.append(v2s_sweep_block(metrics, md))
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


def v2s_sweep_block(metrics: dict, md: list[str]) -> Html:
    """The robot-data sweep: full-horizon causal RMSE per method and the paired differences at each
    number of fitting windows (the smaller sizes from data_sweep, the largest from the main tables)."""
    sweep = dict(mapping(dig(metrics, "data_sweep")))
    if not sweep:
        return Html("")
    sweep["all"] = {
        "dynamics_rmse": dig(metrics, "dynamics_rmse"),
        "dynamics_rmse_diff": dig(metrics, "dynamics_rmse_diff"),
        "best_pets": dig(metrics, "best_pets"),
        "best_pets_full_rmse_ratio": dig(metrics, "best_pets_full_rmse_ratio"),
    }
    sizes = list(sweep)
    methods = ordered(
        {m: 1 for s in sizes for m in mapping(dig(sweep, s, "dynamics_rmse", "full"))}, V2S_METHODS
    )
    rows = [
        [
            Html(f"<code>{esc(m)}</code>"),
            *[
                pm_html(dig(sweep, s, "dynamics_rmse", "full", m, "converged"), err="se", digits=4) or "—"
                for s in sizes
            ],
        ]
        for m in methods
    ]
    pairs = ordered({p: 1 for s in sizes for p in mapping(dig(sweep, s, "dynamics_rmse_diff", "full"))}, [])
    drows = [
        [
            p.replace("_vs_", " − "),
            *[ci_text(dig(sweep, s, "dynamics_rmse_diff", "full", p), 4) for s in sizes],
        ]
        for p in pairs
    ]
    drows.append(
        [
            "best PETS / video2skill",
            *[
                f"{fmt(dig(sweep, s, 'best_pets_full_rmse_ratio'), 3)} ({esc(dig(sweep, s, 'best_pets'))})"
                for s in sizes
            ],
        ]
    )
    head = ["", *[f"{s} windows" for s in sizes]]
    md += [
        "",
        "Robot-data sweep, causal full-horizon RMSE (mean ± se) and paired differences [95% CI]:",
        "",
        md_table(
            ["method", *head[1:]],
            [
                [
                    m,
                    *[
                        pm_text(dig(sweep, s, "dynamics_rmse", "full", m, "converged"), err="se", digits=4)
                        or "—"
                        for s in sizes
                    ],
                ]
                for m in methods
            ],
        ),
        "",
        md_table(["pair", *head[1:]], drows),
    ]
    return Html(
        "<h3>Robot-data sweep: causal full-horizon test RMSE against the number of fitting windows</h3>"
        + table(["method", *head[1:]], rows)
        + table(["video2skill − control (full horizon)", *head[1:]], drows)
        + note(
            "Every model at a size trains on the same fitting windows (nested, seeded per seed) and is scored on the "
            "same test windows; causal: the state at t comes from s_0 and a_0..a_{t-1} only. &lt; 0: Video2Skill "
            "better. best PETS is chosen on validation at each size."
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
