"""`efm inspect show`: an episode as a contact sheet of frames plus state/action plots (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.data.v3_layout import V3Dataset


def show_episode(
    root: str | Path, episode: int, out_png: str | Path, n_frames: int = 8, out_mp4: str | Path | None = None
) -> Path:
    """Write the contact sheet + plots to `out_png` (and the episode's first camera to `out_mp4`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = V3Dataset(root)
    rows = ds.episode_rows(episode)
    if rows.empty:
        raise ValueError(f"{root}: no episode {episode} (episodes 0..{len(ds.episodes) - 1})")
    n = len(rows)
    picks = sorted(set(np.linspace(0, n - 1, min(n_frames, n)).round().astype(int).tolist()))
    cams = ds.video_keys
    plots = [k for k in ("observation.state", "action") if k in ds.features]
    fig = plt.figure(figsize=(2.0 * len(picks), 2.0 * len(cams) + 2.6 * len(plots)), constrained_layout=True)
    grid = fig.add_gridspec(
        len(cams) + len(plots), len(picks), height_ratios=[1] * len(cams) + [1.3] * len(plots)
    )
    for r, cam in enumerate(cams):
        frames = list(ds.episode_frames(cam, episode, picks))
        for c, (i, img) in enumerate(zip(picks, frames, strict=False)):
            ax = fig.add_subplot(grid[r, c])
            ax.imshow(img)
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"t={i}", fontsize=8)
            if c == 0:
                ax.set_ylabel(cam.removeprefix("observation.images."), fontsize=8)
    t = rows["frame_index"].to_numpy() / ds.fps
    for r, key in enumerate(plots):
        ax = fig.add_subplot(grid[len(cams) + r, :])
        arr = ds.column(key, rows)
        names = ds.features[key].get("names") or [str(i) for i in range(arr.shape[1])]
        for d in range(arr.shape[1]):
            ax.plot(t, arr[:, d], lw=1, label=str(names[d]) if arr.shape[1] <= 12 else None)
        ax.set_title(f"{key} ({arr.shape[1]} dims)", fontsize=9)
        ax.set_xlabel("time (s)")
        if arr.shape[1] <= 12:
            ax.legend(fontsize=6, ncol=6, loc="upper right")
    task = ds.tasks().set_index("task_index")["task"].get(int(rows["task_index"].iloc[0]), "")
    fig.suptitle(f"{Path(root).name} episode {episode}: {n} frames, task: {task}", fontsize=10)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
    if out_mp4 is not None and cams:
        _write_mp4(list(ds.episode_frames(cams[0], episode)), Path(out_mp4), ds.fps)
    return out_png


def _write_mp4(frames: list[np.ndarray], path: Path, fps: float) -> None:
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames[0].shape[:2]
    with av.open(str(path), "w") as out:
        stream = out.add_stream("h264", rate=int(round(fps)))
        stream.width, stream.height, stream.pix_fmt = w - w % 2, h - h % 2, "yuv420p"
        for img in frames:
            frame = av.VideoFrame.from_ndarray(
                np.ascontiguousarray(img[: h - h % 2, : w - w % 2]), format="rgb24"
            )
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


VIZ_EXTRA = "pip install -e '.[viz]' (efm's `viz` extra: lerobot[viz], i.e. rerun-sdk)"


def view_episode(root: str | Path, episode: int, rrd_dir: str | Path | None = None) -> Path | None:
    """Open one episode in LeRobot's own viewer (what `lerobot-dataset-viz` runs), or with `rrd_dir`
    write it there as a Rerun recording (`efm_<name>_episode_<k>.rrd`) and return its path.

    Raises UserError naming the extra to install when rerun-sdk is missing."""
    import importlib.util

    from pipelines.config import UserError

    if importlib.util.find_spec("rerun") is None:
        raise UserError(
            f"efm inspect view needs LeRobot's viewer (rerun-sdk), which is not installed: {VIZ_EXTRA}"
        )
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts.lerobot_dataset_viz import visualize_dataset

    root = Path(root)
    ds = LeRobotDataset(f"efm/{root.name}", root=root, episodes=[episode])
    rrd = visualize_dataset(
        ds,
        episode_index=episode,
        num_workers=0,
        save=rrd_dir is not None,
        output_dir=Path(rrd_dir) if rrd_dir is not None else None,
    )
    if rrd is not None:
        import rerun as rr

        rr.disconnect()  # closes the file: the recording is complete once this returns, not at exit
    return rrd
