"""`efm inspect validate`: check a LeRobot v3.0 dataset's integrity, for a person or for CI.

    efm inspect validate datasets/metaworld_demos                      # readable report, exit 1 on errors
    efm inspect validate datasets/metaworld_demos --json --fail-on warning   # CI: JSON on stdout

Every problem is a `Finding` with a stable code. `--fail-on error` (default) exits 1 when any error
is found, `--fail-on warning` also on warnings. `--json` prints
`{"dataset", "tolerance_s", "fail_on", "checks": [names run], "findings": [{"code", "severity",
"check", "message"}], "summary": {"errors", "warnings", "ok", "failed"}}` (`ok`: no errors; `failed`:
what the exit status says under `--fail-on`). Messages name the file, episode and frame.

| code      | severity | what it means                                                        | how to fix |
|-----------|----------|----------------------------------------------------------------------|------------|
| EFM-LY001 | error    | no meta/info.json: not a LeRobot dataset                             | point at the dataset root (the folder holding meta/) |
| EFM-LY002 | error    | meta/info.json or meta/stats.json is not valid JSON                  | rewrite it (a crash mid-write?); re-run the writer |
| EFM-LY003 | error    | a parquet file cannot be read (no footer: half-written, the writer crashed before `finalize()`) | re-record / re-run the stage; LeRobot's `finalize()` must run |
| EFM-LY004 | error    | meta/episodes, meta/tasks.parquet or data/ files are missing          | the dataset is incomplete: re-run the writer |
| EFM-LY005 | error    | meta/episodes points an episode at a data file that does not exist    | the files were moved or deleted (merge/split gone wrong): rewrite |
| EFM-SC001 | error    | meta/info.json lacks required keys or is not codebase_version v3.0   | convert with LeRobot's v2.1 -> v3.0 script, or rewrite |
| EFM-SC002 | error    | a declared feature or a default column is missing from the data      | the feature list and the data disagree: rewrite the dataset |
| EFM-SC003 | error    | a feature's declared shape differs from the values in the data       | fix the feature's `shape` in meta/info.json or the data |
| EFM-SC004 | error    | total_frames / total_episodes / total_tasks in info.json disagree    | the totals were not updated (crash, hand edit): rewrite |
| EFM-SC005 | warning  | a data column is not declared in info.json features                  | declare it, or drop the column |
| EFM-IX001 | error    | global `index` is not 0..N-1 (a gap or a duplicate)                  | re-index, e.g. rewrite through LeRobot's API |
| EFM-IX002 | error    | meta/episodes `episode_index` is not 0..E-1                           | a merge or delete left a gap: rewrite with contiguous indices |
| EFM-IX003 | error    | an episode's `frame_index` is not 0..n-1                              | frames dropped or duplicated: re-record that episode |
| EFM-IX004 | error    | the data holds frames of an episode that meta/episodes does not list | orphan frames (merge misalignment): rewrite |
| EFM-IX005 | error    | `dataset_from_index`/`dataset_to_index` disagree with the episode's frames | merge misalignment: rewrite the episode metadata |
| EFM-IX006 | error    | `data/chunk_index`/`data/file_index` name a file without the episode's frames | merge misalignment: rewrite the episode metadata |
| EFM-EP001 | error    | an episode's `length` in meta/episodes differs from its frames in the data | rewrite the episode (or its metadata) |
| EFM-TS001 | error    | a timestamp is off the fps grid (frame_index / fps) by more than the tolerance | resample to the fps grid, or raise `--tolerance-s` knowingly |
| EFM-TS002 | error    | timestamps not strictly increasing within an episode (or NaN)        | duplicated or reordered frames: re-record / re-sort |
| EFM-TK001 | error    | a `task_index` in the data is not in meta/tasks.parquet              | add the task, or fix the frames' task_index (merge remap) |
| EFM-TK002 | error    | meta/tasks.parquet has a duplicate task or task_index                | deduplicate the task table and remap |
| EFM-TK003 | error    | an episode's `tasks` in meta/episodes differ from its frames' tasks   | merge misalignment: rewrite the episode metadata |
| EFM-TK004 | warning  | a task in meta/tasks.parquet is used by no frame                     | harmless; drop it to keep the table tidy |
| EFM-NF001 | error    | NaN or Inf in a numeric feature                                      | fix the source data; the writer refuses these |
| EFM-ST001 | warning  | no meta/stats.json (training with normalisation will fail)           | recompute: LeRobot's `compute_stats` / `finalize()` |
| EFM-ST002 | error    | a numeric feature has no entry (or no min/max/mean) in meta/stats.json | recompute the statistics |
| EFM-ST003 | error    | meta/stats.json min/max/mean disagree with the data beyond tolerance  | stale statistics (edited or merged data): recompute them |
| EFM-ST004 | warning  | meta/stats.json `count` differs from the number of frames            | stale statistics: recompute them |
| EFM-ST005 | error    | per-episode stats in meta/episodes disagree with that episode's data  | stale episode statistics (merge misalignment): rewrite |
| EFM-VD001 | error    | a video file referenced by meta/episodes is missing                  | restore the file or rewrite the dataset |
| EFM-VD002 | error    | a video file cannot be decoded                                       | re-encode it (truncated write?) |
| EFM-VD003 | error    | decoded frames in an episode's video segment differ from its data rows | a dropped/duplicated frame: re-encode that episode |
| EFM-VD004 | error    | a video segment's from/to timestamps do not span length / fps        | merge misalignment of video timestamps: rewrite metadata |
| EFM-SD001 | error    | the efm sidecar (meta/efm/) is incomplete, or absent where required   | re-run the efm writer; LeRobot's edit tools drop it |
| EFM-SD002 | error    | a sidecar file cannot be read                                        | re-run the efm writer |
| EFM-SD003 | error    | sidecar meta/efm/episodes.parquet episodes differ from the dataset's | the dataset was edited without the sidecar: re-run, or drop meta/efm |
| EFM-SD004 | error    | a sidecar episode's `length` differs from meta/episodes              | the sidecar belongs to another version of the data: re-run |
| EFM-SD005 | error    | a demo subset (meta/efm/subsets.json) names an episode not in the dataset | recompute the subsets for this dataset |
| EFM-SD006 | error    | a demo subset lists an episode under a task the sidecar gives another | recompute the subsets (indices shifted by an edit) |
| EFM-SD007 | error    | a segment (meta/efm/segments.parquet) names a missing episode or lies outside it | recompute the segments |
| EFM-SD008 | error    | a sidecar episode's `fingerprint` (length, tasks, non-video values) differs from that episode's data | the sidecar is stale (edited or reordered data, e.g. by lerobot-edit-dataset): edit with `efm dataset ...`, or re-run |
| EFM-SD009 | warning  | meta/efm/episodes.parquet has no `fingerprint` column (an older writer) | re-run the writer to get fingerprints |
| EFM-PV001 | error    | an efm dataset's sidecar lacks an episode's provenance (source_file/record/start/end/unit) or fidelity columns | re-run the ingester (datasets written before provenance was recorded lack it) |
| EFM-PV002 | error    | fidelity violated: frames written differ from the source's (or from meta/episodes), a numeric feature differs from the source beyond float32 rounding, or written timestamps drift beyond `--tolerance-s` | the writer or a later edit changed the data: re-run the ingester; find the record by its provenance |
| EFM-PV003 | warning  | a video's sampled frames differ from the source by more than 8/255 on average (lossy encoding gives ~1) | check the episode (`efm inspect show`): wrong, shifted or dropped frames; lower the crf |

A dataset that cannot be read (no info.json, a half-written parquet file, missing tables) gives
layout findings naming the file and skips the checks that need what is missing: never a traceback.
Statistics are checked for the user features, not the bookkeeping columns (timestamp, index, ...),
whose own checks come first. A dataset without meta/efm/ is taken as foreign (LeRobot-written) and
passes the sidecar check unless `--require-sidecar`. `efm dataset split|merge|delete-episodes` runs
LeRobot's own edit and carries meta/efm over (pipelines/data/sidecar_edit.py); LeRobot's bare tools
drop it (EFM-SD001 under `--require-sidecar`), and a sidecar copied along by hand is stale (EFM-SD003..8). Provenance and fidelity (EFM-PV) are checked
for datasets with meta/efm/episodes.parquet; the tolerances: pipelines/inspect/provenance_checks.py.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from pipelines.data.v3_layout import LayoutError
from pipelines.inspect import integrity, provenance_checks, sidecar_checks
from pipelines.inspect.findings import Finding, Tables, read_tables

SEVERITY_RANK = {"warning": 1, "error": 2}


@dataclass
class Check:
    """One named check and what it found (`ok`: no error findings; warnings do not fail it)."""

    name: str
    findings: list[Finding] = field(default_factory=list)

    @property
    def problems(self) -> list[str]:
        return [f.message for f in self.findings if f.severity == "error"]

    @property
    def warnings(self) -> list[str]:
        return [f.message for f in self.findings if f.severity == "warning"]

    @property
    def ok(self) -> bool:
        return not self.problems


CHECKS = [
    ("schema", integrity.schema),
    ("contiguous indices", integrity.indices),
    ("episode lengths and locations", integrity.episode_lengths),
    ("timestamps (monotonic, on the fps grid)", integrity.timestamps),
    ("task index integrity", integrity.tasks),
    ("finite numeric features (no NaN/Inf)", integrity.finite),
    ("statistics (meta/stats.json and per-episode stats vs data)", integrity.stats),
    ("frame counts (meta vs parquet vs decoded video)", integrity.videos),
    ("efm sidecar (meta/efm/)", sidecar_checks.sidecar),
    ("provenance and fidelity (meta/efm/episodes.parquet)", provenance_checks.provenance),
]


def validate(root, tolerance_s: float = 1e-4, require_sidecar: bool = False) -> list[Check]:
    """Run every check; a folder that cannot be read at all gives a single failed 'layout' check.

    `require_sidecar`: a dataset without meta/efm/ is an error (EFM-SD001), not a foreign dataset.
    """
    layout = Check("layout")
    try:
        t: Tables = read_tables(
            root, layout.findings, tolerance_s=tolerance_s, require_sidecar=require_sidecar
        )
    except LayoutError as e:
        code = "EFM-LY002" if "invalid JSON" in str(e) else "EFM-LY001"
        layout.findings.append(Finding(code, "error", "layout", str(e)))
        return [layout]
    checks = [layout]
    if t.data is None or t.episodes is None or t.tasks is None:
        return checks  # nothing else can be checked; LY003/LY004 say why
    # without the bookkeeping columns (EFM-SC002) the other checks have nothing to stand on
    runnable = CHECKS if set(integrity.DEFAULT_COLUMNS) <= set(t.data.columns) else CHECKS[:1]
    for name, fn in runnable:
        c = Check(name)
        fn(t, c.findings)
        for f in c.findings:
            f.check = name
        checks.append(c)
    return checks


def findings(checks: list[Check]) -> list[Finding]:
    return [f for c in checks for f in c.findings]


def failed(checks: list[Check], fail_on: str = "error") -> bool:
    return any(SEVERITY_RANK[f.severity] >= SEVERITY_RANK[fail_on] for f in findings(checks))


def to_json(root, checks: list[Check], tolerance_s: float, fail_on: str = "error") -> str:
    fs = findings(checks)
    n_err = sum(f.severity == "error" for f in fs)
    return json.dumps(
        {
            "dataset": str(root),
            "tolerance_s": tolerance_s,
            "fail_on": fail_on,
            "checks": [c.name for c in checks],
            "findings": [f.as_dict() for f in fs],
            "summary": {
                "errors": n_err,
                "warnings": len(fs) - n_err,
                "ok": n_err == 0,
                "failed": failed(checks, fail_on),
            },
        },
        indent=2,
    )


def report(root, checks: list[Check], limit: int = 20) -> str:
    lines = [f"validate {root}"]
    for c in checks:
        lines.append(f"  [{'FAIL' if not c.ok else 'WARN' if c.findings else 'PASS'}] {c.name}")
        lines += [f"         - {f.code} {f.severity}: {f.message}" for f in c.findings[:limit]]
        if len(c.findings) > limit:
            lines.append(f"         ... and {len(c.findings) - limit} more")
    n_fail = sum(not c.ok for c in checks)
    n_warn = sum(len(c.warnings) for c in checks)
    tail = f" ({n_warn} warning(s))" if n_warn else ""
    lines.append(("OK" if n_fail == 0 else f"FAILED: {n_fail} check(s)") + tail)
    return "\n".join(lines)
