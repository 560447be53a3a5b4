"""SHERLock (chapter 5): hierarchical multimodal event model trained with soft-DTW losses.

The video branch (`ModalityBranch`): an encoder that knows where each frame is (PositionalEncoder:
sinusoids at the frame's RELATIVE place t / T, then self-attention), n_low low-level events z^L read
from it by ordered event slots (SlotEvents: slot k carries the sinusoid of its own relative place, so
event k looks first where the k-th share of the video lies, and content moves it), and n_high
high-level events z^H read the same way from z^L; a 3-level variant adds a middle level. Decoding is
hierarchical: each z^H unrolls its own children z'^L (ChildDecoder), and each event decodes one
PROTOTYPE of the frames it stands for (its own reconstruction plus a gated read of those frames).
    L = sdtw(S, P^H) + sdtw(S, P^L) + sdtw(Z^L_s, Z'^L_s)
The transcript branch (`TranscriptBranch`): the commentary as an ordered list of sentences, one
high-level event per sentence from that sentence's own words (no positions, no read of the frames),
each decoding a frame TEMPLATE (cross-decoding: the commentary's events say what the frames of each
event look like). With commentary and cross-decoding the model is this branch alone,
    L = sdtw(S, P^H_w) [+ sdtw(S, P^L_w)] [+ disc_weight * D3TW term] [+ viterbi_weight * NN-Viterbi term];
without cross-decoding both branches train and the sentence events are aligned to the video's
high-level events (sdtw(Z^H_s, Z^H_w), the public code's readout from the video's own events).
All sdtw terms are soft-DTW divergences (the public code's normalised form) on squared distances
divided by the feature size: two unrelated standardised frames cost about 2, so gamma is read against
that scale (0.1: a near-hard soft-min). sdtw(S, P) aligns the T frames to the ordered prototypes, one
prototype covering a run of frames (an event of any duration); it is divided by T, so the loss is per
frame whatever the length.
Inference (`segment`): the frames are assigned to the prototypes in order by a monotone Viterbi
(models/sherlock/event_alignment.py) under the squared distance, each frame to one event, optionally after the
prototypes are adapted to the video's own frames. The readout depends on which prototype a frame is
nearest, not on the prototypes' amplitude; `alpha` = ||P(t) - mu|| / ||S - mu|| (P(t) the prototype a
frame is assigned, mu the video's mean frame) says how much of the frames' variation the prototypes
carry. How the two experts (the video model and the transcript's templates) are read together:
models/sherlock/training.py SherlockSegmentation. Deviations from the paper and why: docs/sherlock.md.
The older blocks (SequenceEncoder with index positions, EventPooler with learned slots, SequenceDecoder)
are Video2Skill's backbone (models/video2skill/model.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from models.core.soft_dtw import soft_dtw, soft_dtw_divergence
from models.sherlock.event_alignment import adapted_segmentation, change_point_ends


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
    n_levels: int = 2  # 1: non-hierarchical (n_high events straight from the sequence); 3 in a
    #                    run's base config: three levels (models/sherlock/training.model_config)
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
    disc_weight: float = 0.0  # the discriminative alignment term (own transcript against negatives)
    sentence_context: int = 0  # self-attention layers over a transcript's sentence events (0: none)
    sentence_children: int = 1  # low-level events (templates) per sentence under the transcript readout
    viterbi_weight: float = 0.0  # NN-Viterbi term: templates regressed to the frames the readout gives them
    viterbi_prior: float = 2.0  # the readout adaptation's prior weight inside that term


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


class TranscriptBranch(nn.Module):
    """Commentary as an ordered transcript: one high-level event per sentence, decoded into frame
    templates. words (B, L, Dw) + sentence ids (B, L) (-1: padding) -> sentence events (B, N, d), their
    children (B, N * c, d) (c = `sentence_children`; 1: the sentence's own template only) and frame
    prototypes of both levels. A word's projection does not see the
    other words or any place (no positions, no read of the frames), so a sentence's template is a
    function of what it says, shared by every video that says it; `sentence_context` > 0 lets the
    sentence events of a transcript attend to each other."""

    def __init__(self, word_dim: int, frame_dim: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.word = nn.Sequential(nn.Linear(word_dim, d), nn.GELU(), nn.Linear(d, d))
        self.event = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.GELU(), nn.Linear(d, d))
        self.context = None
        if cfg.sentence_context:
            layer = nn.TransformerEncoderLayer(d, cfg.n_heads, 2 * d, cfg.dropout, batch_first=True)
            self.context = nn.TransformerEncoder(layer, cfg.sentence_context, enable_nested_tensor=False)
        if cfg.n_mid:  # three levels: a sentence, 2 middle events, 4 children
            counts = [1, cfg.n_mid // cfg.n_high, cfg.n_low // cfg.n_high]
        else:
            counts = [1, cfg.sentence_children]
        direct = cfg.single_level_decoding or cfg.n_levels == 1 or counts[-1] == 1
        self.children_ = 1 if direct else counts[-1]
        self.dec_levels = nn.ModuleList(
            []
            if direct
            else [ChildDecoder(lo // hi, cfg) for hi, lo in zip(counts, counts[1:], strict=False)]
        )
        self.prototype = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.GELU(), nn.Linear(d, frame_dim))

    def events(self, words: torch.Tensor, sent_ids: torch.Tensor, n_sent: torch.Tensor) -> torch.Tensor:
        """(B, L, Dw), (B, L), (B,) -> sentence events (B, N, d), N = max(n_sent): the mean of each
        sentence's word projections, then an MLP (zeros beyond a video's own sentences)."""
        N = int(n_sent.max())
        member = (
            sent_ids[:, None, :] == torch.arange(N, device=words.device)[None, :, None]
        ).float()  # (B, N, L)
        pooled = member @ self.word(words) / member.sum(-1, keepdim=True).clamp(min=1.0)  # (B, N, d)
        z = pooled + self.event(pooled)
        pad = torch.arange(N, device=words.device)[None] >= n_sent[:, None]  # (B, N)
        if self.context is not None:
            z = self.context(z, src_key_padding_mask=pad)
        return z.masked_fill(pad[..., None], 0.0)

    def decode(self, z_high: torch.Tensor) -> Decoded:
        """Sentence events (B, N, d) -> children (B, N * c, d) and prototypes (frame space) of the
        children (B, N * c, Df) and of the sentences (B, N, Df); children are laid out sentence by
        sentence, so a video's first n_sent * c are its own."""
        z = z_high
        for level in self.dec_levels:
            z = level(z)
        high = self.prototype(z_high)
        if not len(self.dec_levels):
            return Decoded(None, None, high)
        return Decoded(z, self.prototype(z), high)


