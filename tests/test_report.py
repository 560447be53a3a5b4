"""Stage `report` and `efm report compare`: built from test fixtures written here into tmp_path.

Every metrics file below is a TEST FIXTURE with made-up numbers (each carries "fixture": "test"),
shaped like what the upstream stages write; none of it is a measured result.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from pipelines.config import ConfigError, load_config
from pipelines.report.build import ReportInputs, build_report
from pipelines.report.compare import compare, flatten, read_folder, render
from pipelines.stages.report import Config

ROOT = Path(__file__).resolve().parent.parent
VOID = {"img", "br", "meta", "link", "input", "hr", "source", "col", "area", "base", "embed", "track", "wbr"}


class Page(HTMLParser):
    """Tags, attributes and per-section text of a page; raises on unbalanced tags."""

    def __init__(self, text: str):
        super().__init__()
        self.stack, self.attrs, self.section_text, self.current = [], [], {}, None
        self.feed(text)
        self.close()
        assert not self.stack, f"unclosed tags: {self.stack}"

    def handle_starttag(self, tag, attrs):
        self.attrs.append((tag, dict(attrs)))
        if tag == "section":
            self.current = dict(attrs)["id"]
            self.section_text[self.current] = ""
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()

    def handle_data(self, data):
        if self.current:
            self.section_text[self.current] += data


@pytest.fixture(scope="module")
def cfg():
    return load_config(Config, "report", profile="default")


def test_config_is_typed_and_keeps_the_paper_numbers_as_written(cfg, tmp_path):
    """conf/report.yaml is checked once: an unknown key or a wrong type names the file and the key;
    the paper's numbers reach the sections exactly as the yaml gives them (ints stay ints)."""
    raw = yaml.safe_load((ROOT / "conf" / "report.yaml").read_text())
    assert list(Config.model_fields) == ["profile", *raw]  # the yaml's keys, in its order
    assert cfg.paper_reference.model_dump() == raw["paper_reference"]
    assert cfg.pipeline_budget_min == 180 and isinstance(cfg.pipeline_budget_min, int)
    conf = tmp_path / "conf"
    shutil.copytree(ROOT / "conf", conf)
    for bad, key in (
        ({**raw, "titel": "x"}, "titel"),
        ({**raw, "contact_sheet": {**raw["contact_sheet"], "episodes": "four"}}, "contact_sheet.episodes"),
        (
            {**raw, "media": {k: v for k, v in raw["media"].items() if k != "max_video_mb"}},
            "media.max_video_mb",
        ),
    ):
        (conf / "report.yaml").write_text(yaml.safe_dump(bad))
        with pytest.raises(ConfigError, match=rf"report\.yaml.*{re.escape(key)}"):
            load_config(Config, "report", profile="default", conf_dir=conf)


def _png(path: Path, color=(200, 30, 30)) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", (24, 16), color).save(path)


def _mp4(path: Path, n: int = 4) -> None:
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w", format="mp4") as out:
        s = out.add_stream("libx264", rate=10)
        s.width, s.height, s.pix_fmt = 32, 32, "yuv420p"
        for i in range(n):
            for p in s.encode(
                av.VideoFrame.from_ndarray(np.full((32, 32, 3), 40 * i, np.uint8), format="rgb24")
            ):
                out.mux(p)
        for p in s.encode():
            out.mux(p)


