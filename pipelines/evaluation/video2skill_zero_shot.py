"""Zero-shot skills (section 6.3.3-6.3.4): human events -> text decoder -> g_a -> Metaworld, open loop.

For each sample i: a human video's K visual events (a human event sequence, never seen with robot
data) are decoded by the frozen text decoder, resampled to T-1 steps and mapped to actions by g_a,
conditioned on the reset state of task `tasks[i % len(tasks)]` at a placement not used by the
demonstrations. The T-1 actions (de-normalised, clipped to [-1, 1]) run open loop.
Score (`ee_dtw`): hard DTW between the end-effector trajectory (T x 3, obs[:3], metres) and every
expert window of the same length (all windows, stride 1, of the robot dataset's states[:, :3]); the
cost of a path is the sum of Euclidean distances of its matched points, divided by T; the score of
a skill is its smallest such cost (the nearest expert segment); lower is closer to expert motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from pipelines.evaluation.video2skill_config import ZeroShotSettings


def expert_ee_windows(episodes, length: int) -> np.ndarray:
    """(M, length, 3) end-effector windows, stride 1, from RobotEpisodes' states[:, :3]."""
    out = [e.states[t : t + length, :3] for e in episodes for t in range(len(e.states) - length + 1)]
    return np.stack(out).astype(np.float64)


def nearest_dtw(traj: np.ndarray, bank: np.ndarray) -> float:
    """Smallest DTW cost / T of traj (T, 3) against every bank window (M, T, 3), vectorised over M."""
    T = len(traj)
    C = np.linalg.norm(bank[:, None, :, :] - traj[None, :, None, :], axis=-1)  # (M, T, T)
    R = np.full((len(bank), T + 1, T + 1), np.inf)
    R[:, 0, 0] = 0.0
    for i in range(1, T + 1):
        for j in range(1, T + 1):
            R[:, i, j] = C[:, i - 1, j - 1] + np.minimum(
                np.minimum(R[:, i - 1, j], R[:, i, j - 1]), R[:, i - 1, j - 1]
            )
    return float(R[:, T, T].min() / T)


def sample_human_events(backbone, space, videos, n: int, seed: int) -> torch.Tensor:
    """(n, K, d): the visual events of n human videos drawn without replacement (seeded)."""
    from models.sherlock.training import make_batch

    pick = np.random.default_rng(seed).choice(len(videos), size=min(n, len(videos)), replace=False)
    with torch.no_grad():
        return torch.cat(
            [backbone.encode_video(make_batch([videos[i]], space)["frames"]) for i in sorted(pick)]
        )


def run_actions(env, placement: int, actions: np.ndarray, render: bool = False):
    """Reset, run the actions open loop; -> end-effector trajectory (len+1, 3) and frames."""
    obs = env.reset(placement)
    ee, frames = [obs[:3].copy()], []
    if render:
        frames.append(env.render()["corner"])
    for a in actions:
        obs = env.step(np.clip(a, -1.0, 1.0)).observation
        ee.append(obs[:3].copy())
        if render:
            frames.append(env.render()["corner"])
    return np.stack(ee), frames


def zero_shot(
    models: dict,
    events: dict[str, torch.Tensor],
    tasks: list[str],
    zcfg: ZeroShotSettings,
    state_norm,
    action_norm,
    bank: np.ndarray,
    length: int,
    video_dir: Path | None,
    seed: int,
) -> dict[str, dict]:
    """models: name -> CyclicHomomorphism; events: name -> (n, K, d) events in that model's latent space.
    Also scores `random_actions` (uniform in [-1, 1]^4). Writes `videos` mp4s of the first model."""
    from pipelines.evaluation.metaworld_env import MetaworldEnv

    envs = {t: MetaworldEnv(t, zcfg.env_seed, cameras=[]) for t in tasks}
    g = np.random.default_rng(seed)
    plans: dict[str, list] = {name: [] for name in [*models, "random_actions"]}
    n = min(len(z) for z in events.values())
    for i in range(n):
        task, placement = tasks[i % len(tasks)], zcfg.placement + i // len(tasks)
        s0 = state_norm(envs[task].reset(placement)[None].astype(np.float32))
        for name, m in models.items():
            with torch.no_grad():
                a = m.actions_from_skills(events[name][i : i + 1], torch.from_numpy(s0), length - 1)[
                    0
                ].numpy()
            plans[name].append((task, placement, action_norm.inverse(a)))
        plans["random_actions"].append((task, placement, g.uniform(-1.0, 1.0, (length - 1, 4))))
    out = {}
    for name, runs in plans.items():
        scores = [nearest_dtw(run_actions(envs[t], p, a)[0], bank) for t, p, a in runs]
        out[name] = {
            "mean": round(float(np.mean(scores)), 4),
            "se": round(float(np.std(scores, ddof=1) / np.sqrt(len(scores))) if len(scores) > 1 else 0.0, 4),
            "n_skills": len(scores),
        }
    for e in envs.values():
        e.close()
    if video_dir is not None and zcfg.videos > 0:
        import imageio.v3 as iio

        video_dir.mkdir(parents=True, exist_ok=True)
        first = next(iter(models))
        for k, (t, p, a) in enumerate(plans[first][: zcfg.videos]):
            env = MetaworldEnv(t, zcfg.env_seed, cameras=["corner"], image_size=tuple(zcfg.image_size))
            _, frames = run_actions(env, p, a, render=True)
            env.close()
            iio.imwrite(
                video_dir / f"zero_shot_{k}_{t}.mp4", np.stack(frames), fps=10, plugin="pyav", codec="libx264"
            )
    return out


def zero_shot_skills(
    zcfg: ZeroShotSettings,
    human,
    models: dict,
    state_norm,
    action_norm,
    episodes,
    length: int,
    video_dir: Path,
) -> dict:
    """metrics.json `zero_shot_dtw`: skills from the held-out human videos' events through seed 0's
    adapters of the pretrained backbone (`video2skill`) and of the untrained one
    (models: video2skill, video2skill_random_backbone; human: a video2skill_backbone.HumanSide), on
    the robot dataset's tasks, against random actions."""
    events = {
        "video2skill": sample_human_events(human.backbone, human.space, human.test, zcfg.n_samples, 0),
        "untrained_backbone": sample_human_events(
            human.random_backbone, human.space, human.test, zcfg.n_samples, 0
        ),
    }
    by_backbone = {
        "video2skill": models["video2skill"],
        "untrained_backbone": models["video2skill_random_backbone"],
    }
    tasks = sorted({e.task for e in episodes})
    out = zero_shot(
        by_backbone,
        events,
        tasks,
        zcfg,
        state_norm,
        action_norm,
        expert_ee_windows(episodes, length),
        length,
        video_dir,
        seed=0,
    )
    out["measures"] = (
        "hard-DTW cost / T (metres) of the open-loop end-effector path to "
        "the nearest same-length expert window; lower is closer"
    )
    return out
