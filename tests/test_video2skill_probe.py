"""The Video2Skill backbone gate: frame labels from segments, the probe, perturbed simulator windows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from models.sherlock.event_video import EventVideo
from pipelines.evaluation import video2skill_probe as vp


def _videos(n=30, T=40, seed=0):
    """Videos of two steps (a+b then c, or c then a+b at random) with their segment table."""
    g = np.random.default_rng(seed)
    videos, rows = [], []
    for e in range(n):
        cut = int(g.integers(10, 30))
        first, second = (("a", "b"), ("c",)) if g.random() < 0.5 else (("c",), ("a", "b"))
        spans = [(0, cut, first), (cut, T, second)]
        for lo, hi, prims in spans:
            rows.append(
                dict(episode_index=e, level=0, start_frame=lo, end_frame=hi, motion=None, sentence="s")
            )
            edges = np.linspace(lo, hi, len(prims) + 1).round().astype(int)
            for p, a, b in zip(prims, edges[:-1], edges[1:], strict=True):
                rows.append(dict(episode_index=e, level=1, start_frame=a, end_frame=b, motion=p, sentence=""))
        videos.append(
            EventVideo(
                e, g.normal(size=(T, 4)).astype(np.float32), np.zeros((1, 3), np.float32), {}, None, ""
            )
        )
    return videos, pd.DataFrame(rows)


def test_frame_labels_name_steps_by_their_primitives():
    videos, seg = _videos(n=3)
    lab = vp.frame_labels(videos, seg)
    for v in videos:
        s = seg[(seg.episode_index == v.episode_index) & (seg.level == 0)].sort_values("start_frame")
        cut = int(s.iloc[0].end_frame)
        first = "a+b" if lab[v.episode_index]["primitive"][0] == "a" else "c"
        assert set(lab[v.episode_index]["step"][:cut]) == {first}
        assert set(lab[v.episode_index]["primitive"][cut:]) <= {"a", "b", "c"}
    with pytest.raises(ValueError, match="episode 99: no segments"):
        vp.frame_labels([EventVideo(99, np.zeros((5, 4)), np.zeros((1, 3)), {}, None, "")], seg)


def test_probe_separates_informative_features_from_noise():
    """Features that carry the primitive beat noise with an interval above zero; noise stays near
    the majority class; position features carry only what position does."""
    videos, seg = _videos()
    lab = vp.frame_labels(videos, seg)
    g = np.random.default_rng(1)
    code = {"a": 0, "b": 1, "c": 2, "none": 3}
    informative = {
        e: np.eye(4)[[code[p] for p in lab[e]["primitive"]]] + 0.3 * g.normal(size=(40, 4)) for e in lab
    }
    noise = {e: g.normal(size=(40, 4)) for e in lab}
    ids = [v.episode_index for v in videos]
    out = vp.probe(
        {"pretrained": informative, "random": noise, "position": vp.position_features(videos)},
        lab,
        ids[:18],
        ids[18:22],
        ids[22:],
        n_boot=200,
        seed=0,
        pairs=(("pretrained", "random"), ("pretrained", "position")),
    )
    assert out["pretrained"]["primitive"]["mean"] > 0.9
    assert out["diff"]["pretrained_vs_random"]["primitive"]["ci95_low"] > 0.2
    assert out["random"]["primitive"]["mean"] < out["majority"]["primitive"]["mean"] + 0.15
    assert out["n_test_videos"] == 8


def test_event_features_give_every_frame_an_event_of_its_video():
    import torch

    from models.sherlock.training import FrameSpace, make_batch
    from models.video2skill.model import Backbone, BackboneConfig

    videos, _ = _videos(n=2, T=24)
    Space = FrameSpace(videos, 4, 0)
    torch.manual_seed(0)
    bb = Backbone(
        BackboneConfig(frame_dim=4, word_dim=3, d_model=8, n_heads=2, n_events=3, frames_per_event=8)
    ).freeze()
    feats = vp.event_features(bb, Space, videos)
    for v in videos:
        f = feats[v.episode_index]
        with torch.no_grad():
            z = bb.encode_video(make_batch([v], Space)["frames"])[0].numpy()
        assert f.shape == (24, 8)
        assert all(any(np.allclose(row, zk) for zk in z) for row in f)


@pytest.mark.heavy
def test_perturbed_windows_replay_the_simulator():
    """Zero noise reproduces the recorded expert window from the simulator exactly; noise changes it."""
    from pipelines.data.robot_windows import RobotEpisode
    from pipelines.evaluation.expert_demos import record_episode
    from pipelines.evaluation.perturbed_windows import perturbed_windows

    job = dict(
        task="reach-v3",
        placement=0,
        env_seed=0,
        cameras=[],
        image_size=[32, 32],
        max_steps=60,
        steps_after_success=5,
    )
    r = record_episode(job)
    f = r["frames"]
    ep = RobotEpisode(0, "reach-v3", f["observation.state"], f["action"], dict(r["meta"]))
    same, err = perturbed_windows([ep], 12, 0.0, 0, per_episode=2)
    assert err < 1e-4 and same.states.shape == (2, 12, 39) and same.actions.shape == (2, 11, 4)
    last = int(same.start[-1])
    assert np.allclose(same.states[-1], ep.states[last : last + 12], atol=1e-4)
    noisy, _ = perturbed_windows([ep], 12, 0.5, 0, per_episode=2)
    assert not np.allclose(noisy.actions, same.actions) and np.abs(noisy.actions).max() <= 1.0
    assert not np.allclose(noisy.states[:, 1:], same.states[:, 1:])