def shuffled_sentences(n_sent: torch.Tensor, N: int, seed: int) -> torch.Tensor:
    """(B,) sentence counts -> (B, N) a permutation of each video's own sentences that differs from
    their order when it has two or more (a cyclic shift by a random amount), padding left in place."""
    g = torch.Generator().manual_seed(seed)
    idx = torch.arange(N).repeat(len(n_sent), 1)
    for b, n in enumerate(n_sent.tolist()):
        if n > 1:
            shift = int(torch.randint(1, n, (1,), generator=g))
            idx[b, :n] = (torch.arange(n) + shift) % n
    return idx.to(n_sent.device)


def expand_children(order: torch.Tensor, c: int) -> torch.Tensor:
    """(B, N) sentence order -> (B, N * c) the order of their children (each sentence's c in a row)."""
    return (order[..., None] * c + torch.arange(c, device=order.device)).flatten(1)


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
    """The event model. With commentary and cross-decoding (the default) the frame prototypes come
    from the transcript alone (TranscriptBranch); without cross-decoding the video's own events
    decode them and the transcript's events are aligned to the video's in training only (the
    public code's readout); without commentary only the video branch exists."""

    def __init__(self, cfg: SherlockConfig):
        super().__init__()
        if cfg.n_low % cfg.n_high or (cfg.n_mid and (cfg.n_low % cfg.n_mid or cfg.n_mid % cfg.n_high)):
            raise ValueError(
                f"n_low {cfg.n_low}, n_mid {cfg.n_mid}, n_high {cfg.n_high}: each level must divide the one below"
            )
        self.cfg = cfg
        self.transcript_readout = cfg.with_comment and cfg.cross_decoding
        self.video = None if self.transcript_readout else ModalityBranch(cfg.frame_dim, cfg)
        self.text = TranscriptBranch(cfg.word_dim, cfg.frame_dim, cfg) if cfg.with_comment else None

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

    def _reconstruction(self, terms: dict, x, lengths, dec: Decoded, n_high=None, n_low=None) -> None:
        """sdtw(x, P^H) and, with a low level, sdtw(x, P^L): every level's prototypes reconstruct x."""
        terms["sdtw_S"] = self._div(x, dec.high, lengths, n_high)
        if dec.low is not None:
            terms["sdtw_S_low"] = self._div(x, dec.low, lengths, n_low)

    def _discriminative(self, S, ls, P, lp, n_sent, c: int, seed: int) -> torch.Tensor:
        """Cross-entropy of the video's own transcript against two negatives, its sentences in a
        shifted order and the next video's transcript, with logits -1/(2T) sum_t ||x_t - p||^2 along
        the soft alignment (a unit-variance Gaussian's log-likelihood per frame): the own transcript
        must explain the frames better (D3TW's discriminative term)."""
        s = 1.0 / math.sqrt(S.shape[-1])
        g, D = self.cfg.gamma, S.shape[-1]
        order = expand_children(shuffled_sentences(n_sent, P.shape[1] // c, seed), c)  # (B, N*c)
        P_shuf = torch.gather(P, 1, order[..., None].expand(-1, -1, P.shape[-1]))
        k = -0.5 * D / ls  # (B,) per frame
        logits = [k * soft_dtw(S * s, P * s, g, ls, lp)]  # (B,) each
        logits.append((k * soft_dtw(S * s, P_shuf * s, g, ls, lp)).masked_fill(n_sent < 2, float("-inf")))
        if len(S) > 1:
            logits.append(k * soft_dtw(S * s, P.roll(1, 0) * s, g, ls, lp.roll(1, 0)))
        lg = torch.stack(logits, 1)  # (B, 1 + negatives)
        return torch.nn.functional.cross_entropy(lg, torch.zeros(len(S), dtype=torch.long, device=S.device))

    def _viterbi_term(self, S, ls, P, lp) -> torch.Tensor:
        """NN-Viterbi's pseudo-label loss: each frame's squared distance / feature size to the template
        that the readout (the adapted monotone Viterbi, no gradient through it) assigns it, mean over
        frames."""
        labels = torch.zeros(S.shape[:2], dtype=torch.long, device=S.device)  # (B, T)
        x = S.detach().double().cpu().numpy()
        p = P.detach().double().cpu().numpy()
        for b in range(len(S)):
            T, K = int(ls[b]), int(lp[b])
            ends = adapted_segmentation(x[b, :T], p[b, :K], self.cfg.viterbi_prior)[0]
            labels[b, :T] = torch.from_numpy(
                np.repeat(np.arange(len(ends)), np.diff(np.concatenate([[0], ends])))
            )
        target = torch.gather(P, 1, labels[..., None].expand(-1, -1, P.shape[-1]))  # (B, T, D)
        mask = (torch.arange(S.shape[1], device=S.device)[None] < ls[:, None]).float()  # (B, T)
        err = (S - target).pow(2).mean(-1)  # (B, T)
        return (err * mask).sum() / mask.sum()

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,), sent_ids (B, L)
        (-1: padding), n_sent (B,); optional "seed" (int) for the shifted-order negatives."""
        cfg = self.cfg
        S, ls = batch["frames"], batch["frame_len"]
        terms: dict[str, torch.Tensor] = {}
        if self.transcript_readout:
            n = batch["n_sent"]
            d = self.text.decode(self.text.events(batch["words"], batch["sent_ids"], n))
            c = self.text.children_
            self._reconstruction(terms, S, ls, d, n, None if d.low is None else n * c)
            if cfg.viterbi_weight > 0:
                P, lp = (d.high, n) if d.low is None else (d.low, n * c)
                terms["viterbi"] = cfg.viterbi_weight * self._viterbi_term(S, ls, P, lp)
            if cfg.disc_weight > 0:
                P, lp = (d.high, n) if d.low is None else (d.low, n * c)
                disc = self._discriminative(S, ls, P, lp, n, 1 if d.low is None else c, batch.get("seed", 0))
                terms["disc"] = cfg.disc_weight * disc
        else:
            es = self.video.encode(S, ls, _pad_mask(S, ls))
            ds = self.video.decode(es.z_high, es)
            self._reconstruction(terms, S, ls, ds)
            if cfg.use_low_align and ds.z_low is not None:
                terms["sdtw_ZLs"] = self._div(es.z_low, ds.z_low)
            if self.text is not None:  # the transcript's sentence events, aligned to the video's events
                n = batch["n_sent"]
                zw = self.text.events(batch["words"], batch["sent_ids"], n)  # (B, N, d)
                terms["sdtw_ZH"] = cfg.beta * self._div(es.z_high, zw, None, n)
        loss = sum(terms.values())
        return loss, {k: float(v.detach()) for k, v in terms.items()}

    @torch.no_grad()
    def prototypes(self, frames: torch.Tensor, length: int, words=None, sent_ids=None) -> Decoded:
        """The decoded frame prototypes a video is read with, batch dimension dropped: from the
        transcript (words (L, Dw) and their sentence ids (L,)) under the transcript readout, else from
        the video's own events."""
        self.eval()
        if self.transcript_readout:
            if words is None or sent_ids is None:
                raise ValueError("the transcript readout needs the video's words and sentence ids")
            n = torch.tensor([int(sent_ids.max()) + 1], device=words.device)
            d = self.text.decode(self.text.events(words[None], sent_ids[None], n))
            return Decoded(None, None if d.low is None else d.low[0], d.high[0])
        S = frames[None, :length]
        ls = torch.tensor([length], device=S.device)
        es = self.video.encode(S, ls, _pad_mask(S, ls))
        d = self.video.decode(es.z_high, es)
        return Decoded(None, None if d.low is None else d.low[0], d.high[0])

    @torch.no_grad()
    def decoded_sequence(self, frames: torch.Tensor, length: int, adapt: float | None = None) -> np.ndarray:
        """(T, Df) the video's own decoded sequence: each frame's low-level template after the
        readout (`segment`'s), for a model that reads the video's own events."""
        d = self.prototypes(frames, length)
        S = frames[:length].double().cpu().numpy()
        ends, P = adapted_segmentation(S, (d.high if d.low is None else d.low).double().cpu().numpy(), adapt)
        return P[np.repeat(np.arange(len(ends)), np.diff(np.concatenate([[0], ends])))]

    @torch.no_grad()
    def segment(
        self, frames: torch.Tensor, length: int, words=None, sent_ids=None, ks=(), adapt: float | None = None
    ) -> tuple[dict, float]:
        """({"high": ends, "low": ends, k: ends for k in ks}, alpha) of one video: exclusive end frame
        indices per level, from the monotone Viterbi of the module docstring over the low-level
        prototypes. "high": under the transcript readout, where each sentence's last child ends (one
        event per sentence); otherwise the model's n_high least-squares groups of the low-level
        events. Each k in ks: the k least-squares groups of the low-level events (any K from one
        model). `adapt`: the low-level templates are adapted to the video's own frames with that prior
        weight (models/event_alignment.adapted_segmentation; None: read as decoded). alpha: the
        decoded sequence's share of the frames' variation."""
        d = self.prototypes(frames, length, words, sent_ids)
        S = frames[:length].double().cpu().numpy()  # (T, Df)

        def read(P: torch.Tensor, prior: float | None = None) -> tuple[list[int], np.ndarray]:
            ends, P = adapted_segmentation(S, P.double().cpu().numpy(), prior)  # (K,), (K, Df)
            return ends, P[np.repeat(np.arange(len(ends)), np.diff(np.concatenate([[0], ends])))]  # (T, Df)

        out: dict = {}
        if d.low is None:
            high, decoded = read(d.high, adapt)
            low = high
        else:
            low, decoded = read(d.low, adapt)
            if self.transcript_readout:
                c = self.text.children_
                high = [low[i] for i in range(c - 1, len(low), c)] if len(low) == len(d.low) else None
                if high is None:  # fewer frames than children: the sentences' own prototypes
                    high = read(d.high)[0]
            else:
                high = change_point_ends(decoded, self.cfg.n_high)
        out.update(high=high, low=low)
        for k in ks:
            out[int(k)] = change_point_ends(decoded, int(k))
        mu = S.mean(0)
        alpha = float(np.linalg.norm(decoded - mu) / max(np.linalg.norm(S - mu), 1e-12))
        return out, alpha
