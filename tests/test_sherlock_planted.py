"""SHERLock's gate: on planted-events videos (tests/planted_events.py) it finds the events it is given.

SherlockSegmentation with the shipped settings (conf/shared.yaml sherlock_setup, default profile), K = the video's commentary
sentences (one per planted event), scored on held-out planted videos against an exact least-squares
change point at the same K and uniform:
  * 4 events in every video: TW-IoU >= 90 with commentary, boundaries that move with the input
    (spread >= 0.7 x the truth's);
  * 3-5 events: within 5 points of the change point at the same K;
  * frames alone ambiguous (prototypes scaled down until the change point falls to uniform's level)
    while the words are distinct: with commentary beats without by >= 5 points, paired interval > 0.
"""

import numpy as np
import pytest
import torch
from planted_events import PlantedSpec, planted_corpus, template_oracle_ends

from models.segmentation.baselines import ChangePointSegmentation, UniformSegmentation
from models.segmentation.metrics import tw_iou
from pipelines.config import load_shared
from pipelines.evaluation.segmentation_eval import boundary_spread
from pipelines.evaluation.segmentation_jobs import build_sherlock
from pipelines.evaluation.segmentation_methods import SHERLOCK_METHODS
from pipelines.shared_config import SherlockSetup

pytestmark = pytest.mark.heavy  # SHERLock trained on planted corpora: ~40 s per test on 2 cores

K = 4
AMBIGUOUS_SCALE = 0.1  # frame prototypes against noise 1 in 96 dimensions (see the ambiguous test)
SETUP = SherlockSetup.model_validate(load_shared("sherlock_setup", profile="default"))


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)  # the gate's budget is one core
    yield
    torch.set_num_threads(before)


def _scores(predict, videos) -> np.ndarray:
    return np.array([tw_iou(predict(v), v.gt_ends[0]) for v in videos])


def _change_point(corpus):
    cp = ChangePointSegmentation(K, pca_dim=32, min_len=2)
    cp.fit(corpus.train, corpus.val, 0, 0)
    return cp


def _at_sentences(cp):
    """The change point at K = the video's sentences."""

    def predict(v):
        cp.k = v.n_sentences
        return cp.predict_ends(v)

    return predict


def _sherlock(corpus, with_comment: bool) -> tuple[np.ndarray, list[list[int]]]:
    name = "sherlock_with_comment" if with_comment else "sherlock_without_comment"
    model = build_sherlock(SETUP, SHERLOCK_METHODS[name], name=name)
    info = model.fit(corpus.train, corpus.val, 0, 0)
    assert info["stopped"] == "plateau", info  # at convergence, not at the epoch cap
    ends = [model.predict_ends(v) for v in corpus.test]  # K = the video's sentences
    return np.array([tw_iou(e, v.gt_ends[0]) for e, v in zip(ends, corpus.test, strict=True)]), ends


def _spread(ends, videos) -> float:
    return boundary_spread(ends, [v.length for v in videos])


def test_planted_four_events():
    corpus = planted_corpus(PlantedSpec(), seed=0)
    scores, ends = _sherlock(corpus, with_comment=True)
    truth = _spread([v.gt_ends[0] for v in corpus.test], corpus.test)
    assert scores.mean() >= 0.90, scores.mean()
    assert _spread(ends, corpus.test) >= 0.7 * truth, (_spread(ends, corpus.test), truth)


def test_planted_three_to_five_events():
    corpus = planted_corpus(PlantedSpec(k_range=(3, 5)), seed=1)
    scores, _ = _sherlock(corpus, with_comment=True)
    cp = _scores(_at_sentences(_change_point(corpus)), corpus.test)
    assert scores.mean() >= cp.mean() - 0.05, (scores.mean(), cp.mean())


def _ambiguous():
    return planted_corpus(PlantedSpec(frame_scale=AMBIGUOUS_SCALE), seed=2)


def test_planted_ambiguous_variant_is_what_it_says():
    """The frames alone do not show the events (the change point is at uniform's level or below);
    the known event types do (the template oracle: the true prototypes, in order)."""
    corpus = _ambiguous()
    uniform = _scores(UniformSegmentation(K).predict_ends, corpus.test)
    cp = _scores(_change_point(corpus).predict_ends, corpus.test)
    oracle = _scores(lambda v: template_oracle_ends(v, corpus), corpus.test)
    assert cp.mean() <= uniform.mean() + 0.03, (cp.mean(), uniform.mean())
    assert oracle.mean() >= uniform.mean() + 0.15, (oracle.mean(), uniform.mean())


def test_planted_ambiguous_frames_need_the_words():
    corpus = _ambiguous()
    with_c, _ = _sherlock(corpus, with_comment=True)
    without, _ = _sherlock(corpus, with_comment=False)
    diff = with_c - without  # paired by test video
    rng = np.random.default_rng(0)
    boots = np.array([diff[rng.integers(len(diff), size=len(diff))].mean() for _ in range(2000)])
    assert diff.mean() >= 0.05, (with_c.mean(), without.mean())
    assert np.quantile(boots, 0.025) > 0, np.quantile(boots, [0.025, 0.975])
