"""Video2Skill (chapter 6): a multimodal temporal autoencoder and cyclic MDP homomorphisms.

Backbone (section 6.2.1), pretrained on human video + commentary, then frozen:
    Z_v = q(z|V) (video encoder), Z_w = q(z|W) (text encoder): K ordered events of size d each
    V' = p(v|Z_w) (video decoder), W' = p(w|Z_v) (text decoder): cross-modal decoding
    L_pretrain = sdtw(V, V') + sdtw(Z_v, Z_w) + sdtw(W, W')                       (eq. 6.3)
Built from SHERLock's blocks (models/sherlock/model.py): PositionalEncoder -> SlotEvents (one level of K
ordered events) and SequenceDecoder (each event unrolls F steps, K * F steps in all). Items and event
slots carry sinusoids of their RELATIVE place in the sequence (t / T), as SHERLock's event model, so a
32-step robot window is read like a whole 200-frame human video rather than like its first 32 frames
(`relative_places=False`: the absolute positions 0..T-1 of the first design). A decoded sequence is
resampled linearly in time to the length it is compared with (a robot window of T steps).

Cyclic homomorphism (section 6.2.2), adapters trained with the backbone frozen:
    f_s: state -> frame-embedding space, f_a: action -> word-embedding space,
    g_s, g_a: the inverses, both conditioned on the window's start state s_0 (eq. 6.4 conditions
    the model and the policy on the state; here the state enters once, at the start).
    S' = g_s(p(v | q(z | f_a(A))), s_0)   the latent-conditioned dynamics model (actions -> states)
    A' = g_a(p(w | q(z | f_s(S))), s_0)   the latent-conditioned policy (states -> actions)
    L_distil = sdtw(S, S') + sdtw(A, A')                                            (eq. 6.8)
All sdtw terms are soft-DTW divergences on costs divided by the feature size (as SHERLock's),
optionally inside a Sakoe-Chiba band (`band`, in steps) limiting how far in time a step may be matched.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from models.core.soft_dtw import soft_dtw, soft_dtw_divergence
from models.sherlock.model import (
    EventPooler,
    PositionalEncoder,
    SequenceDecoder,
    SequenceEncoder,
    SherlockConfig,
    SlotEvents,
)


@dataclass
class BackboneConfig:
    frame_dim: int = 64  # input frame embedding size (after PCA + standardisation)
    word_dim: int = 384  # input word embedding size (MiniLM tokens)
    d_model: int = 64  # event / hidden size (paper: 768)
    n_heads: int = 4
    n_layers: int = 1  # transformer layers per encoder / event pooler
    n_events: int = 8  # K events per sequence (paper: 17)
    frames_per_event: int = 12  # F steps each event decodes (K * F decoded steps)
    gamma: float = 1.0  # soft-DTW smoothing
    dropout: float = 0.0
    relative_places: bool = True  # items / slots placed at t / T (False: absolute positions 0..T-1)
    position_scale: float = 64.0  # relative places run over 0..position_scale (SHERLock's units)


@dataclass
class AdapterConfig:
    state_dim: int = 39
    action_dim: int = 4
    hidden: int = 128  # adapter MLP / GRU width
    gamma: float = 0.1  # soft-DTW smoothing of L_distil
    band: float = 0.0  # Sakoe-Chiba half-width in steps (models/core/soft_dtw.py); 0 = none
    skip: bool = False  # g_s / g_a also read the adapted input itself (f_a(A) / f_s(S)) beside the
    #                     backbone's decoded sequence: the backbone adds skill context, not a bottleneck
    pointwise: bool = False  # g_s / g_a map each decoded step on its own (with s_0): no recurrence or side
    #                          path of their own, so the dynamics can only come through the backbone
    decoder_lr_scale: float = 0.0  # > 0: the backbone's two sequence decoders are trained too, at this
    #                                times the adapters' learning rate (the encoders stay frozen)


def _blocks_cfg(cfg: BackboneConfig) -> SherlockConfig:
    return SherlockConfig(
        frame_dim=cfg.frame_dim,
        word_dim=cfg.word_dim,
        d_model=cfg.d_model,
        n_heads=cfg.n_heads,
        n_layers=cfg.n_layers,
        n_low=cfg.n_events,
        n_high=cfg.n_events,
        frames_per_event=cfg.frames_per_event,
        dropout=cfg.dropout,
        position_scale=cfg.position_scale,
    )


def resample(x: torch.Tensor, length: int) -> torch.Tensor:
    """(B, N, D) -> (B, length, D), linear in time, end points kept."""
    if x.shape[1] == length:
        return x
    return F.interpolate(x.transpose(1, 2), size=length, mode="linear", align_corners=True).transpose(1, 2)


def sdtw_div(
    a: torch.Tensor, b: torch.Tensor, gamma: float, la=None, lb=None, band: float = 0.0
) -> torch.Tensor:
    """Soft-DTW divergence (mean over the batch) on costs scaled by 1/dim. The self-term of a
    constant input (the data) carries no gradient and is computed without autograd."""
    s = 1.0 / math.sqrt(a.shape[-1])
    a, b = a * s, b * s
    if a.requires_grad:
        return soft_dtw_divergence(a, b, gamma, la, lb, band).mean()
    with torch.no_grad():
        aa = soft_dtw(a, a, gamma, la, la, band)
    return (soft_dtw(a, b, gamma, la, lb, band) - 0.5 * (aa + soft_dtw(b, b, gamma, lb, lb, band))).mean()


class Backbone(nn.Module):
    """The multimodal temporal autoencoder of Fig. 6.1."""

    def __init__(self, cfg: BackboneConfig):
        super().__init__()
        self.cfg = cfg
        b = _blocks_cfg(cfg)
        enc, events = (
            (PositionalEncoder, SlotEvents) if cfg.relative_places else (SequenceEncoder, EventPooler)
        )
        self.video_enc, self.video_events = enc(cfg.frame_dim, b), events(cfg.n_events, b)
        self.text_enc, self.text_events = enc(cfg.word_dim, b), events(cfg.n_events, b)
        self.video_dec = SequenceDecoder(cfg.frame_dim, cfg.frames_per_event, b)
        self.text_dec = SequenceDecoder(cfg.word_dim, cfg.frames_per_event, b)

    @staticmethod
    def _pad(x: torch.Tensor, lengths: torch.Tensor | None) -> torch.Tensor:  # (B, T) True = padding
        if lengths is None:
            return torch.zeros(x.shape[:2], dtype=torch.bool, device=x.device)
        return torch.arange(x.shape[1], device=x.device)[None] >= lengths[:, None]

    def _encode(self, enc, events, x: torch.Tensor, lengths: torch.Tensor | None) -> torch.Tensor:
        pad = self._pad(x, lengths)
        if not self.cfg.relative_places:
            return events(enc(x, pad), pad)
        if lengths is None:
            lengths = torch.full(x.shape[:1], x.shape[1], dtype=torch.long, device=x.device)
        return events(enc(x, lengths, pad), pad)  # (B, K, d)

    def encode_video(self, V: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        return self._encode(self.video_enc, self.video_events, V, lengths)  # (B, T, Df) -> (B, K, d)

    def encode_text(self, W: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        return self._encode(self.text_enc, self.text_events, W, lengths)  # (B, L, Dw) -> (B, K, d)

    def decode_video(self, Z: torch.Tensor) -> torch.Tensor:
        return self.video_dec(Z)  # (B, K*F, frame_dim)

    def decode_video_ends(self, Z: torch.Tensor) -> torch.Tensor:
        """The first and last decoded frames only (B, 2, frame_dim): decode_video(Z)[:, [0, -1]], from
        the first and last events alone (each event decodes its own steps)."""
        first = self.video_dec(Z[:, :1])[:, :1]  # (B, 1, fd): the first event's first step
        last = self.video_dec(Z[:, -1:])[:, -1:]  # (B, 1, fd): the last event's last step
        return torch.cat([first, last], 1)

    def decode_text(self, Z: torch.Tensor) -> torch.Tensor:
        return self.text_dec(Z)  # (B, K*F, word_dim)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,) -> L_pretrain."""
        V, lv, W, lw = batch["frames"], batch["frame_len"], batch["words"], batch["word_len"]
        zv, zw = self.encode_video(V, lv), self.encode_text(W, lw)
        g = self.cfg.gamma
        terms = {
            "sdtw_V": sdtw_div(V, self.decode_video(zw), g, lv, None),
            "sdtw_Z": sdtw_div(zv, zw, g),
            "sdtw_W": sdtw_div(W, self.decode_text(zv), g, lw, None),
        }
        loss = sum(terms.values())
        return loss, {k: float(v.detach()) for k, v in terms.items()}

    def freeze(self) -> Backbone:
        for p in self.parameters():
            p.requires_grad_(False)
        return self.eval()


