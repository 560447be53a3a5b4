"""Video2Skill evaluations: long-horizon dynamics RMSE (Table 6.1) and unsupervised analogies.

Dynamics: every model gets the start state s_0 and the whole action sequence of an unseen window
(T states, T-1 actions) and predicts s_1..s_{T-1}; Video2Skill in one pass (eq. 6.4's model fed all
actions at once), the baselines autoregressively. `horizon_rmse` is the RMSE over the first h
predicted states (s_1..s_h), all state dimensions, in the NORMALISED state space (training-window
mean / std per dimension; constant dimensions keep scale 1).

Analogies: human events are the video encoder's K events of each human video; robot skills are
the video encoder's K events of f_s(robot state window). Every robot event is matched to its
nearest human event (Euclidean, in the shared latent space; with `center`, each domain's mean event
is subtracted first, which removes the offset between the domains so that one human event does
not become every robot event's neighbour -- the "hub" problem of cross-domain retrieval). `retrieval_consistency` measures
whether that matching carries task structure: with N(r) the set of human events matched by the
K events of robot window r,
    score = mean Jaccard(N(r), N(r')) over pairs of the same task from different episodes
          - mean Jaccard(N(r), N(r')) over pairs of different tasks.
Positive: windows of one task are explained by the same human events more than windows of other
tasks are; 0: no relation. The shuffled baseline scores the same latents with the window <-> latent
assignment permuted (its value is the noise floor of the score).
"""

from __future__ import annotations

import numpy as np
import torch

from models.core.soft_dtw import dtw_path, squared_l2


def horizon_rmse(pred: np.ndarray, true: np.ndarray, horizons: dict[str, int]) -> dict[str, float]:
    """pred, true (N, H+1, ds) with index 0 the given start state -> {name: RMSE over steps 1..h};
    a horizon of 0 (or beyond H) means the full window."""
    if pred.shape != true.shape:
        raise ValueError(f"prediction {pred.shape} and truth {true.shape} differ")
    H = true.shape[1] - 1
    out = {}
    for name, h in horizons.items():
        h = H if h <= 0 or h > H else h
        out[name] = float(np.sqrt(np.mean((pred[:, 1 : h + 1] - true[:, 1 : h + 1]) ** 2)))
    return out


def predict_video2skill(
    model, states: np.ndarray, actions: np.ndarray, batch_size: int = 128, steps: list[int] | None = None
) -> np.ndarray:
    """Video2Skill's dynamics on normalised windows: (N, T, ds), (N, T-1, da) -> (N, T, ds), in one
    pass over the whole action sequence (non-causal); with `steps`, only the states at those indices
    (N, len(steps), ds) of that one pass."""
    out = []
    with torch.no_grad():
        for b in range(0, len(states), batch_size):
            s0 = torch.from_numpy(states[b : b + batch_size, 0])
            out.append(model.predict_states(s0, torch.from_numpy(actions[b : b + batch_size])).numpy())
    full = np.concatenate(out)
    return full if steps is None else full[:, steps]


def predict_video2skill_causal(
    model, states: np.ndarray, actions: np.ndarray, batch_size: int = 128, steps: list[int] | None = None
) -> np.ndarray:
    """As predict_video2skill, but state h comes from the first h actions only (no future action);
    with `steps`, only the states at those prefix lengths (N, len(steps), ds)."""
    was_training = model.training
    model.eval()
    out = []
    with torch.no_grad():
        for b in range(0, len(states), batch_size):
            s0 = torch.from_numpy(states[b : b + batch_size, 0])
            a = torch.from_numpy(actions[b : b + batch_size])
            out.append(model.predict_states_causal(s0, a, steps).numpy())
    model.train(was_training)
    return np.concatenate(out)


def predict_baseline(
    model, states: np.ndarray, actions: np.ndarray, steps: list[int] | None = None
) -> np.ndarray:
    """A one-step model rolled out from s_0 over the actions: (N, T, ds), or (N, len(steps), ds)."""
    full = model.rollout(torch.from_numpy(states[:, 0]), torch.from_numpy(actions)).numpy()
    return full if steps is None else full[:, steps]


def validation_steps(horizon: int, stride: int) -> list[int]:
    """The prefix lengths a validation score reads: every `stride`-th of 1..horizon and the last."""
    return sorted({*range(stride, horizon + 1, stride), horizon})


def steps_rmse(pred: np.ndarray, true: np.ndarray, steps: list[int]) -> float:
    """pred (N, len(steps), ds) against the true states at those steps of true (N, H+1, ds)."""
    return float(np.sqrt(np.mean((pred - true[:, steps]) ** 2)))


