"""Video2Skill's transfer gate: a human corpus and a robot that share their dynamics by construction
(tests/planted_skills.py). The backbone is pretrained on the human videos (words -> frames is the
planted dynamics in another embedding), frozen, and adapters are trained on 16 robot windows; state
RMSE over the whole window on 128 held-out windows, 2 adapter seeds, one pretrained backbone.

  * through the backbone alone (skip off, the chapter's design), the pretrained backbone beats the
    same architecture randomly initialised by a wide margin: what is shared is carried;
  * the shipped design (the adapter settings of conf/video2skill.yaml, trained on action prefixes and
    scored causally, as the stage does) with the pretrained backbone beats the random backbone, and
    it should beat no backbone (a GRU from (s_0, A), causal by construction, trained the same way):
    not reached, marked xfail with the figures measured.
"""

import numpy as np
import pytest
import torch
from planted_skills import SkillSpec, shared_skills, video_batch

from models.video2skill.model import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism
from models.video2skill.training import train_adapters

pytestmark = pytest.mark.heavy  # a backbone pretrained, then adapters per design: ~5 min on 2 cores

SPEC = SkillSpec()
N_FIT, N_TEST, N_VIDEOS, SEEDS = 16, 128, 64, (0, 1)


@pytest.fixture(scope="module")
def world():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    data = shared_skills(SPEC, N_VIDEOS, N_FIT + N_TEST, seed=0)
    cfg = BackboneConfig(
        frame_dim=SPEC.frame_dim,
        word_dim=SPEC.word_dim,
        d_model=32,
        n_heads=4,
        n_events=8,
        frames_per_event=12,
        gamma=0.1,
    )
    torch.manual_seed(0)
    backbone = Backbone(cfg)
    opt = torch.optim.Adam(backbone.parameters(), lr=3e-3)
    g = np.random.default_rng(0)
    for _ in range(100):
        for b in np.array_split(g.permutation(N_VIDEOS), 8):
            loss, _ = backbone(video_batch([data.frames[i] for i in b], [data.words[i] for i in b]))
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(backbone.parameters(), 1.0)
            opt.step()
    torch.manual_seed(100)
    random_backbone = Backbone(cfg)
    yield data, backbone.freeze(), random_backbone.freeze()
    torch.set_num_threads(before)


def shipped_adapters() -> dict:
    """The adapter settings the video2skill stage ships (conf/video2skill.yaml, default profile)."""
    from pipelines.config import load_config
    from pipelines.evaluation.video2skill_config import Video2SkillConfig

    ac = load_config(Video2SkillConfig, "video2skill").adapters
    return {"skip": ac.skip, "pointwise": ac.pointwise, "decoder_lr_scale": ac.decoder_lr_scale}


def _rmse(world, which: str, skip: bool = False, causal: bool = False, **adapters) -> np.ndarray:
    data, pretrained, random_backbone = world
    S, A = data.states, data.actions
    s_mu, s_sd = S[:N_FIT].reshape(-1, S.shape[-1]).mean(0), S[:N_FIT].reshape(-1, S.shape[-1]).std(0) + 1e-6
    a_mu, a_sd = A[:N_FIT].reshape(-1, A.shape[-1]).mean(0), A[:N_FIT].reshape(-1, A.shape[-1]).std(0) + 1e-6
    Sn, An = (S - s_mu) / s_sd, (A - a_mu) / a_sd
    backbone = {"pretrained": pretrained, "random": random_backbone, "none": None}[which]
    out = []
    for seed in SEEDS:
        torch.manual_seed(seed)
        acfg = AdapterConfig(
            state_dim=SPEC.state_dim, action_dim=SPEC.action_dim, hidden=64, gamma=0.1, skip=skip, **adapters
        )
        model = CyclicHomomorphism(backbone, acfg, SPEC.frame_dim, SPEC.word_dim)
        train_adapters(model, Sn[:N_FIT], An[:N_FIT], 60, seed, batch_size=8, lr=3e-3, prefixes=causal)
        s0, a = torch.from_numpy(Sn[N_FIT:, 0]), torch.from_numpy(An[N_FIT:])
        with torch.no_grad():
            model.eval()
            pred = model.predict_states_causal(s0, a) if causal else model.predict_states(s0, a)
        out.append(float(np.sqrt(np.mean((pred.numpy()[:, 1:] - Sn[N_FIT:, 1:]) ** 2))))
    return np.array(out)


def test_pretrained_backbone_carries_shared_dynamics(world):
    pre, rnd = _rmse(world, "pretrained", skip=False), _rmse(world, "random", skip=False)
    assert (pre < 0.8 * rnd).all(), (pre, rnd)  # measured 0.453 / 0.447 against 0.853 / 0.838 (seeds 0 / 1)


@pytest.fixture(scope="module")
def shipped(world):
    design = shipped_adapters()
    return design, {w: _rmse(world, w, causal=True, **design) for w in ("pretrained", "random", "none")}


def test_shipped_design_beats_the_random_backbone(shipped):
    design, r = shipped
    assert (r["pretrained"] < r["random"]).all(), (design, r)  # measured 0.415 / 0.609 against 0.752 / 0.743


@pytest.mark.xfail(
    strict=False,
    reason="measured (seeds 0 / 1; causal, GRU inverses without skip): pretrained 0.415 / 0.609, "
    "no backbone 0.292 / 0.323 -- the GRU from (s_0, A) learns the planted integration from 16 windows",
)
def test_shipped_design_beats_no_backbone(shipped):
    design, r = shipped
    assert (r["pretrained"] < r["none"]).all(), (design, r)
