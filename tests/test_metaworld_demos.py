"""The Metaworld demonstration stage: real scripted-expert rollouts written through LeRobot."""

import numpy as np
import pytest

from pipelines.data.demo_subsets import load_subset, read_subsets
from pipelines.data.lerobot_writer import read_efm_episodes
from pipelines.data.v3_layout import V3Dataset
from pipelines.evaluation.metaworld_env import MetaworldEnv, expert_policy, task_sentences
from pipelines.inspect.validate import validate


def test_dataset_contents(smoke_demos, smoke_cfg, read_lerobot, provenance_ok):
    root, summary = smoke_demos
    data = read_lerobot(root)
    n_eps = len(smoke_cfg.tasks) * smoke_cfg.episodes_per_task
    assert summary["episodes_written"] == n_eps  # reach and drawer-open experts always succeed
    assert data["observation.state"].shape[1:] == (39,)
    assert data["action"].shape[1:] == (4,)
    h, w = smoke_cfg.image_size
    for cam in smoke_cfg.cameras:
        assert data[f"observation.images.{cam}"].shape[1:] == (3, h, w)
    sentences = task_sentences()
    assert set(data["task"]) == {sentences[t] for t in smoke_cfg.tasks}
    meta = read_efm_episodes(root)
    assert list(meta.columns[:3]) == ["episode_index", "record", "length"]
    assert meta["success"].all() and (meta["env_seed"] == smoke_cfg.env_seed).all()
    # every episode ends with success recorded on its last frames
    ep_idx = data["episode_index"]
    for e in range(n_eps):
        succ = data["next.success"][ep_idx == e]
        assert succ[-1]
        for cam in smoke_cfg.cameras:  # no black frames (the EGL context pitfall)
            assert data[f"observation.images.{cam}"][ep_idx == e].mean() > 0.1, (e, cam)
    side = provenance_ok(root, "step")
    assert side["source_file"].tolist() == [f"metaworld/{t}" for t in meta["task"]]
    assert side["source_record"].tolist() == [
        f"env_seed {smoke_cfg.env_seed}, placement {p}" for p in meta["placement"]
    ]
    assert all(c.ok for c in validate(root)), [c.problems for c in validate(root)]


def test_images_upright_and_match_simulator(smoke_demos, smoke_cfg):
    """Frame 0 of an episode equals a fresh render of the same placement (within codec error)."""
    root, _ = smoke_demos
    meta = read_efm_episodes(root)
    row = meta.iloc[0]
    env = MetaworldEnv(row["task"], int(row["env_seed"]), smoke_cfg.cameras, tuple(smoke_cfg.image_size))
    env.reset(int(row["placement"]))
    rendered = env.render()
    env.close()
    ds = V3Dataset(root)
    for cam, img in rendered.items():
        decoded = next(ds.episode_frames(f"observation.images.{cam}", 0, [0]))
        err = np.abs(decoded.astype(float) - img.astype(float)).mean()
        flipped = np.abs(decoded.astype(float) - img[::-1, ::-1].astype(float)).mean()
        assert err < 6.0 and err < flipped, (cam, err, flipped)


def test_two_envs_in_one_process_render_their_own_scene():
    """Two rendering envs in one process (the EGL pitfall): each frame equals its task rendered alone."""
    alone = {}
    for task in ("reach-v3", "drawer-open-v3"):
        env = MetaworldEnv(task, 0, ["corner"], (48, 48))
        env.reset(0)
        alone[task] = env.render()["corner"]
        env.close()
    a = MetaworldEnv("reach-v3", 0, ["corner"], (48, 48))
    b = MetaworldEnv("drawer-open-v3", 0, ["corner"], (48, 48))
    a.reset(0)
    b.reset(0)
    for _ in range(2):
        fa, fb = a.render()["corner"], b.render()["corner"]
        assert np.abs(fa.astype(int) - alone["reach-v3"]).mean() < 1.0
        assert np.abs(fb.astype(int) - alone["drawer-open-v3"]).mean() < 1.0
    a.close()
    b.close()


def test_first_frame_after_reset_does_not_depend_on_the_previous_episode():
    """Metaworld moves the goal on reset without updating its drawn position: an env that ran another
    placement first must still render placement 2's first frame exactly as a fresh env does, and its
    physics must not change (the same observations after the same actions)."""
    fresh = MetaworldEnv("push-v3", 0, ["corner"], (128, 128))
    obs_fresh = fresh.reset(2)
    first = fresh.render()["corner"]
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 4))
    after_fresh = [fresh.step(a).observation for a in actions]
    used = MetaworldEnv("push-v3", 0, ["corner"], (128, 128))
    used.reset(3)
    for a in actions:
        used.step(a)
    used.render()
    obs_used = used.reset(2)
    assert np.array_equal(used.render()["corner"], first)
    assert np.array_equal(obs_used, obs_fresh)
    assert np.array_equal(np.stack([used.step(a).observation for a in actions]), np.stack(after_fresh))
    fresh.close()
    used.close()


def test_subsets_nested_disjoint_and_seeded(smoke_demos, smoke_cfg):
    root, _ = smoke_demos
    subsets = read_subsets(root)
    assert set(subsets) == {"1_demo", "3_demos", "held_out"}
    meta = read_efm_episodes(root).set_index("episode_index")
    for task in smoke_cfg.tasks:
        one, three, held = (subsets[n]["episodes"][task] for n in ("1_demo", "3_demos", "held_out"))
        assert len(one) == 1 and len(three) == 3 and one[0] in three
        assert not set(three) & set(held)
        assert all(meta.loc[e, "task"] == task for e in three + held)
    assert load_subset(root, "3_demos", tasks=["reach-v3"]) == sorted(
        subsets["3_demos"]["episodes"]["reach-v3"]
    )
    with pytest.raises(KeyError, match="available"):
        load_subset(root, "5_demos")


def test_failed_expert_episodes_are_dropped_and_counted(tmp_path, smoke_cfg):
    from pipelines.evaluation.expert_demos import record_dataset as run

    # 20 steps are too few for the drawer-open expert: every episode fails and is dropped.
    cfg = smoke_cfg.replace(
        tasks=["reach-v3", "drawer-open-v3"],
        episodes_per_task=2,
        max_steps=20,
        cameras=["corner"],
        subsets={"seed": 0, "demos": [1]},
    )
    with pytest.raises(ValueError, match="drawer-open-v3: 0 usable episodes"):
        run(cfg, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not list(tmp_path.iterdir())


def test_expert_actions_are_replayable():
    """The recorded actions reproduce the recorded states when replayed from the same placement."""
    env = MetaworldEnv("reach-v3", 0)
    pol = expert_policy("reach-v3")
    obs = env.reset(3)
    states, actions = [obs], []
    for _ in range(30):
        a = np.clip(pol.get_action(obs), -1, 1)
        obs = env.step(a).observation
        actions.append(a)
        states.append(obs)
    obs = env.reset(3)
    for t, a in enumerate(actions):
        obs = env.step(a).observation
        np.testing.assert_allclose(obs, states[t + 1], atol=1e-9)
