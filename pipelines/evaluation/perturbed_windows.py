"""Non-expert test windows from the simulator: the expert's actions with seeded noise, replayed in Metaworld.

For a recorded Metaworld episode (its metadata names task, env_seed and placement), the env is reset
to the same placement, the recorded actions are replayed up to the window's start, and from there
the window's T-1 actions are the recorded ones plus Gaussian noise (clipped to [-1, 1]); the states
are what the simulator returns. A dynamics model that only memorised expert behaviour (e.g. reads
the task off the start state and ignores the actions) is wrong on these windows.

    w = perturbed_windows(episodes, length=32, noise=0.5, seed=0)   # RobotWindows + replay_error

`replay_error` is the largest absolute difference between a replayed start state and the recorded
one: 0 when the simulator reproduces the recording; contact-rich tasks drift a little under the
float32-stored actions. The windows themselves are exact simulator trajectories from the replayed
state, so the drift does not bias them; it only means a window starts near, not at, a recorded state.
"""

from __future__ import annotations

import numpy as np

from pipelines.data.robot_windows import RobotWindows


def perturbed_windows(episodes, length: int, noise: float, seed: int, per_episode: int = 2):
    """`per_episode` windows of `length` states per episode (evenly spaced starts), from the
    simulator under perturbed actions -> (RobotWindows, replay_error)."""
    from pipelines.evaluation.metaworld_env import MetaworldEnv

    envs: dict[tuple[str, int], MetaworldEnv] = {}
    S, A, E, T0, K = [], [], [], [], []
    err = 0.0
    for ep in episodes:
        L = len(ep.states)
        if L < length or "placement" not in ep.meta:
            continue
        key = (ep.meta.get("task", ep.task), int(ep.meta.get("env_seed", 0)))
        if key not in envs:
            envs[key] = MetaworldEnv(key[0], key[1])
        env = envs[key]
        starts = np.linspace(0, L - length, per_episode).round().astype(int)
        for start in sorted(set(starts.tolist())):
            obs = env.reset(int(ep.meta["placement"]))
            for t in range(start):
                obs = env.step(ep.actions[t]).observation
            err = max(err, float(np.abs(obs - ep.states[start]).max()))
            g = np.random.default_rng([seed, ep.episode, start])
            acts = np.clip(
                ep.actions[start : start + length - 1]
                + noise * g.normal(size=(length - 1, ep.actions.shape[1])),
                -1,
                1,
            )
            states = [obs]
            for a in acts:
                states.append(env.step(a).observation)
            S.append(np.asarray(states, np.float32))
            A.append(acts.astype(np.float32))
            E.append(ep.episode), T0.append(start), K.append(ep.task)
    for env in envs.values():
        env.close()
    if not S:
        raise ValueError("no episode long enough with Metaworld metadata (task, env_seed, placement)")
    return RobotWindows(np.stack(S), np.stack(A), np.array(E), np.array(T0), np.array(K)), err
