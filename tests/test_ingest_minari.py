"""Minari ingestion: datasets written by minari.DataCollector, N+1 observations, Dict flattening."""

import gymnasium as gym
import numpy as np
import pytest

from pipelines.data.v3_layout import V3Dataset
from pipelines.ingest.minari_dir import ingest_minari
from pipelines.inspect.validate import validate


class ToyReach(gym.Env):
    """A point that moves by its action; Dict observation with a state vector and a camera image."""

    def __init__(self, horizon=12):
        self.observation_space = gym.spaces.Dict(
            {
                "agent": gym.spaces.Dict({"pos": gym.spaces.Box(-10, 10, (3,), np.float32)}),
                "camera": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8),
            }
        )
        self.action_space = gym.spaces.Box(-1, 1, (3,), np.float32)
        self.horizon = horizon

    def _obs(self):
        img = np.zeros((16, 16, 3), np.uint8)
        img[..., 0] = np.uint8(self.t * 20)
        return {"agent": {"pos": self.pos.astype(np.float32)}, "camera": img}

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.t = self.np_random.normal(size=3), 0
        return self._obs(), {}

    def step(self, action):
        self.pos = self.pos + action
        self.t += 1
        return self._obs(), -float(np.linalg.norm(self.pos)), False, self.t >= self.horizon, {}


@pytest.fixture
def minari_dataset(tmp_path, monkeypatch):
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    env = minari.DataCollector(ToyReach())
    actions = []
    for ep in range(3):
        env.reset(seed=ep)
        done = False
        while not done:
            a = env.action_space.sample()
            actions.append(a)
            _, _, term, trunc, _ = env.step(a)
            done = term or trunc
    ds = env.create_dataset(dataset_id="efm/toyreach-v0", algorithm_name="random", author="efm tests")
    return tmp_path / "minari" / "efm" / "toyreach-v0", ds, np.asarray(actions)


def test_round_trip(minari_dataset, tmp_path, read_lerobot, provenance_ok):
    path, src, actions = minari_dataset
    out = tmp_path / "out"
    summary = ingest_minari(path, out, fps=10)
    assert summary["episodes"] == 3
    feats = V3Dataset(out).features
    assert {"observation.agent.pos", "observation.images.camera", "action"} <= set(feats)
    back = read_lerobot(out)
    np.testing.assert_allclose(back["action"], actions, atol=1e-6)
    eps = list(src.iterate_episodes())
    # N+1 observations per episode in Minari -> N frames: the last observation is dropped.
    want_pos = np.concatenate([e.observations["agent"]["pos"][:-1] for e in eps])
    np.testing.assert_allclose(back["observation.agent.pos"], want_pos, atol=1e-6)
    want_red = np.concatenate([e.observations["camera"][:-1, 0, 0, 0] for e in eps]) / 255.0
    np.testing.assert_allclose(back["observation.images.camera"][:, 0, 8, 8], want_red, atol=4 / 255)
    assert back["task"][0] == "efm/toyreach-v0"
    side = provenance_ok(out, "step")
    assert side["source_file"].tolist() == ["data/main_data.hdf5"] * 3
    assert side["source_record"].tolist() == [f"episode {e.id}" for e in eps]
    assert side["source_end"].tolist() == [len(e.rewards) for e in eps]
    assert all(c.ok for c in validate(out))


def test_not_a_minari_folder(tmp_path):
    from pipelines.ingest.common import IngestError

    (tmp_path / "x").mkdir()
    with pytest.raises(IngestError, match="not a Minari dataset"):
        ingest_minari(tmp_path / "x", tmp_path / "out")
    with pytest.raises(FileNotFoundError, match="no such Minari"):
        ingest_minari(tmp_path / "nope", tmp_path / "out")
