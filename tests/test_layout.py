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
    for argv in (["--help"], ["stage", "--help"], ["ingest", "--help"], ["ingest", "d4rl", "--help"],
                 ["ingest", "minari", "--help"], ["ingest", "mcap", "--help"], ["ingest", "youcook2", "--help"], ["ingest", "ssv2", "--help"],
                 ["ingest", "chess-openings", "--help"], ["inspect", "--help"],
                 ["inspect", "info", "--help"], ["inspect", "validate", "--help"], ["inspect", "show", "--help"],
                 ["inspect", "stats", "--help"], ["export", "--help"]):
        try:
            parser.parse_args(argv)
        except SystemExit as e:
            assert e.code == 0, argv


def test_dvc_telemetry_off():
    text = (ROOT / ".dvc" / "config").read_text()
    assert "analytics = false" in text
