"""The procedural cooking corpus: determinism, YouCook2 schema, mp4s, card, and distinct primitive dynamics."""

from __future__ import annotations

import json

import av
import numpy as np
import pytest

from pipelines.data import procedural_scenes as scenes
from pipelines.data.procedural_recipes import ACTIONS, RECIPES, food_colour, recipe_book
from pipelines.stages.procedural_corpus import Config, run

RAW = dict(
    seed=0,
    n_videos=4,
    n_recipes=2,
    fps=10,
    frames_per_video=[30, 40],
    image_size=[48, 64],
    validation_fraction=0.2,
    crf=23,
    close_up_zoom=[1.6, 2.2],
    reframe_inside_step=0.3,
    workers=0,
    profile="smoke",
)
CFG = Config.model_validate(RAW)


def decode(path) -> tuple[np.ndarray, av.VideoStream]:
    with av.open(str(path)) as box:
        stream = box.streams.video[0]
        frames = np.stack([f.to_ndarray(format="rgb24") for f in box.decode(stream)])
        return frames, (stream.codec_context.name, stream.codec_context.pix_fmt)


@pytest.fixture(scope="module")
def corpora(tmp_path_factory):
    """The tiny corpus generated twice: in this process, and in a fresh process with two spawned workers
    while other processes load the cores (as on a busy CI machine)."""
    from test_byte_stable import cpu_load, run_fresh

    root = tmp_path_factory.mktemp("proc")
    one = run(CFG.replace(workers=1), root / "one")
    with cpu_load():
        two = run_fresh("pipelines.stages.procedural_corpus.run", CFG.replace(workers=2), root / "two")
    return root / "one", root / "two", one, two


def test_same_bytes_across_runs_workers_and_load(corpora):
    from test_byte_stable import assert_same_tree

    a, b, sa, sb = corpora
    assert_same_tree(a, b)  # every file, videos included, byte for byte
    assert sa["n_frames"] == sb["n_frames"] and sa["n_videos"] == 4 and sa["n_recipes"] == 2


def test_youcook2_schema(corpora):
    out, _, summary, _ = corpora
    db = json.loads((out / "annotations.json").read_text())
    assert list(db) == ["database"]
    db = db["database"]
    assert sorted(db) == [f"proc_{i:06d}" for i in range(4)]
    names = {name for name, _ in recipe_book(2)}
    for vid, e in db.items():
        assert list(e) == [
            "duration",
            "subset",
            "recipe_type",
            "video_url",
            "annotations",
            "low_level_annotations",
        ]
        assert e["subset"] in ("training", "validation") and e["recipe_type"] in names
        assert e["video_url"] == f"generated://{vid}"
        assert 30 <= round(e["duration"] * CFG.fps) <= 40
        high, low = e["annotations"], e["low_level_annotations"]
        assert [a["id"] for a in high] == list(range(len(high))) and 3 <= len(high) <= 6
        assert [a["id"] for a in low] == list(range(len(low)))
        last_end = 0.0
        for a in high:
            start, end = a["segment"]
            assert last_end <= start < end <= e["duration"]
            assert isinstance(a["sentence"], str) and a["sentence"]
            last_end = end
            parts = [p for p in low if start <= p["segment"][0] < end]
            assert 1 <= len(parts) <= 3
            assert (
                parts[0]["segment"][0] == start and parts[-1]["segment"][1] == end
            )  # primitives tile the step
            assert all(p["segment"][1] == q["segment"][0] for p, q in zip(parts, parts[1:], strict=False))
            assert all(
                p["segment"][0] < p["segment"][1] and p["motion"] in scenes.PRIMITIVES and p["sentence"]
                for p in parts
            )
        assert sum(
            1 for p in low for a in high if a["segment"][0] <= p["segment"][0] < a["segment"][1]
        ) == len(low)
    subsets = [e["subset"] for e in db.values()]
    assert subsets.count("validation") == 2  # one of each recipe's two videos
    assert summary["n_frames"] == sum(round(e["duration"] * CFG.fps) for e in db.values())


def test_mp4s_match_durations(corpora):
    out = corpora[0]
    db = json.loads((out / "annotations.json").read_text())["database"]
    for vid, e in db.items():
        frames, (codec, pix_fmt) = decode(out / "videos" / f"{vid}.mp4")
        assert len(frames) == round(e["duration"] * CFG.fps)
        assert frames.shape[1:] == (*CFG.image_size, 3) and codec == "h264" and pix_fmt == "yuv420p"
        assert frames.std() > 5  # something is drawn


def test_card_says_generated(corpora):
    card = (corpora[0] / "dataset_card.md").read_text()
    assert "GENERATED" in card and "pipelines/data/procedural_corpus.py" in card and "not recorded" in card
    assert "tomato soup" in card and "pancakes" in card


def test_replaces_output_whole_and_refuses_foreign_folders(tmp_path):
    cfg = CFG.replace(n_videos=2, workers=1)
    out = tmp_path / "corpus"
    run(cfg, out)
    (out / "stray.txt").write_text("old")
    (tmp_path / ".corpus.partial").mkdir()  # a stale partial from an interrupted run
    run(cfg, out)
    assert not (out / "stray.txt").exists() and len(list((out / "videos").iterdir())) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corpus"]
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("x")
    with pytest.raises(ValueError, match="not a procedural corpus"):
        run(cfg, foreign)


