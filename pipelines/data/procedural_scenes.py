"""Drawing for the procedural cooking corpus (pipelines/data/procedural_corpus.py): scenes and motion primitives.

Needs numpy and opencv; nothing else. `make_scene` draws everything random about one video (viewpoint
and its slow drift, colours, background texture, clutter, object placement, hand, distractors,
lighting, noise); `render` yields the video's RGB frames from a scene and a plan of timed motion
primitives. Coordinates are world units: the work surface is [0, 1] x [0, 1], y pointing down as in
images; a per-frame camera (an affine map that drifts like a hand-held phone) takes them to pixels.
"""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np

PRIMITIVES = ("stir", "whisk", "spread", "chop", "pour", "flip", "shake", "scoop")
UTENSILS = {
    "stir": "spoon",
    "whisk": "whisk",
    "spread": "knife",
    "chop": "knife",
    "pour": "cup",
    "flip": "spatula",
    "shake": "shaker",
    "scoop": "spoon",
}
KINDS = ("board", "bowl", "pot", "pan", "plate")
_SLOTS = [(0.22, 0.34), (0.5, 0.3), (0.78, 0.34), (0.22, 0.72), (0.5, 0.74), (0.78, 0.72)]
_ANCHORS = [(0.5, 1.45), (1.25, 1.3), (1.45, 0.6), (-0.25, 1.3)]  # where the arm enters
_SKIN = [(233, 192, 160), (198, 134, 96), (141, 85, 54), (250, 214, 185), (170, 110, 75)]
_COS, _SIN = (
    np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
    np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
)
_BLEND_S = 0.3  # seconds the hand takes to settle onto a new primitive's path


def ellipse_pts(c, rx: float, ry: float, ang: float = 0.0) -> np.ndarray:
    """(24, 2) points of an ellipse centred at c, radii rx, ry, rotated by ang radians."""
    x, y = rx * _COS, ry * _SIN
    ca, sa = np.cos(ang), np.sin(ang)
    return np.stack([c[0] + ca * x - sa * y, c[1] + sa * x + ca * y], 1)


def rect_pts(c, hw: float, hh: float, ang: float = 0.0) -> np.ndarray:
    """(4, 2) corners of a rectangle centred at c with half sizes hw, hh, rotated by ang radians."""
    ca, sa = np.cos(ang), np.sin(ang)
    x, y = np.array([-hw, hw, hw, -hw]), np.array([-hh, -hh, hh, hh])
    return np.stack([c[0] + ca * x - sa * y, c[1] + sa * x + ca * y], 1)


def _col(c) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.clip(c, 0, 255))


class Canvas:
    """Draws world-unit shapes into an RGB uint8 image through the affine map px = A @ p + b."""

    def __init__(self, img: np.ndarray, A: np.ndarray, b: np.ndarray):
        self.img, self.A, self.b = img, A, b
        self.k = float(np.sqrt(abs(np.linalg.det(A))))  # pixels per world unit

    def _px(self, pts) -> np.ndarray:
        return np.round((np.asarray(pts, dtype=np.float64) @ self.A.T + self.b) * 16).astype(np.int32)

    def poly(self, pts, col) -> None:
        cv2.fillPoly(self.img, [self._px(pts)], _col(col), cv2.LINE_AA, 4)

    def ring(self, pts, col, width: float) -> None:
        cv2.polylines(
            self.img, [self._px(pts)], True, _col(col), max(1, round(width * self.k)), cv2.LINE_AA, 4
        )

    def line(self, p, q, width: float, col) -> None:
        a, b = self._px([p, q])
        cv2.line(
            self.img,
            tuple(map(int, a)),
            tuple(map(int, b)),
            _col(col),
            max(1, round(width * self.k)),
            cv2.LINE_AA,
            4,
        )


