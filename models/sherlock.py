"""SHERLock (chapter 5): hierarchical multimodal event model trained with soft-DTW losses.

Per modality (video frames S, commentary words W): an encoder with no absolute positions
(RelativeEncoder: temporal convolutions and content-only attention), low-level events z^L read from
it one after another (AutoregressiveEvents: event k's query depends on the events before it), and
high-level events z^H read the same way from z^L; a 3-level variant adds a middle level. Decoding is
grouped as in the public code's autoregressive event decoders: each high-level event unrolls its own
n_low / n_high low-level events z'^L, and each z'^L unrolls `frames_per_event` frames (the stage sets
it to ~ T / n_low, so the decoded sequence is as long as the input) or `words_per_event` words.
Cross-modal decoding: the other modality's high-level events regenerate this modality's z'^L and x'.
    L_dyn    = sdtw(Z^L_w, Z'^L_w) + sdtw(Z^L_s, Z'^L_s) + sdtw(S, S') + sdtw(W, W') + sdtw(Z^H_s, Z^H_w)
    L_static = L2(Z^H_s, Z^H_w) + L2(Z'^L_s, Z'^L_w),        L = L_dyn + beta * L_static
All sdtw terms are soft-DTW divergences (the public code's normalised form) on squared distances
divided by the feature size: two unrelated standardised frames cost about 2, so gamma is read against
that scale (gamma = 1 is half of it: a soft alignment; 0.1 is near-hard). Without commentary only the
frame branch exists (decoding from its own events).
Inference: the decoded frame sequence is aligned to the input frames by hard DTW; every time the
decoded index crosses an event's last frame, the matched input frame is an event boundary.
The older blocks (SequenceEncoder with sinusoidal positions, EventPooler with learned slots) are
kept for Video2Skill's backbone (models/video2skill.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn

from models.soft_dtw import dtw_path, soft_dtw, soft_dtw_divergence, squared_l2


@dataclass
class SherlockConfig:
    frame_dim: int = 1280  # input frame embedding size
    word_dim: int = 384  # input word embedding size
    d_model: int = 128  # event / hidden size
    n_heads: int = 4
    n_layers: int = 2  # transformer layers per encoder / decoder
    n_low: int = 16  # low-level event slots
    n_high: int = 4  # high-level event slots
    n_mid: int = 0  # > 0: a three-level hierarchy (e.g. 16 / 8 / 4)
    n_levels: int = 2  # 1: non-hierarchical (n_high events straight from the sequence)
    frames_per_event: int = 12  # frames each decoded low-level event generates (SHERLock: ~ T / n_low)
    words_per_event: int = 3  # word embeddings each decoded low-level text event generates (~ L / n_low)
    backbone: str = "transformer"  # transformer | gru
    with_comment: bool = True  # use the commentary modality
    cross_decoding: bool = True  # decode each modality from the OTHER modality's events
    single_level_decoding: bool = False  # decode the sequence from high-level events directly
    use_l2: bool = True  # the L_static alignment terms
    use_low_align: bool = True  # the sdtw(Z^L, Z'^L) terms
    beta: float = 1.0
    gamma: float = 1.0  # soft-DTW smoothing; costs are squared distances / feature size (see Sherlock._div)
    dropout: float = 0.1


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


class RelativeEncoder(nn.Module):
    """(B, T, in_dim) + mask -> (B, T, d) with no absolute position in it: a projection, two residual
    temporal convolutions (kernel 5: local order only) and content-only self-attention (or a BiGRU)."""

    def __init__(self, in_dim: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.proj = nn.Sequential(nn.Linear(in_dim, d), nn.GELU(), nn.Linear(d, d))
        self.convs = nn.ModuleList(nn.Conv1d(d, d, 5, padding=2) for _ in range(2))
        self.kind = cfg.backbone
        if cfg.backbone == "gru":
            self.rnn = nn.GRU(d, d // 2, num_layers=cfg.n_layers, batch_first=True, bidirectional=True)
        else:
            layer = nn.TransformerEncoderLayer(d, cfg.n_heads, 2 * d, cfg.dropout, batch_first=True)
            self.net = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)

    def forward(self, x: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:  # pad (B, T) True = padding
        keep = (~pad).unsqueeze(-1).to(x.dtype)  # (B, T, 1)
        h = self.proj(x) * keep
        for conv in self.convs:
            h = (h + torch.nn.functional.gelu(conv(h.transpose(1, 2)).transpose(1, 2))) * keep
        if self.kind == "gru":
            return self.rnn(h)[0]
        return self.net(h, src_key_padding_mask=pad)


class AutoregressiveEvents(nn.Module):
    """K ordered events read from a sequence one after another: (B, T, d) -> (B, K, d). Event k's query
    is a GRU state fed the previous event (a learned start event before the first), so what an
    event reads depends on the content read before it; the sequence carries no absolute position,
    so "event k = time bin k" is not available for free. Multi-head attention with the keys and
    values projected once per sequence."""

    def __init__(self, n_events: int, cfg: SherlockConfig):
        super().__init__()
        d = cfg.d_model
        self.K, self.heads = n_events, cfg.n_heads
        self.start = nn.Parameter(torch.randn(d) * 0.02)
        self.cell = nn.GRUCell(d, d)
        self.q, self.kv, self.o = nn.Linear(d, d), nn.Linear(d, 2 * d), nn.Linear(d, d)
        self.drop = nn.Dropout(cfg.dropout)
        self.ff = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, 2 * d), nn.GELU(), nn.Linear(2 * d, d))
        self.norm = nn.LayerNorm(d)

    def forward(self, memory: torch.Tensor, pad: torch.Tensor | None = None) -> torch.Tensor:
        B, T, d = memory.shape
        H = self.heads
        k, v = self.kv(memory).view(B, T, 2, H, d // H).permute(2, 0, 3, 1, 4)  # each (B, H, T, d/H)
        bias = None if pad is None else torch.zeros(B, 1, T, dtype=memory.dtype, device=memory.device).masked_fill(
            pad[:, None], float("-inf")
        )  # (B, 1, T)
        prev = self.start.expand(B, d)
        h = torch.zeros(B, d, device=memory.device, dtype=memory.dtype)
        events = []
        for _ in range(self.K):
            h = self.cell(prev, h)  # (B, d)
            q = self.q(h).view(B, H, 1, d // H)
            w = (q @ k.transpose(-1, -2)) / math.sqrt(d // H)  # (B, H, 1, T)
            if bias is not None:
                w = w + bias[:, None]
            read = (self.drop(w.softmax(-1)) @ v).reshape(B, d)  # (B, d)
            z = self.norm(h + self.o(read))
            z = z + self.ff(z)  # (B, d)
            events.append(z)
            prev = z
        return torch.stack(events, 1)  # (B, K, d)


class ModalityBranch(nn.Module):
    """Encoder side (sequence -> z^L [-> z^M] -> z^H, each level read autoregressively from the one
    below) and decoder side (each z^H unrolls its own n_low / n_high low-level events z'^L, each
    z'^L unrolls `steps` sequence items x')."""

    def __init__(self, in_dim: int, steps: int, cfg: SherlockConfig):
        super().__init__()
        self.cfg = cfg
        one_level = cfg.n_levels == 1
        if cfg.n_low % cfg.n_high or (cfg.n_mid and (cfg.n_low % cfg.n_mid or cfg.n_mid % cfg.n_high)):
            raise ValueError(f"n_low {cfg.n_low}, n_mid {cfg.n_mid}, n_high {cfg.n_high}: each level must divide the one below")
        self.encoder = RelativeEncoder(in_dim, cfg)
        self.low = None if one_level else AutoregressiveEvents(cfg.n_low, cfg)
        self.mid = AutoregressiveEvents(cfg.n_mid, cfg) if cfg.n_mid and not one_level else None
        self.high = AutoregressiveEvents(cfg.n_high, cfg)
        direct = cfg.single_level_decoding or one_level
        if direct:
            self.dec_levels = nn.ModuleList()
        else:
            counts = [cfg.n_high] + ([cfg.n_mid] if self.mid is not None else []) + [cfg.n_low]
            self.dec_levels = nn.ModuleList(
                SequenceDecoder(cfg.d_model, lo // hi, cfg) for hi, lo in zip(counts, counts[1:], strict=False)
            )
        self.dec_seq = SequenceDecoder(in_dim, steps * (cfg.n_low // cfg.n_high if direct else 1), cfg)

    def encode(self, x: torch.Tensor, pad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(x, pad)  # (B, T, d)
        if self.low is None:
            z = self.high(h, pad)  # (B, n_high, d): one level of events
            return z, z
        z_low = self.low(h, pad)  # (B, n_low, d)
        upper = self.mid(z_low) if self.mid is not None else z_low
        return z_low, self.high(upper)  # (B, n_high, d)

    def decode(self, z_high: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        z = z_high
        for level in self.dec_levels:
            z = level(z)  # (B, K_next, d): each event unrolls its own children
        if not len(self.dec_levels):
            return None, self.dec_seq(z_high)
        return z, self.dec_seq(z)


class Sherlock(nn.Module):
    def __init__(self, cfg: SherlockConfig):
        super().__init__()
        self.cfg = cfg
        self.video = ModalityBranch(cfg.frame_dim, cfg.frames_per_event, cfg)
        self.text = ModalityBranch(cfg.word_dim, cfg.words_per_event, cfg) if cfg.with_comment else None

    def _div(self, a, b, la=None, lb=None):
        """Soft-DTW divergence on costs scaled by 1/dim, mean over the batch. The self-term of a
        constant input (the data) carries no gradient and is computed without autograd."""
        s = 1.0 / math.sqrt(a.shape[-1])
        a, b = a * s, b * s
        if a.requires_grad:
            return soft_dtw_divergence(a, b, self.cfg.gamma, la, lb).mean()
        with torch.no_grad():
            aa = soft_dtw(a, a, self.cfg.gamma, la, la)
        return (
            soft_dtw(a, b, self.cfg.gamma, la, lb) - 0.5 * (aa + soft_dtw(b, b, self.cfg.gamma, lb, lb))
        ).mean()

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,)."""
        cfg = self.cfg
        S, ls = batch["frames"], batch["frame_len"]
        pad_s = torch.arange(S.shape[1], device=S.device)[None] >= ls[:, None]
        zl_s, zh_s = self.video.encode(S, pad_s)
        terms: dict[str, torch.Tensor] = {}
        if self.text is None:
            zl_s2, S2 = self.video.decode(zh_s)
            terms["sdtw_S"] = self._div(S, S2, ls, None)
            if cfg.use_low_align and zl_s2 is not None:
                terms["sdtw_ZLs"] = self._div(zl_s, zl_s2)
        else:
            W, lw = batch["words"], batch["word_len"]
            pad_w = torch.arange(W.shape[1], device=W.device)[None] >= lw[:, None]
            zl_w, zh_w = self.text.encode(W, pad_w)
            src_s, src_w = (zh_w, zh_s) if cfg.cross_decoding else (zh_s, zh_w)
            zl_s2, S2 = self.video.decode(src_s)
            zl_w2, W2 = self.text.decode(src_w)
            terms["sdtw_S"] = self._div(S, S2, ls, None)
            terms["sdtw_W"] = self._div(W, W2, lw, None)
            terms["sdtw_ZH"] = self._div(zh_s, zh_w)
            if cfg.use_low_align and zl_s2 is not None:
                terms["sdtw_ZLs"] = self._div(zl_s, zl_s2)
                terms["sdtw_ZLw"] = self._div(zl_w, zl_w2)
            if cfg.use_l2:
                terms["l2_ZH"] = cfg.beta * (zh_s - zh_w).pow(2).mean()
                if zl_s2 is not None:
                    terms["l2_ZL"] = cfg.beta * (zl_s2 - zl_w2).pow(2).mean()
        loss = sum(terms.values())
        return loss, {k: float(v.detach()) for k, v in terms.items()}

    @torch.no_grad()
    def segment(
        self,
        frames: torch.Tensor,
        length: int,
        words: torch.Tensor | None = None,
        word_len: int | None = None,
    ) -> dict[str, list[int]]:
        """Event boundaries of one video, as exclusive end frame indices per level ("high", "low").

        The frame sequence is decoded from the events (the text's, with commentary and cross-
        decoding) and aligned to the input frames by hard DTW; an event ends at the input frame
        matched to its last decoded frame.
        """
        self.eval()
        S = frames[None, :length]
        pad = torch.zeros(1, length, dtype=torch.bool, device=S.device)
        zl_s, zh_s = self.video.encode(S, pad)
        src = zh_s
        if self.text is not None and self.cfg.cross_decoding and words is not None:
            W = words[None, :word_len]
            src = self.text.encode(W, torch.zeros(1, W.shape[1], dtype=torch.bool, device=W.device))[1]
        _, S2 = self.video.decode(src)
        scale = 1.0 / S.shape[-1]
        _, path = dtw_path(squared_l2(S2 * scale**0.5, S * scale**0.5)[0])  # decoded index -> input index
        F_low = self.cfg.frames_per_event
        per_high = S2.shape[1] // self.cfg.n_high
        out = {}
        levels = (("high", per_high),) if self.cfg.n_levels == 1 else (("low", F_low), ("high", per_high))
        for level, span in levels:
            ends = []
            for k in range(1, S2.shape[1] // span + 1):
                last = k * span - 1
                matched = path[path[:, 0] == last, 1]
                ends.append(int(matched.max()) + 1)
            ends[-1] = length
            out[level] = sorted(set(ends))
        return out