def write_tiny_dataset(root: Path) -> None:
    """TEST FIXTURE: a 2-episode x 6-frame LeRobot v3.0 layout (one 32x32 camera) written by hand, so
    that the test does not pay LeRobot's import; the report reads it with pipelines.inspect."""
    import av
    import pandas as pd

    key = "observation.images.cam"
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "meta" / "efm").mkdir()
    info = {
        "codebase_version": "v3.0",
        "fps": 10,
        "robot_type": None,
        "total_episodes": 2,
        "total_frames": 12,
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
        "features": {
            key: {
                "dtype": "video",
                "shape": [32, 32, 3],
                "info": {"video.codec": "h264", "video.width": 32, "video.height": 32},
            },
            "index": {"dtype": "int64", "shape": [1]},
            "episode_index": {"dtype": "int64", "shape": [1]},
            "frame_index": {"dtype": "int64", "shape": [1]},
            "task_index": {"dtype": "int64", "shape": [1]},
        },
    }
    (root / "meta" / "info.json").write_text(json.dumps(info))
    pd.DataFrame({"task_index": [0, 1], "task": ["fixture task a", "fixture task b"]}).to_parquet(
        root / "meta" / "tasks.parquet"
    )
    pd.DataFrame(
        {
            "episode_index": [0, 1],
            "length": [6, 6],
            f"videos/{key}/chunk_index": [0, 0],
            f"videos/{key}/file_index": [0, 0],
            f"videos/{key}/from_timestamp": [0.0, 0.6],
            f"videos/{key}/to_timestamp": [0.6, 1.2],
        }
    ).to_parquet(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    pd.DataFrame(
        {
            "index": range(12),
            "episode_index": [0] * 6 + [1] * 6,
            "frame_index": list(range(6)) * 2,
            "task_index": [0] * 6 + [1] * 6,
        }
    ).to_parquet(root / "data" / "chunk-000" / "file-000.parquet")
    mp4 = root / "videos" / key / "chunk-000" / "file-000.mp4"
    mp4.parent.mkdir(parents=True)
    with av.open(str(mp4), "w", format="mp4") as out:
        st = out.add_stream("libx264", rate=10)
        st.width, st.height, st.pix_fmt = 32, 32, "yuv420p"
        for i in range(12):
            frame = av.VideoFrame.from_ndarray(np.full((32, 32, 3), 20 * i, np.uint8), format="rgb24")
            frame.pts = i
            for p in st.encode(frame):
                out.mux(p)
        for p in st.encode():
            out.mux(p)
    (root / "meta" / "efm" / "card.json").write_text(
        json.dumps({"source": "fixture source", "generated": False})
    )


def write_fixtures(root: Path) -> None:
    """TEST FIXTURES: every upstream output the report reads, with made-up values."""
    write_tiny_dataset(root / "datasets" / "metaworld_demos")
    rep = root / "reports"
    entry = {"mean": 12.34, "std": 0.56, "ci95_low": 11.0, "ci95_high": 13.5, "n_seeds": 3}
    sherlock = {
        "fixture": "test",
        "corpus_gate": {
            "human_corpus": {
                "oracle_change_point": 67.3,
                "uniform_true_k": 57.58,
                "oracle_minus_uniform": 9.72,
                "supervised": 79.1,
                "uniform": 60.54,
                "supervised_minus_uniform": 18.56,
                "holds": True,
            }
        },
        "tw_iou_ksent": {
            "human_corpus": {
                "sherlock_with_comment": entry,
                "uniform": {"mean": 50.0, "std": 0.0, "ci95_low": 48.0, "ci95_high": 52.0, "n_seeds": 3},
            },
            "chess_openings": {
                "sherlock_with_comment": {
                    "mean": 45.67,
                    "std": 1.0,
                    "ci95_low": 44.0,
                    "ci95_high": 47.0,
                    "n_seeds": 3,
                }
            },
        },
        "tw_iou_ksent_diff": {
            "human_corpus": {
                "sherlock_with_comment_vs_best_unsupervised": {
                    "mean": -3.21,
                    "ci95_low": -4.5,
                    "ci95_high": -1.9,
                }
            }
        },
        "best_unsupervised": {
            "human_corpus": {
                "sentences": "change_point (sentences)",
                "val": "kmeans (val)",
                "k4": "kmeans (k4)",
            }
        },
        "mof_ksent": {
            "human_corpus": {"uniform": {"mean": 61.5, "ci95_low": 60.0, "ci95_high": 63.0, "n_seeds": 3}}
        },
        "chosen_k": {"human_corpus": {"uniform": [8, 8, 6]}},
    }
    (rep / "sherlock").mkdir(parents=True)
    (rep / "sherlock" / "metrics.json").write_text(json.dumps(sherlock))
    (rep / "sherlock_ablations").mkdir(parents=True)
    (rep / "sherlock_ablations" / "metrics.json").write_text(
        json.dumps(
            {
                "tw_iou": {
                    "human_corpus": {
                        "sherlock_without_cross_decoding": {
                            "mean": 7.77,
                            "ci95_low": 7.0,
                            "ci95_high": 8.5,
                            "n_seeds": 2,
                        }
                    }
                },
                "tw_iou_diff": {
                    "human_corpus": {
                        "sherlock_without_cross_decoding_vs_sherlock_with_comment": {
                            "mean": -4.57,
                            "ci95_low": -6.0,
                            "ci95_high": -3.1,
                        }
                    }
                },
            }
        )
    )
    _png(rep / "sherlock" / "timelines_human_corpus.png")
    _png(rep / "sherlock" / "tsne_low_events_human_corpus.png", (30, 30, 200))
    (rep / "soft_dtw_bench.json").write_text(
        json.dumps(
            {
                "fixture": "test",
                "threads": [1, 2],
                "cpu": "fixture cpu",
                "peers_missing": {"torchdtw": "exact DTW only"},
                "b4_n50_m40_d8": {
                    "efm": {"fwd_s": 0.125, "bwd_s": 0.125, "total_s": 0.25, "peak_mb": 12.5},
                    "pysdtw": {"fwd_s": 0.25, "bwd_s": 0.25, "total_s": 0.5, "peak_mb": 25.0},
                    "speedup_vs_fastest_peer": 2.0,
                    "threads_1": {
                        "efm": {"total_s": 0.375},
                        "pysdtw": {"total_s": 1.125},
                        "speedup_vs_fastest_peer": 3.0,
                    },
                },
            }
        )
    )
    v2s = {
        "fixture": "test",
        "dynamics_rmse": {
            h: {m: {"epochs_1": {"mean": 0.1234, "se": 0.0012, "n_seeds": 2}} for m in ("dnn", "video2skill")}
            for h in ("step_2", "step_5", "full")
        },
        "analogy_score": {"video2skill": 0.321, "shuffled_baseline": 0.01, "measures": "fixture measure"},
        "zero_shot_dtw": {"video2skill": {"mean": 0.4}, "measures": "fixture dtw"},
        "backbone_probe": {
            "pretrained": {
                t: {"mean": 0.6543, "ci95_low": 0.61, "ci95_high": 0.7} for t in ("step", "primitive")
            },
            "diff": {
                "pretrained_vs_random": {
                    t: {"mean": 0.0777, "ci95_low": 0.01, "ci95_high": 0.14} for t in ("step", "primitive")
                }
            },
            "n_test_videos": 30,
        },
        "backbone_gate_holds": True,
        "dynamics_rmse_diff": {
            h: {"video2skill_vs_no_backbone": {"mean": -0.0123, "ci95_low": -0.02, "ci95_high": -0.0046}}
            for h in ("step_2", "step_5", "full")
        },
        "best_pets": "dnn",
        "best_pets_full_rmse_ratio": 1.5,
        "data_sweep": {
            "16": {
                "dynamics_rmse": {
                    "full": {"video2skill": {"converged": {"mean": 0.3456, "se": 0.01, "n_seeds": 2}}}
                },
                "dynamics_rmse_diff": {
                    "full": {
                        "video2skill_vs_random_backbone": {
                            "mean": -0.0567,
                            "ci95_low": -0.08,
                            "ci95_high": -0.03,
                        }
                    }
                },
                "best_pets": "de",
                "best_pets_full_rmse_ratio": 0.987,
            }
        },
    }
    (rep / "video2skill").mkdir()
    (rep / "video2skill" / "metrics.json").write_text(json.dumps(v2s))
    frames = [Image.new("RGB", (16, 16), c) for c in ((255, 0, 0), (0, 255, 0))]
    frames[0].save(rep / "video2skill" / "skill.gif", save_all=True, append_images=frames[1:], duration=100)
    _mp4(rep / "video2skill" / "videos" / "zero_shot.mp4")
    bc = {
        "fixture": "test",
        "bc_success": {
            f"demos_{n}": {
                m: {"mean": v, "ci95_low": v - 0.1, "ci95_high": v + 0.1, "n_tasks": 2, "n_episodes": 20}
                for m, v in (("scratch", 0.25), ("robogpt_2to18", 0.5), ("expert", 1.0))
            }
            for n in (1, 3)
        },
    }
    bc["bc_success"]["frozen"] = {
        "demos_3": {
            m: {"mean": v, "ci95_low": v - 0.1, "ci95_high": v + 0.1, "n_tasks": 2, "n_episodes": 20}
            for m, v in (("random", 0.125), ("robogpt_2to18", 0.625), ("expert", 1.0))
        }
    }
    (rep / "bc_eval" / "videos").mkdir(parents=True)
    (rep / "bc_eval" / "metrics.json").write_text(json.dumps(bc))
    with open(rep / "bc_eval" / "per_task.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["demos", "method", "task", "seed", "success", "n_episodes", "mean_return"])
        w.writerows(
            [
                [1, "scratch", "reach-v3", 0, 0.3, 10, 1.0],
                [1, "scratch", "reach-v3", 1, 0.5, 10, 1.0],
                [0, "expert", "reach-v3", 0, 1.0, 10, 9.0],
            ]
        )
    _png(rep / "bc_eval" / "success.png", (10, 150, 10))
    _mp4(rep / "bc_eval" / "videos" / "expert_reach-v3_placement_10.mp4")
    (rep / "robogpt").mkdir()
    (rep / "robogpt" / "metrics.json").write_text(
        json.dumps(
            {
                "robogpt": {
                    "fixture": "test",
                    "robogpt_2to1": {"best_val_mse": 0.0321, "best_epoch": 2, "epochs": 2},
                }
            }
        )
    )
    (rep / "robogpt" / "curve_robogpt_2to1.csv").write_text("epoch,train_mse,val_mse\n1,0.5,0.6\n2,0.3,0.4\n")
    (rep / "eval_bench.json").write_text(json.dumps({"eval_bench": {"fixture": "test", "ratio": 0.876}}))
    (rep / "representation_probe").mkdir()
    probe = {
        "probe_r2": {
            "random_init": {
                "hand_pos": {"mean": 0.5, "ci95_low": 0.4, "ci95_high": 0.6},
                "action": {"mean": 0.1, "ci95_low": 0.0, "ci95_high": 0.2},
            },
            "robogpt_2to18": {
                "hand_pos": {"mean": 0.812, "ci95_low": 0.7, "ci95_high": 0.9},
                "action": {"mean": 0.2, "ci95_low": 0.1, "ci95_high": 0.3},
            },
        },
        "probe_r2_diff": {
            "robogpt_2to18_vs_random_init": {
                "hand_pos": {"mean": 0.312, "ci95_low": 0.2, "ci95_high": 0.4},
                "action": {"mean": 0.1, "ci95_low": -0.1, "ci95_high": 0.3},
            }
        },
        "protocol": {"episodes": 36, "frames": 3000, "folds": 6, "ci": "fixture ci"},
    }
    (rep / "representation_probe" / "metrics.json").write_text(json.dumps(probe))
    feats = {
        "features": {
            "robogpt_2to18": {"t1": {"dim": 256, "effective_rank": [3.25], "top5_variance": [0.99]}},
            "random": {"t1": {"dim": 256, "effective_rank": [20.0, 24.5], "top5_variance": [0.5, 0.6]}},
        }
    }
    (rep / "bc_features.json").write_text(json.dumps(feats))
    from pipelines.run_timings import (
        write_timing,  # run times: beside the outputs, as `efm stage` writes them
    )

    write_timing("metaworld_demos", 3.5, "default", {"workers": 2}, folder=rep / "timings")
    write_timing("bc_eval", 42.0, "default", {"workers": 2}, folder=rep / "timings")


def _build(cfg, root: Path) -> tuple[str, Page]:
    out = root / "reports" / "report"
    build_report(cfg, out, ReportInputs.under(root, cfg.datasets))
    text = (out / "index.html").read_text()
    assert (out / "summary.md").read_text().startswith("# ")
    return text, Page(text)


@pytest.fixture(scope="module")
def fixture_report(cfg, tmp_path_factory):
    """The report built once from write_fixtures: (project root, html text, parsed page)."""
    root = tmp_path_factory.mktemp("proj")
    write_fixtures(root)
    return (root, *_build(cfg, root))


def test_everything_missing_says_not_run(cfg, tmp_path):
    text, page = _build(cfg, tmp_path)
    assert set(page.section_text) == {"datasets", "sherlock", "video2skill", "robot", "provenance"}
    for sid in ("datasets", "sherlock", "video2skill", "robot"):
        assert "not run" in page.section_text[sid], sid
    assert page.section_text["datasets"].count("not run") >= len(cfg.datasets)
    assert "not run" in (tmp_path / "reports" / "report" / "summary.md").read_text()


def test_fixture_values_appear_in_tables(fixture_report):
    root, text, page = fixture_report
    s = page.section_text
    assert "12.34 [11.00, 13.50]" in s["sherlock"] and "45.67 [44.00, 47.00]" in s["sherlock"]
    assert "7.77 [7.00, 8.50]" in s["sherlock"] and "-4.57 [-6.00, -3.10]" in s["sherlock"]  # ablations
    assert "9.72" in s["sherlock"] and "18.56" in s["sherlock"] and "holds" in s["sherlock"]  # the gate
    assert (
        "-3.21 [-4.50, -1.90]" in s["sherlock"] and "change_point (sentences)" in s["sherlock"]
    )  # paired diff
    assert (
        "47.44 ± 1.64" in s["sherlock"] and "paper, reported (not this run)" in s["sherlock"]
    )  # conf paper_reference
    assert "61.50 [60.00, 63.00]" in s["sherlock"] and "2.00×" in s["sherlock"] and "3.00×" in s["sherlock"]
    assert "0.3750" in s["sherlock"] and "12.5" in s["sherlock"] and "exact DTW only" in s["sherlock"]
    assert (
        "0.1234 ± 0.0012" in s["video2skill"]
        and "0.0511" in s["video2skill"]
        and "0.3210" in s["video2skill"]
    )
    assert "50.0 [40.0, 60.0]" in s["robot"] and "100.0 [90.0, 110.0]" in s["robot"]
    assert "40 (n=2)" in s["robot"]  # per-task mean over training seeds
    assert "62.5 [52.5, 72.5]" in s["robot"] and "12.5 [2.5, 22.5]" in s["robot"]  # the frozen protocol
    assert "random init (frozen: random, fine-tuned: scratch)" in s["robot"]
    assert "0.03210" in s["robot"] and "0.876" in s["robot"] and "VC-1" in s["robot"]
    assert "0.812 [0.700, 0.900]" in s["robot"] and "0.312 [0.200, 0.400]" in s["robot"]  # the probe table
    assert "3.2" in s["robot"] and "22.2" in s["robot"] and "0.55" in s["robot"]  # frozen feature ranks
    assert "0.654 [0.610, 0.700]" in s["video2skill"] and "0.078 [0.010, 0.140]" in s["video2skill"]
    assert "-0.0123 [-0.0200, -0.0046]" in s["video2skill"]  # the paired difference table
    assert (
        "0.3456 ± 0.0100" in s["video2skill"] and "-0.0567 [-0.0800, -0.0300]" in s["video2skill"]
    )  # the sweep
    assert "0.987 (de)" in s["video2skill"]
    assert "not run" not in s["sherlock"] + s["video2skill"]
    md = (root / "reports" / "report" / "summary.md").read_text()
    assert "12.34 [11.00, 13.50]" in md and "0.1234 ± 0.0012" in md


def test_dataset_card_and_contact_sheet(fixture_report):
    root, text, page = fixture_report
    s = page.section_text["datasets"]
    assert "fixture source" in s and "no (real data)" in s
    assert s.count("not run") == 3  # the three configured datasets the fixture does not write
    assert "3.5 s" in page.section_text["provenance"] and "42.0 s" in page.section_text["provenance"]
    assert "sum of 2 (the report not timed)" in page.section_text["provenance"]
    assert "0.8 min (within 180 min)" in page.section_text["provenance"]  # 45.5 s against conf/report.yaml's
    assert (
        "Stage wall time of the last run: 42.0 s on" in page.section_text["robot"]
    )  # reports/timings/bc_eval.json
    sheet = next(
        a["src"] for t, a in page.attrs if t == "img" and a.get("alt") == "metaworld_demos contact sheet"
    )
    with Image.open(io.BytesIO(base64.b64decode(sheet.split(",", 1)[1]))) as im:
        assert im.size[1] == 2 * 80 + 3 * 2  # 2 episodes of 80-pixel thumbnails with 2-pixel gaps
        px = np.asarray(im.convert("L"))
    assert px[2:82, 2:82].mean() < px[84:164, 84:164].mean()  # first frame of episode 0 darker than last of 1


def test_images_and_videos_are_embedded_and_decode(fixture_report):
    root, text, page = fixture_report
    imgs = [a["src"] for t, a in page.attrs if t == "img"]
    assert len(imgs) == 6  # contact sheet, 2 SHERLock figures, 1 Video2Skill GIF, 1 BC figure, RoboGPT curves
    kinds = set()
    for src in imgs + [a["poster"] for t, a in page.attrs if t == "video"]:
        assert src.startswith("data:image/"), src[:40]
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n" or data[:6] in (b"GIF87a", b"GIF89a")
        with Image.open(io.BytesIO(data)) as im:
            im.verify()
        kinds.add(data[:3])
    assert kinds == {b"\x89PN", b"GIF"}
    vids = [a["src"] for t, a in page.attrs if t == "video"]
    assert len(vids) == 2 and all(base64.b64decode(v.split(",", 1)[1])[4:8] == b"ftyp" for v in vids)


def test_page_is_offline(fixture_report):
    root, text, page = fixture_report
    assert not [t for t, _ in page.attrs if t in ("script", "link", "iframe", "object")]
    for tag, attrs in page.attrs:
        for name in ("src", "href", "poster", "srcset", "data"):
            v = attrs.get(name)
            if v is not None:
                assert v.startswith(("data:", "#")), (tag, name, v[:60])
    assert "url(" not in text and "@import" not in text


def test_partial_and_odd_json_never_crash(cfg, tmp_path):
    rep = tmp_path / "reports"
    (rep / "sherlock").mkdir(parents=True)
    (rep / "sherlock" / "metrics.json").write_text(
        json.dumps({"tw_iou": {"human_corpus": {"uniform": {"std": 1}, "x": "oops"}, "c": []}})
    )
    (rep / "video2skill").mkdir()
    (rep / "video2skill" / "metrics.json").write_text("{not json")
    (rep / "bc_eval").mkdir()
    (rep / "bc_eval" / "metrics.json").write_text(json.dumps({"bc_success": {"demos_1": {"scratch": "?"}}}))
    (rep / "bc_eval" / "per_task.csv").write_text("demos,method\n1,scratch\n")
    (rep / "soft_dtw_bench.json").write_text(
        json.dumps({"b1_n2_m2_d1": {"efm": {"total_s": "slow"}}, "cases": 3})
    )
    (rep / "robogpt").mkdir()
    (rep / "robogpt" / "metrics.json").write_text(json.dumps({"robogpt": ["odd"]}))
    (rep / "eval_bench.json").write_text(json.dumps([1, 2]))
    (tmp_path / "dvc.lock").write_text("stages:\n  a: [1, 2]\n  b:\n    outs: oops\n")
    text, page = _build(cfg, tmp_path)
    assert "unreadable JSON" in page.section_text["video2skill"]
    # the other odd shapes: rendered as missing, never as a value
    (rep / "sherlock" / "metrics.json").write_text(json.dumps({"tw_iou": ["a"], "mof": 3, "seconds": "x"}))
    (rep / "video2skill" / "metrics.json").write_text(
        json.dumps({"dynamics_rmse": "x", "analogy_score": [1]})
    )
    (rep / "bc_eval" / "metrics.json").write_text(json.dumps({"bc_success": []}))
    text, page = _build(cfg, tmp_path)
    assert "not run" in page.section_text["robot"]


def test_compare_highlights_a_changed_value(cfg, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b" / "reports"
    write_fixtures(a)
    shutil.copytree(a / "reports", b)
    m = json.loads((b / "sherlock" / "metrics.json").read_text())
    m["tw_iou_ksent"]["human_corpus"]["uniform"]["mean"] = 55.0
    (b / "sherlock" / "metrics.json").write_text(json.dumps(m))
    files = cfg.compare_files
    ra, rb = read_folder(a, files), read_folder(b, files)  # a checkout root and a reports/ copy
    assert flatten({"x": {"y": [1, {"z": 2}]}}) == {"x.y.0": 1, "x.y.1.z": 2}
    rows = compare(ra, rb)
    changed = [r for r in rows if r.status == "changed"]
    assert [(r.key, r.delta) for r in changed] == [("tw_iou_ksent.human_corpus.uniform.mean", 5.0)]
    page = Page(render(rows, "a", "b"))
    cells = [a_ for t, a_ in page.attrs if t == "tr" and a_.get("class") == "changed"]
    assert len(cells) == 1 + 2  # the summary's "changed" row, the key in Differences and in its file's table
    out = tmp_path / "cmp.html"
    from pipelines.cli import main

    assert main(["report", "compare", str(a), str(b), "--out", str(out)]) == 0
    assert (
        "tw_iou_ksent.human_corpus.uniform.mean" in out.read_text() and 'class="changed"' in out.read_text()
    )
    assert main(["report", "compare", str(a), str(tmp_path / "missing"), "--out", str(out)]) == 2


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium not installed")
def test_images_render_in_headless_chromium(fixture_report, tmp_path):
    script = ROOT / "scripts" / "check_report_browser.py"
    page = fixture_report[0] / "reports" / "report" / "index.html"
    done = subprocess.run(
        [sys.executable, str(script), str(page)], capture_output=True, text=True, timeout=180
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["images"] == 6
    broken = tmp_path / "broken.html"  # the check can fail: a PNG header with nothing behind it
    broken.write_text(
        '<!DOCTYPE html><html><body><img alt="bad" src="data:image/png;base64,iVBORw0KGgo="></body></html>'
    )
    done = subprocess.run(
        [sys.executable, str(script), str(broken)], capture_output=True, text=True, timeout=180
    )
    assert done.returncode == 1 and "bad" in done.stdout
