"""Planted shared skills: a human corpus and a robot whose dynamics are the same by construction, to
gate Video2Skill's transfer before it meets real corpora (tests/test_video2skill_planted.py).

A latent point p in R^`latent_dim` moves by p_{t+1} = p_t + step * B a_t under actions a_t in
R^`action_dim` (B fixed, from `seed`). Actions come from skills: a library of `n_skills` action vectors;
a sequence chains skills of random durations (`skill_len`), each step its skill's vector plus noise.
    human video:  frames  x_t = M_v p_t + noise        (T frames, T in `video_len`)
                  words   w_t = M_w a_t + noise        (the commentary narrates every command: T-1 words)
    robot window: states  s_t = M_s p_t + noise        (`window` states, `window` - 1 actions a_t)
M_v, M_w, M_s are fixed random linear maps. A backbone pretrained on the human corpus has seen the
dynamics (words -> frames) in another embedding; the robot's adapters only need to learn linear maps
into and out of it, so with few robot windows pretraining must help here. Everything comes from `seed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SkillSpec:
    latent_dim: int = 3
    action_dim: int = 4
    state_dim: int = 12
    frame_dim: int = 32
    word_dim: int = 16
    n_skills: int = 6
    skill_len: tuple[int, int] = (4, 12)  # steps per skill, inclusive
    video_len: tuple[int, int] = (80, 120)  # frames per human video, inclusive
    window: int = 32  # robot states per window
    step: float = 0.15  # latent displacement per unit action
    action_noise: float = 0.1
    obs_noise: float = 0.02  # on frames, words and states


@dataclass
class SharedSkills:
    """Human videos (lists of (T, frame_dim) frames and (T-1, word_dim) words) and robot windows
    (N, window, state_dim) states and (N, window - 1, action_dim) actions, from one dynamics."""

    frames: list[np.ndarray]
    words: list[np.ndarray]
    states: np.ndarray
    actions: np.ndarray


class _World:
    def __init__(self, spec: SkillSpec, seed: int):
        g = np.random.default_rng([seed, 0])
        self.spec = spec
        self.B = g.normal(size=(spec.latent_dim, spec.action_dim)) / np.sqrt(spec.action_dim)
        self.skills = np.clip(g.normal(size=(spec.n_skills, spec.action_dim)), -1.5, 1.5)
        self.Mv = g.normal(size=(spec.frame_dim, spec.latent_dim))
        self.Mw = g.normal(size=(spec.word_dim, spec.action_dim))
        self.Ms = g.normal(size=(spec.state_dim, spec.latent_dim))

    def sequence(self, g: np.random.Generator, T: int) -> tuple[np.ndarray, np.ndarray]:
        """T latent points (T, latent_dim) and the T-1 actions between them."""
        s = self.spec
        acts = []
        while len(acts) < T - 1:
            k = int(g.integers(s.n_skills))
            n = int(g.integers(s.skill_len[0], s.skill_len[1] + 1))
            acts.extend(self.skills[k] + g.normal(size=(n, s.action_dim)) * s.action_noise)
        A = np.asarray(acts[: T - 1])  # (T-1, da)
        p0 = g.normal(size=s.latent_dim) * 0.5
        P = np.concatenate([p0[None], p0 + np.cumsum(s.step * A @ self.B.T, 0)])  # (T, latent)
        return P, A


def shared_skills(spec: SkillSpec, n_videos: int, n_windows: int, seed: int) -> SharedSkills:
    """`n_videos` human videos and `n_windows` robot windows of one planted world (`seed`)."""
    w = _World(spec, seed)
    g = np.random.default_rng([seed, 1])
    frames, words = [], []
    for _ in range(n_videos):
        P, A = w.sequence(g, int(g.integers(spec.video_len[0], spec.video_len[1] + 1)))
        frames.append((P @ w.Mv.T + g.normal(size=(len(P), spec.frame_dim)) * spec.obs_noise).astype(np.float32))
        words.append((A @ w.Mw.T + g.normal(size=(len(A), spec.word_dim)) * spec.obs_noise).astype(np.float32))
    S, A = [], []
    for _ in range(n_windows):
        P, a = w.sequence(g, spec.window)
        S.append(P @ w.Ms.T + g.normal(size=(len(P), spec.state_dim)) * spec.obs_noise)
        A.append(a)
    return SharedSkills(frames, words, np.asarray(S, np.float32), np.asarray(A, np.float32))


def video_batch(frames: list[np.ndarray], words: list[np.ndarray]) -> dict:
    """Padded backbone batch: frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,)."""
    import torch

    T, L = max(len(f) for f in frames), max(len(w) for w in words)
    F = np.zeros((len(frames), T, frames[0].shape[1]), np.float32)
    W = np.zeros((len(words), L, words[0].shape[1]), np.float32)
    for i, (f, w) in enumerate(zip(frames, words, strict=True)):
        F[i, : len(f)], W[i, : len(w)] = f, w
    return {
        "frames": torch.from_numpy(F),
        "frame_len": torch.tensor([len(f) for f in frames]),
        "words": torch.from_numpy(W),
        "word_len": torch.tensor([len(w) for w in words]),
    }
