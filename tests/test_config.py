import json

import pytest

from pipelines.config import ConfigError, deep_merge, load_stage_config


def test_profiles_override_only_what_they_name():
    default = load_stage_config("metaworld_demos", profile="default")
    smoke = load_stage_config("metaworld_demos", profile="smoke")
    paper = load_stage_config("metaworld_demos", profile="paper")
    assert len(default["tasks"]) >= 10
    assert smoke["tasks"] == ["reach-v3", "drawer-open-v3"]
    assert smoke["fps"] == default["fps"]  # not overridden -> inherited
    assert paper["image_size"] == [224, 224]
    assert len(paper["tasks"]) == 31


def test_unknown_override_key_is_rejected(tmp_path):
    (tmp_path / "profiles").mkdir()
    (tmp_path / "s.yaml").write_text("a: 1\n")
    (tmp_path / "profile.yaml").write_text("profile: smoke\n")
    (tmp_path / "profiles" / "smoke.yaml").write_text("s:\n  b: 2\n")
    with pytest.raises(ConfigError, match="unknown keys \\['b'\\]"):
        load_stage_config("s", conf_dir=tmp_path)


def test_bad_yaml_names_the_file(tmp_path):
    (tmp_path / "s.yaml").write_text("a: [1,\n")
    with pytest.raises(ConfigError, match="s.yaml"):
        load_stage_config("s", profile="default", conf_dir=tmp_path)


def test_deep_merge():
    assert deep_merge({"a": {"b": 1, "c": 2}, "d": [1]}, {"a": {"b": 3}, "d": [2]}) == {
        "a": {"b": 3, "c": 2},
        "d": [2],
    }


def test_default_profile_overlay_is_empty():
    """conf/profiles/default.yaml only gives dvc.yaml a file to track for the default profile:
    load_stage_config never reads it, so it must hold no overrides (they would silently not apply)."""
    from pathlib import Path

    import yaml

    sections = yaml.safe_load(
        (Path(__file__).resolve().parent.parent / "conf/profiles/default.yaml").read_text()
    )
    assert sections and all(v == {} for v in sections.values()), sections


def test_cli_output_redirects_every_output(monkeypatch, tmp_path):
    """`efm stage NAME --output DIR`: the stage gets DIR for its main output and DIR/checkpoints for
    its checkpoints; without --output, the paths of conf/paths.yaml (as dvc.yaml has them)."""
    import importlib
    import types

    from pipelines import cli, run_timings
    from pipelines.config import Outputs, stage_output

    seen = []
    real = {name: importlib.import_module(name) for name in cli.STAGES.values()}

    def fake(name):  # the stage's own typed config, a run that only records its outputs
        return types.SimpleNamespace(
            Config=real[name].Config, run=lambda cfg, outputs, **kw: seen.append(outputs)
        )

    monkeypatch.setattr(importlib, "import_module", fake)
    monkeypatch.setattr(run_timings, "TIMINGS_DIR", tmp_path / "timings")
    assert cli.main(["stage", "bc", "--profile", "smoke", "--output", str(tmp_path / "x")]) == 0
    assert seen[-1] == Outputs(tmp_path / "x", tmp_path / "x" / "checkpoints")
    assert cli.main(["stage", "bc", "--profile", "smoke"]) == 0
    assert seen[-1] == Outputs(stage_output("bc"), stage_output("checkpoints") / "bc")
    assert cli.main(["stage", "embeddings", "--profile", "smoke", "--item", "human_corpus"]) == 0
    assert seen[-1].main == stage_output("embeddings") / "human_corpus"
    # runs at the configured paths record their run time (reports/timings/), redirected ones do not
    assert sorted(p.name for p in (tmp_path / "timings").iterdir()) == [
        "bc.json",
        "embeddings.human_corpus.json",
    ]
    assert json.loads((tmp_path / "timings" / "bc.json").read_text())["profile"] == "smoke"