@pytest.mark.parametrize(
    "change, key",
    [
        ({"image_size": [47, 64]}, "image_size"),
        ({"frames_per_video": [40, 30]}, "frames_per_video"),
        ({"n_recipes": 0}, "n_recipes"),
        ({"validation_fraction": 1.5}, "validation_fraction"),
        ({"fps": "10"}, "fps"),
        ({"close_up_zoom": [2.0, 1.5]}, "close_up_zoom"),
        ({"close_up_zoom": 2.0}, "close_up_zoom"),
        ({"reframe_inside_step": 1.5}, "reframe_inside_step"),
    ],
)
def test_bad_config_names_the_key(change, key):
    with pytest.raises(ValueError, match=key):
        Config.model_validate(RAW | change)


def test_missing_key_is_named():
    with pytest.raises(ValueError, match="crf"):
        Config.model_validate({k: v for k, v in RAW.items() if k != "crf"})


def test_conf_file_loads_and_the_card_settings_keep_its_keys_and_values():
    from pipelines.config import load_config

    cfg = load_config(Config, "procedural_corpus", profile="smoke")
    assert cfg.n_videos == 6 and cfg.frames_per_video == (40, 60) and cfg.workers == 2
    settings = CFG.settings()  # written into the card: the conf's keys and values, workers left out
    assert list(settings) == [k for k in RAW if k not in ("workers", "profile")]
    assert settings == {k: v for k, v in RAW.items() if k not in ("workers", "profile")}
    assert isinstance(
        Config.model_validate(RAW | {"reframe_inside_step": 1}).settings()["reframe_inside_step"], int
    )


def test_recipes_are_well_formed():
    book = recipe_book(128)
    assert len({name for name, _ in book}) == 128 and [n for n, _ in book[: len(RECIPES)]] == list(RECIPES)
    assert recipe_book(3) == book[:3]
    for _, steps in book:
        assert 3 <= len(steps) <= 6 and sum(not s["optional"] for s in steps) >= 3
        assert all(s["action"] in ACTIONS and s["obj"] in scenes.KINDS for s in steps)


def test_primitives_have_distinct_dynamics():
    """In a still scene (no noise, drift or distractors): chop moves vertically, spread horizontally, stir
    in circles; pouring mostly holds still while whisking keeps the frame changing."""
    rng = np.random.default_rng(0)
    sc = scenes.make_scene(rng, 64, 64, ["board", "bowl"])
    sc.update(noise=[np.zeros((64, 64, 3), np.int16)] * 4, distractors=[])
    sc["cam"].update(th_amp=0.0, s_amp=0.0, sh_amp=np.zeros(2))
    sc["light"]["amp"] = 0.0
    prims = ["chop", "stir", "pour", "whisk", "spread"]
    plan = [
        dict(
            prim=p, obj="board" if p in ("chop", "spread") else "bowl", food="soup", f0=40 * k, f1=40 * k + 40
        )
        for k, p in enumerate(prims)
    ]
    frames = np.stack(list(scenes.render(sc, plan, 200, 10, {"soup": food_colour("soup")}, rng))).astype(
        float
    )
    tips = scenes.trajectory(sc, plan, 200, 10, np.random.default_rng(1))[0]
    motion, change = {}, {}
    for k, p in enumerate(prims):
        motion[p] = np.abs(np.diff(tips[40 * k + 5 : 40 * k + 40], axis=0)).mean(
            0
        )  # mean |dx|, |dy| per frame
        change[p] = np.abs(np.diff(frames[40 * k + 5 : 40 * k + 40], axis=0)).mean()
    assert motion["chop"][1] > 3 * motion["chop"][0]
    assert motion["spread"][0] > 3 * motion["spread"][1]
    assert 0.33 < motion["stir"][1] / motion["stir"][0] < 3
    assert change["pour"] < 0.5 * change["whisk"] and change["pour"] < 0.5 * change["chop"]


def test_each_step_is_a_new_shot_cut_where_the_previous_step_ends():
    """camera_plan: one shot per step starting at the previous step's end (0 for the first), at most one
    more inside a step at a primitive change; the frames around a cut differ far more than frames
    inside a shot."""
    from pipelines.data.procedural_videos import compose_video, frames_of

    c = CFG.replace(frames_per_video=[120, 140], reframe_inside_step=0.0, image_size=[64, 64])
    v = compose_video(c, 1, recipe_book(2)[1])
    plan, shots = v["plan"], v["shots"]
    assert [s["f0"] for s in shots] == [0] + [s["f1"] for s in plan[:-1]]
    assert [i["food"] for i in v["ingredients"]] == [s["food"] for s in plan]
    frames = np.stack(list(frames_of(v))).astype(np.float32)
    step = np.abs(np.diff(frames, axis=0)).mean((1, 2, 3))  # (T - 1,) change from frame t to t + 1
    cuts = [s["f0"] for s in shots[1:]]
    around = [step[f - 1 : f + 3].max() for f in cuts]  # the cut and the short pan after it
    assert min(around) > 2 * np.median(step)
    inside = CFG.replace(reframe_inside_step=1.0)
    v2 = compose_video(inside, 1, recipe_book(2)[1])
    assert len(v2["shots"]) == len(v2["plan"]) + sum(len(s["prims"]) > 1 for s in v2["plan"])
