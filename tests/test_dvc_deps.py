"""dvc.yaml tells the truth: each stage's deps are exactly the project modules its stage module
imports (transitively, from the static import graph) plus the conf files it reads; its params track
its own conf, the confs of the stages whose settings it loads, and only the active profile's overlay.

conf/paths.yaml is left out on purpose: dvc.yaml reads it through `vars`, so every path it gives is
already a dep or an out of the stage that uses it. pipelines/cli.py is left out too (it only picks
the module and its output paths, which dvc.yaml spells out)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml
from import_graph import closure, import_graph, project_modules

ROOT = Path(__file__).resolve().parent.parent
DVC = yaml.safe_load((ROOT / "dvc.yaml").read_text())
NOT_TRACKED = {"paths.yaml", "shared.yaml"}  # vars; shared sections: test_stage_tracks_the_shared_sections
OVERLAY = "conf/profiles/${profile}.yaml"


def _stage_body(name: str) -> dict:
    st = DVC["stages"][name]
    return st["do"] if "foreach" in st else st


def _strings(path: Path) -> tuple[set[str], set[str]]:
    """(conf files named by a string literal that is exactly 'NAME.yaml', stage names passed to
    load_stage_config) in one source file."""
    tree = ast.parse(path.read_text())
    files, stages = set(), set()
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and re.fullmatch(r"\w+\.yaml", node.value)
        ):
            files.add(node.value)
        if (
            isinstance(node, ast.Call)
            and getattr(node.func, "id", getattr(node.func, "attr", None)) == "load_stage_config"
            and node.args
            and isinstance(node.args[0], ast.Constant)
        ):
            stages.add(node.args[0].value)
    return files, stages


def _params(body: dict) -> dict[str, list | None]:
    out = {}
    for entry in body.get("params", []):
        ((path, keys),) = entry.items() if isinstance(entry, dict) else ((entry, None),)
        out[path] = keys
    return out


@pytest.mark.parametrize("name", sorted(DVC["stages"]))
def test_stage_deps_are_its_import_closure_and_the_conf_it_reads(name):
    from pipelines.cli import STAGES

    graph, modules = import_graph(), project_modules()
    needed = {m for m in closure(STAGES[name], graph) if modules[m].name != "__init__.py"}
    code = {modules[m].relative_to(ROOT).as_posix() for m in needed}
    body = _stage_body(name)
    deps = [d for d in body["deps"] if isinstance(d, str)]
    listed = {d for d in deps if d.endswith(".py")}
    assert code - listed == set(), f"{name}: imported but not a dep: {sorted(code - listed)}"
    assert listed - code == set(), f"{name}: a dep it does not import: {sorted(listed - code)}"

    conf_files, loaded = set(), {name}
    for m in needed:
        f, s = _strings(modules[m])
        conf_files |= f
        loaded |= s
    params = _params(body)
    for f in sorted(conf_files - NOT_TRACKED):
        path = f"conf/{f}"
        if not (ROOT / path).exists():  # e.g. "dvc.yaml", which config.project_root looks for
            continue
        assert path in deps or path in params, f"{name}: reads {path} but neither deps nor params track it"
    for stage in sorted(loaded):
        assert f"conf/{stage}.yaml" in params, (
            f"{name}: loads the {stage} config but does not track conf/{stage}.yaml"
        )
        assert stage in (params.get(OVERLAY) or []), (
            f"{name}: the active overlay's {stage} section is not tracked"
        )


@pytest.mark.parametrize("name", sorted(DVC["stages"]))
def test_stage_tracks_the_shared_sections_its_config_reads(name):
    """A stage's typed config (`Config.SHARED`) names the conf/shared.yaml sections it reads: each is
    a param (whole, or key by key) and the active overlay's section of that name is tracked too."""
    import importlib

    from pipelines.cli import STAGES

    schema = getattr(importlib.import_module(STAGES[name]), "Config", None)
    params = _params(_stage_body(name))
    shared_keys = params.get("conf/shared.yaml") or []
    for section in (schema.SHARED if schema else {}).values():
        assert any(k == section or k.startswith(f"{section}.") for k in shared_keys), (
            f"{name}: reads conf/shared.yaml section {section} but does not track it"
        )
        assert section in (params.get(OVERLAY) or []), (
            f"{name}: the overlay's {section} section is not tracked"
        )


@pytest.mark.parametrize("name", sorted(DVC["stages"]))
def test_only_the_active_profiles_overlay_is_tracked(name):
    params = _params(_stage_body(name))
    overlays = [p for p in params if p.startswith("conf/profiles/")]
    assert overlays == [OVERLAY], (name, overlays)
    assert params["conf/profile.yaml"] == ["profile"]


def test_every_profile_file_has_every_tracked_overlay_section():
    """DVC refuses a tracked params key that is missing, so every profile holds every section a
    stage tracks (an empty one where that profile changes nothing)."""
    from pipelines.config import PROFILES

    tracked = {k for n in DVC["stages"] for k in (_params(_stage_body(n)).get(OVERLAY) or [])}
    for profile in PROFILES:
        sections = yaml.safe_load((ROOT / "conf" / "profiles" / f"{profile}.yaml").read_text())
        assert tracked <= set(sections), (profile, sorted(tracked - set(sections)))


def test_dvc_vars_name_the_profile():
    assert "conf/profile.yaml" in DVC["vars"]
