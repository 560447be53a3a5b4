"""Figures of stage robogpt (PNG): validation windows with the model's predicted frames beside the
true ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from models.robogpt.model import RoboGPT
from models.robogpt.training import WindowSampler


def sample_figure(model: RoboGPT, val: WindowSampler, path: Path, seed: int, n: int = 4) -> None:
    """Rows of validation windows: the K inputs, then predicted | true for up to 6 future frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed + 7)
    b = val.batch(rng, n)
    with torch.no_grad():
        pred = model.frames(model.predict(b["past"], b["text"]), b["past"][:, -1])  # (B, H, 3, S, S)
    shown = np.unique(np.linspace(0, b["future"].shape[1] - 1, min(6, b["future"].shape[1])).astype(int))
    cols = b["past"].shape[1] + 2 * len(shown)
    fig, axes = plt.subplots(n, cols, figsize=(1.3 * cols, 1.4 * n), squeeze=False)
    for r in range(n):
        k_in, s = b["past"].shape[1], val.stride
        images = [(b["past"][r, k], f"in t-{(k_in - 1 - k) * s}") for k in range(k_in)]
        for j in shown:
            images += [(pred[r, j], f"pred t+{(j + 1) * s}"), (b["future"][r, j], f"true t+{(j + 1) * s}")]
        for c, (img, title) in enumerate(images):
            axes[r, c].imshow(img.permute(1, 2, 0).clamp(0, 1).numpy())
            axes[r, c].set_axis_off()
            if r == 0:
                axes[r, c].set_title(title, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
