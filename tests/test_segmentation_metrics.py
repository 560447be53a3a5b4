"""TW-IoU (eq. 5.12 and the public code's variant), MoF and boundary F1 on hand-computed examples."""

import numpy as np
import pytest

from models.segmentation.metrics import (
    boundary_f1,
    dtw_alignment,
    edit_score,
    labels_from_ends,
    mean_over_frames,
    segmental_f1,
    tw_iou,
    tw_iou_public_code,
)


def test_perfect_segmentation():
    assert tw_iou([2, 5, 10], [2, 5, 10]) == 1.0
    assert tw_iou_public_code([2, 5, 10], [2, 5, 10]) == 1.0


def test_one_predicted_segment_against_three():
    # every ground-truth segment is warped onto the single predicted [0, 10]:
    # IoUs 2/10, 3/10, 5/10 -> mean 1/3; the public code: (2 + 3 + 5) / (10 + 10 + 10)
    assert tw_iou([10], [2, 5, 10]) == pytest.approx(1 / 3)
    assert tw_iou_public_code([10], [2, 5, 10]) == pytest.approx(1 / 3)


def test_shifted_boundary_differs_between_variants():
    # pred [0,4],[4,10] vs truth [0,5],[5,10]: IoUs 4/5 and 5/6 -> mean 0.81667; public 9/11
    assert tw_iou([4, 10], [5, 10]) == pytest.approx((4 / 5 + 5 / 6) / 2)
    assert tw_iou_public_code([4, 10], [5, 10]) == pytest.approx(9 / 11)


def test_over_segmentation_is_not_penalised_by_tw_iou_but_is_by_boundary_f1():
    """A documented property of eq. 5.12: every fine segment lies inside the true one."""
    fine = np.arange(1, 11)
    assert tw_iou(fine, [10]) == 1.0
    assert boundary_f1(fine, [5, 10], tolerance=0.5)["precision"] == pytest.approx(1 / 9)


def test_duplicate_and_zero_boundaries_are_dropped():
    assert tw_iou([0, 4, 4, 10], [5, 10]) == tw_iou([4, 10], [5, 10])
    with pytest.raises(ValueError):
        tw_iou([0], [5])


def test_dtw_alignment_path():
    assert dtw_alignment(np.array([4.0, 10.0]), np.array([5.0, 10.0])) == [(0, 0), (1, 1)]
    assert dtw_alignment(np.array([10.0]), np.array([2.0, 5.0, 10.0])) == [(0, 0), (0, 1), (0, 2)]


def test_mof_and_labels():
    assert mean_over_frames(np.array([0, 0, 1, 1, 1, 2]), np.array([0, 0, 0, 1, 1, 1])) == pytest.approx(
        4 / 6
    )
    assert labels_from_ends([2, 5, 10], 10).tolist() == [0, 0, 1, 1, 1, 2, 2, 2, 2, 2]


def test_boundary_f1():
    r = boundary_f1([3, 6, 10], [2.5, 8, 10], tolerance=1.0)
    assert r == {"precision": 0.5, "recall": 0.5, "f1": 0.5}


def test_segmental_f1_by_hand():
    # truth [0,4) [4,10); prediction [0,5) [5,6) [6,10): IoUs 0.8 and 4/6 with the true segments
    assert segmental_f1([5, 6, 10], [4, 10], 0.5) == pytest.approx(2 * (2 / 3) * 1.0 / (2 / 3 + 1.0))
    assert segmental_f1([5, 6, 10], [4, 10], 0.7) == pytest.approx(2 * (1 / 3) * 0.5 / (1 / 3 + 0.5))
    assert segmental_f1([4, 10], [4, 10], 0.9) == 1.0
    # [0,1) vs [0,9): IoU 1/9; [1,10) claims [0,9) first (IoU 0.8): one hit of two each
    assert segmental_f1([1, 10], [9, 10], 0.5) == pytest.approx(0.5)
    assert segmental_f1([1, 10], [9, 10], 0.85) == 0.0


def test_edit_score_by_hand():
    assert edit_score([4, 10], [4, 10]) == 1.0
    # an extra predicted segment: P = (0, 2, 1) after matching, G = (0, 1): one insertion of 3
    assert edit_score([5, 6, 10], [4, 10]) == pytest.approx(1 - 1 / 3)
    # one predicted segment for two true ones: P = (0 or 1), G = (0, 1): one deletion of 2
    assert edit_score([10], [4, 10]) == pytest.approx(0.5)
