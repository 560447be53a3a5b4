"""The segmentation methods of the SHERLock stages, by name (the paper's table rows, snake_case): the
one list that the stages' configs are checked against, the jobs build from and the report orders its
rows by (pipelines/report/sherlock_section.py).

  SHERLOCK_METHODS  Table 5.1's SHERLock variants, in the report's row order (the weakest first): the
                    SherlockConfig fields each sets (models/sherlock/model.py; `with_comment`: the
                    commentary modality) and `transcript_only` (SherlockSegmentation: the transcript
                    expert alone); conf/sherlock.yaml `methods` picks which run
  ABLATIONS         Table 5.2's ablations of FULL_MODEL as they apply to the transcript readout, the
                    same form; conf/sherlock_ablations.yaml `ablations` picks which run; the
                    frame-count ablation is `frame_ablation_name(n)` (docs/sherlock.md says which of
                    the paper's ablations have no counterpart)
  UNSUPERVISED, GRU_BASELINES, REPORTED_ONLY   the baselines (pipelines/evaluation/segmentation_jobs.py)
"""

from __future__ import annotations

from typing import Any

UNSUPERVISED = ("uniform", "kmeans", "change_point")
BEST_UNSUPERVISED = "best_unsupervised"  # per protocol, the unsupervised method best on validation
GRU_BASELINES = ("gru_change_point", "gru_supervised_segments")  # supervised references
REPORTED_ONLY = ("family_median",)  # label-aware references, never a "best unsupervised" candidate

FULL_MODEL = "sherlock_with_comment"
SHERLOCK_METHODS: dict[str, dict[str, Any]] = {
    "non_hierarchical": {"with_comment": False, "n_levels": 1},
    "non_hierarchical_with_comment": {"n_levels": 1},
    "sherlock_gru_without_comment": {"with_comment": False, "backbone": "gru"},
    "sherlock_without_comment": {"with_comment": False},
    FULL_MODEL: {},
}
ABLATIONS: dict[str, dict[str, Any]] = {
    "sherlock_without_cross_decoding": {"cross_decoding": False},  # the public code's readout
    "sherlock_transcript_only": {"transcript_only": True},  # the transcript's templates alone
    "sherlock_hierarchical_transcript": {"sentence_children": 4, "transcript_only": True},  # 4 per sentence
    "sherlock_three_levels": {"n_levels": 3},
    "sherlock_with_discriminative": {"disc_weight": 1.0, "transcript_only": True},  # + D3TW's term
    "sherlock_viterbi_training": {"viterbi_weight": 1.0, "transcript_only": True},  # + NN-Viterbi's term
}


def frame_ablation_name(n_frames: int) -> str:
    """The frame-count ablation's method name: FULL_MODEL on `n_frames` frames per video."""
    return f"{FULL_MODEL}_{n_frames}_frames"


def frames_of_ablation(name: str) -> int | None:
    """The frame count of a frame_ablation_name, else None."""
    head, _, tail = name.removeprefix(f"{FULL_MODEL}_").partition("_")
    return int(head) if name.startswith(f"{FULL_MODEL}_") and tail == "frames" and head.isdigit() else None


def check_names(names: list[str], known: dict[str, Any] | tuple[str, ...], what: str) -> list[str]:
    """`names` when each is one of `known`; else a ValueError naming the unknown ones (a config
    validator's message)."""
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"unknown {what} {bad} (known: {list(known)})")
    return names
