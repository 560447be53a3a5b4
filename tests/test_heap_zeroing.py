"""pipelines/data/heap_zeroing.py: blocks handed out inside the block are zero-filled, whatever was
freed before, and the two ways we encode video (the procedural corpus's encoder; the options our
LeRobot writer gives libx264) give one byte string after any heap state, at widths where without
the zeroing they did not (64 px procedural videos, 96 px chess boards). CI once saw a long-lived
process and a fresh worker write different bytes for one procedural video."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pipelines.data import heap_zeroing

pytestmark = pytest.mark.skipif(not heap_zeroing.available(), reason="needs glibc")

# Run in a fresh process. dirty(seed) leaves freed blocks full of garbage, as a long-lived process has.
PRELUDE = """
import ctypes, hashlib, json, random, sys
import numpy as np
from pipelines.data.heap_zeroing import zeroed_allocations
libc = ctypes.CDLL("libc.so.6")
libc.malloc.restype, libc.malloc.argtypes, libc.free.argtypes = ctypes.c_void_p, [ctypes.c_size_t], [ctypes.c_void_p]
def dirty(seed):
    r, blocks = random.Random(seed), []
    for _ in range(3000):
        size = r.choice([512, 1024, 2048, 3072, 4608, 9216, 9300, 16384, 65536, 300000]) + r.randrange(64)
        blocks.append(libc.malloc(size))
        ctypes.memset(blocks[-1], r.randrange(256), size)
    r.shuffle(blocks)
    for b in blocks[: r.randrange(1, len(blocks))]:
        libc.free(b)
"""

BLOCKS = """
found = []
for seed in range(4):
    dirty(seed)
    with zeroed_allocations():
        ps = [libc.malloc(n) for n in (2048, 4608, 9300, 65536)]
        found.append(all(not any(ctypes.string_at(p, n)) for p, n in zip(ps, (2048, 4608, 9300, 65536))))
    for p in ps:
        libc.free(p)
print(json.dumps(found))
"""

LEROBOT_ENCODE = """
from fractions import Fraction
import av
from PIL import Image
from lerobot.datasets.video_utils import RGBEncoderConfig
import chess
from pipelines.ingest.chess_board import render_board
enc = RGBEncoderConfig(vcodec="h264", crf=18)  # as pipelines/data/lerobot_writer.py builds it
board, frames = chess.Board(), []
for san in ["e4", "e5", "Nf3", "Nc6", "Bb5", "a6", "Ba4", "Nf6", "O-O", "Be7", "Re1", "b5", "Bb3", "d6"]:
    move = board.push_san(san)
    frames += [render_board(board, 96, move)] * 3
def encode():
    with zeroed_allocations(), av.open(sys.argv[1], "w") as box:
        s = box.add_stream(enc.vcodec, 10, options=enc.get_codec_options(None, as_strings=True))
        s.pix_fmt, s.width, s.height, s.time_base = enc.pix_fmt, 96, 96, Fraction(1, 10)
        for k, img in enumerate(frames):
            f = av.VideoFrame.from_image(Image.fromarray(img))
            f.pts, f.time_base = k, Fraction(1, 10)
            for p in s.encode(f):
                box.mux(p)
        for p in s.encode():
            box.mux(p)
    return hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest()
digests = [encode()]
for seed in range(12):  # without the zeroing, one of these states changed the bytes
    dirty(seed)
    digests.append(encode())
print(json.dumps(digests))
"""


PROCEDURAL_ENCODE = """
import pipelines.data.procedural_videos as pv
from pipelines.data.procedural_recipes import recipe_book
if sys.argv[3] == "off":
    from contextlib import nullcontext
    pv.zeroed_allocations = nullcontext
cfg = pv.CorpusConfig.model_validate_json(sys.argv[1])
frames = list(pv.frames_of(pv.compose_video(cfg, 0, recipe_book(cfg.n_recipes)[0])))
def encode():
    pv.encode_video(frames, sys.argv[2], cfg.fps, cfg.crf, cfg.image_size[1], cfg.image_size[0])
    return hashlib.sha256(open(sys.argv[2], "rb").read()).hexdigest()
digests = [encode()]
for seed in range(12):
    dirty(seed)
    digests.append(encode())
print(json.dumps(digests))
"""


def _run(code: str, *args: str) -> list:
    out = subprocess.run([sys.executable, "-c", PRELUDE + code, *args], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_blocks_are_zero_whatever_was_freed_before():
    assert _run(BLOCKS) == [True] * 4


def test_zeroing_is_off_outside_the_block():
    import ctypes

    libc = ctypes.CDLL("libc.so.6")
    with heap_zeroing.zeroed_allocations(), heap_zeroing.zeroed_allocations():
        pass
    assert heap_zeroing._depth == 0  # nested blocks unwind to off
    assert libc.mallopt(heap_zeroing.M_PERTURB, 0) == 1


def test_lerobot_encoder_options_give_one_byte_string(tmp_path):
    """Measured with nullcontext in place of the zeroing: 2 digests (not asserted, as above)."""
    digests = _run(LEROBOT_ENCODE, str(tmp_path / "board.mp4"))
    assert len(set(digests)) == 1, digests


def test_procedural_videos_give_one_byte_string(tmp_path):
    """Measured on an AVX-512 machine with the zeroing off (argument "off"), this probe found 3
    digests at this width; that is not asserted, since it depends on the CPU and the heap."""
    from test_procedural_corpus import CFG

    digests = _run(PROCEDURAL_ENCODE, CFG.model_dump_json(), str(tmp_path / "v.mp4"), "on")
    assert len(set(digests)) == 1, digests