def _mlp(i: int, h: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, h), nn.GELU(), nn.Linear(h, h), nn.GELU(), nn.Linear(h, o))


class InverseAdapter(nn.Module):
    """g: a decoded embedding sequence (B, T, D) and the start state (B, ds) -> (B, T, out):
    a GRU whose initial hidden state is the embedded start state."""

    def __init__(self, in_dim: int, state_dim: int, out_dim: int, hidden: int, residual: bool):
        super().__init__()
        self.inp, self.h0 = nn.Linear(in_dim, hidden), nn.Linear(state_dim, hidden)
        self.rnn = nn.GRU(hidden, hidden, batch_first=True)
        self.out = nn.Sequential(nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, out_dim))
        self.residual = residual  # states: predict s_t - s_0, exactly s_0 at t = 0

    def forward(self, x: torch.Tensor, s0: torch.Tensor) -> torch.Tensor:
        h, _ = self.rnn(self.inp(x), torch.tanh(self.h0(s0)).unsqueeze(0).contiguous())  # (B, T, hidden)
        y = self.out(h)
        return y - y[:, :1] + s0.unsqueeze(1) if self.residual else y  # states: the path starts at s_0


class PointwiseAdapter(nn.Module):
    """g without memory: a decoded embedding sequence (B, T, D) and the start state (B, ds) -> (B, T, out),
    each step mapped on its own from (x_t, s_0); with `residual`, s_0 + g(x_t) - g(x_0) (exactly s_0 at t = 0)."""

    def __init__(self, in_dim: int, state_dim: int, out_dim: int, hidden: int, residual: bool):
        super().__init__()
        self.net = _mlp(in_dim + state_dim, hidden, out_dim)
        self.residual = residual

    def forward(self, x: torch.Tensor, s0: torch.Tensor) -> torch.Tensor:
        y = self.net(torch.cat([x, s0.unsqueeze(1).expand(-1, x.shape[1], -1)], -1))  # (B, T, out)
        return y - y[:, :1] + s0.unsqueeze(1) if self.residual else y


