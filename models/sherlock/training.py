"""Training and inference for SHERLock on EventVideos: batching, PCA input space, checkpoints.

`train_sherlock(cfg, train, val, space, ckpt_dir, SherlockTraining(...))` trains with Adam through
`models.core.train_engine.fit`: validation loss per epoch, the best state in `ckpt_dir/best`, resume (or
extension to more epochs) from `ckpt_dir/last` (checkpoint_io folders: safetensors weights, JSON
meta, optimiser and RNG state loaded with `weights_only=True`).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from models.core.checkpoint_io import load_checkpoint
from models.core.pca import pca_basis
from models.core.train_curves import CurveLog
from models.core.train_engine import TrainConfig, fit
from models.sherlock.event_video import EventVideo
from models.sherlock.model import Sherlock, SherlockConfig

log = logging.getLogger(__name__)


class FrameSpace:
    """PCA (fitted on training frames) then per-dimension standardisation: (T, D) -> (T, k); with
    `centre`, each video's mean frame is removed first (a per-video offset, such as a kitchen's
    light, then moves no boundary)."""

    def __init__(self, videos: list[EventVideo], dim: int, seed: int = 0, centre: bool = False):
        self.centre = centre
        X = np.concatenate([self._own(v.frames) for v in videos]).astype(np.float64)
        self.mean = X.mean(0)
        k = min(dim, X.shape[1], len(X))
        self.components = pca_basis(X, k, seed)  # (k, D)
        Z = (X - self.mean) @ self.components.T
        self.std = Z.std(0) + 1e-6
        self.word_mean = np.concatenate([v.words for v in videos]).mean(0)
        self.word_std = np.concatenate([v.words for v in videos]).std(0) + 1e-6

    def _own(self, frames: np.ndarray) -> np.ndarray:
        return frames - frames.mean(0, keepdims=True) if self.centre else frames

    def frames(self, v: EventVideo, n_frames: int | None = None) -> np.ndarray:
        x = ((self._own(v.frames) - self.mean) @ self.components.T / self.std).astype(np.float32)
        if n_frames is not None and n_frames < len(x):  # the frame-count ablation: even subsampling
            x = x[np.linspace(0, len(x) - 1, n_frames).round().astype(int)]
        return x

    def words(self, v: EventVideo) -> np.ndarray:
        return ((v.words - self.word_mean) / self.word_std).astype(np.float32)


def make_batch(
    videos: list[EventVideo], space: FrameSpace, n_frames: int | None = None
) -> dict[str, torch.Tensor]:
    """Padded frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,), sent_ids (B, L)
    (each word's sentence, -1 on padding) and n_sent (B,)."""
    fr = [space.frames(v, n_frames) for v in videos]
    wd = [space.words(v) for v in videos]
    T, L = max(len(f) for f in fr), max(len(w) for w in wd)
    frames = np.zeros((len(videos), T, fr[0].shape[1]), np.float32)
    words = np.zeros((len(videos), L, wd[0].shape[1]), np.float32)
    sent_ids = np.full((len(videos), L), -1, np.int64)
    for i, (f, w, v) in enumerate(zip(fr, wd, videos, strict=True)):
        frames[i, : len(f)], words[i, : len(w)] = f, w
        sent_ids[i, : len(w)] = v.sentence_ids()
    return {
        "frames": torch.from_numpy(frames),
        "frame_len": torch.tensor([len(f) for f in fr]),
        "words": torch.from_numpy(words),
        "word_len": torch.tensor([len(w) for w in wd]),
        "sent_ids": torch.from_numpy(sent_ids),
        "n_sent": torch.tensor([v.n_sentences for v in videos]),
    }


def load_sherlock(folder: str | Path) -> Sherlock:
    """A model from a checkpoint folder written by train_sherlock (no code is unpickled)."""
    tensors, meta, _ = load_checkpoint(folder)
    model = Sherlock(SherlockConfig(**meta["config"]))
    model.load_state_dict(tensors)
    return model.eval()


@dataclass
class SherlockTraining:
    """One SHERLock training run (the model config is a SherlockConfig)."""

    epochs: int
    batch_size: int
    lr: float  # Adam
    seed: int  # model initialisation and the per-epoch order
    n_frames: int | None = None  # frames per video (None: all)
    patience: int | None = None  # early stopping on the validation loss
    desc: str = "sherlock"
    curves: CurveLog | None = None  # per-epoch train_loss / val_loss as DVC plot files


def train_sherlock(
    cfg: SherlockConfig,
    train: list[EventVideo],
    val: list[EventVideo],
    space: FrameSpace,
    ckpt_dir: str | Path | None,
    run: SherlockTraining,
) -> tuple[Sherlock, dict]:
    """Train (or resume, or extend) one model through `fit`; returns the best-by-validation model
    (`<ckpt_dir>/best`; without a folder, kept in memory) and its history {"train_loss": [...],
    "val_loss": [...]}."""
    torch.manual_seed(run.seed)
    model = Sherlock(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=run.lr)
    run_key = {
        "config": asdict(cfg),
        "batch_size": run.batch_size,
        "lr": run.lr,
        "seed": run.seed,
        "n_frames": run.n_frames,
        "train": [v.episode_index for v in train],
    }
    val_batch: dict = {}

    def train_epoch(epoch, net, opt, engine):
        order = np.random.default_rng([run.seed, epoch]).permutation(len(train))  # the same after a resume
        losses = []
        for b in range(0, len(order), run.batch_size):
            videos = [train[i] for i in order[b : b + run.batch_size]]  # the global batch, on every process
            part = engine.part(len(videos))
            batch = engine.to_device(make_batch(videos[part.slice], space, run.n_frames))
            loss, _ = net({**batch, "seed": run.seed * 100003 + epoch * 1009 + b})
            losses.append(engine.step(loss, opt, part, model.parameters(), clip=1.0))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        if not val_batch:
            val_batch.update(engine.to_device(make_batch(val, space, run.n_frames)))
        with torch.no_grad(), engine.autocast():
            loss, terms = model(val_batch)
        # the frames' reconstruction by their decoded prototypes: what the boundaries are read from
        return {"val_loss": float(loss), "val_frame_loss": terms["sdtw_S"] + terms.get("sdtw_S_low", 0.0)}

    result = fit(
        model,
        opt,
        TrainConfig(
            run.epochs,
            monitor="val_frame_loss",
            patience=run.patience,
            ckpt_dir=ckpt_dir,
            desc=run.desc,
            curves=run.curves,
        ),
        train_epoch,
        validate,
        run_key=run_key,
        meta={"kind": "sherlock", "config": asdict(cfg)},
    )
    if result.start_epoch:
        log.info("%s: resumed after epoch %d", run.desc, result.start_epoch)
    history = {k: [h[k] for h in result.history] for k in ("train_loss", "val_loss", "val_frame_loss")}
    if ckpt_dir is None:
        return model.eval(), history  # fit loaded the best epoch's weights back
    return load_sherlock(Path(ckpt_dir) / "best"), history


def predict_ends(
    model: Sherlock, video: EventVideo, space: FrameSpace, n_frames: int | None = None, ks=(), adapt=None
) -> dict:
    """Predicted event end frames per level ("high", "low") and at each K in ks, on the video's own
    frame indices, and the readout's "alpha" (models.sherlock.model.Sherlock.segment)."""
    b = make_batch([video], space, n_frames)
    L, nw = int(b["frame_len"][0]), int(b["word_len"][0])
    seg, alpha = model.segment(b["frames"][0], L, b["words"][0, :nw], b["sent_ids"][0, :nw], ks, adapt)
    scale = video.length / L  # back to full-length frame indices when frames were subsampled
    out: dict = {
        k: sorted({min(video.length, max(1, int(round(e * scale)))) for e in v} | {video.length})
        for k, v in seg.items()
    }
    out["alpha"] = alpha
    return out


def model_config(
    videos: list[EventVideo], space: FrameSpace, n_high: int, lows_per_high: int, base: SherlockConfig
) -> SherlockConfig:
    """The config of one run: `base` with the input sizes from the data and n_low = n_high *
    lows_per_high. `n_levels: 3` in `base` asks for three levels: a middle level of 2 events per
    high-level event (as 16 / 8 / 4), built as n_levels 2 with n_mid = 2 * n_high."""
    three = base.n_levels == 3
    return replace(
        base,
        frame_dim=space.components.shape[0],
        word_dim=videos[0].words.shape[1],
        n_high=n_high,
        n_low=n_high * lows_per_high,
        n_mid=n_high * 2 if three else 0,
        n_levels=2 if three else base.n_levels,
    )


@dataclass(kw_only=True)
class SherlockSegmentation:
    """SHERLock as a segmentation method (the `SegmentationBaseline` protocol of
    models/segmentation/baselines.py); `predict_ends` gives its events at K = the video's number of
    commentary sentences and `predict(video, ks)` at other K too. Every training setting is given
    (pipelines/evaluation/segmentation_jobs.build_sherlock builds it from conf/shared.yaml's
    sherlock_setup); `model` is the whole SherlockConfig of the method, commentary or not included
    (`model.with_comment`); its sizes (frame_dim, word_dim, n_low, n_high, n_mid) are set from the data.

    Without commentary: one model of the video's own events (early stopping on the validation frame
    loss); K events are the least-squares grouping of its decoded sequence, after the readout adapts
    its templates to the video (the prior weight chosen on the validation videos).
    With commentary (and cross-decoding): two experts, the same video model (same seed, same
    training: the model without commentary, bit for bit) and the transcript model (one template per
    sentence, decoded from the words alone). Its events are one per sentence: the K = n_sentences
    segments that minimise the video model's within-segment squared error plus `text_weight` times
    the frames' squared distance to their sentence's template (models/event_alignment.
    guided_change_point_ends), `text_weight` chosen on the validation videos; 0 reads the video model
    alone, so any difference from the model without commentary is what the words moved."""

    model: SherlockConfig  # the method's architecture and losses (Table 5.1 variants, ablations)
    lows_per_high: int  # low-level events per high-level event of the video model
    epochs: int  # at most; stops when the validation loss has not improved for `patience` epochs
    patience: int
    batch_size: int
    lr: float  # Adam
    pca_dim: int  # frames are PCA-reduced (fitted on the training frames) and standardised
    centre: bool  # each video's mean frame removed first (FrameSpace)
    n_high: int | None = None  # the video model's events (None: a training video's most sentences)
    # prior weights (frames) of the readout's adaptation of the templates to each video's own frames,
    # chosen on the validation videos (models/event_alignment.adapted_segmentation); None: as decoded
    adapt_priors: tuple[float | None, ...] = (None, 0.0, 2.0, 8.0, 32.0)
    # the transcript's weight against the video model's squared error, chosen on the validation videos
    text_weights: tuple[float, ...] = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0)
    transcript_only: bool = False  # with commentary: the transcript model alone (no video expert)
    n_frames: int | None = None  # frames per video (the frame-count ablation; None: all)
    ckpt_dir: str | Path | None = None  # the checkpoint folder (None: kept in memory)
    curves: CurveLog | None = None  # per-epoch curves
    name: str = "sherlock"  # the progress and error label

    def __post_init__(self):
        self.net: Sherlock | None = None  # the video model, or the only model
        self.transcript: Sherlock | None = None  # with commentary and cross-decoding
        self.space: FrameSpace | None = None
        self.adapt: float | None = None
        self.text_weight = 0.0

    @property
    def with_comment(self) -> bool:
        return self.model.with_comment

    def _train(self, cfg: SherlockConfig, train, val, seed: int, part: str) -> tuple[Sherlock, dict]:
        """Train one model (with two experts, `part` names its sub-folder and curves run)."""
        import time

        t0 = time.time()
        sub = part if self.transcript_expert and not self.transcript_only else ""
        curves = self.curves
        if curves is not None and sub:
            curves = replace(curves, run=f"{curves.run}/{sub}".strip("/"))
        net, hist = train_sherlock(
            cfg,
            train,
            val,
            self.space,
            None if self.ckpt_dir is None else Path(self.ckpt_dir) / sub,
            SherlockTraining(
                self.epochs,
                self.batch_size,
                self.lr,
                seed,
                self.n_frames,
                patience=self.patience,
                desc="/".join(x for x in (self.name, sub, f"seed{seed}") if x),
                curves=curves,
            ),
        )
        best = int(np.argmin(hist["val_frame_loss"]))
        epochs_run = len(hist["val_loss"])
        return net, {
            "epochs_run": epochs_run,
            "best_epoch": best + 1,
            "best_val_loss": round(float(hist["val_loss"][best]), 4),
            "best_val_frame_loss": round(float(hist["val_frame_loss"][best]), 4),
            "stopped": "plateau" if epochs_run < self.epochs else "epoch_cap",
            "train_seconds": round(time.time() - t0, 1),
        }

    @property
    def transcript_expert(self) -> bool:
        return self.model.with_comment and self.model.cross_decoding

    def _choose(self, attr: str, options, labelled: list[EventVideo], level: int) -> dict[str, float]:
        """Set `attr` to the option with the best mean validation TW-IoU at K = the sentences."""
        from models.segmentation.metrics import tw_iou

        scores = {}
        for o in options:
            setattr(self, attr, o)
            scores[str(o)] = round(
                float(np.mean([tw_iou(self.predict_ends(v), v.gt_ends[level]) for v in labelled])), 4
            )
        setattr(self, attr, options[int(np.argmax(list(scores.values())))])
        return scores

    def fit(self, train: list[EventVideo], val: list[EventVideo], level: int, seed: int) -> dict:
        """Train the model(s), then choose the readout's adaptation prior and (with commentary) the
        transcript's weight on the validation videos' level-`level` events; returns {"n_high",
        "adapt", "text_weight", "val_tw_iou": {...}, "epochs_run", "best_epoch", "best_val_loss",
        "best_val_frame_loss", "stopped", "train_seconds"[, "transcript": the same for it]}."""
        labelled = [v for v in val if v.gt_ends.get(level)]
        if not labelled:
            raise ValueError(
                f"{self.name}: choosing the readout needs validation videos with level-{level} events"
            )
        self.space = FrameSpace(train, self.pca_dim, seed, self.centre)
        n_high = self.n_high or max(v.n_sentences for v in train)
        two = self.transcript_expert and not self.transcript_only
        video_model = replace(self.model, with_comment=False) if two else self.model
        cfg = model_config(train, self.space, n_high, self.lows_per_high, video_model)
        self.transcript = None
        self.net, info = self._train(cfg, train, val, seed, "video")
        self.text_weight = 0.0
        info.update(
            n_high=n_high, val_tw_iou={"adapt": self._choose("adapt", self.adapt_priors, labelled, level)}
        )
        info["adapt"] = self.adapt
        if two:
            tcfg = model_config(train, self.space, n_high, self.lows_per_high, self.model)
            self.transcript, info["transcript"] = self._train(tcfg, train, val, seed, "transcript")
            info["val_tw_iou"]["text_weight"] = self._choose(
                "text_weight", self.text_weights, labelled, level
            )
        info["text_weight"] = self.text_weight
        return info

    def predict(self, video: EventVideo, ks=()) -> dict:
        """{"high": ends at K = the video's sentences, "low": ends, k: ends for each k in ks, "alpha"}."""
        if self.net is None:
            raise ValueError(f"{self.name} must be fitted first")
        k_sent = video.n_sentences
        own = self.net.transcript_readout  # a single transcript model (no video expert)
        out = predict_ends(
            self.net, video, self.space, self.n_frames, tuple(ks) + (() if own else (k_sent,)), self.adapt
        )
        if own:
            return out
        out["high"] = out[k_sent] if k_sent in ks else out.pop(k_sent)
        if self.transcript is not None and self.text_weight > 0:
            out.update(self._guided(video, ks))
        return out

    def _guided(self, video: EventVideo, ks) -> dict:
        """The two experts' events: "high" (K = the sentences) and the least-squares grouping at
        each k in ks of the decoded sequence [video model's ; sqrt(weight) x the assigned sentence
        template]."""
        from models.sherlock.event_alignment import change_point_ends, guided_change_point_ends

        b = make_batch([video], self.space, self.n_frames)
        L, nw = int(b["frame_len"][0]), int(b["word_len"][0])
        x = b["frames"][0, :L].double().numpy()  # (T, D)
        decoded = self.net.decoded_sequence(b["frames"][0], L, self.adapt)  # (T, D)
        P = self.transcript.prototypes(b["frames"][0], L, b["words"][0, :nw], b["sent_ids"][0, :nw])
        P = P.high.double().numpy()  # (N, D) one template per sentence
        cost = ((x[:, None, :] - P[None]) ** 2).sum(-1)  # (T, N)
        ends = guided_change_point_ends(decoded, cost, self.text_weight)
        labels = np.repeat(np.arange(len(ends)), np.diff(np.concatenate([[0], ends])))
        joint = np.concatenate([decoded, np.sqrt(self.text_weight) * P[labels]], 1)  # (T, 2D)
        scale = video.length / L
        out = {"high": ends, **{int(k): change_point_ends(joint, int(k)) for k in ks}}
        return {
            k: sorted({min(video.length, max(1, int(round(e * scale)))) for e in v} | {video.length})
            for k, v in out.items()
        }

    def predict_ends(self, video: EventVideo) -> list[int]:
        return self.predict(video)["high"]
