"""Fingerprint a smoke-profile `dvc repro` of a checkout, to prove a refactor leaves outputs unchanged.

    python scripts/smoke_fingerprint.py run  SRC OUT.json [KEEP]  # copy SRC's project, repro on smoke, hash
                                                                  # outputs (KEEP: keep the project there)
    python scripts/smoke_fingerprint.py diff A.json B.json        # list the output files whose bytes differ
    python scripts/smoke_fingerprint.py stage NAME BASE WORK      # rerun one stage with this checkout's code
                                                                  # and conf on a copy of a kept project BASE
                                                                  # (in WORK); list the outputs that differ

The copy runs SRC's own code (PYTHONPATH puts the copy ahead of the editable install), so two
checkouts (before and after a change) can be compared with one environment. Every file under
the stages' outputs (datasets/, reports/, checkpoints/) is hashed; files that hold wall-clock
timings are listed but expected to differ.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

COPIED = (
    "dvc.yaml",
    "conf",
    "pipelines",
    "models",
    "benchmarks",
    ".dvc/config",
    ".dvcignore",
    "reports/timings/README.md",
)
HASHED = ("datasets", "reports", "checkpoints")


def _env(proj: Path, code: Path) -> dict[str, str]:
    bindir = Path(sys.executable).parent
    return {
        **os.environ,
        "PATH": f"{bindir}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": str(code),
        "DVC_NO_ANALYTICS": "1",
        "EFM_ROOT": str(proj),
        "HF_HUB_OFFLINE": "1",
    }


def _hashes(proj: Path) -> dict[str, str]:
    return {
        str(p.relative_to(proj)): hashlib.sha256(p.read_bytes()).hexdigest()
        for top in HASHED
        for p in sorted((proj / top).rglob("*"))
        if p.is_file()
    }


def copy_project(src: Path, proj: Path) -> None:
    """Copy what a `dvc repro` of SRC needs (code, conf, pipeline) into PROJ, set to the smoke profile;
    tests/test_dvc_pipeline.py builds its project with this too."""
    for name in COPIED:
        s, d = src / name, proj / name
        d.parent.mkdir(parents=True, exist_ok=True)
        if s.is_dir():
            shutil.copytree(s, d, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(s, d)
    (proj / "conf" / "profile.yaml").write_text("profile: smoke\n")


def stage(name: str, base: Path, work: Path) -> None:
    repo = Path(__file__).resolve().parent.parent
    shutil.rmtree(work, ignore_errors=True)
    shutil.copytree(base, work, symlinks=True)
    for item in ("conf", "dvc.yaml"):
        shutil.rmtree(work / item, ignore_errors=True) if (work / item).is_dir() else None
        (shutil.copytree if (repo / item).is_dir() else shutil.copy)(repo / item, work / item)
    (work / "conf" / "profile.yaml").write_text("profile: smoke\n")
    bindir = Path(sys.executable).parent
    done = subprocess.run([str(bindir / "efm"), "stage", name], cwd=work, env=_env(work, repo))
    if done.returncode:
        sys.exit(f"efm stage {name} failed ({done.returncode})")
    a, b = _hashes(base), _hashes(work)
    diff_maps(a, b)


def run(src: Path, out: Path, keep: Path | None = None) -> None:
    with tempfile.TemporaryDirectory(prefix="efm-fingerprint-") as tmp:
        proj = Path(tmp) / "proj"
        copy_project(src, proj)
        bindir = Path(sys.executable).parent
        env = _env(proj, proj)
        subprocess.run([str(bindir / "dvc"), "config", "core.no_scm", "true"], cwd=proj, env=env, check=True)
        done = subprocess.run(
            [str(bindir / "dvc"), "repro"], cwd=proj, env=env, capture_output=True, text=True
        )
        if done.returncode:
            sys.exit(done.stdout[-5000:] + done.stderr[-5000:])
        hashes = _hashes(proj)
        out.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
        print(f"{len(hashes)} files hashed -> {out}")
        if keep:
            shutil.copytree(proj, keep, symlinks=True)


def diff_maps(ha: dict[str, str], hb: dict[str, str]) -> None:
    only_a = sorted(set(ha) - set(hb))
    only_b = sorted(set(hb) - set(ha))
    changed = sorted(k for k in set(ha) & set(hb) if ha[k] != hb[k])
    for label, keys in (("only in A", only_a), ("only in B", only_b), ("differ", changed)):
        for k in keys:
            print(f"{label}: {k}")
    print(
        f"{len(ha)} / {len(hb)} files; {len(changed)} differ, {len(only_a)} only in A, {len(only_b)} only in B"
    )


if __name__ == "__main__":
    cmd, *args = sys.argv[1:]
    if cmd == "run":
        run(Path(args[0]).resolve(), Path(args[1]), Path(args[2]) if len(args) > 2 else None)
    elif cmd == "stage":
        stage(args[0], Path(args[1]).resolve(), Path(args[2]).resolve())
    else:
        diff_maps(json.loads(Path(args[0]).read_text()), json.loads(Path(args[1]).read_text()))
