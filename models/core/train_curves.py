"""Training curves as DVC data-series plots, in DVCLive's file layout (without DVCLive).

    log = CurveLog("reports/sherlock/curves", "human_corpus/sherlock_with_comment/seed_0")
    fit(..., TrainConfig(epochs, curves=log))   # or log.start(history); log.log(row) in any loop
    write_summary("reports/sherlock/curves")    # once every run of the folder has finished

writes, as DVCLive's `Live(dir).log_metric("<run>/<name>", v)` would:

    <root>/plots/metrics/<run>/<name>.tsv   step<TAB><name>, one row per epoch (step = the 1-based epoch)
    <root>/metrics.json                     {<run parts...>: {<name>: last value, "step": last step}}

so that dvc.yaml declares `<root>/plots/metrics` as a plot folder (`x: step`, y inferred: the last
column) and `<root>/metrics.json` as metrics, and `dvc plots diff` overlays two revisions' curves.

Unlike DVCLive, no `timestamp` column (DVCLive writes the wall clock into every row): the same run
writes the same bytes. Values are written with `repr` (shortest round-trip float). Wall-clock keys
(`seconds`) and the epoch counter itself are never logged. One writer per run: runs of one folder
may train in different processes, so `metrics.json` is written by `write_summary` afterwards, from
the TSV files, by whoever waits for all of them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from models.core.atomic_io import write_atomic

NOT_LOGGED = frozenset({"epoch", "seconds"})  # the step itself; wall-clock time (not byte-stable)


@dataclass(frozen=True)
class CurveLog:
    """Per-epoch metrics of one training run, appended to `<root>/plots/metrics/<run>/<name>.tsv`."""

    root: str | Path  # the DVCLive-style folder of a stage (several runs may share it)
    run: str = ""  # the run's metric prefix, "/"-separated ("": metrics at the top)
    every: int = 1  # keep every `every`-th epoch (and the first); for loops of many one-step "epochs"

    def path(self, name: str) -> Path:
        return Path(self.root) / "plots" / "metrics" / self.run / f"{name}.tsv"

    def _kept(self, step: int) -> bool:
        return step == 1 or step % self.every == 0

    def start(self, history: list[dict]) -> None:
        """(Re)write this run's files from `history` (empty for a fresh run, the checkpoint's rows
        for a resumed one), so that a resumed run's files equal an unbroken run's."""
        folder = Path(self.root) / "plots" / "metrics" / self.run
        if folder.is_dir():
            for old in folder.glob("*.tsv"):
                old.unlink()
        for row in history:
            self.log(row)

    def log(self, row: dict) -> None:
        """Append one epoch's row ({"epoch": k (1-based), name: value, ...}); non-numeric values
        and NOT_LOGGED keys are skipped."""
        step = int(row["epoch"])
        if not self._kept(step):
            return
        for name, value in row.items():
            if name in NOT_LOGGED or isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            path = self.path(name)
            new = not path.exists()
            if new:
                path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "a", encoding="utf-8", newline="") as f:
                if new:
                    f.write(f"step\t{name}\n")
                f.write(f"{step}\t{float(value)!r}\n")


def read_curve(path: str | Path) -> tuple[list[int], list[float]]:
    """(steps, values) of one TSV written by CurveLog."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()[1:]
    steps, values = [], []
    for line in lines:
        s, v = line.split("\t")
        steps.append(int(s))
        values.append(float(v))
    return steps, values


def summary(root: str | Path) -> dict:
    """{<run parts...>: {<name>: last value, "step": last step}} of every curve under `root`,
    keys sorted (non-finite values become null: JSON has no NaN)."""
    base = Path(root) / "plots" / "metrics"
    out: dict = {}
    for path in sorted(base.rglob("*.tsv")) if base.is_dir() else []:
        steps, values = read_curve(path)
        if not steps:
            continue
        node = out
        for part in path.parent.relative_to(base).parts:
            node = node.setdefault(part, {})
        node[path.stem] = values[-1] if math.isfinite(values[-1]) else None
        node["step"] = max(node.get("step", 0), steps[-1])
    return out


def write_summary(root: str | Path) -> dict:
    """Writes `<root>/metrics.json` (see `summary`) and returns it."""
    data = summary(root)
    write_atomic(Path(root) / "metrics.json", json.dumps(data, indent=2, sort_keys=True) + "\n")
    return data