class CyclicHomomorphism(nn.Module):
    """Frozen backbone + adapters f_s, f_a, g_s, g_a (Fig. 6.2 / 6.3).

    `backbone=None` is the no-backbone control: the same four adapters with the backbone taken out,
    g_s reading f_a(a_{t-1}) at step t (a GRU sequence model from (s_0, A) to S, causal) and g_a reading
    f_s(S) resampled to T-1 steps; `frame_dim` / `word_dim` give the adapters' embedding sizes.
    `cfg.pointwise` (with a backbone): g_s / g_a are PointwiseAdapters, so the backbone is the only
    sequence model between the actions and the states."""

    def __init__(
        self, backbone: Backbone | None, cfg: AdapterConfig, frame_dim: int = 64, word_dim: int = 384
    ):
        super().__init__()
        self.cfg = cfg
        if backbone is not None and cfg.decoder_lr_scale > 0:
            backbone = copy.deepcopy(backbone)  # its decoders are trained: never the caller's backbone
        self.backbone = backbone.freeze() if backbone is not None else None
        if self.backbone is not None and cfg.decoder_lr_scale > 0:
            for p in (*self.backbone.video_dec.parameters(), *self.backbone.text_dec.parameters()):
                p.requires_grad_(True)
        fd, wd = (
            (backbone.cfg.frame_dim, backbone.cfg.word_dim) if backbone is not None else (frame_dim, word_dim)
        )
        self.f_s = _mlp(cfg.state_dim, cfg.hidden, fd)
        self.f_a = _mlp(cfg.action_dim, cfg.hidden, wd)
        # g_s reads decoded frames (backbone) or the action embeddings themselves (no backbone)
        gs_in, ga_in = (fd, wd) if backbone is not None else (wd, fd)
        if backbone is not None and cfg.skip:
            if cfg.pointwise:
                raise ValueError(
                    "AdapterConfig: skip and pointwise exclude each other (a side path goes around)"
                )
            gs_in, ga_in = fd + wd, wd + fd
        inverse = PointwiseAdapter if cfg.pointwise and backbone is not None else InverseAdapter
        self.g_s = inverse(gs_in, cfg.state_dim, cfg.state_dim, cfg.hidden, residual=True)
        self.g_a = inverse(ga_in, cfg.state_dim, cfg.action_dim, cfg.hidden, residual=False)

    def train(self, mode: bool = True) -> CyclicHomomorphism:
        super().train(mode)
        if self.backbone is not None:
            self.backbone.eval()  # frozen: never in training mode
        return self

    def adapter_parameters(self):  # everything trained: the adapters (and decoders with decoder_lr_scale)
        return [p for p in self.parameters() if p.requires_grad]

    def param_groups(self, lr: float) -> list[dict]:
        """Optimiser groups: the adapters at lr, the backbone's decoders (if trained) at lr * decoder_lr_scale."""
        adapters = [p for n, p in self.named_parameters() if not n.startswith("backbone.")]
        decoders = [p for n, p in self.named_parameters() if n.startswith("backbone.") and p.requires_grad]
        groups = [{"params": adapters, "lr": lr}]
        return groups + [{"params": decoders, "lr": lr * self.cfg.decoder_lr_scale}] if decoders else groups

    def _with_side(self, x: torch.Tensor, side: torch.Tensor | None, dim: int) -> torch.Tensor:
        """With `skip`, the decoded sequence x (B, T, D) and the adapted input (B, T, dim) side by side;
        skills that come from elsewhere (a human video, zero-shot) have no robot input: zeros."""
        if not self.cfg.skip:
            return x
        if side is None:
            side = x.new_zeros(*x.shape[:2], dim)
        return torch.cat([x, side], -1)  # (B, T, D + dim)

    # -- the two arms of the cycle --------------------------------------------------------
    def skills_from_states(self, S: torch.Tensor) -> torch.Tensor:
        return self.backbone.encode_video(self.f_s(S))  # (B, T, ds) -> (B, K, d)

    def skills_from_actions(self, A: torch.Tensor) -> torch.Tensor:
        return self.backbone.encode_text(self.f_a(A))  # (B, T-1, da) -> (B, K, d)

    def states_from_skills(
        self, Z: torch.Tensor, s0: torch.Tensor, length: int, side: torch.Tensor | None = None
    ) -> torch.Tensor:
        x = resample(self.backbone.decode_video(Z), length)  # (B, length, fd)
        return self.g_s(self._with_side(x, side, self.f_a[-1].out_features), s0)  # (B, length, ds)

    def actions_from_skills(
        self, Z: torch.Tensor, s0: torch.Tensor, length: int, side: torch.Tensor | None = None
    ) -> torch.Tensor:
        x = resample(self.backbone.decode_text(Z), length)  # (B, length, wd)
        return self.g_a(self._with_side(x, side, self.f_s[-1].out_features), s0)  # (B, length, da)

    def predict_states(self, s0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The dynamics model: start state (B, ds) + whole action sequence (B, H, da) -> (B, H+1, ds)."""
        e = F.pad(self.f_a(actions), (0, 0, 1, 0))  # (B, H+1, wd): step t reads a_{t-1}; step 0 nothing
        if self.backbone is None:
            return self.g_s(e, s0)
        side = e if self.cfg.skip else None
        return self.states_from_skills(self.skills_from_actions(actions), s0, actions.shape[1] + 1, side)

    @torch.no_grad()
    def predict_states_causal(
        self, s0: torch.Tensor, actions: torch.Tensor, steps: list[int] | None = None, chunk: int = 1024
    ) -> torch.Tensor:
        """The dynamics model without future actions: s_h from (s_0, a_0..a_{h-1}) only.
        (B, ds), (B, H, da) -> (B, H+1, ds); with `steps` (prefix lengths h in 1..H) only those states,
        (B, len(steps), ds). The no-backbone GRU is causal as it stands; with the backbone every prefix
        is its own pass (pointwise adapters: all prefixes in padded batches)."""
        B, H, _ = actions.shape
        hs = list(range(1, H + 1)) if steps is None else [int(h) for h in steps]
        if self.backbone is None:
            full = self.predict_states(s0, actions)
            return full if steps is None else full[:, hs]
        if not isinstance(self.g_s, PointwiseAdapter):
            out = [self.predict_states(s0, actions[:, :h])[:, -1] for h in hs]
            return torch.stack([s0, *out] if steps is None else out, 1)
        n = len(hs)
        lengths = torch.tensor(hs, device=actions.device).repeat(B)  # (B*n,): row b*n + j is prefix hs[j]
        keep = torch.arange(H, device=actions.device)[None] < lengths[:, None]  # (B*n, H)
        A = actions.repeat_interleave(n, 0) * keep[..., None]  # (B*n, H, da): the prefix, then padding
        S0 = s0.repeat_interleave(n, 0)  # (B*n, ds)
        last = []
        for c in range(0, B * n, chunk):
            sl = slice(c, c + chunk)
            e = self.f_a(A[sl]) * keep[sl, :, None]  # padding embeds to 0 as well as masked
            x = self.backbone.decode_video_ends(self.backbone.encode_text(e, lengths[sl]))  # (m, 2, fd)
            last.append(self.g_s(x, S0[sl])[:, -1])  # the resampled path's end (resample keeps it), pointwise
        pred = torch.cat(last).view(B, n, -1)  # (B, n, ds)
        return torch.cat([s0[:, None], pred], 1) if steps is None else pred

    def predict_actions(self, states: torch.Tensor) -> torch.Tensor:
        """The skill policy: a state window (B, T, ds) -> its actions (B, T-1, da)."""
        if self.backbone is None:
            return self.g_a(resample(self.f_s(states), states.shape[1] - 1), states[:, 0])
        side = resample(self.f_s(states), states.shape[1] - 1) if self.cfg.skip else None
        return self.actions_from_skills(
            self.skills_from_states(states), states[:, 0], states.shape[1] - 1, side
        )

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: states (B, T, ds), actions (B, T-1, da), normalised -> L_distil."""
        S, A = batch["states"], batch["actions"]
        c = self.cfg
        terms = {
            "sdtw_S": sdtw_div(S, self.predict_states(S[:, 0], A), c.gamma, band=c.band),
            "sdtw_A": sdtw_div(A, self.predict_actions(S), c.gamma, band=c.band),
        }
        loss = sum(terms.values())
        return loss, {k: float(v.detach()) for k, v in terms.items()}
