"""SHERLock: losses fall on synthetic event data, boundaries are valid, checkpoints resume exactly."""

import json

import numpy as np
import pytest
import torch

from models.sherlock.event_video import EventVideo
from models.sherlock.model import Sherlock, SherlockConfig
from models.sherlock.training import FrameSpace, SherlockTraining, predict_ends, train_sherlock

torch.set_num_threads(1)


def synthetic_videos(n=24, seed=0):
    """Videos of 3-4 segments, each segment a distinct mean frame embedding; words follow the segments."""
    rng = np.random.default_rng(seed)
    means = rng.normal(size=(6, 16)) * 3
    word_means = rng.normal(size=(6, 8)) * 3
    videos = []
    for i in range(n):
        k = rng.integers(3, 5)
        types = np.sort(rng.choice(6, size=k, replace=False))
        lengths = rng.integers(8, 16, size=k)
        frames = np.concatenate(
            [means[t] + rng.normal(size=(L, 16)) * 0.3 for t, L in zip(types, lengths, strict=True)]
        )
        words = np.concatenate([word_means[t] + rng.normal(size=(3, 8)) * 0.3 for t in types])
        videos.append(
            EventVideo(
                i,
                frames.astype(np.float32),
                words.astype(np.float32),
                {0: np.cumsum(lengths).tolist()},
                None,
                sentence_lengths=(3,) * int(k),
            )
        )
    return videos


CFG = dict(
    frame_dim=8,
    word_dim=8,
    d_model=32,
    n_heads=2,
    n_layers=1,
    n_low=8,
    n_high=4,
    frames_per_event=4,
    dropout=0.0,
)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"with_comment": False},
        {"n_levels": 1},
        {"n_low": 16, "n_mid": 8},
        {"single_level_decoding": True},
        {"backbone": "gru"},
        {"cross_decoding": False, "use_l2": False, "use_low_align": False},
    ],
)
def test_every_variant_trains_and_segments(tmp_path, overrides):
    videos = synthetic_videos()
    space = FrameSpace(videos[:16], 8)
    cfg = SherlockConfig(**{**CFG, **overrides})
    model, hist = train_sherlock(
        cfg,
        videos[:16],
        videos[16:20],
        space,
        tmp_path,
        SherlockTraining(epochs=6, batch_size=8, lr=3e-3, seed=0),
    )
    assert hist["train_loss"][-1] < hist["train_loss"][0]
    assert np.isfinite(hist["val_loss"]).all()
    for v in videos[20:]:
        ends = predict_ends(model, v, space)
        assert np.isfinite(ends.pop("alpha"))
        assert sorted(ends) == ["high", "low"]
        for level_ends in ends.values():
            assert level_ends == sorted(set(level_ends)) and level_ends[-1] == v.length and level_ends[0] >= 1


def test_finished_run_extended_to_more_epochs_equals_an_unbroken_run(tmp_path):
    videos = synthetic_videos()
    space = FrameSpace(videos[:16], 8)
    cfg = SherlockConfig(**{**CFG, "dropout": 0.1})  # dropout: the torch RNG state must be restored too
    full, h_full = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "a", SherlockTraining(4, 8, 3e-3, 1)
    )
    _, h_first = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "b", SherlockTraining(2, 8, 3e-3, 1)
    )
    resumed, h_res = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "b", SherlockTraining(4, 8, 3e-3, 1)
    )
    meta = json.loads((tmp_path / "b" / "last" / "meta.json").read_text())
    assert meta["epoch"] == 4 and "epochs" not in meta["run_key"]  # the budget is not part of the resume key
    assert h_res == h_full and h_res["val_loss"][:2] == h_first["val_loss"]
    for (k, a), b in zip(full.state_dict().items(), resumed.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    # another run (a different learning rate) over the same folder starts clean instead of resuming
    _, h_other = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "b", SherlockTraining(2, 8, 1e-3, 1)
    )
    assert len(h_other["val_loss"]) == 2 and h_other["val_loss"] != h_full["val_loss"][:2]


def test_same_seed_same_history(tmp_path):
    videos = synthetic_videos()
    space = FrameSpace(videos[:16], 8)
    cfg = SherlockConfig(**CFG)
    _, h1 = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "a", SherlockTraining(2, 8, 3e-3, 3)
    )
    _, h2 = train_sherlock(
        cfg, videos[:16], videos[16:20], space, tmp_path / "b", SherlockTraining(2, 8, 3e-3, 3)
    )
    assert h1 == h2


