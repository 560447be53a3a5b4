"""SherlockSegmentation and SherlockConfig defaults are the shipped settings of conf/sherlock.yaml, so
the method constructed with no arguments is the one the stage runs."""

from dataclasses import fields
from pathlib import Path

import yaml

from models.sherlock import SherlockConfig
from models.sherlock_training import SherlockSegmentation

CONF = yaml.safe_load((Path(__file__).resolve().parent.parent / "conf" / "sherlock.yaml").read_text())


def test_segmentation_defaults_are_the_shipped_ones():
    m = SherlockSegmentation()
    assert m.name == "sherlock_with_comment" and m.with_comment
    for key in ("lows_per_high", "epochs", "patience", "batch_size", "lr", "pca_dim"):
        assert getattr(m, key) == CONF[key], key
    assert m.centre == CONF["centre_frames"]
    assert SherlockSegmentation(with_comment=False).name == "sherlock_without_comment"


def test_model_defaults_are_the_shipped_ones():
    defaults = {f.name: f.default for f in fields(SherlockConfig)}
    for key, value in CONF["model"].items():
        assert defaults[key] == value, key
