"""DVC stage `report`: one self-contained offline HTML report of every stage's results.

Needs: nothing; it reads whatever the other stages wrote (datasets/*, reports/*, dvc.lock) and says
"not run" for what is missing. Settings: conf/report.yaml (paper reference numbers included).
Writes reports/report/index.html (images and videos embedded as data URIs; no network, no scripts)
and reports/report/summary.md, each atomically.
    efm stage report
    efm report compare reports_run_a/ reports_run_b/     # two runs side by side (pipelines/report/compare.py)

The sections are pipelines/report/*_section.py and provenance.py, composed by
`pipelines.report.build.build_report`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import REPO_ROOT, Outputs, as_outputs
from pipelines.report.build import ReportInputs, build_report
from pipelines.report.report_config import ReportConfig


class Config(ReportConfig):
    """conf/report.yaml."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Render the report of the project at REPO_ROOT into the folder `outputs.main`."""
    return build_report(cfg, as_outputs(outputs).main, ReportInputs.under(REPO_ROOT, cfg.datasets))