def test_no_nan_at_small_gamma():
    videos = synthetic_videos(4)
    space = FrameSpace(videos, 8)
    from models.sherlock.training import make_batch

    model = Sherlock(SherlockConfig(**{**CFG, "gamma": 1e-3}))
    loss, terms = model(make_batch(videos, space))
    loss.backward()
    assert torch.isfinite(loss) and all(
        torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None
    )


def test_encoder_and_slots_know_order():
    """Items carry their relative place: the encoding of a reversed sequence is not the reversed
    encoding; the ordered slots read different events from the same memory."""
    from models.sherlock.model import PositionalEncoder, SlotEvents

    torch.manual_seed(0)
    cfg = SherlockConfig(**{**CFG, "dropout": 0.0})
    enc, slots = PositionalEncoder(8, cfg).eval(), SlotEvents(5, cfg).eval()
    x = torch.randn(1, 30, 8)
    lengths, pad = torch.tensor([30]), torch.zeros(1, 30, dtype=torch.bool)
    with torch.no_grad():
        h, h_rev = enc(x, lengths, pad), enc(x.flip(1), lengths, pad)
        z = slots(h)
    assert not torch.allclose(h.flip(1), h_rev, atol=1e-3)
    assert z.shape == (1, 5, 32) and not torch.allclose(z[:, 1], z[:, 2])


