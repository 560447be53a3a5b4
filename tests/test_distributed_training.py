"""Every training loop under `accelerate launch` with 2 CPU processes (gloo) follows the 1-process
loss curve for the same global batch, and a checkpoint of the 2-process run resumes in 1 process."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECK = str(ROOT / "scripts" / "train_check.py")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "EFM_TORCH_THREADS": "1",
        "EFM_MIXED_PRECISION": "no",
        "CUDA_VISIBLE_DEVICES": "",
        "PYTHONPATH": str(ROOT),
    }
    for k in ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(k, None)
    return env


def run_check(out: Path, procs: int, *extra: str, expect: int = 0) -> dict:
    if procs == 1:
        cmd = [sys.executable, CHECK]
    else:
        # on a machine without GPUs, accelerate's --multi_gpu starts torchrun workers that use gloo
        cmd = [
            sys.executable,
            "-m",
            "accelerate.commands.launch",
            "--multi_gpu",
            "--num_processes",
            str(procs),
            "--num_machines",
            "1",
            "--mixed_precision",
            "no",
            "--dynamo_backend",
            "no",
            "--main_process_port",
            str(_free_port()),
            CHECK,
        ]
    r = subprocess.run(
        [*cmd, "--out", str(out), *extra], env=_env(), capture_output=True, text=True, timeout=900
    )
    assert r.returncode == expect or (expect and r.returncode != 0), r.stdout[-3000:] + r.stderr[-3000:]
    return json.loads(out.read_text()) if out.exists() else {}


@pytest.fixture(scope="module")
def one_process(tmp_path_factory):
    d = tmp_path_factory.mktemp("one")
    return run_check(d / "out.json", 1, "--ckpt", str(d / "ckpt"))


@pytest.mark.heavy  # accelerate launch with 2 processes: minutes on 2 cores
def test_two_processes_follow_the_one_process_curve(one_process, tmp_path):
    two = run_check(tmp_path / "out.json", 2, "--ckpt", str(tmp_path / "ckpt"))
    assert two["world_size"] == 2 and one_process["world_size"] == 1
    expected = {
        "sherlock",
        "video2skill_backbone",
        "video2skill_adapters",
        "dynamics_pe",
        "robogpt",
        "bc_robogpt_cnn",
        "bc_efficientnet",
        "idm",
    }
    assert expected <= set(one_process["models"]), one_process["models"].keys()
    for name in expected:
        a, b = one_process["models"][name], two["models"][name]
        assert len(a["loss"]) == len(b["loss"]) > 1, name
        np.testing.assert_allclose(b["loss"], a["loss"], rtol=2e-4, atol=1e-5, err_msg=name)
        assert a["loss"][-1] != a["loss"][0], f"{name}: the loss did not move, the check would be vacuous"


@pytest.mark.heavy
def test_distributed_checkpoint_resumes_in_one_process(one_process, tmp_path):
    ckpt = tmp_path / "ckpt"
    crashed = run_check(
        tmp_path / "crash.json",
        2,
        "--only",
        "sherlock",
        "robogpt",
        "--ckpt",
        str(ckpt),
        "--crash-after-epochs",
        "2",
        expect=3,
    )
    assert all("crashed" in crashed["models"][m] for m in ("sherlock", "robogpt")), crashed
    resumed = run_check(tmp_path / "resumed.json", 1, "--only", "sherlock", "robogpt", "--ckpt", str(ckpt))
    for name in ("sherlock", "robogpt"):
        np.testing.assert_allclose(
            resumed["models"][name]["loss"],
            one_process["models"][name]["loss"],
            rtol=2e-4,
            atol=1e-5,
            err_msg=name,
        )
        np.testing.assert_allclose(
            resumed["models"][name]["val"],
            one_process["models"][name]["val"],
            rtol=2e-4,
            atol=1e-5,
            err_msg=name,
        )


def test_job_pool_stages_refuse_a_multi_process_launch(monkeypatch, capsys):
    from pipelines.cli import main

    monkeypatch.setenv("WORLD_SIZE", "2")
    assert main(["stage", "sherlock"]) == 2
    assert "not data-parallel" in capsys.readouterr().err
