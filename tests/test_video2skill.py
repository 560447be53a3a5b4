"""Video2Skill: backbone, cyclic adapters, robot windows, evaluation helpers, checkpoints (tiny data)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
import torch

from models.video2skill.model import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism, resample
from models.video2skill.training import load_backbone, load_cyclic, save_backbone, save_cyclic, train_adapters
from pipelines.data.robot_windows import (
    Normaliser,
    RobotEpisode,
    load_robot_episodes,
    make_windows,
    split_episodes,
)
from pipelines.evaluation import video2skill_eval as ev

torch.set_num_threads(1)
numba.set_num_threads(1)  # idle numba workers spin-wait and slow torch ops
TINY = BackboneConfig(
    frame_dim=8, word_dim=12, d_model=16, n_heads=2, n_layers=1, n_events=4, frames_per_event=4
)


def tiny_episodes(n=24, length=30, ds=6, da=2, seed=0):
    """Point-mass episodes: the first da state dims integrate the actions, the rest are fixed goals."""
    g = np.random.default_rng(seed)
    eps = []
    for e in range(n):
        a = np.cumsum(g.normal(0, 0.3, (length, da)), 0).clip(-1, 1).astype(np.float32)  # smooth actions
        pos = np.cumsum(0.1 * a, 0) + g.normal(0, 0.5, da)
        goal = np.repeat(g.normal(size=(1, ds - da)), length, 0)
        eps.append(RobotEpisode(e, f"task{e % 3}", np.concatenate([pos, goal], 1).astype(np.float32), a, {}))
    return eps


def tiny_model(seed=0):
    torch.manual_seed(seed)
    return CyclicHomomorphism(
        Backbone(TINY), AdapterConfig(state_dim=6, action_dim=2, hidden=32, gamma=0.1, band=0.0)
    )


def windows_split(seed=0):
    eps = tiny_episodes()
    tr, te = split_episodes([e.episode for e in eps], seed, 0.25)
    W = make_windows([e for e in eps if e.episode in tr], 12, 3)
    Wt = make_windows([e for e in eps if e.episode in te], 12, 6)
    ns, na = Normaliser.fit(W.states), Normaliser.fit(W.actions)
    return W, Wt, ns, na, tr, te


def test_shapes_of_the_cycle():
    m = tiny_model()
    S, A = torch.randn(3, 12, 6), torch.randn(3, 11, 2)
    assert m.skills_from_states(S).shape == (3, 4, 16)
    assert m.skills_from_actions(A).shape == (3, 4, 16)
    assert m.predict_states(S[:, 0], A).shape == (3, 12, 6)  # start state + whole action sequence
    assert m.predict_actions(S).shape == (3, 11, 2)
    assert resample(torch.randn(2, 16, 5), 12).shape == (2, 12, 5)
    loss, terms = m({"states": S, "actions": A})
    loss.backward()
    assert set(terms) == {"sdtw_S", "sdtw_A"}
    assert all(p.grad is None for p in m.backbone.parameters())  # the backbone stays frozen
    assert all(p.grad is not None for p in m.adapter_parameters())


def test_backbone_pretraining_loss_is_finite_and_differentiable():
    torch.manual_seed(0)
    bb = Backbone(TINY)
    batch = {
        "frames": torch.randn(2, 20, 8),
        "frame_len": torch.tensor([20, 14]),
        "words": torch.randn(2, 9, 12),
        "word_len": torch.tensor([9, 5]),
    }
    loss, terms = bb(batch)
    loss.backward()
    assert set(terms) == {"sdtw_V", "sdtw_Z", "sdtw_W"} and torch.isfinite(loss)
    assert bb.video_enc.proj[0].weight.grad is not None


def test_adapters_invert_on_held_out_windows():
    """After a short training, the cycle (actions -> skills -> states) reproduces unseen windows
    better than before training and better than holding the start state."""
    W, Wt, ns, na, _, _ = windows_split()
    S, A = ns(Wt.states), na(Wt.actions)
    m = tiny_model()
    before = ev.horizon_rmse(ev.predict_video2skill(m, S, A), S, {"full": 0})["full"]
    train_batch = {"states": torch.from_numpy(ns(W.states)), "actions": torch.from_numpy(na(W.actions))}
    with torch.no_grad():
        policy_before = m(train_batch)[1]["sdtw_A"]
    train_adapters(m, ns(W.states), na(W.actions), epochs=25, seed=0, batch_size=16, lr=3e-3)
    after = ev.horizon_rmse(ev.predict_video2skill(m, S, A), S, {"full": 0})["full"]
    hold = ev.horizon_rmse(np.repeat(S[:, :1], S.shape[1], 1), S, {"full": 0})["full"]
    assert after < 0.8 * before
    assert after < hold
    with torch.no_grad():
        assert m(train_batch)[1]["sdtw_A"] < policy_before  # the policy arm's term falls too


def test_training_and_evaluation_are_deterministic_for_a_seed():
    W, Wt, ns, na, _, _ = windows_split()

    def once():
        m = tiny_model(seed=1)
        train_adapters(m, ns(W.states), na(W.actions), epochs=2, seed=1, batch_size=16)
        return ev.horizon_rmse(
            ev.predict_video2skill(m, ns(Wt.states), na(Wt.actions)), ns(Wt.states), {"step_2": 2, "full": 0}
        )

    assert once() == once()


def test_checkpoint_round_trip(tmp_path):
    W, Wt, ns, na, _, _ = windows_split()
    m = tiny_model()
    train_adapters(m, ns(W.states), na(W.actions), epochs=1, seed=0)
    save_cyclic(m, tmp_path / "m.safetensors", {"state_norm": ns.to_dict(), "action_norm": na.to_dict()})
    m2, meta = load_cyclic(tmp_path / "m.safetensors")
    S, A = torch.from_numpy(ns(Wt.states)), torch.from_numpy(na(Wt.actions))
    with torch.no_grad():
        assert torch.equal(m.predict_states(S[:, 0], A), m2.predict_states(S[:, 0], A))
        assert torch.equal(m.predict_actions(S), m2.predict_actions(S))
    assert np.allclose(Normaliser.from_dict(meta["state_norm"]).mean, ns.mean)

    class Space:  # what save_backbone reads from a FrameSpace
        mean, components, std = np.zeros(20), np.eye(8, 20), np.ones(8)
        word_mean, word_std = np.zeros(12), np.ones(12)

    save_backbone(m.backbone, Space, tmp_path / "bb.safetensors")
    bb, space, _ = load_backbone(tmp_path / "bb.safetensors")
    x = torch.randn(2, 10, 8)
    assert torch.equal(bb.encode_video(x), m.backbone.encode_video(x))
    assert np.array_equal(space.components, Space.components)
    with pytest.raises(ValueError, match="not a"):
        (tmp_path / "bad.json").write_text("{}")
        (tmp_path / "bad.safetensors").write_bytes((tmp_path / "m.safetensors").read_bytes())
        load_cyclic(tmp_path / "bad.safetensors")


def test_windows_and_episode_split():
    eps = tiny_episodes(n=10, length=20)
    W = make_windows(eps, 8, 4)
    assert W.states.shape == (10 * 4, 8, 6) and W.actions.shape == (10 * 4, 7, 2)
    assert np.array_equal(W.states[1], eps[0].states[4:12]) and np.array_equal(
        W.actions[1], eps[0].actions[4:11]
    )
    tr, te = split_episodes(list(range(10)), seed=0, test_fraction=0.2)
    assert len(te) == 2 and not set(tr) & set(te) and sorted(tr + te) == list(range(10))
    assert split_episodes(list(range(10)), 0, 0.2) == (tr, te)
    with pytest.raises(ValueError, match="no episode"):
        make_windows(eps, 50, 1)
    n = Normaliser.fit(np.concatenate([W.states, np.zeros_like(W.states)]))
    assert np.allclose(n.inverse(n(W.states)), W.states, atol=1e-5)


def test_robot_episodes_from_a_lerobot_dataset(tmp_path):
    from pipelines.data.lerobot_writer import EpisodeWriter, vector_feature

    feats = {"observation.state": vector_feature(3), "action": vector_feature(2)}
    g = np.random.default_rng(0)
    with EpisodeWriter(tmp_path / "robot", 10, feats) as w:
        for e in range(3):
            w.add_episode(
                {"observation.state": g.normal(size=(6 + e, 3)), "action": g.normal(size=(6 + e, 2))},
                f"task {e % 2}",
                f"ep{e}",
            )
    eps = load_robot_episodes(tmp_path / "robot")
    assert [len(e.states) for e in eps] == [6, 7, 8] and eps[1].task == "task 1"
    assert make_windows(eps, 6, 1).states.shape == (1 + 2 + 3, 6, 3)


def test_horizon_rmse_and_aggregate():
    true = np.zeros((2, 6, 3))
    pred = true.copy()
    pred[:, 1:3] = 1.0  # wrong on steps 1-2 only
    r = ev.horizon_rmse(pred, true, {"step_2": 2, "step_5": 5, "full": 0})
    assert r["step_2"] == pytest.approx(1.0) and r["step_5"] == pytest.approx(np.sqrt(2 / 5))
    assert r["full"] == r["step_5"]
    agg = ev.aggregate([1.0, 2.0, 3.0])
    assert agg["mean"] == 2.0 and agg["se"] == pytest.approx(np.std([1, 2, 3], ddof=1) / np.sqrt(3), abs=1e-4)


def test_retrieval_consistency():
    task = np.array(["a", "a", "b", "b"])
    episode = np.array([0, 1, 2, 3])
    same = ev.retrieval_consistency(np.array([[0, 1], [0, 1], [2, 3], [2, 3]]), task, episode)
    assert same["score"] == 1.0
    none = ev.retrieval_consistency(np.array([[0, 1]] * 4), task, episode)
    assert none["score"] == 0.0


def test_nearest_dtw_matches_dtw_path():
    from models.core.soft_dtw import dtw_path
    from pipelines.evaluation.video2skill_zero_shot import nearest_dtw

    g = np.random.default_rng(0)
    traj, bank = g.normal(size=(7, 3)), g.normal(size=(4, 7, 3))
    costs = [dtw_path(np.linalg.norm(traj[:, None] - b[None], axis=-1))[0] for b in bank]
    assert nearest_dtw(traj, bank) == pytest.approx(min(costs) / 7)


def test_no_backbone_and_causal_predictions_ignore_future_actions():
    """The no-backbone control (a GRU from (s_0, A)) and the causal evaluation of Video2Skill predict
    s_h from a_0..a_{h-1} only: changing later actions leaves the earlier predicted states unchanged."""
    W, Wt, ns, na, _, _ = windows_split()
    S, A = torch.from_numpy(ns(Wt.states[:3])), torch.from_numpy(na(Wt.actions[:3]))
    A2 = A.clone()
    A2[:, 5:] += 3.0  # actions 5.. differ
    torch.manual_seed(0)
    nb = CyclicHomomorphism(
        None, AdapterConfig(state_dim=6, action_dim=2, hidden=16), frame_dim=8, word_dim=12
    )
    full = tiny_model()
    with torch.no_grad():
        for pred in (nb.predict_states, full.predict_states_causal):
            p1, p2 = pred(S[:, 0], A), pred(S[:, 0], A2)
            assert p1.shape == (3, 12, 6) and torch.equal(p1[:, 0], S[:, 0])
            assert torch.allclose(p1[:, :6], p2[:, :6]) and not torch.allclose(p1[:, 6:], p2[:, 6:])
        # the non-causal Video2Skill sees the whole sequence: an early state moves with late actions
        assert not torch.allclose(
            full.predict_states(S[:, 0], A)[:, 1], full.predict_states(S[:, 0], A2)[:, 1]
        )
        assert nb.predict_actions(S).shape == (3, 11, 2)


def test_validation_keeps_the_best_epoch_and_updates_are_counted(tmp_path):
    """With `validate`, the model ends with the weights of its lowest validation score (not the last
    epoch's); on_update sees every optimiser update once; a no-backbone model round-trips."""
    W, Wt, ns, na, _, _ = windows_split()
    S, A = ns(Wt.states), na(Wt.actions)
    m = tiny_model()
    vals, seen = [], []

    def validate(model):
        vals.append(ev.horizon_rmse(ev.predict_video2skill(model, S, A), S, {"full": 0})["full"])
        return -len(vals) if len(vals) == 2 else vals[-1] + 100  # epoch 2 "best" on purpose

    snapshot = {}

    def on_epoch(epoch, model):
        if epoch == 2:
            snapshot["p"] = ev.predict_video2skill(model, S, A)

    train_adapters(
        m,
        ns(W.states),
        na(W.actions),
        4,
        0,
        16,
        3e-3,
        on_epoch=on_epoch,
        validate=validate,
        on_update=lambda n, _m: seen.append(n),
    )
    assert len(vals) == 4 and np.array_equal(ev.predict_video2skill(m, S, A), snapshot["p"])
    per_epoch = int(np.ceil(len(W) / 16))
    assert seen == list(range(1, 4 * per_epoch + 1))
    torch.manual_seed(0)
    nb = CyclicHomomorphism(
        None, AdapterConfig(state_dim=6, action_dim=2, hidden=16), frame_dim=8, word_dim=12
    )
    train_adapters(nb, ns(W.states), na(W.actions), 1, 0, 16, prefixes=True)
    save_cyclic(nb, tmp_path / "nb.safetensors")
    nb2, _ = load_cyclic(tmp_path / "nb.safetensors")
    with torch.no_grad():
        assert torch.equal(
            nb.predict_states(torch.from_numpy(S[:, 0]), torch.from_numpy(A)),
            nb2.predict_states(torch.from_numpy(S[:, 0]), torch.from_numpy(A)),
        )


def test_paired_interval_is_the_student_t_interval_of_seed_differences():
    from models.core.intervals import paired_t_interval

    a, b = [1.0, 2.0, 3.0, 4.0], [0.5, 1.0, 2.5, 3.0]
    d = np.array(a) - np.array(b)
    r = paired_t_interval(a, b)
    half = 3.182446305284263 * d.std(ddof=1) / 2  # t_{0.975, 3}
    assert r["mean"] == pytest.approx(d.mean()) and r["n_seeds"] == 4
    assert r["ci95_low"] == pytest.approx(d.mean() - half, abs=1e-5)
    assert r["ci95_high"] == pytest.approx(d.mean() + half, abs=1e-5)
    assert paired_t_interval([1.0], [0.0])["ci95_low"] is None


def test_skip_adapters_decode_skills_without_a_robot_input():
    """With skip on, skills from elsewhere (zero-shot: a human video's events) decode with a zero side
    input, and the side input changes the prediction when given."""
    torch.manual_seed(0)
    bb = Backbone(TINY).freeze()
    model = CyclicHomomorphism(bb, AdapterConfig(state_dim=5, action_dim=2, hidden=16, skip=True)).eval()
    S, A = torch.randn(3, 9, 5), torch.randn(3, 8, 2)
    z = model.skills_from_states(S)
    with torch.no_grad():
        free = model.actions_from_skills(z, S[:, 0], 8)  # no side input: zeros
        fed = model.predict_actions(S)
        states = model.states_from_skills(model.skills_from_actions(A), S[:, 0], 9)
    assert free.shape == fed.shape == (3, 8, 2) and states.shape == (3, 9, 5)
    assert not torch.allclose(free, fed)


@pytest.mark.parametrize("pointwise", [True, False])
def test_causal_prefix_batches_equal_one_pass_per_prefix(pointwise):
    """predict_states_causal (all prefixes in padded batches for pointwise adapters, a loop for GRU
    inverses) gives, for each h, the last state of predict_states on the first h actions; `steps`
    picks those prefixes."""
    torch.manual_seed(0)
    m = CyclicHomomorphism(
        Backbone(TINY), AdapterConfig(state_dim=6, action_dim=2, hidden=16, pointwise=pointwise)
    )
    s0, A = torch.randn(3, 6), torch.randn(3, 9, 2)
    with torch.no_grad():
        ref = torch.stack([s0, *(m.predict_states(s0, A[:, :h])[:, -1] for h in range(1, 10))], 1)
        got = m.predict_states_causal(s0, A, chunk=7)  # chunks that cut windows' prefixes apart
        part = m.predict_states_causal(s0, A, steps=[2, 5, 9])
    assert torch.allclose(got, ref, atol=1e-5)
    assert torch.allclose(part, ref[:, [2, 5, 9]], atol=1e-5)


def test_pointwise_adapters_have_no_memory_and_exclude_skip():
    """A pointwise g_s maps each decoded step alone: changing step 3 of its input changes only its
    output at step 3; skip + pointwise is refused."""
    from models.video2skill.model import PointwiseAdapter

    torch.manual_seed(0)
    g = PointwiseAdapter(5, 4, 4, 16, residual=True)
    x, s0 = torch.randn(2, 7, 5), torch.randn(2, 4)
    x2 = x.clone()
    x2[:, 3] += 1.0
    with torch.no_grad():
        y, y2 = g(x, s0), g(x2, s0)
    assert torch.equal(y[:, 0], s0) and torch.allclose(y[:, [1, 2, 4, 5, 6]], y2[:, [1, 2, 4, 5, 6]])
    assert not torch.allclose(y[:, 3], y2[:, 3])
    with pytest.raises(ValueError, match="exclude"):
        CyclicHomomorphism(
            Backbone(TINY), AdapterConfig(state_dim=6, action_dim=2, skip=True, pointwise=True)
        )


def test_trained_decoders_move_only_decoders_and_not_the_callers_backbone():
    torch.manual_seed(0)
    bb = Backbone(TINY).freeze()
    before = {k: v.clone() for k, v in bb.state_dict().items()}
    m = CyclicHomomorphism(bb, AdapterConfig(state_dim=6, action_dim=2, hidden=16, decoder_lr_scale=0.1))
    groups = m.param_groups(1e-2)
    assert [g["lr"] for g in groups] == [1e-2, pytest.approx(1e-3)]
    W, _, ns, na, _, _ = windows_split()
    train_adapters(m, ns(W.states), na(W.actions), 1, 0, 16, 1e-2)
    after = m.backbone.state_dict()
    assert all(torch.equal(v, bb.state_dict()[k]) for k, v in before.items())  # the caller's copy untouched
    moved = {k for k in before if not torch.equal(before[k], after[k])}
    assert moved and all(k.startswith(("video_dec.", "text_dec.")) for k in moved)


def test_robot_data_sizes_are_nested_and_epochs_make_enough_updates():
    from pipelines.evaluation import video2skill_protocol as protocol

    W, _, _, _, _, _ = windows_split()
    assert protocol.size_labels(["all", 16, 4]) == ["4", "16", "all"]
    small, mid = protocol.subset(W, "4", 3), protocol.subset(W, "16", 3)
    key = {(int(e), int(s)) for e, s in zip(mid.episode, mid.start, strict=True)}
    assert len(small) == 4 and len(mid) == 16 and protocol.subset(W, "all", 3) is W
    assert {(int(e), int(s)) for e, s in zip(small.episode, small.start, strict=True)} <= key
    assert protocol.passes_per_epoch(16, 32, 10) == 10 and protocol.passes_per_epoch(348, 32, 10) == 1
    with pytest.raises(Exception, match="fit_windows"):
        protocol.size_labels([4, 4, "all"])


def test_typed_config_keeps_the_yaml_values_and_types():
    """Config's dump is conf/video2skill.yaml as written (an int stays an int: adapters.band is
    recorded in the adapters' checkpoints); every profile loads."""
    import json

    from pipelines.config import CONF_DIR, PROFILES, load_config, read_yaml
    from pipelines.evaluation.video2skill_config import Video2SkillConfig

    cfg = load_config(Video2SkillConfig, "video2skill", profile="default")
    raw = read_yaml(CONF_DIR / "video2skill.yaml")
    assert json.dumps(cfg.model_dump(mode="json", exclude={"profile"})) == json.dumps(raw)
    assert isinstance(cfg.adapters.band, int) and cfg.robot.fit_windows[-1] == "all"
    for profile in PROFILES:
        assert load_config(Video2SkillConfig, "video2skill", profile=profile).profile == profile


def test_non_causal_prediction_at_steps_is_the_one_pass_sliced():
    W, Wt, ns, na, _, _ = windows_split()
    S, A = ns(Wt.states), na(Wt.actions)
    m = tiny_model()
    steps = ev.validation_steps(A.shape[1], 4)
    assert np.array_equal(
        ev.predict_video2skill(m, S, A, steps=steps), ev.predict_video2skill(m, S, A)[:, steps]
    )


def test_one_seed_of_the_protocol_and_its_summary(tmp_path):
    """run_seed trains and scores every method at every size on tiny episodes (the smoke profile's
    budgets), saves the adapter models; the summary over seeds has the rows metrics.json reads."""
    from pipelines.config import load_config
    from pipelines.evaluation import video2skill_metrics as summary
    from pipelines.evaluation import video2skill_protocol as protocol
    from pipelines.evaluation.video2skill_config import Video2SkillConfig

    cfg = load_config(Video2SkillConfig, "video2skill", profile="smoke")
    cfg = cfg.replace(robot={**cfg.robot.model_dump(), "window": 12, "stride": 3, "fit_windows": [4, "all"]})
    torch.manual_seed(0)
    backbones = {"pretrained": Backbone(TINY).freeze(), "random": Backbone(TINY).freeze()}
    r = protocol.run_seed(cfg, 0, tiny_episodes(), backbones, tmp_path, tmp_path / "curves")
    assert list(r["rmse"]) == ["4", "all"] and r["windows"]["4"] == 4
    assert list(r["rmse"]["4"]) == [
        *cfg.baselines.methods,
        "video2skill",
        "video2skill_random_backbone",
        "no_backbone",
    ]
    assert "video2skill_noncausal" in r["rmse"]["all"]
    assert set(r["rmse"]["all"]["video2skill"]) == {"epochs_1", "epochs_2", "equal_updates", "converged"}
    assert list(r["rmse"]["4"]["video2skill"]) == ["converged"]
    models, ns, _ = protocol.load_seed_models(tmp_path, ("video2skill", "no_backbone"))
    assert set(models) == {"video2skill", "no_backbone"} and ns.mean.shape == (6,)
    sweep, labels = summary.summarise_sweep(cfg, [r])
    assert labels == ["4", "all"] and sweep["all"]["best_pets"] in cfg.baselines.methods
    assert set(sweep["all"]["dynamics_rmse_diff"]["full"]) == {
        f"video2skill_vs_{o}" for o in ("random_backbone", "no_backbone", "best_pets", "noncausal")
    }
    assert "dynamics_rmse_diff_equal_updates" in sweep["all"] and "noncausal" not in str(
        list(sweep["4"]["dynamics_rmse_diff"]["full"])
    )
