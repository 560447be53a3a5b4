"""PETS-style dynamics baselines: losses fall, rollouts have the documented shapes, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from models.video2skill.dynamics_baselines import BASELINES, DynamicsConfig, DynamicsEnsemble, train_epochs

torch.set_num_threads(1)


def linear_system(n=400, ds=5, da=2, seed=0):
    g = np.random.default_rng(seed)
    A = np.eye(ds) + 0.05 * g.normal(size=(ds, ds))
    B = 0.3 * g.normal(size=(da, ds))
    s = g.normal(size=(n, ds)).astype(np.float32)
    a = g.uniform(-1, 1, (n, da)).astype(np.float32)
    return s, a, (s @ A + a @ B).astype(np.float32), (A, B)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_loss_falls_and_rollout_shapes(name):
    members, prob = BASELINES[name]
    s, a, s1, _ = linear_system()
    torch.manual_seed(0)
    model = DynamicsEnsemble(
        DynamicsConfig(5, 2, hidden=32, n_layers=2, n_members=members, probabilistic=prob)
    )
    mse = []
    hist = train_epochs(
        model,
        s,
        a,
        s1,
        epochs=15,
        seed=0,
        batch_size=64,
        lr=3e-3,
        on_epoch=lambda e, m: mse.append(
            m(
                {
                    "state": torch.from_numpy(s),
                    "action": torch.from_numpy(a),
                    "next_state": torch.from_numpy(s1),
                }
            )[1]["mse"]
        ),
    )
    assert hist[-1] < hist[0]
    assert mse[-1] < 0.5 * mse[0]
    traj = model.rollout(torch.zeros(3, 5), torch.zeros(3, 7, 2))
    assert traj.shape == (3, 8, 5)
    assert torch.equal(traj[:, 0], torch.zeros(3, 5))


def test_training_is_deterministic_for_a_seed():
    s, a, s1, _ = linear_system()

    def fit():
        torch.manual_seed(0)
        m = DynamicsEnsemble(DynamicsConfig(5, 2, hidden=16, n_layers=2, n_members=5, probabilistic=True))
        train_epochs(m, s, a, s1, epochs=2, seed=3, batch_size=64)
        return m.rollout(torch.from_numpy(s[:4]), torch.from_numpy(np.repeat(a[:4, None], 6, 1)))

    assert torch.equal(fit(), fit())


def test_ensemble_members_see_different_bootstraps():
    s, a, s1, _ = linear_system()
    torch.manual_seed(0)
    m = DynamicsEnsemble(DynamicsConfig(5, 2, hidden=16, n_layers=2, n_members=3))
    train_epochs(m, s, a, s1, epochs=1, seed=0)
    mean, logvar = m.predict(torch.from_numpy(s[:8]), torch.from_numpy(a[:8]))
    assert mean.shape == (3, 8, 5) and logvar is None
    assert not torch.allclose(mean[0], mean[1])
