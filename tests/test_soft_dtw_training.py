"""SHERLock and Video2Skill train the same with the stored-weight kernel as with the previous one
(R stored, exps recomputed; kept in tests/test_soft_dtw.py as the reference): loss curves agree to
float tolerance over a few Adam steps."""

import numpy as np
import pytest
import torch
from test_soft_dtw import _ref_backward, _ref_forward

import models.sherlock.model as sherlock_mod
import models.video2skill.model as v2s_mod
from models.core.soft_dtw import squared_l2
from models.sherlock.model import Sherlock, SherlockConfig
from models.video2skill.model import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism


class _Reference(torch.autograd.Function):
    @staticmethod
    def forward(ctx, D, nx, ny, gamma, band):
        D64 = D.detach().double().contiguous().numpy()
        R = _ref_forward(D64, nx, ny, gamma, band)
        ctx.saved = (D64, R, nx, ny, gamma, band)
        return torch.from_numpy(R[np.arange(D64.shape[0]), nx, ny]).to(D.dtype)

    @staticmethod
    def backward(ctx, g):
        D64, R, nx, ny, gamma, band = ctx.saved
        E = torch.from_numpy(_ref_backward(D64, R, nx, ny, gamma, band))
        return (g.double().view(-1, 1, 1) * E).to(g.dtype), None, None, None, None


def _ref_soft_dtw(x, y, gamma=1.0, x_lengths=None, y_lengths=None, band=0.0, backend="auto"):
    B, N, M = x.shape[0], x.shape[1], y.shape[1]
    nx = np.full(B, N) if x_lengths is None else np.asarray(torch.as_tensor(x_lengths), dtype=np.int64)
    ny = np.full(B, M) if y_lengths is None else np.asarray(torch.as_tensor(y_lengths), dtype=np.int64)
    return _Reference.apply(squared_l2(x, y), nx, ny, float(gamma), float(band))


def _ref_divergence(x, y, gamma=1.0, x_lengths=None, y_lengths=None, band=0.0):
    return _ref_soft_dtw(x, y, gamma, x_lengths, y_lengths, band) - 0.5 * (
        _ref_soft_dtw(x, x, gamma, x_lengths, x_lengths, band)
        + _ref_soft_dtw(y, y, gamma, y_lengths, y_lengths, band)
    )


def _curve(make_model, batch, steps=4):
    torch.manual_seed(0)
    model = make_model()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=3e-3)
    out = []
    for _ in range(steps):
        loss, _ = model(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        out.append(loss.item())
    return out


def _both(monkeypatch, module, make_model, batch):
    new = _curve(make_model, batch)
    monkeypatch.setattr(module, "soft_dtw", _ref_soft_dtw)
    monkeypatch.setattr(module, "soft_dtw_divergence", _ref_divergence)
    return new, _curve(make_model, batch)


def test_sherlock_loss_curve_equals_the_reference_kernels(monkeypatch):
    cfg = SherlockConfig(
        frame_dim=16,
        word_dim=12,
        d_model=16,
        n_heads=2,
        n_layers=1,
        n_low=8,
        n_high=4,
        frames_per_event=6,
        dropout=0.0,
        disc_weight=1.0,  # the discriminative term's soft-DTW calls too
    )
    g = torch.Generator().manual_seed(0)
    batch = {
        "frames": torch.randn(4, 48, 16, generator=g),
        "frame_len": torch.tensor([48, 40, 31, 48]),
        "words": torch.randn(4, 10, 12, generator=g),
        "word_len": torch.tensor([10, 7, 10, 4]),
        "sent_ids": torch.tensor(
            [
                [0, 0, 0, 1, 1, 1, 2, 2, 3, 3],
                [0, 0, 1, 1, 2, 3, 3, -1, -1, -1],
                [0] * 5 + [1] * 5,
                [0, 1, 2, 3] + [-1] * 6,
            ]
        ),
        "n_sent": torch.tensor([4, 4, 2, 4]),
        "seed": 0,
    }
    new, ref = _both(monkeypatch, sherlock_mod, lambda: Sherlock(cfg), batch)
    np.testing.assert_allclose(new, ref, rtol=1e-6)
    assert new[-1] < new[0]  # it trains


@pytest.mark.parametrize("band", [0.0, 2.0])
def test_video2skill_adapter_loss_curve_equals_the_reference_kernels(monkeypatch, band):
    tiny = BackboneConfig(
        frame_dim=8, word_dim=12, d_model=16, n_heads=2, n_layers=1, n_events=4, frames_per_event=4
    )

    def make():
        return CyclicHomomorphism(
            Backbone(tiny), AdapterConfig(state_dim=6, action_dim=2, hidden=32, gamma=0.1, band=band)
        )

    g = torch.Generator().manual_seed(1)
    batch = {"states": torch.randn(5, 12, 6, generator=g), "actions": torch.randn(5, 11, 2, generator=g)}
    new, ref = _both(monkeypatch, v2s_mod, make, batch)
    np.testing.assert_allclose(new, ref, rtol=1e-6)
    assert new[-1] < new[0]