def _background(rng: np.random.Generator, size: int) -> np.ndarray:
    """A (size, size, 3) raster of the counter top covering world [-0.5, 1.5]^2: colour and texture."""
    base = rng.uniform(40, 220, 3)
    style = int(rng.integers(4))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size * 2 - 0.5  # world coordinates
    smooth = cv2.resize(rng.random((8, 8)).astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC)
    if style == 0:  # wood planks with grain
        period = rng.uniform(0.12, 0.3)
        tex = 0.5 * np.sin(yy * 2 * np.pi / period * 3 + 4 * smooth) + 0.5 * ((yy // period) % 2)
    elif style == 1:  # tiles with grout
        period = rng.uniform(0.15, 0.35)
        tex = ((xx // period + yy // period) % 2) * 0.6 - 1.2 * (
            (xx % period < 0.012) | (yy % period < 0.012)
        )
    elif style == 2:  # granite speckle
        tex = smooth + 1.5 * (rng.random((size, size)).astype(np.float32) > 0.93)
    else:  # cloth stripes
        period = rng.uniform(0.05, 0.2)
        tex = 0.8 * ((np.cos(rng.uniform(0, 3)) * xx + np.sin(rng.uniform(0, 3)) * yy) % period < period / 2)
    amp = rng.uniform(10, 35)
    img = base[None, None, :] + amp * tex[..., None] * rng.uniform(0.6, 1.4, 3)
    wall = rng.uniform(-0.45, 0.05)  # everything above this line is the wall behind the counter
    img[yy < wall] = rng.uniform(60, 230, 3) + 8 * smooth[yy < wall, None]
    return np.clip(img, 0, 255).astype(np.uint8)


def _object_colour(rng: np.random.Generator, kind: str) -> np.ndarray:
    if kind == "board":
        return np.array([170, 120, 70]) * rng.uniform(0.7, 1.25) + rng.uniform(-15, 15, 3)
    if kind in ("pot", "pan"):
        return np.full(3, rng.uniform(50, 170)) + rng.uniform(-25, 25, 3)
    if kind == "plate":
        return np.full(3, rng.uniform(200, 250)) + rng.uniform(-15, 5, 3)
    return rng.uniform(30, 240, 3)


def make_scene(rng: np.random.Generator, height: int, width: int, kinds: list[str]) -> dict:
    """Everything random about one video; `kinds` are the work objects its recipe needs (each once)."""
    R = max(height, width)
    bg = _background(rng, 2 * R)
    order = rng.permutation(len(_SLOTS))
    objects = {}
    for slot, kind in zip(order[: len(kinds)], kinds, strict=True):
        c = np.array(_SLOTS[slot]) + rng.uniform(-0.04, 0.04, 2)
        objects[kind] = dict(
            kind=kind,
            c=c,
            r=rng.uniform(0.1, 0.14),
            colour=_object_colour(rng, kind),
            ang=rng.uniform(-0.6, 0.6),
            spots=rng.uniform(-1, 1, (40, 2)),
        )
    cv = Canvas(bg, np.eye(2) * R, np.array([0.5 * R, 0.5 * R]))  # world -> background raster
    for slot in order[len(kinds) :][: int(rng.integers(0, 3))]:  # static clutter in the free slots
        c = np.array(_SLOTS[slot]) + rng.uniform(-0.05, 0.05, 2)
        col = rng.uniform(20, 240, 3)
        if rng.random() < 0.5:
            cv.poly(ellipse_pts(c, 0.05, 0.05), col)
            cv.poly(ellipse_pts(c, 0.035, 0.035), col * 0.7)
        else:
            cv.poly(rect_pts(c, rng.uniform(0.03, 0.1), rng.uniform(0.03, 0.08), rng.uniform(0, 3)), col)
    u = rng.uniform
    return dict(
        height=height,
        width=width,
        bg=bg,
        objects=objects,
        cam=dict(
            s=u(0.8, 1.0),
            th=u(-0.25, 0.25),
            shift=u(-0.06, 0.06, 2),
            th_amp=u(0, 0.04),
            sh_amp=u(0, 0.025, 2),
            s_amp=u(0, 0.03),
            period=u(4, 12, 3),
            phase=u(0, 6.3, 3),
        ),
        anchor=np.array(_ANCHORS[int(rng.integers(len(_ANCHORS)))]) + u(-0.1, 0.1, 2),
        skin=np.array(_SKIN[int(rng.integers(len(_SKIN)))]) + u(-12, 12, 3),
        sleeve=u(20, 240, 3),
        handle=u(20, 240, 3),
        metal=np.full(3, u(150, 230)),
        cup=u(30, 240, 3),
        shaker=u(30, 240, 3),
        speed=u(0.75, 1.3),
        wobble=dict(amp=u(0.002, 0.01), freq=u(0.2, 0.8, 2), phase=u(0, 6.3, 2)),
        distractors=[
            dict(
                shape=int(rng.integers(3)),
                col=u(20, 240, 3),
                size=u(0.015, 0.05),
                c=u(0.0, 1.0, 2),
                amp=u(0.05, 0.35, 2),
                freq=u(0.03, 0.6, 2),
                phase=u(0, 6.3, 2),
                above=rng.random() < 0.3,
            )
            for _ in range(int(rng.integers(1, 4)))
        ],
        light=dict(gain=u(0.85, 1.1), amp=u(0, 0.08), period=u(3, 10), phase=u(0, 6.3), bias=u(-10, 10)),
        noise=[rng.normal(0, u(1, 4), (height, width, 3)).astype(np.int16) for _ in range(4)],
    )


def camera(scene: dict, t: float, shot: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(A, b): world -> pixel affine map at time t (base viewpoint plus a slow hand-held drift);
    `shot` (focus, zoom, th: see `shot_track`) frames a close-up: the world point `focus` at the
    image centre, magnified by `zoom` and turned by `th` radians."""
    c, h, w = scene["cam"], scene["height"], scene["width"]
    osc = np.sin(2 * np.pi * t / c["period"] + c["phase"])
    focus, zoom, dth = (shot["focus"], shot["zoom"], shot["th"]) if shot else (np.array([0.5, 0.5]), 1.0, 0.0)
    th = c["th"] + dth + c["th_amp"] * osc[0]
    s = c["s"] * zoom * (1 + c["s_amp"] * osc[1]) * min(h, w)
    A = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    shift = (c["shift"] + c["sh_amp"] * osc[[2, 0]]) * min(h, w)
    return A, np.array([w / 2, h / 2]) + shift - A @ focus


def shot_track(shots: list[dict], n_frames: int, fps: float, blend_s: float = 0.3) -> list[dict]:
    """Per frame, the camera shot: each shot (f0 = its first frame, focus (2,), zoom, th) holds until
    the next begins; the camera moves to a new shot within `blend_s` seconds (a quick pan), and
    frames before the first shot use the first."""
    out, k = [], 0
    keys = ("focus", "zoom", "th")
    for f in range(n_frames):
        while k + 1 < len(shots) and shots[k + 1]["f0"] <= f:
            k += 1
        cur = shots[k]
        u = _smooth((f - cur["f0"] + 1) / max(blend_s * fps, 1.0)) if k > 0 else 1.0
        prev = shots[k - 1] if k > 0 else cur
        out.append(
            {key: np.asarray(prev[key]) + (np.asarray(cur[key]) - np.asarray(prev[key])) * u for key in keys}
        )
    return out


def _path(prim: str, tau: float, dur: float, speed: float, r: float) -> tuple[float, float, float]:
    """Offset (dx, dy) of the utensil tip from the object centre tau s into a primitive, and an aux value
    (pour: tilt 0..1; flip: phase of the arc 0..1)."""
    w = 2 * np.pi * speed
    if prim == "stir":  # circles
        return r * 0.55 * np.cos(w * 0.6 * tau), r * 0.4 * np.sin(w * 0.6 * tau), 0.0
    if prim == "whisk":  # fast small circles
        return r * 0.22 * np.cos(w * 2.0 * tau), r * 0.16 * np.sin(w * 2.0 * tau), 0.0
    if prim == "spread":  # horizontal sweeps
        ph = (speed * 0.8 * tau) % 1
        return r * 0.6 * (4 * abs(ph - 0.5) - 1), r * 0.25 * np.sin(w * 0.15 * tau), 0.0
    if prim == "chop":  # vertical strokes, advancing across the board
        return r * (tau / dur - 0.5), -r * 0.55 * abs(np.sin(w * 0.7 * tau)), 0.0
    if prim == "pour":  # tilt, hold, tilt back
        u = tau / dur
        return r * 0.35, -r * 1.05, float(np.clip(min(u / 0.25, (1 - u) / 0.15), 0, 1))
    if prim == "flip":  # arc up and over
        ph = (speed * 0.7 * tau) % 1
        return r * 0.6 * (2 * ph - 1), -r * 1.4 * np.sin(np.pi * ph), ph
    if prim == "shake":  # fast small jitter above the object
        j = np.sin(41.3 * speed * tau), np.sin(57.1 * speed * tau + 1.0) + 0.5 * np.sin(23.9 * tau)
        return r * 0.16 * j[0], -r * 0.9 + r * 0.12 * j[1], 0.0
    if prim == "scoop":  # U-shaped dip, then back through the air
        ph = (speed * 0.6 * tau) % 1
        if ph < 0.7:
            u = 2 * ph / 0.7 - 1
            return r * 0.6 * u, -r * 0.6 * u * u + r * 0.1, ph
        u = (ph - 0.7) / 0.3
        return r * 0.6 * (1 - 2 * u), -r * 0.6 - r * 0.25 * np.sin(np.pi * u), ph
    raise ValueError(f"unknown primitive {prim!r} (known: {PRIMITIVES})")


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)


def trajectory(scene: dict, plan: list[dict], n_frames: int, fps: float, rng: np.random.Generator):
    """Per frame: the utensil tip (world), aux value, index of the active primitive (-1 when idle) and index
    of the primitive whose utensil the hand holds (idle frames: the next one's).

    The hand glides between primitives and objects (no jumps at boundaries)."""
    idx = np.full(n_frames, -1)
    for k, s in enumerate(plan):
        idx[s["f0"] : s["f1"]] = k
    speeds = [scene["speed"] * rng.uniform(0.85, 1.15) for _ in plan]
    wb = scene["wobble"]
    rest = scene["anchor"] + 0.6 * (np.array([0.5, 0.5]) - scene["anchor"])
    tips, aux = np.zeros((n_frames, 2)), np.zeros(n_frames)
    prev, f = rest, 0

    def target(k: int, tau: float) -> tuple[np.ndarray, float]:
        s, obj = plan[k], scene["objects"][plan[k]["obj"]]
        dx, dy, a = _path(s["prim"], tau, (s["f1"] - s["f0"]) / fps, speeds[k], obj["r"])
        return obj["c"] + np.array([dx, dy]), a

    while f < n_frames:
        if idx[f] >= 0:
            k, start = idx[f], prev
            for g in range(plan[k]["f0"], plan[k]["f1"]):
                tau = (g - plan[k]["f0"]) / fps
                p, aux[g] = target(k, tau)
                tips[g] = start + (p - start) * _smooth((tau + 1 / fps) / _BLEND_S)
            f = plan[k]["f1"]
        else:
            g1 = f + int(np.argmax(idx[f:] >= 0)) if (idx[f:] >= 0).any() else n_frames
            goal = target(idx[g1], 0.0)[0] if g1 < n_frames else rest
            for g in range(f, g1):
                tips[g] = prev + (goal - prev) * _smooth((g - f + 1) / (g1 - f + 1))
            f = g1
        prev = tips[f - 1]
    t = np.arange(n_frames) / fps
    tips += wb["amp"] * np.sin(2 * np.pi * wb["freq"][None] * t[:, None] + wb["phase"][None])
    held, k_next = [], len(plan) - 1
    for g in range(n_frames - 1, -1, -1):
        k_next = idx[g] if idx[g] >= 0 else k_next
        held.append(k_next)
    return tips, aux, idx, held[::-1]


def object_state(obj: dict, segs: list[dict], f: int, foods: dict) -> dict:
    """What is on/in an object at frame f, from the primitives done to it so far (and their progress)."""
    st = dict(
        contents=None,
        level=0.0,
        speck=None,
        n_speck=0,
        item=None,
        bread=False,
        band=None,
        cov=0.0,
        pieces=None,
        n_pieces=0,
        alpha=0.0,
        whole=None,
    )
    board = obj["kind"] == "board"
    for s in segs:
        p = float(np.clip((f - s["f0"] + 1) / (s["f1"] - s["f0"]), 0, 1))
        col, prim = foods[s["food"]], s["prim"]
        st["bread"] |= prim == "spread" and obj["kind"] in ("board", "plate")
        if p <= 0:
            if board and prim == "chop" and st["whole"] is None and st["alpha"] <= 0:
                st["whole"] = col  # the next thing to chop waits on the board
            continue
        if prim == "pour":
            st["contents"] = (
                col if st["contents"] is None else st["contents"] + (col - st["contents"]) * 0.7 * p
            )
            st["level"] = min(1.0, st["level"] + 0.5 * p)
        elif prim == "chop" and board:
            st.update(pieces=col, n_pieces=1 + int(p * 8), alpha=1.0, whole=None)
        elif prim == "scoop" and board and st["pieces"] is not None:
            st["alpha"] = 1 - p
        elif prim in ("stir", "whisk", "chop") and st["contents"] is not None:
            st["contents"] = st["contents"] + (col - st["contents"]) * 0.6 * p
        elif prim == "spread":
            st.update(band=col, cov=p)
        elif prim == "shake":
            st.update(speck=col, n_speck=int(30 * p))
        elif prim == "flip":
            st["item"] = col * (1 - 0.25 * p)
    return st


def draw_object(cv: Canvas, obj: dict, st: dict, flipping: bool) -> None:
    """An object (board, bowl, pot, pan, plate) with what is on or in it."""
    c, r, col, ang, kind = obj["c"], obj["r"], obj["colour"], obj["ang"], obj["kind"]
    inner = r * 0.8
    if kind == "board":
        cv.poly(rect_pts(c, 1.15 * r, 0.8 * r, ang), col)
        for d in (-0.4, 0.3):
            off = np.array([-np.sin(ang), np.cos(ang)]) * d * r
            cv.line(c + off - np.array([np.cos(ang), np.sin(ang)]) * r, c + off, 0.006, col * 0.8)
    elif kind == "pan":
        cv.line(c, c + 2.1 * r * np.array([np.cos(ang), np.sin(ang)]), 0.03, col * 0.5)
        cv.poly(ellipse_pts(c, r, r), col * 0.6)
        cv.poly(ellipse_pts(c, 0.88 * r, 0.88 * r), col * 0.8)
    elif kind == "pot":
        for side in (-1, 1):
            cv.poly(rect_pts(c + side * np.array([1.05 * r, 0]), 0.2 * r, 0.1 * r), col * 0.7)
        cv.poly(ellipse_pts(c, r, r), col)
        cv.poly(ellipse_pts(c, 0.86 * r, 0.86 * r), col * 0.55)
    elif kind == "bowl":
        cv.poly(ellipse_pts(c, r, 0.85 * r, ang * 0.3), col)
        cv.poly(ellipse_pts(c, 0.82 * r, 0.68 * r, ang * 0.3), col * 0.6)
        cv.ring(ellipse_pts(c, r, 0.85 * r, ang * 0.3), np.minimum(col * 1.3 + 30, 255), 0.006)
    else:  # plate
        cv.poly(ellipse_pts(c, r, r), col)
        cv.ring(ellipse_pts(c, 0.7 * r, 0.7 * r), col * 0.85, 0.006)
        inner = r * 0.55
    if st["contents"] is not None:
        k = 0.55 + 0.4 * st["level"]
        cv.poly(ellipse_pts(c, inner * k, inner * k * (0.83 if kind == "bowl" else 1.0)), st["contents"])
    if st["bread"]:
        cv.poly(rect_pts(c, 0.6 * r, 0.5 * r, ang), (205, 160, 95))
        if st["band"] is not None and st["cov"] > 0:
            cv.poly(
                rect_pts(c - np.array([0.5 * r * (1 - st["cov"]), 0]), 0.5 * r * st["cov"], 0.4 * r, ang),
                st["band"],
            )
    if st["whole"] is not None:
        cv.poly(ellipse_pts(c, 0.35 * r, 0.28 * r, ang), st["whole"])
    if st["pieces"] is not None and st["alpha"] > 0:
        pcol = col + (st["pieces"] - col) * st["alpha"]
        for dx, dy in obj["spots"][: st["n_pieces"]]:
            cv.poly(ellipse_pts(c + 0.55 * r * np.array([dx, dy]), 0.1 * r, 0.08 * r, dx * 3), pcol)
    for dx, dy in obj["spots"][: st["n_speck"]]:
        cv.poly(rect_pts(c + 0.6 * r * np.array([dx, dy]), 0.006, 0.006, dy), st["speck"])
    if st["item"] is not None and not flipping:
        cv.poly(ellipse_pts(c, 0.5 * r, 0.45 * r), st["item"])


def draw_hand(cv: Canvas, sc: dict, tip: np.ndarray, prim: str, aux: float, t: float, food, item) -> None:
    """Arm, hand and the utensil of `prim` with its tip at `tip`; pour streams and shaker grains in the
    food's colour (None: idle, no stream); `item` (flipping) rides on the spatula."""
    L, utensil = 0.13, UTENSILS[prim]
    d = tip - sc["anchor"]
    if prim == "chop":  # knife held upright above the board
        d = np.array([0.15, 1.0])
    elif prim == "spread":  # knife held flat
        d = np.array([np.sign(d[0]) or 1.0, 0.3])
    d = d / np.linalg.norm(d)
    held = utensil in ("cup", "shaker")  # held in the fist: the hand is beside the tip, behind the utensil
    hand = tip - (0.045 if held else L) * d
    cv.line(sc["anchor"], hand, 0.065, sc["sleeve"])
    if held:
        cv.poly(ellipse_pts(hand, 0.036, 0.027), sc["skin"])
    if utensil == "cup":
        tilt = aux * 1.9
        cv.poly(rect_pts(tip, 0.04, 0.05, tilt), sc["cup"])
        if aux > 0.6 and food is not None:
            lip = tip + np.array([[np.cos(tilt), -np.sin(tilt)], [np.sin(tilt), np.cos(tilt)]]) @ [
                0.04,
                -0.05,
            ]
            for j in range(6):
                u = (j / 6 + t * 2.5) % 1
                cv.poly(ellipse_pts(lip + u * np.array([-0.04, 0.14]), 0.011, 0.015), food)
    elif utensil == "shaker":
        cv.poly(rect_pts(tip, 0.022, 0.036), sc["shaker"])
        cv.poly(rect_pts(tip - [0, 0.036], 0.022, 0.009), sc["metal"])
        for j in range(4 if food is not None else 0):
            u = (j / 4 + t * 3) % 1
            cv.poly(rect_pts(tip + [0.015 * np.sin(7 * j + 11 * t), 0.04 + 0.1 * u], 0.006, 0.006), food)
    else:
        ang = float(np.arctan2(d[1], d[0]))
        mid = hand + 0.45 * L * d
        cv.line(hand, mid, 0.014, sc["handle"])
        if utensil == "knife":
            cv.line(mid, tip, 0.02, sc["metal"])
        else:
            cv.line(mid, tip, 0.008, sc["metal"])
            if utensil == "spoon":
                cv.poly(
                    ellipse_pts(tip, 0.024, 0.016, ang),
                    food if aux > 0.5 and food is not None else sc["metal"],
                )
            elif utensil == "spatula":
                cv.poly(rect_pts(tip, 0.025, 0.03, ang), sc["metal"] * 0.6)
                if item is not None:
                    cv.poly(ellipse_pts(tip, 0.05, 0.05 * max(0.15, abs(np.cos(np.pi * aux)))), item)
            else:  # whisk
                for a in (0.0, 1.0, 2.1):
                    cv.ring(ellipse_pts(tip, 0.026, 0.01 + 0.006 * a, ang + a), sc["metal"], 0.004)
        cv.poly(ellipse_pts(hand, 0.036, 0.027, ang), sc["skin"])


def _draw_distractor(cv: Canvas, d: dict, t: float) -> None:
    c = d["c"] + d["amp"] * np.sin(2 * np.pi * d["freq"] * t + d["phase"])
    if d["shape"] == 0:
        cv.poly(ellipse_pts(c, d["size"], d["size"]), d["col"])
    elif d["shape"] == 1:
        cv.poly(rect_pts(c, d["size"], d["size"] * 0.7, t * d["freq"][0] * 4), d["col"])
    else:
        cv.poly(ellipse_pts(c, d["size"] * 1.4, d["size"] * 0.5, t * 2 + d["phase"][0]), d["col"])


def draw_ingredient(cv: Canvas, obj: dict, colour, style: int) -> None:
    """The step's ingredient beside its work object: a jar, a heap or a cup of the food's colour."""
    c = obj["c"] + obj["r"] * np.array([1.25, 0.85])
    if style == 0:  # jar with a lid
        cv.poly(rect_pts(c, 0.035, 0.05), colour)
        cv.poly(rect_pts(c - [0, 0.055], 0.038, 0.012), np.asarray(colour) * 0.55)
    elif style == 1:  # heap on a small dish
        cv.poly(ellipse_pts(c, 0.06, 0.045), (235, 235, 230))
        cv.poly(ellipse_pts(c, 0.045, 0.03), colour)
    else:  # cup
        cv.poly(ellipse_pts(c, 0.045, 0.045), np.asarray(colour) * 0.6 + 60)
        cv.poly(ellipse_pts(c, 0.034, 0.034), colour)


def render(
    scene: dict,
    plan: list[dict],
    n_frames: int,
    fps: float,
    foods: dict,
    rng: np.random.Generator,
    shots: list[dict] | None = None,
    ingredients: list[dict] | None = None,
) -> Iterator[np.ndarray]:
    """Yield n_frames (H, W, 3) uint8 RGB frames; `plan` holds the primitives, each a dict with f0, f1
    (frame range), prim, obj (a kind in the scene) and food (a key of `foods`, RGB colours).
    `shots` (see `shot_track`) frame close-ups over time (None: the whole counter throughout);
    `ingredients` (f0, f1, obj, food, style) are drawn beside their object while f0 <= frame < f1."""
    h, w = scene["height"], scene["width"]
    tips, aux, idx, held = trajectory(scene, plan, n_frames, fps, rng)
    track = shot_track(shots, n_frames, fps) if shots else [None] * n_frames
    R = max(h, w)
    segs = {kind: [s for s in plan if s["obj"] == kind] for kind in scene["objects"]}
    lt = scene["light"]
    for f in range(n_frames):
        t = f / fps
        A, b = camera(scene, t, track[f])
        M = np.hstack([A / R, (b - A @ np.array([0.5, 0.5]))[:, None]])  # background raster -> pixels
        img = cv2.warpAffine(scene["bg"], M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        cv = Canvas(img, A, b)
        cur = plan[idx[f]] if idx[f] >= 0 else None
        item = None
        for kind, obj in scene["objects"].items():
            st = object_state(obj, segs[kind], f, foods)
            flipping = cur is not None and cur["prim"] == "flip" and cur["obj"] == kind
            item = st["item"] if flipping else item
            draw_object(cv, obj, st, flipping)
        for ing in ingredients or ():
            if ing["f0"] <= f < ing["f1"]:
                draw_ingredient(cv, scene["objects"][ing["obj"]], foods[ing["food"]], ing["style"])
        for d in scene["distractors"]:
            if not d["above"]:
                _draw_distractor(cv, d, t)
        food = foods[cur["food"]] if cur is not None else None
        draw_hand(cv, scene, tips[f], plan[held[f]]["prim"], aux[f], t, food, item)
        for d in scene["distractors"]:
            if d["above"]:
                _draw_distractor(cv, d, t)
        gain = lt["gain"] * (1 + lt["amp"] * np.sin(2 * np.pi * t / lt["period"] + lt["phase"]))
        out = img.astype(np.int16) * gain + lt["bias"] + scene["noise"][int(rng.integers(4))]
        yield np.clip(out, 0, 255).astype(np.uint8)
