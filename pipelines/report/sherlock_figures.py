"""SHERLock figures: predicted vs true segmentation timelines, and a t-SNE of low-level events
(`stage_figures`: stage sherlock's, per corpus)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from models.sherlock.training import FrameSpace, load_sherlock, make_batch
from pipelines.data.event_data import split_videos
from pipelines.evaluation.segmentation_jobs import corpus_videos
from pipelines.evaluation.segmentation_methods import FULL_MODEL
from pipelines.evaluation.sherlock_scoring import SENTENCES, CorpusResults
from pipelines.shared_config import SherlockSetup


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def timelines(videos, preds: dict[int, dict], level: int, path: Path, title: str, n: int = 6) -> None:
    """For a few test videos: true level-`level` segments above predicted high-level segments."""
    plt = _plt()
    by_ep = {v.episode_index: v for v in videos}
    eps = sorted(preds)[:n]
    fig, axes = plt.subplots(len(eps), 1, figsize=(10, 0.9 * len(eps) + 0.8), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, e in zip(axes[:, 0], eps, strict=True):
        v = by_ep[e]
        for row, ends in enumerate((v.gt_ends[level], preds[e]["high"])):
            start = 0
            for k, end in enumerate(ends):
                ax.barh(1 - row, end - start, left=start, color=cmap(k % 10), edgecolor="white", height=0.8)
                start = end
        ax.set_yticks([1, 0], ["true", "pred"], fontsize=7)
        ax.set_xlim(0, v.length)
        ax.set_title(f"episode {e}: {v.label}", fontsize=8, loc="left")
        ax.tick_params(axis="x", labelsize=7)
    axes[-1, 0].set_xlabel("frame")
    fig.suptitle(f"{title}: true vs predicted high-level events (test videos)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


@torch.no_grad()
def tsne_low_events(model, space, videos, path: Path, title: str, max_videos: int = 60) -> None:
    """t-SNE of the decoded low-level events z'^L of up to `max_videos` videos, coloured by the
    high-level event that unrolled them (under the transcript readout: the sentence, in order; else
    z'^L k belongs to high-level event k // (n_low / n_high))."""
    from sklearn.manifold import TSNE

    plt = _plt()
    vids = videos[:max_videos]
    batch = make_batch(vids, space)
    if model.transcript_readout:
        n = batch["n_sent"]
        d = model.text.decode(model.text.events(batch["words"], batch["sent_ids"], n))
        c = model.text.children_
        z = d.z_low if d.z_low is not None else model.text.events(batch["words"], batch["sent_ids"], n)
        keep = (torch.arange(z.shape[1])[None] < (n * c)[:, None]).reshape(-1).numpy()  # (V * N * c,)
        X = z.reshape(-1, z.shape[-1]).numpy()[keep]
        group = np.tile(np.arange(z.shape[1]) // c, len(vids))[keep]
    else:
        pad = torch.arange(batch["frames"].shape[1])[None] >= batch["frame_len"][:, None]
        enc = model.video.encode(batch["frames"], batch["frame_len"], pad)  # (V, n_low, d), (V, n_high, d)
        decoded = model.video.decode(enc.z_high, enc).z_low
        z_low = decoded if decoded is not None else enc.z_low  # (V, n_low, d): grouped by high-level event
        n_low, n_high = z_low.shape[1], model.cfg.n_high
        X = z_low.reshape(-1, z_low.shape[-1]).numpy()
        group = np.tile(np.arange(n_low) // max(1, n_low // n_high), len(vids))
    emb = TSNE(
        n_components=2, perplexity=min(30, max(5, len(X) // 10), len(X) - 1), random_state=0, init="pca"
    ).fit_transform(X)
    fig, ax = plt.subplots(figsize=(6, 5))
    sc = ax.scatter(emb[:, 0], emb[:, 1], c=group, cmap="tab10", s=8)
    ax.legend(*sc.legend_elements(), title="high-level event", fontsize=7, title_fontsize=7)
    ax.set_title(f"{title}: t-SNE of decoded low-level events", fontsize=9)
    ax.set_xticks([]), ax.set_yticks([])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def stage_figures(
    setup: SherlockSetup, methods: list[str], results: list[dict], checkpoints: Path, out: Path
) -> None:
    """Stage sherlock's figures of each corpus: timelines at K = the sentences and the t-SNE of the
    with-comment model's seed-0 run (of the first method when it did not run), from its jobs'
    `results` and its checkpoints."""
    method = FULL_MODEL if FULL_MODEL in methods else methods[0]
    for corpus, ccfg in setup.corpora.items():
        cr = CorpusResults(setup, corpus, results)
        loaded, videos = corpus_videos(ccfg, corpus, setup.centre_frames)
        preds = {
            v.episode_index: {"high": e}
            for v, e in zip(cr.test, cr.preds[method][SENTENCES][0]["test"], strict=True)
        }
        timelines(
            loaded, preds, ccfg.level, out / f"timelines_{corpus}.png", f"{corpus} ({method}, {SENTENCES})"
        )
        train = split_videos(videos, 0)[0]
        space = FrameSpace(train, setup.pca_dim, 0, setup.centre_frames)
        run = checkpoints / corpus / method / "seed_0"
        model = load_sherlock(run / "transcript" / "best" if (run / "transcript").is_dir() else run / "best")
        tsne_low_events(model, space, cr.test, out / f"tsne_low_events_{corpus}.png", corpus)
