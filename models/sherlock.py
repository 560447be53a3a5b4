"""SHERLock (chapter 5): hierarchical multimodal event model trained with soft-DTW losses.

Per modality (video frames S, commentary words W): an encoder that knows where each item is
(PositionalEncoder: sinusoidal positions at the item's RELATIVE place in its sequence, as the public
code adds absolute ones, then self-attention), n_low low-level events z^L read from it by ordered
event slots (SlotEvents: slot k carries the sinusoid of its own relative place, so event k looks
first where the k-th share of the sequence lies, and content moves it), and n_high high-level events
z^H read the same way from z^L; a 3-level variant adds a middle level (e.g. 16 / 8 / 4).
Decoding is hierarchical: each z^H unrolls its own n_low / n_high low-level events z'^L
(ChildDecoder), and each z'^L decodes one PROTOTYPE of the items it stands for (a frame, or a word).
Cross-modal decoding: the other modality's high-level events regenerate this modality's z'^L and
prototypes, so the commentary's events must say what the frames of each event look like.
    L_dyn    = sdtw(Z^L_w, Z'^L_w) + sdtw(Z^L_s, Z'^L_s) + sdtw(S, P_s) + sdtw(W, P_w) + sdtw(Z^H_s, Z^H_w)
    L_static = L2(Z^H_s, Z^H_w) + L2(Z'^L_s, Z'^L_w),        L = L_dyn + beta * L_static
All sdtw terms are soft-DTW divergences (the public code's normalised form) on squared distances
divided by the feature size: two unrelated standardised frames cost about 2, so gamma is read against
that scale (0.1: a near-hard soft-min). sdtw(S, P) aligns the T frames to the ordered prototypes, one
prototype covering a run of frames (an event of any duration); it is divided by T, so the loss is per
frame whatever the length. Without commentary only the frame branch exists (decoding from its own
events).
Inference (`segment`): the frames are assigned to the prototypes in order by a monotone Viterbi
(models/event_alignment.py) under the squared distance, each frame to one event; a high-level event's
cost for a frame is its best child's. The readout depends on which prototype a frame is nearest, not
on the prototypes' amplitude; `alpha` = ||P(t) - mu|| / ||S - mu|| (P(t) the prototype a frame is
assigned, mu the video's mean frame) says how much of the frames' variation the prototypes carry.
Deviations from the paper and why: docs/sherlock.md.
The older blocks (SequenceEncoder with index positions, EventPooler with learned slots, SequenceDecoder)
are Video2Skill's backbone (models/video2skill.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from models.event_alignment import change_point_ends, monotone_segmentation
from models.soft_dtw import soft_dtw, soft_dtw_divergence


@dataclass
class SherlockConfig:
    frame_dim: int = 1280  # input frame embedding size
    word_dim: int = 384  # input word embedding size
    d_model: int = 64  # event / hidden size
    n_heads: int = 4
    n_layers: int = 1  # transformer layers per encoder / event reader
    n_low: int = 16  # low-level event slots
    n_high: int = 4  # high-level event slots
    n_mid: int = 0  # > 0: a three-level hierarchy (e.g. 16 / 8 / 4)
    n_levels: int = 2  # 1: non-hierarchical (n_high events straight from the sequence)
    frames_per_event: int = (
        12  # Video2Skill's SequenceDecoder only (SHERLock decodes one prototype per event)
    )
    backbone: str = "transformer"  # transformer | gru (the encoders)
    with_comment: bool = True  # use the commentary modality
    cross_decoding: bool = True  # decode each modality from the OTHER modality's events
    single_level_decoding: bool = False  # decode prototypes from the high-level events directly
    use_l2: bool = True  # the L_static alignment terms
    use_low_align: bool = True  # the sdtw(Z^L, Z'^L) terms
    beta: float = 1.0
    gamma: float = 0.1  # soft-DTW smoothing; costs are squared distances / feature size (see Sherlock._div)
    dropout: float = 0.0
    position_scale: float = 64.0  # relative places run over 0..position_scale in the sinusoids


def _sinusoid(n: int, d: int, device) -> torch.Tensor:
    pos = torch.arange(n, device=device, dtype=torch.float32).unsqueeze(1)
    div = torch.exp(torch.arange(0, d, 2, device=device, dtype=torch.float32) * (-math.log(10000.0) / d))
    pe = torch.zeros(n, d, device=device)
    pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)
    return pe  # (n, d)


class SequenceEncoder(nn.Module):
    """(B, T, in_dim) + mask -> (B, T, d): projection, positions, transformer or GRU."""

    def __init__(self, in_dim: int, cfg: SherlockConfig):
        super().__init__()
        self.proj = nn.Sequential(
            nn.Linear(in_dim, cfg.d_model), nn.GELU(), nn.Linear(cfg.d_model, cfg.d_model)
        )
        self.kind = cfg.backbone
        if cfg.backbone == "gru":
            self.rnn = nn.GRU(
                cfg.d_model, cfg.d_model // 2, num_layers=cfg.n_layers, batch_first=True, bidirectional=True
            )
        else:
            layer = nn.TransformerEncoderLayer(
                cfg.d_model, cfg.n_heads, 2 * cfg.d_model, cfg.dropout, batch_first=True
            )
            self.net = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)

    def forward(self, x: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:  # pad (B, T) True = padding
        h = self.proj(x)
        if self.kind == "gru":
            return self.rnn(h)[0]
        h = h + _sinusoid(h.shape[1], h.shape[2], h.device)
        return self.net(h, src_key_padding_mask=pad)


class EventPooler(nn.Module):
    """Ordered event slots attending to a sequence: (B, T, d) -> (B, K, d)."""

    def __init__(self, n_events: int, cfg: SherlockConfig):
        super().__init__()
        self.slots = nn.Parameter(torch.randn(n_events, cfg.d_model) * 0.02)
        layer = nn.TransformerDecoderLayer(
            cfg.d_model, cfg.n_heads, 2 * cfg.d_model, cfg.dropout, batch_first=True
        )
        self.net = nn.TransformerDecoder(layer, cfg.n_layers)

    def forward(self, memory: torch.Tensor, pad: torch.Tensor | None = None) -> torch.Tensor:
        B, K = memory.shape[0], self.slots.shape[0]
        q = (self.slots + _sinusoid(K, self.slots.shape[1], memory.device)).unsqueeze(0).expand(B, -1, -1)
        return self.net(q, memory, memory_key_padding_mask=pad)


class SequenceDecoder(nn.Module):
    """Events (B, K, d) -> sequence (B, K * F, out_dim): a GRU unrolls F steps per event."""

    def __init__(self, out_dim: int, frames_per_event: int, cfg: SherlockConfig):
        super().__init__()
        self.F = frames_per_event
        self.step = nn.Parameter(torch.randn(frames_per_event, cfg.d_model) * 0.02)
        self.rnn = nn.GRU(cfg.d_model, cfg.d_model, batch_first=True)
        self.out = nn.Sequential(
            nn.Linear(cfg.d_model, cfg.d_model), nn.GELU(), nn.Linear(cfg.d_model, out_dim)
        )

    def forward(self, events: torch.Tensor) -> torch.Tensor:
        B, K, d = events.shape
        inp = events.reshape(B * K, 1, d) + self.step.unsqueeze(0)  # (B*K, F, d)
        h, _ = self.rnn(inp, events.reshape(1, B * K, d).contiguous())
        return self.out(h).reshape(B, K * self.F, -1)  # (B, K*F, out_dim)


def _sinusoid_at(pos: torch.Tensor, d: int) -> torch.Tensor:
    """Sinusoids of real-valued positions: pos (..., n) -> (..., n, d)."""
    div = torch.exp(torch.arange(0, d, 2, device=pos.device, dtype=torch.float32) * (-math.log(10000.0) / d))
    ang = pos.unsqueeze(-1).float() * div  # (..., n, d/2)
    return torch.stack([ang.sin(), ang.cos()], -1).flatten(-2)  # (..., n, d), sin/cos interleaved


def _relative_places(lengths: torch.Tensor, n: int, scale: float) -> torch.Tensor:
    """(B,) lengths -> (B, n) places scale * (t + 1/2) / length of items t = 0..n-1 (padding: beyond)."""
    t = torch.arange(n, device=lengths.device, dtype=torch.float32)[None] + 0.5
    return scale * t / lengths[:, None].float()


class PositionalEncoder(nn.Module):
    """(B, T, in_dim) + lengths -> (B, T, d): projection, + sinusoids of each item's relative place,
    then self-attention (or a BiGRU)."""

    def __init__(self, in_dim: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.scale = cfg.position_scale
        self.proj = nn.Sequential(nn.Linear(in_dim, d), nn.GELU(), nn.Linear(d, d))
        self.kind = cfg.backbone
        if cfg.backbone == "gru":
            self.rnn = nn.GRU(d, d // 2, num_layers=cfg.n_layers, batch_first=True, bidirectional=True)
        else:
            layer = nn.TransformerEncoderLayer(d, cfg.n_heads, 2 * d, cfg.dropout, batch_first=True)
            self.net = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:
        h = self.proj(x)  # (B, T, d)
        h = h + _sinusoid_at(_relative_places(lengths, x.shape[1], self.scale), h.shape[-1])
        if self.kind == "gru":
            return self.rnn(h)[0] * (~pad).unsqueeze(-1)
        return self.net(h, src_key_padding_mask=pad)


class SlotEvents(nn.Module):
    """K ordered events read from a sequence: (B, T, d) -> (B, K, d). Slot k is a learned vector plus
    the sinusoid of its relative place scale * (k + 1/2) / K, in the same units as the items' places,
    and attends to the sequence (a transformer decoder: slots attend to each other and to the items)."""

    def __init__(self, n_events: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.slots = nn.Parameter(torch.randn(n_events, d) * 0.02)
        places = cfg.position_scale * (torch.arange(n_events, dtype=torch.float32) + 0.5) / n_events
        self.register_buffer("places", _sinusoid_at(places, d), persistent=False)  # (K, d)
        layer = nn.TransformerDecoderLayer(d, cfg.n_heads, 2 * d, cfg.dropout, batch_first=True)
        self.net = nn.TransformerDecoder(layer, cfg.n_layers)

    def forward(self, memory: torch.Tensor, pad: torch.Tensor | None = None) -> torch.Tensor:
        q = (self.slots + self.places).unsqueeze(0).expand(memory.shape[0], -1, -1)  # (B, K, d)
        return self.net(q, memory, memory_key_padding_mask=pad)


class ChildDecoder(nn.Module):
    """Each of K events unrolls `children` ordered child events: (B, K, d) -> (B, K * children, d)."""

    def __init__(self, children: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.children_ = children
        self.child = nn.Parameter(torch.randn(children, d) * 0.02)
        self.net = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, 2 * d), nn.GELU(), nn.Linear(2 * d, d))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        B, K, d = z.shape
        h = z.unsqueeze(2) + self.child  # (B, K, c, d)
        return (h + self.net(h)).reshape(B, K * self.children_, d)  # (B, K*c, d)


@dataclass
class Encoded:
    """One modality's encoding: events z_low (B, n_low, d), z_high (B, n_high, d), and its items as
    decoders read them: keys (B, T, d), the items x (B, T, in_dim), padding (B, T)."""

    z_low: torch.Tensor
    z_high: torch.Tensor
    keys: torch.Tensor
    x: torch.Tensor
    pad: torch.Tensor


@dataclass
class Decoded:
    """Decoded events z'^L (B, n_low, d) and prototypes of the low (B, n_low, in_dim) and high-level
    (B, n_high, in_dim) events; the low ones are None when decoding straight from z^H."""

    z_low: torch.Tensor | None
    low: torch.Tensor | None
    high: torch.Tensor


class ModalityBranch(nn.Module):
    """Encoder side (sequence -> z^L [-> z^M] -> z^H, each level read by ordered slots from the one
    below) and decoder side (z^H -> its children z'^L -> one prototype per z'^L)."""

    def __init__(self, in_dim: int, cfg: SherlockConfig):
        super().__init__()
        self.cfg = cfg
        one_level = cfg.n_levels == 1
        if cfg.n_low % cfg.n_high or (cfg.n_mid and (cfg.n_low % cfg.n_mid or cfg.n_mid % cfg.n_high)):
            raise ValueError(
                f"n_low {cfg.n_low}, n_mid {cfg.n_mid}, n_high {cfg.n_high}: each level must divide the one below"
            )
        self.encoder = PositionalEncoder(in_dim, cfg)
        self.low = None if one_level else SlotEvents(cfg.n_low, cfg)
        self.mid = SlotEvents(cfg.n_mid, cfg) if cfg.n_mid and not one_level else None
        self.high = SlotEvents(cfg.n_high, cfg)
        counts = [cfg.n_high] + ([cfg.n_mid] if self.mid is not None else []) + [cfg.n_low]
        direct = cfg.single_level_decoding or one_level
        self.dec_levels = nn.ModuleList(
            []
            if direct
            else [ChildDecoder(lo // hi, cfg) for hi, lo in zip(counts, counts[1:], strict=False)]
        )
        d = cfg.d_model
        self.prototype = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.GELU(), nn.Linear(d, in_dim))
        self.query, self.key = (
            nn.Linear(d, d),
            nn.Linear(d, d),
        )  # decoded events read the items they stand for
        self.pool_gate = nn.Parameter(torch.zeros(()))  # sigmoid: the read items' share of a prototype

    def encode(self, x: torch.Tensor, lengths: torch.Tensor, pad: torch.Tensor) -> Encoded:
        h = self.encoder(x, lengths, pad)  # (B, T, d)
        if self.low is None:
            z = self.high(h, pad)  # (B, n_high, d): one level of events
            return Encoded(z, z, self.key(h), x, pad)
        z_low = self.low(h, pad)  # (B, n_low, d)
        upper = self.mid(z_low) if self.mid is not None else z_low
        return Encoded(z_low, self.high(upper), self.key(h), x, pad)  # z_high (B, n_high, d)

    def _prototypes(self, z: torch.Tensor, items: Encoded) -> torch.Tensor:
        """Events (B, K, d) -> prototypes (B, K, in_dim): each event's own reconstruction plus the mean
        of this modality's items the event attends to, weighted by the learned gate (under
        cross-decoding the other modality's events ask, this modality's items answer)."""
        w = self.query(z) @ items.keys.transpose(1, 2) / math.sqrt(z.shape[-1])  # (B, K, T)
        w = w.masked_fill(items.pad[:, None], float("-inf")).softmax(-1)
        return self.prototype(z) + torch.sigmoid(self.pool_gate) * (w @ items.x)

    def decode(self, z_high: torch.Tensor, items: Encoded) -> Decoded:
        """z^H (B, n_high, d) -> its children z'^L (B, n_low, d) (None when decoding directly) and the
        prototypes of both levels: every level of events reconstructs the sequence (`items`: this
        modality's encoding, which the decoded events read)."""
        z = z_high
        for level in self.dec_levels:
            z = level(z)  # (B, K_next, d): each event unrolls its own children
        high = self._prototypes(z_high, items)  # (B, n_high, in_dim)
        if not len(self.dec_levels):
            return Decoded(None, None, high)
        return Decoded(z, self._prototypes(z, items), high)


def _pad_mask(x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    return torch.arange(x.shape[1], device=x.device)[None] >= lengths[:, None]  # (B, T) True = padding


class Sherlock(nn.Module):
    def __init__(self, cfg: SherlockConfig):
        super().__init__()
        self.cfg = cfg
        self.video = ModalityBranch(cfg.frame_dim, cfg)
        self.text = ModalityBranch(cfg.word_dim, cfg) if cfg.with_comment else None

    def _div(self, a, b, la=None, lb=None):
        """Soft-DTW divergence on costs scaled by 1/dim, divided by a's lengths (per item), mean over
        the batch. The self-term of a constant input (the data) is computed without autograd."""
        s = 1.0 / math.sqrt(a.shape[-1])
        a, b = a * s, b * s
        n = torch.full((a.shape[0],), a.shape[1], device=a.device) if la is None else la
        g = self.cfg.gamma
        if a.requires_grad:
            return (soft_dtw_divergence(a, b, g, la, lb) / n).mean()
        with torch.no_grad():
            aa = soft_dtw(a, a, g, la, la)
        return ((soft_dtw(a, b, g, la, lb) - 0.5 * (aa + soft_dtw(b, b, g, lb, lb))) / n).mean()

    def _reconstruction(
        self, terms: dict, name: str, x: torch.Tensor, lengths: torch.Tensor, dec: Decoded
    ) -> None:
        """sdtw(x, P^H) and, with a low level, sdtw(x, P^L): every level's prototypes reconstruct x."""
        terms[f"sdtw_{name}"] = self._div(x, dec.high, lengths, None)
        if dec.low is not None:
            terms[f"sdtw_{name}_low"] = self._div(x, dec.low, lengths, None)

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,)."""
        cfg = self.cfg
        S, ls = batch["frames"], batch["frame_len"]
        es = self.video.encode(S, ls, _pad_mask(S, ls))
        zl_s, zh_s = es.z_low, es.z_high
        terms: dict[str, torch.Tensor] = {}
        if self.text is None:
            ds = self.video.decode(zh_s, es)
            self._reconstruction(terms, "S", S, ls, ds)
            if cfg.use_low_align and ds.z_low is not None:
                terms["sdtw_ZLs"] = self._div(zl_s, ds.z_low)
        else:
            W, lw = batch["words"], batch["word_len"]
            ew = self.text.encode(W, lw, _pad_mask(W, lw))
            zl_w, zh_w = ew.z_low, ew.z_high
            src_s, src_w = (zh_w, zh_s) if cfg.cross_decoding else (zh_s, zh_w)
            ds, dw = self.video.decode(src_s, es), self.text.decode(src_w, ew)
            self._reconstruction(terms, "S", S, ls, ds)
            self._reconstruction(terms, "W", W, lw, dw)
            terms["sdtw_ZH"] = self._div(zh_s, zh_w)
            if cfg.use_low_align and ds.z_low is not None:
                terms["sdtw_ZLs"] = self._div(zl_s, ds.z_low)
                terms["sdtw_ZLw"] = self._div(zl_w, dw.z_low)
            if cfg.use_l2:
                terms["l2_ZH"] = cfg.beta * (zh_s - zh_w).pow(2).mean()
                if ds.z_low is not None:
                    terms["l2_ZL"] = cfg.beta * (ds.z_low - dw.z_low).pow(2).mean()
        loss = sum(terms.values())
        return loss, {k: float(v.detach()) for k, v in terms.items()}

    @torch.no_grad()
    def prototypes(self, frames: torch.Tensor, length: int, words=None, word_len=None) -> Decoded:
        """The decoded frame prototypes a video is read with: from the commentary's events (with
        commentary and cross-decoding), else from the video's own; batch dimension dropped."""
        self.eval()
        S = frames[None, :length]
        ls = torch.tensor([length], device=S.device)
        es = self.video.encode(S, ls, _pad_mask(S, ls))
        if self.text is not None and self.cfg.cross_decoding and words is not None:
            W = words[None, :word_len]
            lw = torch.tensor([W.shape[1]], device=W.device)
            d = self.video.decode(self.text.encode(W, lw, _pad_mask(W, lw)).z_high, es)
        else:
            d = self.video.decode(es.z_high, es)
        return Decoded(None, None if d.low is None else d.low[0], d.high[0])

    @torch.no_grad()
    def segment(
        self, frames: torch.Tensor, length: int, words=None, word_len=None
    ) -> tuple[dict[str, list[int]], float]:
        """({"high": ends, "low": ends}, alpha) of one video: exclusive end frame indices per level (the
        monotone Viterbi of the module docstring over that level's prototypes) and the high-level
        prototypes' share of the frames' variation."""
        d = self.prototypes(frames, length, words, word_len)
        S = frames[:length].double().cpu().numpy()  # (T, Df)

        def read(P: torch.Tensor) -> tuple[list[int], np.ndarray]:
            P = P.double().cpu().numpy()  # (K, Df)
            ends = monotone_segmentation(((S[:, None, :] - P[None]) ** 2).sum(-1))  # cost (T, K)
            return ends, P[np.repeat(np.arange(len(ends)), np.diff(np.concatenate([[0], ends])))]  # (T, Df)

        if d.low is None:
            high, decoded = read(d.high)
            low = high
        else:  # the high-level events: the n_high contiguous groups of low-level events that best
            low, decoded = read(d.low)  # explain the decoded sequence (least squares)
            high = change_point_ends(decoded, self.cfg.n_high)
        mu = S.mean(0)
        alpha = float(np.linalg.norm(decoded - mu) / max(np.linalg.norm(S - mu), 1e-12))
        return {"high": high, "low": low}, alpha