def aggregate(values: list[float]) -> dict[str, float]:
    """Mean and standard error (sample std / sqrt(n); 0 for one seed) over seeds."""
    v = np.asarray(values, np.float64)
    se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0
    return {"mean": round(float(v.mean()), 4), "se": round(se, 4), "n_seeds": len(v)}


# ---------------------------------------------------------------------------------------------
# Analogies
# ---------------------------------------------------------------------------------------------
def human_events(backbone, space, videos, segments) -> dict[str, np.ndarray]:
    """The K events of each human video, each with the motion primitive and caption at the centre
    of the frames it explains (the events decode to frames, aligned to the input by hard DTW)."""
    from models.sherlock.training import make_batch

    Z, motion, caption, video, slot, frames = [], [], [], [], [], []
    K, F = backbone.cfg.n_events, backbone.cfg.frames_per_event
    with torch.no_grad():
        for v in videos:
            b = make_batch([v], space)
            z = backbone.encode_video(b["frames"])  # (1, K, d)
            dec = backbone.decode_video(z)  # (1, K*F, Df)
            scale = 1.0 / dec.shape[-1]
            _, path = dtw_path(squared_l2(dec * scale**0.5, b["frames"] * scale**0.5)[0])
            seg = segments[
                (segments["episode_index"] == v.episode_index)
                & (segments["level"] == segments["level"].max())
            ]
            for k in range(K):
                matched = path[(path[:, 0] >= k * F) & (path[:, 0] < (k + 1) * F), 1]
                lo, hi = int(matched.min()), int(matched.max()) + 1
                c = (lo + hi) // 2
                row = seg[(seg["start_frame"] <= c) & (seg["end_frame"] > c)]
                motion.append(str(row["motion"].iloc[0]) if len(row) and "motion" in row else "none")
                caption.append(str(row["sentence"].iloc[0]) if len(row) else "")
                video.append(v.episode_index), slot.append(k), frames.append(f"{lo}-{hi}")
            Z.append(z[0].numpy())
    return {
        "z": np.concatenate(Z),
        "motion": np.array(motion),
        "caption": np.array(caption),
        "video": np.array(video),
        "slot": np.array(slot),
        "frames": np.array(frames),
    }


def center_domains(h: dict, z_robot: np.ndarray) -> tuple[dict, np.ndarray]:
    """Human events and robot skills (N, K, d), each minus its own domain's mean event."""
    return {**h, "z": h["z"] - h["z"].mean(0)}, z_robot - z_robot.reshape(-1, z_robot.shape[-1]).mean(0)


def robot_events(model, states: np.ndarray, batch_size: int = 128) -> np.ndarray:
    """(N, T, ds) normalised windows -> (N, K, d) skill latents through f_s and the video encoder."""
    with torch.no_grad():
        return np.concatenate(
            [
                model.skills_from_states(torch.from_numpy(states[b : b + batch_size])).numpy()
                for b in range(0, len(states), batch_size)
            ]
        )


def nearest(query: np.ndarray, bank: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, d), (m, d) -> index (n,) and Euclidean distance (n,) of each query's nearest bank row."""
    d2 = (query**2).sum(1)[:, None] + (bank**2).sum(1)[None] - 2.0 * query @ bank.T
    i = d2.argmin(1)
    return i, np.sqrt(np.maximum(d2[np.arange(len(i)), i], 0.0))


def retrieval_consistency(matched: np.ndarray, task: np.ndarray, episode: np.ndarray) -> dict[str, float]:
    """matched (N, K) human-event ids per robot window -> same-task / different-task mean Jaccard and
    their difference (the score; see the module docstring)."""
    sets = [set(m.tolist()) for m in matched]
    same, diff = [], []
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            if episode[i] == episode[j]:
                continue
            jac = len(sets[i] & sets[j]) / len(sets[i] | sets[j])
            (same if task[i] == task[j] else diff).append(jac)
    s, d = float(np.mean(same)) if same else 0.0, float(np.mean(diff)) if diff else 0.0
    return {"score": round(s - d, 4), "same_task_jaccard": round(s, 4), "different_task_jaccard": round(d, 4)}


