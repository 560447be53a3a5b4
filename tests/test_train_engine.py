"""`fit`, the one epoch loop: resume and extension equal an unbroken run, early stopping, best-by-validation."""

import numpy as np
import pytest
import torch

from models.core.train_curves import CurveLog, read_curve, summary, write_summary
from models.core.train_engine import TrainConfig, fit

torch.set_num_threads(1)
X = torch.randn(64, 3, generator=torch.Generator().manual_seed(0))
Y = X @ torch.tensor([[1.0], [-2.0], [0.5]])


def _run(tmp, epochs, patience=None, val=None, lr=0.05, calls=None, curves=None):
    torch.manual_seed(0)
    model = torch.nn.Sequential(torch.nn.Linear(3, 8), torch.nn.Dropout(0.2), torch.nn.Linear(8, 1))
    opt = torch.optim.Adam(model.parameters(), lr=lr)

    def train_epoch(epoch, net, opt, engine):
        if calls is not None:
            calls.append(epoch)
        order = np.random.default_rng([0, epoch]).permutation(len(X))
        losses = []
        for b in range(0, len(X), 16):
            i = order[b : b + 16]
            losses.append(engine.step(torch.nn.functional.mse_loss(net(X[i]), Y[i]), opt))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        if val is not None:  # a scripted validation curve
            return {"val_loss": val[len(calls or []) - 1] if calls is not None else 0.0}
        with torch.no_grad():
            return {"val_loss": float(torch.nn.functional.mse_loss(model(X), Y))}

    result = fit(
        model,
        opt,
        TrainConfig(
            epochs, monitor="val_loss", patience=patience, ckpt_dir=tmp, progress=False, curves=curves
        ),
        train_epoch,
        validate,
        run_key={"lr": lr},
    )
    return model, result


def _strip(history):
    return [{k: v for k, v in h.items() if k != "seconds"} for h in history]


def test_stopped_then_extended_equals_unbroken(tmp_path):
    full_model, full = _run(tmp_path / "a", 5)
    _, first = _run(tmp_path / "b", 2)
    calls = []
    model, ext = _run(tmp_path / "b", 5, calls=calls)
    assert ext.start_epoch == 2 and calls == [2, 3, 4]  # resumed: only epochs 3-5 ran
    assert ext.history[:2] == _strip(first.history)  # read back (checkpoints keep no run times)
    assert all("seconds" in h for h in ext.history[2:])  # the epochs this call ran are timed
    assert _strip(ext.history) == _strip(full.history)
    for a, b in zip(full_model.state_dict().values(), model.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert (ext.best, ext.best_epoch) == (full.best, full.best_epoch)
    # the same budget again: nothing left to do
    calls = []
    _, again = _run(tmp_path / "b", 5, calls=calls)
    assert calls == [] and _strip(again.history) == _strip(full.history)


def test_another_run_key_starts_clean(tmp_path):
    _run(tmp_path, 2)
    calls = []
    _, other = _run(tmp_path, 2, lr=0.01, calls=calls)
    assert other.start_epoch == 0 and calls == [0, 1]


def test_early_stopping_and_best_checkpoint(tmp_path):
    from models.core.checkpoint_io import load_checkpoint

    val = [5.0, 3.0, 4.0, 4.5, 1.0, 0.5]
    calls = []
    _, result = _run(tmp_path, 6, patience=2, val=val, calls=calls)
    assert result.stopped_early and calls == [0, 1, 2, 3]  # epochs 3 and 4 did not beat epoch 2
    assert (result.best, result.best_epoch) == (3.0, 2)
    _, meta, _ = load_checkpoint(tmp_path / "best")
    assert meta["epoch"] == 2 and meta["best_val_loss"] == 3.0
    calls = []
    _, again = _run(tmp_path, 6, patience=2, val=val, calls=calls)
    assert calls == [] and again.stopped_early  # a stopped run stays stopped


def test_in_memory_best_is_restored():
    torch.manual_seed(0)
    model = torch.nn.Linear(3, 1)
    snapshots = []

    def train_epoch(epoch, net, opt, engine):
        loss = engine.step(torch.nn.functional.mse_loss(net(X), Y), opt)
        snapshots.append({k: v.clone() for k, v in model.state_dict().items()})
        return {"train_loss": loss}

    curve = iter([2.0, 1.0, 3.0])
    result = fit(
        model,
        torch.optim.SGD(model.parameters(), lr=0.1),
        TrainConfig(3, monitor="val_loss", progress=False),
        train_epoch,
        lambda m, e: {"val_loss": next(curve)},
    )
    assert result.best_epoch == 2
    for k, v in model.state_dict().items():
        assert torch.equal(v, snapshots[1][k])


@pytest.mark.parametrize("bad", [0])
def test_zero_epochs_trains_nothing(tmp_path, bad):
    calls = []
    _, result = _run(tmp_path, bad, calls=calls)
    assert calls == [] and result.history == [] and result.best_epoch is None


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_curves_in_dvclive_layout_byte_stable_and_resumable(tmp_path):
    """fit writes <root>/plots/metrics/<run>/<name>.tsv (step, value; no timestamp, no seconds): the
    same run gives the same bytes, and a resumed, extended run the files of an unbroken one."""
    _, full = _run(tmp_path / "a", 4, curves=CurveLog(tmp_path / "ca", "toy/seed_0"))
    _run(tmp_path / "b", 4, curves=CurveLog(tmp_path / "cb", "toy/seed_0"))
    _run(tmp_path / "c", 2, curves=CurveLog(tmp_path / "cc", "toy/seed_0"))
    _run(tmp_path / "c", 4, curves=CurveLog(tmp_path / "cc", "toy/seed_0"))  # resumes after epoch 2
    files = _files(tmp_path / "ca")
    assert sorted(files) == [
        "plots/metrics/toy/seed_0/train_loss.tsv",
        "plots/metrics/toy/seed_0/val_loss.tsv",
    ]
    assert files == _files(tmp_path / "cb") == _files(tmp_path / "cc")
    text = files["plots/metrics/toy/seed_0/val_loss.tsv"].decode()
    assert text.splitlines()[0] == "step\tval_loss" and len(text.splitlines()) == 5
    steps, values = read_curve(tmp_path / "ca" / "plots/metrics/toy/seed_0/val_loss.tsv")
    assert steps == [1, 2, 3, 4] and values == [h["val_loss"] for h in full.history]
    data = write_summary(tmp_path / "ca")
    assert data == {
        "toy": {
            "seed_0": {
                "step": 4,
                "train_loss": full.history[-1]["train_loss"],
                "val_loss": full.history[-1]["val_loss"],
            }
        }
    }
    write_summary(tmp_path / "cb")
    assert (tmp_path / "ca" / "metrics.json").read_bytes() == (tmp_path / "cb" / "metrics.json").read_bytes()


def test_curve_log_thins_and_skips_non_numbers(tmp_path):
    log = CurveLog(tmp_path, "", every=3)
    log.start([])
    for k in range(1, 8):
        log.log({"epoch": k, "loss": k / 10, "seconds": 1.5, "note": "x", "flag": True})
    assert read_curve(tmp_path / "plots/metrics/loss.tsv") == ([1, 3, 6], [0.1, 0.3, 0.6])
    assert sorted(p.name for p in (tmp_path / "plots/metrics").iterdir()) == ["loss.tsv"]
    assert summary(tmp_path) == {"loss": 0.6, "step": 6}
