"""No stale stage can land: for every stage in dvc.lock, each code or conf dependency that is a file in
the checkout has the md5 dvc.lock recorded, and each tracked param has the value recorded. This is
what `dvc status` checks for code and params (data folders are DVC outputs, not in git, and are left
out), but here it fails the build: a committed metric is what the committed code and conf produce."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
LOCK = yaml.safe_load((ROOT / "dvc.lock").read_text())["stages"]
_MISSING = object()


def _md5(path: Path) -> str:
    # DVC hashes text files as they are on disk (no CRLF normalisation since DVC 3)
    return hashlib.md5(path.read_bytes()).hexdigest()


def _dig(data, dotted: str):
    for part in dotted.split("."):
        if not isinstance(data, dict) or part not in data:
            return _MISSING
        data = data[part]
    return data


@pytest.mark.parametrize("stage", sorted(LOCK))
def test_stage_lock_matches_its_code_and_params(stage):
    entry = LOCK[stage]
    stale = []
    for dep in entry.get("deps", []):
        path = ROOT / dep["path"]
        if path.is_file() and "md5" in dep and _md5(path) != dep["md5"]:
            stale.append(f"{dep['path']} (code or conf changed)")
    for file, values in (entry.get("params") or {}).items():
        conf = yaml.safe_load((ROOT / file).read_text()) if (ROOT / file).exists() else {}
        for key, recorded in values.items():
            if _dig(conf or {}, key) != recorded:
                stale.append(f"{file}:{key} (param changed)")
    assert not stale, f"{stage} is stale, rerun `dvc repro -s {stage.split('@')[0]}` and commit: {stale}"
