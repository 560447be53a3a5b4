"""Video2Skill's analogies in the shared latent space (pipelines/evaluation/video2skill_eval.py).

    scores = analogies(cfg.analogies, human, models, state_norm, windows, out)

Seed 0's adapters read every robot window (no labels are used): each robot skill is matched to its
nearest human event, for the pretrained and the random backbone, and scored by
`retrieval_consistency` (with the shuffled baseline of the pretrained one). Writes analogies.csv
(the closest pairs per robot task) and tsne.png under `out`.
"""

from __future__ import annotations

import csv
from pathlib import Path

from pipelines.data.robot_windows import Normaliser, RobotWindows
from pipelines.evaluation import video2skill_eval as ev
from pipelines.evaluation.video2skill_backbone import HumanSide
from pipelines.evaluation.video2skill_config import AnalogySettings

METHODS = ("video2skill", "video2skill_random_backbone")  # the two backbones of the analogies / zero-shot


def _write_table(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


def analogies(
    ac: AnalogySettings, human: HumanSide, models: dict, ns: Normaliser, windows: RobotWindows, out: Path
) -> dict:
    """metrics.json `analogy_score`: per backbone (METHODS: models[name] reads human.backbone /
    human.random_backbone) the score and its detail, and the shuffled baseline."""
    scores, rows = {}, []
    for name, bb in zip(METHODS, (human.backbone, human.random_backbone), strict=True):
        h = ev.human_events(bb, human.space, human.videos, human.segments)
        z = ev.robot_events(models[name], ns(windows.states))
        if ac.center:
            h, z = ev.center_domains(h, z)
        s = ev.analogy_scores(h, z, windows, seed=0)
        scores[name] = s["real"]["score"]
        scores[f"{name}_detail"] = s["real"]
        if name == "video2skill":
            scores["shuffled_baseline"] = s["shuffled"]["score"]
            scores["shuffled_baseline_detail"] = s["shuffled"]
            rows = ev.analogy_table(h, z, windows, ac.per_task)
            z_by_task = {
                t: z[windows.task == t].reshape(-1, z.shape[-1]) for t in sorted(set(windows.task.tolist()))
            }
            ev.tsne_figure(
                h,
                z_by_task,
                out / "tsne.png",
                0,
                ac.tsne_points,
                "Human events (dots) and robot skills (crosses), Video2Skill latent space",
            )
    scores["measures"] = (
        "mean Jaccard overlap of the nearest human events of robot windows of the same task "
        "(different episodes) minus that of different tasks; 0 = no task structure"
    )
    _write_table(rows, out / "analogies.csv")
    return scores