def test_each_high_event_decodes_its_own_group():
    """Decoding is grouped: changing high-level event j changes only the low-level events and the
    prototypes it unrolls (n_low / n_high of them) and its own high-level prototype."""
    from models.sherlock.model import _pad_mask

    torch.manual_seed(0)
    cfg = SherlockConfig(**{**CFG, "dropout": 0.0, "with_comment": False})
    branch = Sherlock(cfg).video.eval()
    x, lengths = torch.randn(1, 20, cfg.frame_dim), torch.tensor([20])
    z = torch.randn(1, cfg.n_high, cfg.d_model)
    z2 = z.clone()
    z2[0, 2] += 1.0
    with torch.no_grad():
        items = branch.encode(x, lengths, _pad_mask(x, lengths))
        a, b = branch.decode(z, items), branch.decode(z2, items)
    per = cfg.n_low // cfg.n_high
    for got, want in ((a.z_low, b.z_low), (a.low, b.low)):
        changed = (got - want).abs().amax(-1)[0] > 1e-6  # (n_low,)
        assert changed.tolist() == [k // per == 2 for k in range(cfg.n_low)]
    assert ((a.high - b.high).abs().amax(-1)[0] > 1e-6).tolist() == [k == 2 for k in range(cfg.n_high)]


def test_monotone_segmentation_is_the_least_cost_ordered_assignment():
    """Against brute force over every way to cut T frames into K non-empty ordered events."""
    from itertools import combinations

    from models.sherlock.event_alignment import monotone_segmentation

    rng = np.random.default_rng(0)
    for T, K in ((7, 3), (9, 4), (6, 1), (5, 5)):
        cost = rng.normal(size=(T, K))
        best = min(
            (
                sum(cost[a:e, k].sum() for k, (a, e) in enumerate(zip((0, *cuts), (*cuts, T), strict=True))),
                list(cuts) + [T],
            )
            for cuts in combinations(range(1, T), K - 1)
        )
        ends = monotone_segmentation(cost)
        got = sum(cost[a:e, k].sum() for k, (a, e) in enumerate(zip([0] + ends[:-1], ends, strict=True)))
        assert np.isclose(got, best[0]) and ends[-1] == T and len(ends) == K
    assert monotone_segmentation(np.zeros((2, 4))) == [1, 2]  # more events than frames


def test_readout_ignores_a_cost_common_to_every_prototype():
    """Adding any per-frame constant (e.g. ||x_t||^2) to every prototype's cost moves no boundary."""
    from models.sherlock.event_alignment import monotone_segmentation

    rng = np.random.default_rng(1)
    cost = rng.normal(size=(40, 4))
    shifted = cost + rng.normal(size=(40, 1)) * 100
    assert monotone_segmentation(cost) == monotone_segmentation(shifted)


def test_levels_must_nest():
    with pytest.raises(ValueError, match="divide"):
        Sherlock(SherlockConfig(**{**CFG, "n_low": 10, "n_high": 4}))


def test_transcript_templates_are_keyed_by_their_sentence():
    """Under the transcript readout a sentence's frame templates depend on its own words only:
    changing sentence 1's words changes its children's prototypes and no other sentence's."""
    torch.manual_seed(0)
    model = Sherlock(SherlockConfig(**CFG, sentence_children=4)).eval()
    words = torch.randn(1, 9, CFG["word_dim"])
    ids = torch.tensor([[0, 0, 0, 1, 1, 1, 2, 2, 2]])
    n = torch.tensor([3])
    w2 = words.clone()
    w2[0, 4] += 1.0
    with torch.no_grad():
        a = model.text.decode(model.text.events(words, ids, n))
        b = model.text.decode(model.text.events(w2, ids, n))
    c = model.text.children_
    changed = (a.low - b.low).abs().amax(-1)[0] > 1e-6  # (3 * c,)
    assert c == 4 and changed.tolist() == [k // c == 1 for k in range(3 * c)]
    assert ((a.high - b.high).abs().amax(-1)[0] > 1e-6).tolist() == [False, True, False]


def test_transcript_readout_gives_one_event_per_sentence():
    videos = synthetic_videos(6, seed=3)
    space = FrameSpace(videos, 8)
    model = Sherlock(SherlockConfig(**CFG))
    for v in videos:
        ends = predict_ends(model, v, space)["high"]
        assert len(ends) == v.n_sentences and ends[-1] == v.length


def test_sentence_lengths_must_cut_the_words():
    v = synthetic_videos(1)[0]
    v.sentence_lengths = (2, 2)
    with pytest.raises(ValueError, match="episode 0: sentence lengths"):
        v.sentence_ids()


def test_guided_change_point_is_the_least_cost_partition():
    """Against brute force: within-segment squared error plus weight x each frame's cost under its
    event; weight 0 is the least-squares change point."""
    from itertools import combinations

    from models.sherlock.event_alignment import change_point_ends, guided_change_point_ends

    rng = np.random.default_rng(2)
    x, C = rng.normal(size=(9, 2)), rng.normal(size=(9, 3))

    def total(ends, w):
        e = [0, *ends]
        return sum(
            ((x[a:b] - x[a:b].mean(0)) ** 2).sum() + w * C[a:b, k].sum()
            for k, (a, b) in enumerate(zip(e, e[1:], strict=False))
        )

    for w in (0.0, 0.7, 5.0):
        best = min(total([*cuts, 9], w) for cuts in combinations(range(1, 9), 2))
        assert np.isclose(total(guided_change_point_ends(x, C, w), w), best)
    assert guided_change_point_ends(x, C, 0.0) == change_point_ends(x, 3)


def test_with_comment_at_text_weight_zero_is_the_model_without():
    """The commented method's video expert is the model without commentary, bit for bit (same seed,
    same training), so at text weight 0 its events are the same: a paired difference measures what
    the words moved."""
    from dataclasses import replace

    from models.sherlock.training import SherlockSegmentation

    videos = synthetic_videos(16, seed=5)
    kw = dict(epochs=2, patience=6, batch_size=8, lr=0.01, pca_dim=8, lows_per_high=4, centre=True)
    model = SherlockConfig(
        **{k: v for k, v in CFG.items() if k not in ("frame_dim", "word_dim", "n_low", "n_high")}
    )
    without = SherlockSegmentation(model=replace(model, with_comment=False), **kw)
    assert not without.with_comment
    without.fit(videos[:10], videos[10:13], 0, 0)
    with_c = SherlockSegmentation(model=model, **kw)
    info = with_c.fit(videos[:10], videos[10:13], 0, 0)
    assert "transcript" in info and with_c.transcript is not None
    with_c.text_weight = 0.0
    assert [with_c.predict_ends(v) for v in videos[13:]] == [without.predict_ends(v) for v in videos[13:]]
    with_c.text_weight = 100.0
    assert all(len(with_c.predict_ends(v)) == v.n_sentences for v in videos[13:])
