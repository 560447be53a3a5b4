"""Chess positions as pixels and as exact piece planes (needs python-chess: the `chess` extra).

`render_board` draws a board as an RGB uint8 image with OpenCV: white at the bottom (a1 bottom left),
light/dark squares, the last move's from/to squares tinted yellow, and one glyph per piece type
(pawn small disc, knight triangle, bishop diamond, rook square, queen large disc, king large disc
with a cross), white pieces light with a dark rim, black pieces dark with a light rim, and the
piece letter inside the glyph (legible from about 96 px). Drawn at twice the size or more, then
resized down (INTER_AREA), so edges stay smooth at any size.

`board_planes` is the exact encoding: 12 planes x 64 squares = 768 float32 values, index
`plane * 64 + square`, planes white P N B R Q K then black P N B R Q K, squares in python-chess
order (a1=0, b1=1, ..., h8=63); 1.0 where that piece stands, else 0.0.
"""

from __future__ import annotations

import chess
import cv2
import numpy as np

PIECE_ORDER = (chess.PAWN, chess.KNIGHT, chess.BISHOP, chess.ROOK, chess.QUEEN, chess.KING)
PLANE_NAMES = [
    f"{colour}_{chess.piece_name(p)}_{chess.square_name(s)}"
    for colour in ("white", "black")
    for p in PIECE_ORDER
    for s in chess.SQUARES
]

LIGHT, DARK = (240, 217, 181), (181, 136, 99)
LIGHT_MOVED, DARK_MOVED = (247, 236, 116), (218, 195, 74)
WHITE_FILL, WHITE_RIM = (250, 250, 250), (20, 20, 20)
BLACK_FILL, BLACK_RIM = (25, 25, 25), (235, 235, 235)
_BACKGROUND: dict[int, np.ndarray] = {}  # cell size -> empty board


def board_planes(board: chess.Board) -> np.ndarray:
    """The (768,) float32 piece-plane encoding of `board` (layout in the module docstring)."""
    planes = np.zeros((12, 64), dtype=np.float32)
    for square, piece in board.piece_map().items():
        planes[(0 if piece.color == chess.WHITE else 6) + PIECE_ORDER.index(piece.piece_type), square] = 1.0
    return planes.reshape(-1)


def planes_to_board(planes: np.ndarray) -> dict[int, chess.Piece]:
    """Inverse of `board_planes`: square -> piece, for values > 0.5."""
    out = {}
    for plane, square in zip(*np.nonzero(np.asarray(planes).reshape(12, 64) > 0.5), strict=True):
        out[int(square)] = chess.Piece(PIECE_ORDER[plane % 6], chess.WHITE if plane < 6 else chess.BLACK)
    return out


def _glyph(img: np.ndarray, piece: chess.Piece, cx: int, cy: int, cell: int) -> None:
    fill, rim = (WHITE_FILL, WHITE_RIM) if piece.color == chess.WHITE else (BLACK_FILL, BLACK_RIM)
    h = cell // 2
    t = piece.piece_type
    if t in (chess.PAWN, chess.QUEEN, chess.KING):
        r = int(h * (0.45 if t == chess.PAWN else 0.8))
        cv2.circle(img, (cx, cy), r, fill, -1, cv2.LINE_AA)
        cv2.circle(img, (cx, cy), r, rim, max(1, cell // 16), cv2.LINE_AA)
        if t == chess.KING:
            a = int(r * 0.55)
            cv2.line(img, (cx - a, cy), (cx + a, cy), rim, max(1, cell // 12), cv2.LINE_AA)
            cv2.line(img, (cx, cy - a), (cx, cy + a), rim, max(1, cell // 12), cv2.LINE_AA)
            return
    else:
        r = int(h * 0.75)
        if t == chess.KNIGHT:
            pts = [(cx, cy - r), (cx + r, cy + r), (cx - r, cy + r)]
        elif t == chess.BISHOP:
            pts = [(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)]
        else:
            pts = [(cx - r, cy - r), (cx + r, cy - r), (cx + r, cy + r), (cx - r, cy + r)]
        poly = np.array(pts, dtype=np.int32)
        cv2.fillPoly(img, [poly], fill, cv2.LINE_AA)
        cv2.polylines(img, [poly], True, rim, max(1, cell // 16), cv2.LINE_AA)
    if t != chess.PAWN:
        letter = piece.symbol().upper()
        scale = cell / 64
        (w, hh), _ = cv2.getTextSize(letter, cv2.FONT_HERSHEY_SIMPLEX, scale, max(1, cell // 20))
        org = (cx - w // 2, cy + hh // 2 + (r // 4 if t == chess.KNIGHT else 0))
        cv2.putText(img, letter, org, cv2.FONT_HERSHEY_SIMPLEX, scale, rim, max(1, cell // 20), cv2.LINE_AA)


def _paint(img: np.ndarray, cell: int, squares, moved: set[int]) -> np.ndarray:
    """Fill `squares` of the canvas with their colour (highlighted if in `moved`)."""
    for square in squares:
        f, r = chess.square_file(square), chess.square_rank(square)
        light = (f + r) % 2 == 1
        colour = (LIGHT_MOVED if light else DARK_MOVED) if square in moved else (LIGHT if light else DARK)
        img[(7 - r) * cell : (8 - r) * cell, f * cell : (f + 1) * cell] = colour
    return img


def render_board(board: chess.Board, size: int, last_move: chess.Move | None = None) -> np.ndarray:
    """`board` as a (size, size, 3) RGB uint8 image (white at the bottom); `last_move` is highlighted."""
    if size < 8:
        raise ValueError(f"image size {size} is too small for an 8x8 board")
    cell = max(16, 2 * -(-size // 8))  # drawn at >= 2x, then resized down: smooth edges at any size
    if cell not in _BACKGROUND:
        empty = np.zeros((8 * cell, 8 * cell, 3), dtype=np.uint8)
        _BACKGROUND[cell] = _paint(empty, cell, chess.SQUARES, set())
    img = _BACKGROUND[cell].copy()
    if last_move is not None:
        moved = {last_move.from_square, last_move.to_square}
        _paint(img, cell, moved, moved)
    for square, piece in board.piece_map().items():
        f, r = chess.square_file(square), chess.square_rank(square)
        _glyph(img, piece, f * cell + cell // 2, (7 - r) * cell + cell // 2, cell)
    if size == img.shape[0]:
        return img
    return cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)
