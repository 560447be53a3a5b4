"""The repository layout keeps Hugging Face `datasets` importable and the project installable."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_datasets_folder_is_data_only():
    assert not (ROOT / "datasets" / "__init__.py").exists()
    assert not list((ROOT / "datasets").rglob("*.py"))


def test_import_datasets_resolves_to_hugging_face_from_repo_root():
    # `python -c` puts the working directory first on sys.path, the riskiest case.
    code = "import datasets, sys; print(datasets.__file__); assert hasattr(datasets, 'load_dataset')"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert "site-packages" in out.stdout, out.stdout


def test_import_datasets_in_process():
    import datasets

    assert "site-packages" in datasets.__file__


def test_cli_help_on_every_subcommand():
    from pipelines.cli import build_parser

    parser = build_parser()
    for argv in (
        ["--help"],
        ["stage", "--help"],
        ["ingest", "--help"],
        ["ingest", "d4rl", "--help"],
        ["ingest", "minari", "--help"],
        ["ingest", "mcap", "--help"],
        ["ingest", "youcook2", "--help"],
        ["ingest", "ssv2", "--help"],
        ["ingest", "chess-openings", "--help"],
        ["inspect", "--help"],
        ["inspect", "info", "--help"],
        ["inspect", "validate", "--help"],
        ["inspect", "show", "--help"],
        ["inspect", "stats", "--help"],
        ["inspect", "view", "--help"],
        ["export", "--help"],
        ["dataset", "--help"],
        ["dataset", "split", "--help"],
        ["dataset", "merge", "--help"],
        ["dataset", "delete-episodes", "--help"],
    ):
        try:
            parser.parse_args(argv)
        except SystemExit as e:
            assert e.code == 0, argv


def test_dvc_telemetry_off():
    text = (ROOT / ".dvc" / "config").read_text()
    assert "analytics = false" in text


# ---- the plan of the house (static import graph, tests/import_graph.py) ----


def _graph():
    from import_graph import import_graph

    return import_graph()


def test_models_never_import_pipelines():
    bad = {
        m: sorted(d for d in deps if d.startswith("pipelines"))
        for m, deps in _graph().items()
        if m.startswith("models")
    }
    assert not {m: d for m, d in bad.items() if d}, bad


def test_no_import_circle_anywhere():
    from import_graph import cycles

    assert cycles(_graph()) == []


def test_only_the_cli_imports_stage_modules():
    """pipelines/ and models/ by the import graph; benchmarks/ and scripts/ by their import lines."""
    from import_graph import imports_of, project_modules

    graph = _graph()
    importers = {
        m: sorted(d for d in deps if d.startswith("pipelines.stages"))
        for m, deps in graph.items()
        if m != "pipelines.cli"
    }
    assert not {m: d for m, d in importers.items() if d}, importers
    modules = project_modules()
    allowed: set[str] = set()
    for folder in ("benchmarks", "scripts"):
        for path in sorted((ROOT / folder).glob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            stages = sorted(d for d in imports_of(path, modules) if d.startswith("pipelines.stages"))
            assert not stages or rel in allowed, (rel, stages)


def test_one_stage_module_per_dvc_stage_each_with_run():
    import importlib
    import inspect

    import yaml

    from pipelines.cli import STAGES

    stages = set(yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"])
    files = {p.stem for p in (ROOT / "pipelines" / "stages").glob("*.py") if p.stem != "__init__"}
    assert stages == files == set(STAGES), (stages ^ files, files ^ set(STAGES))
    for name, module in STAGES.items():
        assert module == f"pipelines.stages.{name}"
        params = list(inspect.signature(importlib.import_module(module).run).parameters)
        assert params[:2] == ["cfg", "outputs"], (name, params)


def test_every_stage_declares_a_typed_config_and_reads_no_raw_keys():
    """Each stage's settings are a pipelines.config.StageConfig (`Config` in its module), loaded and
    checked once; no stage indexes a raw config mapping or loads another stage's conf file."""
    import importlib

    from pipelines.cli import STAGES
    from pipelines.config import StageConfig

    for name, module in STAGES.items():
        schema = getattr(importlib.import_module(module), "Config", None)
        assert isinstance(schema, type) and issubclass(schema, StageConfig), name
    offenders = []
    for path in sorted((ROOT / "pipelines").rglob("*.py")):
        text = path.read_text()
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("pipelines/stages/") and ('cfg["' in text or "cfg.get(" in text):
            offenders.append((rel, "raw cfg key"))
        if "load_stage_config(" in text and rel not in ("pipelines/config.py",):
            offenders.append((rel, "load_stage_config"))
    assert not offenders, offenders


def test_no_function_in_pipelines_over_80_lines():
    import ast

    long = []
    for path in sorted((ROOT / "pipelines").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    long.append((path.relative_to(ROOT).as_posix(), node.name, n))
    assert not long, long


def test_stages_do_not_import_each_other_and_arrows_run_one_way():
    """cli -> stages -> {evaluation, report, ingest, inspect} -> data -> config, job_pool -> models."""

    def floor(m: str) -> int:
        if m.startswith("models"):
            return 0
        if m in ("pipelines.config", "pipelines.shared_config", "pipelines.job_pool"):
            return 1
        if m.startswith("pipelines.data"):
            return 2
        if m.startswith("pipelines.stages"):
            return 4
        return 5 if m == "pipelines.cli" else 3

    up = [
        (m, d)
        for m, deps in _graph().items()
        for d in deps
        if floor(d) > floor(m) or (floor(m) == floor(d) == 4)
    ]
    assert not up, up


def test_package_inits_hold_no_code():
    """The import graph (and so the dvc.yaml deps check) leaves package __init__ files out."""
    import ast

    for init in sorted((ROOT / "pipelines").rglob("__init__.py")) + [ROOT / "models" / "__init__.py"]:
        body = ast.parse(init.read_text()).body
        assert all(isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body), init