def analogy_table(h: dict, z_robot: np.ndarray, windows, per_task: int) -> list[dict]:
    """The closest robot-event / human-event pairs, `per_task` per robot task (one per window)."""
    N, K, _ = z_robot.shape
    idx, dist = nearest(z_robot.reshape(N * K, -1), h["z"])
    idx, dist = idx.reshape(N, K), dist.reshape(N, K)
    T = windows.states.shape[1]
    rows = []
    for task in sorted(set(windows.task.tolist())):
        ws = np.flatnonzero(windows.task == task)
        best_k = dist[ws].argmin(1)
        for w in ws[np.argsort(dist[ws, best_k])][:per_task]:
            k = int(dist[w].argmin())
            j = int(idx[w, k])
            lo = int(windows.start[w]) + k * T // K
            rows.append(
                {
                    "robot_task": task,
                    "robot_episode": int(windows.episode[w]),
                    "robot_frames": f"{lo}-{lo + max(1, T // K)}",
                    "robot_event": k,
                    "human_video": int(h["video"][j]),
                    "human_event": int(h["slot"][j]),
                    "human_frames": str(h["frames"][j]),
                    "human_motion": str(h["motion"][j]),
                    "human_caption": str(h["caption"][j]),
                    "distance": round(float(dist[w, k]), 4),
                }
            )
    return rows


def analogy_scores(h: dict, z_robot: np.ndarray, windows, seed: int) -> dict[str, dict]:
    N, K, _ = z_robot.shape
    idx, _ = nearest(z_robot.reshape(N * K, -1), h["z"])
    real = retrieval_consistency(idx.reshape(N, K), windows.task, windows.episode)
    perm = np.random.default_rng(seed).permutation(N)
    idx_s, _ = nearest(z_robot[perm].reshape(N * K, -1), h["z"])
    shuffled = retrieval_consistency(idx_s.reshape(N, K), windows.task, windows.episode)
    return {"real": real, "shuffled": shuffled}


def tsne_figure(
    h: dict, z_by_task: dict[str, np.ndarray], path, seed: int, max_points: int, title: str
) -> None:
    """t-SNE of human events (coloured by motion primitive, dots) and robot skills (by task, crosses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    g = np.random.default_rng(seed)
    hi = g.permutation(len(h["z"]))[: max_points // 2]
    rz = np.concatenate(list(z_by_task.values()))
    rt = np.concatenate([[t] * len(z) for t, z in z_by_task.items()])
    ri = g.permutation(len(rz))[: max_points // 2]
    X = np.concatenate([h["z"][hi], rz[ri]])
    Y = TSNE(2, perplexity=min(30, len(X) // 4), random_state=seed, init="pca").fit_transform(X)
    fig, ax = plt.subplots(figsize=(9, 7))
    nh = len(hi)
    cmap = plt.get_cmap("tab10")
    for c, m in enumerate(sorted(set(h["motion"][hi].tolist()))):
        s = h["motion"][hi] == m
        ax.scatter(Y[:nh][s, 0], Y[:nh][s, 1], s=8, color=cmap(c % 10), alpha=0.6, label=f"human: {m}")
    cmap2 = plt.get_cmap("tab20")
    for c, t in enumerate(sorted(set(rt.tolist()))):
        s = rt[ri] == t
        ax.scatter(Y[nh:][s, 0], Y[nh:][s, 1], s=14, marker="x", color=cmap2(c % 20), label=f"robot: {t}")
    ax.set_title(title)
    ax.legend(fontsize=6, ncol=2, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def rmse_figure(metrics: dict, horizons: list[str], methods: list[str], budget: str, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.arange(len(horizons))
    for m in methods:
        mean = [metrics[h][m][budget]["mean"] for h in horizons]
        se = [metrics[h][m][budget]["se"] for h in horizons]
        ax.errorbar(x, mean, yerr=se, marker="o", capsize=3, label=m)
    ax.set_xticks(x, horizons)
    ax.set_yscale("log")
    ax.set_ylabel("RMSE (normalised state space)")
    ax.set_title(f"Long-horizon dynamics on unseen windows ({budget.replace('_', ' ')})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def sweep_figure(sweep: dict, sizes: list[str], methods: list[str], path) -> None:
    """Full-horizon test RMSE (mean +- 95% interval of the seed mean) against the robot fitting windows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [sweep[s]["fit_windows"]["mean"] for s in sizes]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in methods:
        if not all(m in sweep[s]["dynamics_rmse"]["full"] for s in sizes):
            continue  # trained at some sizes only (the non-causal variant)
        r = [sweep[s]["dynamics_rmse"]["full"][m]["converged"] for s in sizes]
        ax.errorbar(
            x, [v["mean"] for v in r], yerr=[1.96 * v["se"] for v in r], marker="o", capsize=3, label=m
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())  # the sizes alone label the axis
    ax.set_xticks(x, [f"{s}\n({v:.0f})" if s == "all" else s for s, v in zip(sizes, x, strict=True)])
    ax.set_xlabel("robot fitting windows")
    ax.set_ylabel("full-horizon RMSE (normalised state)")
    ax.set_title("Causal dynamics on unseen windows against robot data")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
