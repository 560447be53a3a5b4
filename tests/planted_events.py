"""Planted-events videos: a corpus where the true events are known by construction, to gate an event
model before it meets a real corpus (SHERLock's fast loop; tests/test_sherlock_planted.py).

A vocabulary of `n_types` event types; type k has a frame prototype mu_k ~ N(0, I_D) * frame_scale and
`words_per_event` word prototypes omega_k,j ~ N(0, I_Dw). A video draws K distinct types in a random
order (K fixed, or uniform in k_range) and random event lengths (a Dirichlet share of T, each at least
`min_len`), T uniform in t_range. Frame t of event k:
    x_t = mu_k + drift_k * (s - 1/2) + offset_video + noise,   s in [0, 1) the position inside the event
with drift_k ~ N(0, I) * drift_scale (per occurrence), offset_video ~ N(0, I) * offset_scale and
noise ~ N(0, I) * noise_scale. Word j of event k: omega_k,j + N(0, I) * word_noise. The words
follow the events in order (like a commentary of K sentences of `words_per_event` words).

`frame_scale` sets how much the frames alone reveal: at 1 an exact least-squares change point finds
the events; at ~0.15 (with noise 1 in 96 dimensions) it falls to uniform's level while the words stay
distinct, so only a model that reads the events' types from the words and looks for those types'
frames can find the boundaries (the paper's mechanism for commentary). Everything comes from `seed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.sherlock.event_video import EventVideo


@dataclass(frozen=True)
class PlantedSpec:
    n_types: int = 16  # event vocabulary
    k_range: tuple[int, int] = (4, 4)  # events per video, inclusive
    t_range: tuple[int, int] = (80, 140)  # frames per video, inclusive
    min_len: int = 8  # shortest event (frames)
    frame_dim: int = 96
    word_dim: int = 32
    words_per_event: int = 3
    frame_scale: float = 1.0  # prototype size against noise_scale
    drift_scale: float = 0.3
    offset_scale: float = 0.3
    noise_scale: float = 1.0
    word_noise: float = 0.3
    concentration: float = 2.0  # Dirichlet concentration of the event lengths (larger: more equal)


@dataclass
class PlantedCorpus:
    train: list[EventVideo]
    val: list[EventVideo]
    test: list[EventVideo]
    frame_prototypes: np.ndarray  # (n_types, frame_dim)
    word_prototypes: np.ndarray  # (n_types, words_per_event, word_dim)


def _lengths(rng: np.random.Generator, T: int, K: int, min_len: int, concentration: float) -> np.ndarray:
    free = T - K * min_len
    if free < 0:
        raise ValueError(f"T = {T} frames cannot hold {K} events of >= {min_len} frames")
    share = rng.dirichlet(np.full(K, concentration))
    extra = np.floor(share * free).astype(int)
    extra[: free - extra.sum()] += 1  # the rounding remainder, one frame each to the first events
    return min_len + extra  # (K,), sums to T


def planted_video(
    index: int, spec: PlantedSpec, mu: np.ndarray, omega: np.ndarray, rng: np.random.Generator
) -> EventVideo:
    """One planted video (its label: the event types in order, e.g. "3-11-0-7")."""
    K = int(rng.integers(spec.k_range[0], spec.k_range[1] + 1))
    T = int(rng.integers(spec.t_range[0], spec.t_range[1] + 1))
    types = rng.choice(spec.n_types, size=K, replace=False)
    lengths = _lengths(rng, T, K, spec.min_len, spec.concentration)
    offset = rng.normal(size=spec.frame_dim) * spec.offset_scale
    frames, words = [], []
    for k, n in zip(types, lengths, strict=True):
        s = (np.arange(n) / n - 0.5)[:, None]  # (n, 1) position inside the event, centred
        drift = rng.normal(size=spec.frame_dim) * spec.drift_scale
        frames.append(mu[k] + s * drift + offset + rng.normal(size=(n, spec.frame_dim)) * spec.noise_scale)
        words.append(omega[k] + rng.normal(size=omega[k].shape) * spec.word_noise)
    return EventVideo(
        episode_index=index,
        frames=np.concatenate(frames).astype(np.float32),  # (T, frame_dim)
        words=np.concatenate(words).astype(np.float32),  # (K * words_per_event, word_dim)
        gt_ends={0: np.cumsum(lengths).astype(int).tolist()},
        subset=None,
        label="-".join(str(int(t)) for t in types),
        meta={"n_sentences": K, "types": [int(t) for t in types]},
        sentence_lengths=(spec.words_per_event,) * K,
    )


def planted_corpus(
    spec: PlantedSpec, n: tuple[int, int, int] = (140, 30, 40), seed: int = 0
) -> PlantedCorpus:
    """(train, val, test) planted videos of one vocabulary, all from `seed`."""
    rng = np.random.default_rng(seed)
    mu = rng.normal(size=(spec.n_types, spec.frame_dim)) * spec.frame_scale
    omega = rng.normal(size=(spec.n_types, spec.words_per_event, spec.word_dim))
    videos = [planted_video(i, spec, mu, omega, rng) for i in range(sum(n))]
    a, b = n[0], n[0] + n[1]
    return PlantedCorpus(videos[:a], videos[a:b], videos[b:], mu, omega)


def template_oracle_ends(video: EventVideo, corpus: PlantedCorpus) -> list[int]:
    """The ceiling for a model that knows the video's event types and their frame prototypes: the
    monotone assignment of frames to the true prototypes in order, by least squares."""
    from models.sherlock.event_alignment import monotone_segmentation

    mu = corpus.frame_prototypes[video.meta["types"]]  # (K, D)
    cost = ((video.frames[:, None, :] - mu[None]) ** 2).sum(-1)  # (T, K)
    return monotone_segmentation(cost)
