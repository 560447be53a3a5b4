"""One-step dynamics baselines of Chua et al. 2018 (PETS), rolled out autoregressively.

    PNN: one probabilistic network, Gaussian (diagonal) negative log-likelihood
    DNN: one deterministic network, mean squared error
    PE / DE: ensembles of `n_members` such networks, each on its own bootstrap of the data
    model = DynamicsEnsemble(DynamicsConfig(state_dim=39, action_dim=4, n_members=5, probabilistic=True))
    loss, metrics = model({"state": s (N, ds), "action": a (N, da), "next_state": s1 (N, ds)})
    traj = model.rollout(s0 (B, ds), actions (B, H, da))   # (B, H+1, ds), traj[:, 0] = s0
Each member predicts the change s_{t+1} - s_t (as PETS). Rollouts propagate the mean: each step
feeds back the average over members of their predicted means (no sampling, so deterministic);
PETS' trajectory sampling (TS-inf) would add noise to the probabilistic variants, not accuracy.
Members are evaluated in one batched matmul per layer: weights are (E, in, out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

# Method name (as in Table 6.1, lower case) -> (members, probabilistic).
BASELINES: dict[str, tuple[int, bool]] = {
    "pnn": (1, True),
    "dnn": (1, False),
    "de": (5, False),
    "pe": (5, True),
}


@dataclass
class DynamicsConfig:
    state_dim: int = 39
    action_dim: int = 4
    hidden: int = 200  # PETS: 200-unit layers
    n_layers: int = 3  # hidden layers
    n_members: int = 1  # 1 = single network; 5 = the ensembles of Table 6.1
    probabilistic: bool = False  # Gaussian NLL (True) or MSE (False)
    min_logvar: float = -10.0  # soft bounds of the predicted log-variance (PETS)
    max_logvar: float = 0.5


class EnsembleLinear(nn.Module):
    def __init__(self, n: int, i: int, o: int):
        super().__init__()
        self.w = nn.Parameter(torch.empty(n, i, o))
        self.b = nn.Parameter(torch.zeros(n, 1, o))
        for k in range(n):
            nn.init.kaiming_uniform_(self.w.data[k].T, a=5**0.5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (E, N, i) -> (E, N, o)
        return torch.baddbmm(self.b, x, self.w)


class DynamicsEnsemble(nn.Module):
    def __init__(self, cfg: DynamicsConfig):
        super().__init__()
        self.cfg = cfg
        E, d = cfg.n_members, cfg.hidden
        dims = [cfg.state_dim + cfg.action_dim] + [d] * cfg.n_layers
        self.layers = nn.ModuleList(EnsembleLinear(E, a, b) for a, b in zip(dims[:-1], dims[1:], strict=True))
        self.head = EnsembleLinear(E, d, cfg.state_dim * (2 if cfg.probabilistic else 1))
        self.max_logvar = nn.Parameter(torch.full((cfg.state_dim,), cfg.max_logvar))
        self.min_logvar = nn.Parameter(torch.full((cfg.state_dim,), cfg.min_logvar))

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """state (E, N, ds) or (N, ds), action likewise -> next-state mean (E, N, ds), log-variance or None."""
        x = torch.cat([state, action], -1)
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.cfg.n_members, -1, -1)  # (E, N, ds+da)
        h = x
        for layer in self.layers:
            h = F.silu(layer(h))
        out = self.head(h)
        ds = self.cfg.state_dim
        mean = x[..., :ds] + out[..., :ds]  # predicts the change of state
        if not self.cfg.probabilistic:
            return mean, None
        logvar = self.max_logvar - F.softplus(self.max_logvar - out[..., ds:])
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)
        return mean, logvar

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: state, action, next_state, each (E, N, .) (a bootstrap per member) or (N, .)."""
        mean, logvar = self.predict(batch["state"], batch["action"])
        target = batch["next_state"]
        if target.dim() == 2:
            target = target.unsqueeze(0).expand_as(mean)
        mse = (mean - target).pow(2).mean()
        if logvar is None:
            return mse, {"mse": float(mse.detach())}
        nll = ((mean - target).pow(2) * torch.exp(-logvar) + logvar).mean()
        loss = nll + 0.01 * (self.max_logvar.sum() - self.min_logvar.sum()) / self.cfg.state_dim
        return loss, {"nll": float(nll.detach()), "mse": float(mse.detach())}

    @torch.no_grad()
    def rollout(self, s0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Autoregressive mean propagation: s0 (B, ds), actions (B, H, da) -> (B, H+1, ds)."""
        states = [s0]
        for t in range(actions.shape[1]):
            mean, _ = self.predict(states[-1], actions[:, t])
            states.append(mean.mean(0))  # average over members
        return torch.stack(states, 1)


def train_epochs(
    model: DynamicsEnsemble,
    state: np.ndarray,
    action: np.ndarray,
    next_state: np.ndarray,
    epochs: int,
    seed: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    weight_decay: float = 1e-5,
    on_epoch=None,
    curves=None,
    validate=None,
    on_update=None,
    passes: int = 1,
) -> list[float]:
    """Train for `epochs` epochs of `passes` passes each over the N transitions; member k sees its own bootstrap resample
    (ensembles only; one network sees the data as it is). `on_epoch(epoch, model)` runs after each
    epoch (1-based); `curves` (a models.core.train_curves.CurveLog) gets the per-epoch train_loss.
    `validate(model) -> float` (lower is better) runs after each epoch, and the model ends with the
    weights of its best validation epoch (early stopping by selection); `on_update(n, model)` runs
    after the n-th optimiser update (1-based). Returns the mean training loss per epoch."""
    g = np.random.default_rng(seed)
    torch.manual_seed(seed)
    E, N = model.cfg.n_members, len(state)
    boot = np.stack([g.integers(0, N, N) for _ in range(E)]) if E > 1 else np.arange(N)[None]  # (E, N)
    S, A, S1 = (torch.from_numpy(np.asarray(x, np.float32)) for x in (state, action, next_state))
    from models.core.train_engine import TrainConfig, fit

    def train_epoch(epoch, net, opt, engine):
        losses = []
        for _ in range(passes):
            losses += train_pass(engine, net, opt)
        return {"train_loss": float(np.mean(losses))}

    def train_pass(engine, net, opt) -> list[float]:
        perm = boot[:, g.permutation(N)]  # (E, N): each member's bootstrap in a new order
        losses = []
        for b in range(0, N, batch_size):
            idx = torch.from_numpy(perm[:, b : b + batch_size])  # (E, n): the global batch
            part = engine.part(idx.shape[1])
            i = idx[:, part.slice]  # (E, n_local): this process's slice
            loss, _ = net(engine.to_device({"state": S[i], "action": A[i], "next_state": S1[i]}))
            losses.append(engine.step(loss, opt, part))
            updates[0] += 1
            if on_update is not None:
                on_update(updates[0], model)
        return losses

    updates = [0]
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    result = fit(
        model,
        opt,
        TrainConfig(
            epochs, monitor="val" if validate else None, desc="dynamics", progress=False, curves=curves
        ),
        train_epoch,
        (lambda m, _engine: {"val": float(validate(m))}) if validate else None,
        on_epoch=on_epoch if on_epoch is not None else lambda *_: None,
    )
    model.cpu()
    return [h["train_loss"] for h in result.history]
