"""The gate's arithmetic on planted data, and the latent objective's guards against collapse."""

from __future__ import annotations

import numpy as np
import torch

from models.bc.policy import BCPolicy, PolicyConfig
from models.robogpt.model import RoboGPT, RoboGPTConfig, spread_penalties
from pipelines.evaluation.bc_gate import episode_action_mse, placement_probe_r2

TINY = dict(image_size=16, emb_dim=16, width=8, d_model=16, n_heads=2, n_layers=1, text_dim=8)


def _placements(n_eps: int, informative: bool, seed: int = 0):
    """Episodes at their own goal (constant within an episode); features carry it linearly or not."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    mix = rng.normal(size=(3, 12))
    for _ in range(n_eps):
        goal = rng.uniform(-1, 1, size=3)
        y = np.repeat(goal[None], 20, 0)  # (T, 3)
        noise = rng.normal(scale=0.05, size=(20, 12))
        x = (y @ mix + noise) if informative else rng.normal(size=(20, 12))
        xs.append(x)
        ys.append(y)
    return xs, ys


def test_placement_probe_finds_a_planted_goal_and_not_noise():
    assert placement_probe_r2(*_placements(8, informative=True)) > 0.9
    assert placement_probe_r2(*_placements(8, informative=False)) < 0.1  # no better than the mean placement


def test_episode_action_mse_is_the_heads_error_per_episode():
    torch.manual_seed(0)
    policy = BCPolicy(PolicyConfig(backbone="none", proprio_dim=4, head_hidden=16, head_layers=2))
    proprio = [torch.randn(5, 4), torch.randn(7, 4)]
    actions = [torch.randn(5, 4), torch.randn(7, 4)]
    feats = [torch.zeros(5, 0), torch.zeros(7, 0)]
    got = episode_action_mse(policy, feats, proprio, actions)
    with torch.no_grad():
        want = [float(((policy(None, p) - a) ** 2).mean()) for p, a in zip(proprio, actions, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-6)


def test_spread_penalties_are_zero_for_white_features_and_large_for_collapsed_ones():
    g = torch.Generator().manual_seed(0)
    white = torch.randn(4096, 8, generator=g)
    var, cov = spread_penalties(white)
    assert var < 0.02 and cov < 0.01
    shrunk = torch.randn(4096, 8, generator=g) * 0.1  # every dimension nearly constant
    assert spread_penalties(shrunk)[0] > 0.8
    one_direction = torch.randn(4096, 1, generator=g).repeat(1, 8)  # unit variance, all correlated
    var_c, cov_c = spread_penalties(one_direction)
    assert var_c < 0.02 and cov_c > 100 * cov


def test_latent_target_is_an_ema_of_h_and_gets_no_gradient():
    torch.manual_seed(0)
    model = RoboGPT(RoboGPTConfig(**TINY, n_future=3, loss="latent", ema=0.9))
    batch = {
        "past": torch.rand(4, 2, 3, 16, 16),
        "future": torch.rand(4, 2, 3, 16, 16),
        "future_index": torch.tensor([[0, 2]] * 4),
        "text": torch.randn(4, 8),
    }
    loss, metrics = model(batch)
    loss.backward()
    assert all(p.grad is None for p in model.target_encoder.parameters())
    assert model.encoder.proj.weight.grad is not None and {"align", "var", "cov"} <= set(metrics)
    online, target = model.encoder.proj.weight.detach().clone(), model.target_encoder.proj.weight.clone()
    with torch.no_grad():
        model.encoder.proj.weight.add_(1.0)
    model.update_target()
    torch.testing.assert_close(model.target_encoder.proj.weight, 0.9 * target + 0.1 * (online + 1.0))
