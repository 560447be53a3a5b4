"""The SHERLock methods are built from one place: conf/shared.yaml `sherlock_setup` (training settings
and model) with each method's or ablation's own changes (pipelines/evaluation/segmentation_methods.py),
and the shipped configs name only known methods under every profile."""

import shutil
from dataclasses import fields

import pytest

from models.sherlock.model import SherlockConfig
from pipelines.config import CONF_DIR, PROFILES, ConfigError, load_config
from pipelines.evaluation.segmentation_jobs import SherlockStageConfig, build_sherlock
from pipelines.evaluation.segmentation_methods import (
    ABLATIONS,
    FULL_MODEL,
    SHERLOCK_METHODS,
    frame_ablation_name,
    frames_of_ablation,
)

CONFIG_FIELDS = {f.name for f in fields(SherlockConfig)}


@pytest.mark.parametrize("profile", PROFILES)
def test_shipped_configs_load_under_every_profile(profile):
    cfg = load_config(SherlockStageConfig, "sherlock", profile=profile)
    assert FULL_MODEL in cfg.methods and set(cfg.methods) <= set(SHERLOCK_METHODS)
    assert cfg.setup.corpora and cfg.setup.seeds >= 1


def test_an_unknown_method_is_a_config_error(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    text = (conf / "sherlock.yaml").read_text().replace("  - sherlock_without_comment", "  - sherlock_typo")
    (conf / "sherlock.yaml").write_text(text)
    with pytest.raises(ConfigError, match="unknown SHERLock methods \\['sherlock_typo'\\]"):
        load_config(SherlockStageConfig, "sherlock", profile="default", conf_dir=conf)


@pytest.mark.parametrize("name", [*SHERLOCK_METHODS, *ABLATIONS])
def test_every_method_is_the_setup_with_its_own_changes(name):
    setup = load_config(SherlockStageConfig, "sherlock", profile="default").setup
    overrides = {**SHERLOCK_METHODS, **ABLATIONS}[name]
    assert set(overrides) <= CONFIG_FIELDS | {"transcript_only"}, overrides
    m = build_sherlock(setup, overrides, name=name)
    for key, value in setup.model.model_dump().items():
        assert getattr(m.model, key) == overrides.get(key, value), key
    for key in ("lows_per_high", "epochs", "patience", "batch_size", "lr", "pca_dim"):
        assert getattr(m, key) == getattr(setup, key), key
    assert m.centre == setup.centre_frames
    assert m.transcript_only == overrides.get("transcript_only", False)
    assert m.with_comment == ("without_comment" not in name and name != "non_hierarchical")
    assert build_sherlock(setup, overrides, batch_size=64).batch_size == 64  # a corpus's own batch size


def test_frame_ablation_names_round_trip():
    assert frames_of_ablation(frame_ablation_name(32)) == 32
    assert frames_of_ablation(FULL_MODEL) is None and frames_of_ablation("sherlock_three_levels") is None
