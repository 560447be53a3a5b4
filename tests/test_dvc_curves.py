"""Training curves are DVC-native: every training stage declares its `curves/` folder (DVCLive's
layout, written by `fit` through models.core.train_curves) as plots and metrics; in a throwaway git + DVC
project whose one stage trains through efm's `fit`, `dvc exp run -S` makes an experiment that
`dvc exp show --json` lists with its changed param and its metrics, and `dvc plots diff` overlays
a curve of two revisions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
DVC_BIN = Path(sys.executable).parent / "dvc"
TRAINING_STAGES = ("sherlock", "robogpt", "bc", "video2skill")  # the stages that train through fit()


def _entries(body: dict, key: str) -> dict[str, dict]:
    out = {}
    for e in body.get(key, []):
        ((path, opts),) = e.items() if isinstance(e, dict) else ((e, {}),)
        out[path] = opts or {}
    return out


@pytest.mark.parametrize("stage", TRAINING_STAGES)
def test_training_stage_declares_its_curves(stage):
    body = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][stage]
    plots, metrics = _entries(body, "plots"), _entries(body, "metrics")
    curves = f"${{paths.{stage}}}/curves/plots/metrics"
    assert curves in plots, f"{stage}: {curves} is not a plot"
    assert plots[curves] == {"cache": False, "x": "step", "template": "linear"}
    assert f"${{paths.{stage}}}/curves/metrics.json" in metrics
    from import_graph import closure, import_graph, project_modules

    modules = project_modules()  # the stage module and the pipelines code it imports (stages only wire)
    code = [
        modules[m] for m in closure(f"pipelines.stages.{stage}", import_graph()) if m.startswith("pipelines.")
    ]
    writes = [p for p in code if '"curves"' in p.read_text() and "write_summary(" in p.read_text()]
    assert writes, f"{stage}: does not write curves/ and its summary"


TRAIN = textwrap.dedent('''\
    """A tiny regression trained through efm's fit, its curves in DVCLive's layout under live/."""
    import numpy as np
    import torch
    import yaml

    from models.core.train_curves import CurveLog, write_summary
    from models.core.train_engine import TrainConfig, fit

    p = yaml.safe_load(open("params.yaml"))["train"]
    torch.set_num_threads(1)
    torch.manual_seed(0)
    X = torch.randn(32, 3, generator=torch.Generator().manual_seed(0))
    Y = X @ torch.tensor([[1.0], [-2.0], [0.5]])
    model = torch.nn.Linear(3, 1)

    def train_epoch(epoch, net, opt, engine):
        losses = []
        for i in np.array_split(np.random.default_rng([0, epoch]).permutation(32), 4):
            losses.append(engine.step(torch.nn.functional.mse_loss(net(X[i]), Y[i]), opt))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        with torch.no_grad():
            return {"val_loss": float(torch.nn.functional.mse_loss(model(X), Y))}

    fit(model, torch.optim.SGD(model.parameters(), lr=p["lr"]),
        TrainConfig(p["epochs"], monitor="val_loss", progress=False, curves=CurveLog("live", "toy/seed_0")),
        train_epoch, validate)
    write_summary("live")
''')

DVC_YAML = textwrap.dedent("""\
    stages:
      train:
        cmd: python train.py
        deps: [train.py]
        params: [train.lr, train.epochs]
        metrics:
          - live/metrics.json:
              cache: false
        plots:
          - live/plots/metrics:
              cache: false
              x: step
              template: linear
""")


@pytest.mark.heavy
def test_exp_run_set_param_shows_in_exp_show_and_plots_diff_overlays(tmp_path):
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "train.py").write_text(TRAIN)
    (proj / "dvc.yaml").write_text(DVC_YAML)
    (proj / "params.yaml").write_text("train:\n  lr: 0.1\n  epochs: 3\n")
    who = {
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@t",
    }
    env = {
        **os.environ,
        **who,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": str(ROOT),
        "DVC_NO_ANALYTICS": "1",
        "DO_NOT_TRACK": "1",
        "HF_HUB_OFFLINE": "1",
    }

    def run(*args):
        r = subprocess.run(args, cwd=proj, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{args}: {r.stdout}\n{r.stderr}"
        return r.stdout

    def dvc(*args):
        return run(str(DVC_BIN), *args)

    run("git", "init", "-q")
    dvc("init", "-q")
    dvc("config", "core.analytics", "false")
    dvc("repro")
    curve = proj / "live" / "plots" / "metrics" / "toy" / "seed_0" / "val_loss.tsv"
    base = curve.read_bytes()
    assert base.decode().splitlines()[0] == "step\tval_loss" and len(base.decode().splitlines()) == 4
    run("git", "add", "-A")
    run("git", "commit", "-q", "-m", "baseline")

    # an experiment with another learning rate
    dvc("exp", "run", "-S", "train.lr=0.02", "-n", "low-lr")
    shown = json.loads(dvc("exp", "show", "--json"))
    exps = {}
    for commit in shown:
        for e in [commit, *(commit.get("experiments") or [])]:
            for rev in e.get("revs", [e]):
                data = rev.get("data") or {}
                exps[rev.get("name") or data.get("rev")] = data
    assert "low-lr" in exps, sorted(exps)
    data = exps["low-lr"]
    assert data["params"]["params.yaml"]["data"]["train"]["lr"] == 0.02
    summary = data["metrics"]["live/metrics.json"]["data"]["toy"]["seed_0"]
    assert summary["step"] == 3 and summary["val_loss"] > 0 and summary["train_loss"] > 0

    # the workspace (the experiment applied) against the baseline commit: one curve, two sources
    dvc("exp", "apply", "low-lr")
    assert curve.read_bytes() != base
    diff = json.loads(dvc("plots", "diff", "HEAD", "--json"))
    assert not diff.get("errors"), diff["errors"]
    (plot,) = diff["data"]["live/plots/metrics/toy/seed_0/val_loss.tsv"]  # one chart, both revisions in it
    assert (
        set(plot["revisions"]) == {"HEAD", "workspace"}
        and plot["content"]["encoding"]["x"]["field"] == "step"
    )
    values = plot["content"]["data"]["values"]
    for rev, text in (("HEAD", base), ("workspace", curve.read_bytes())):
        want = [tuple(line.split("\t")) for line in text.decode().splitlines()[1:]]
        assert [(r["step"], r["val_loss"]) for r in values if r["rev"] == rev] == want, rev
