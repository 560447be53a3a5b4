"""Policies from self-contained checkpoints, driven with raw camera frames and observations.

    policy = load_policy("checkpoints/bc/demos_3/robogpt_2to1/drawer-open-v3/seed_0")
    policy.reset()
    actions = policy.act(frames, obs, ids)  # (B, H, W, 3) uint8 renders, (B, 39) observations,
                                            # (B,) env ids (for policies with memory) -> (B, 4) in [-1, 1]

Kinds: "bc" (BCPolicy), "idm" (section 7.3: RoboGPT predicts h(x_{t+1}) from the last two frames
and the instruction; Omega maps (h(x_t), prediction) to a_t) and "expert" (Metaworld's scripted
policy, which reads the state only).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from models.bc.policy import BCPolicy, PolicyConfig
from models.core.checkpoint_io import load_checkpoint, unprefixed
from models.robogpt.model import InverseDynamics, RoboGPT, RoboGPTConfig

PROPRIO_DIMS = 4  # Metaworld obs[:4]: hand xyz + gripper opening


def _resize(frames: np.ndarray, size: int) -> np.ndarray:
    from pipelines.data.episode_arrays import resize_frames

    return resize_frames(frames, size)


def _images(frames: np.ndarray, size: int) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, S, S) float in [0, 1], channels-last in memory (the layout the
    runners' conv nets are kept in: about 30% faster CPU inference than NCHW, measured here)."""
    x = torch.from_numpy(np.ascontiguousarray(_resize(frames, size)))  # (B, S, S, 3)
    return x.permute(0, 3, 1, 2).float().div_(255.0).contiguous(memory_format=torch.channels_last)


class _Normaliser:
    def __init__(self, meta: dict):
        self.a_mean, self.a_std = (np.asarray(meta["action_stats"][k], np.float32) for k in ("mean", "std"))
        ps = meta.get("proprio_stats")
        self.p = (
            None if ps is None else (np.asarray(ps["mean"], np.float32), np.asarray(ps["std"], np.float32))
        )

    def proprio(self, obs: np.ndarray) -> torch.Tensor | None:
        if self.p is None:
            return None
        return torch.from_numpy(((obs[:, :PROPRIO_DIMS] - self.p[0]) / self.p[1]).astype(np.float32))

    def action(self, y: torch.Tensor) -> np.ndarray:
        return np.clip(y.numpy() * self.a_std + self.a_mean, -1.0, 1.0)


class BCRunner:
    def __init__(self, tensors: dict, meta: dict):
        self.meta = meta
        self.net = BCPolicy(PolicyConfig(**meta["policy"]))
        self.net.load_state_dict(tensors)
        self.net.eval().to(memory_format=torch.channels_last)
        self.norm = _Normaliser(meta)
        self.size = meta["policy"]["image_size"]
        self.needs_frames = self.net.needs_images  # proprioception-only policies are not rendered for

    def reset(self) -> None:
        pass

    @torch.inference_mode()
    def act(self, frames: np.ndarray | None, obs: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
        images = _images(frames, self.size) if self.needs_frames else None
        return self.norm.action(self.net(images, self.norm.proprio(obs)))


class IDMRunner:
    def __init__(self, tensors: dict, meta: dict):
        self.meta = meta
        self.predictor = RoboGPT(RoboGPTConfig(**meta["robogpt"]))
        self.predictor.load_state_dict(unprefixed("robogpt", tensors))
        self.omega = InverseDynamics(**meta["omega"])
        self.omega.load_state_dict(unprefixed("omega", tensors))
        self.predictor.eval().to(memory_format=torch.channels_last)
        self.omega.eval()
        self.text = tensors["text"].float()[None]  # (1, text_dim): the instruction's embedding
        self.norm = _Normaliser(meta)
        self.size = meta["robogpt"]["image_size"]
        self.prev: dict[int, torch.Tensor] = {}

    needs_frames = True

    def reset(self) -> None:
        self.prev = {}

    @torch.inference_mode()
    def act(self, frames: np.ndarray, obs: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
        x = _images(frames, self.size)  # (B, 3, S, S)
        ids = np.arange(len(x)) if ids is None else ids
        prev = torch.stack(
            [self.prev.get(int(i), x[k]) for k, i in enumerate(ids)]
        )  # t = 0: the frame itself
        self.prev.update({int(i): x[k] for k, i in enumerate(ids)})
        past = torch.stack([prev, x], 1)  # (B, 2, 3, S, S)
        z_next = self.predictor.next_embedding(past, self.text.expand(len(x), -1))  # (B, emb)
        z_t = self.predictor.encoder(x)
        return self.norm.action(self.omega(z_t, z_next, self.norm.proprio(obs)))


class ExpertRunner:
    """The scripted expert (reads the state; frames are ignored)."""

    def __init__(self, task: str):
        from pipelines.evaluation.metaworld_env import expert_policy

        self.task, self.policy, self.meta = task, expert_policy(task), {"kind": "expert", "task": task}

    needs_frames = False

    def reset(self) -> None:
        pass

    def act(self, frames: np.ndarray | None, obs: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
        return np.stack([np.clip(self.policy.get_action(o), -1.0, 1.0) for o in obs])


def load_policy(folder: str | Path):
    """A runner for the checkpoint folder (or "expert:<task>" for the scripted expert)."""
    if isinstance(folder, str) and folder.startswith("expert:"):
        return ExpertRunner(folder.split(":", 1)[1])
    tensors, meta, _ = load_checkpoint(folder)
    kind = meta.get("kind")
    if kind == "bc":
        return BCRunner(tensors, meta)
    if kind == "idm":
        return IDMRunner(tensors, meta)
    raise ValueError(f"{folder}: unknown policy kind {kind!r} (bc | idm)")
