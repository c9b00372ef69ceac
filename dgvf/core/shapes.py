"""Formation shapes: text rendered to points, for per-robot constant offsets g_i = (alpha_i, beta_i, 0).

The paper's "ICRA25" formation puts each letter on its own robots (13, 7, 18, 10, 17, 17) and moves
each letter along the path by its w1 offset (0, 10, ..., 50). A letter's robots sit on its strokes,
chosen by farthest-point sampling of the strokes: corners and ends come first, points are well
spread, and no two robots share a spot. Pure Python, so a robot process renders its own letter.
"""

from __future__ import annotations

import itertools
import math

# A stroke font on a 4 x 6 box (x right, y up, baseline y = 0): each glyph a list of polylines.
# Arcs are (cx, cy, rx, ry, start_deg, end_deg), expanded by _arc.


def _arc(cx, cy, rx, ry, a0, a1, n=12):
    return [(cx + rx * math.cos(math.radians(a0 + (a1 - a0) * i / n)),
             cy + ry * math.sin(math.radians(a0 + (a1 - a0) * i / n))) for i in range(n + 1)]


def _join(*parts):
    out = []
    for p in parts:
        out.extend(p if isinstance(p, list) else [p])
    return out


GLYPHS: dict[str, list[list[tuple[float, float]]]] = {
    "A": [[(0, 0), (2, 6), (4, 0)], [(0.7, 2.1), (3.3, 2.1)]],
    "B": [_join((0, 0), (0, 6), (2.6, 6), _arc(2.6, 4.5, 1.4, 1.5, 90, -90, 8), (0, 3)),
          _join((0, 3), (2.8, 3), _arc(2.8, 1.5, 1.2, 1.5, 90, -90, 8), (0, 0))],
    "C": [_arc(2.4, 3, 2.4, 3, 40, 320, 16)],
    "D": [_join((0, 0), (0, 6), (1.5, 6), _arc(1.5, 3, 2.5, 3, 90, -90, 14), (0, 0))],
    "E": [[(4, 6), (0, 6), (0, 0), (4, 0)], [(0, 3), (3, 3)]],
    "F": [[(4, 6), (0, 6), (0, 0)], [(0, 3), (3, 3)]],
    "G": [_join(_arc(2.4, 3, 2.4, 3, 40, 330, 16), (4, 2.6), (2.4, 2.6))],
    "H": [[(0, 0), (0, 6)], [(4, 0), (4, 6)], [(0, 3), (4, 3)]],
    "I": [[(2, 0), (2, 6)], [(0.8, 6), (3.2, 6)], [(0.8, 0), (3.2, 0)]],
    "J": [_join((4, 6), (4, 1.6), _arc(2.2, 1.6, 1.8, 1.6, 0, -180, 10))],
    "K": [[(0, 0), (0, 6)], [(4, 6), (0, 2.2)], [(1.3, 3.3), (4, 0)]],
    "L": [[(0, 6), (0, 0), (4, 0)]],
    "M": [[(0, 0), (0, 6), (2, 2.5), (4, 6), (4, 0)]],
    "N": [[(0, 0), (0, 6), (4, 0), (4, 6)]],
    "O": [_arc(2, 3, 2, 3, 0, 360, 20)],
    "P": [_join((0, 0), (0, 6), (2.5, 6), _arc(2.5, 4.4, 1.5, 1.6, 90, -90, 8), (0, 2.8))],
    "Q": [_arc(2, 3, 2, 3, 0, 360, 20), [(2.5, 1.2), (4, -0.4)]],
    "R": [_join((0, 0), (0, 6), (2.5, 6), _arc(2.5, 4.5, 1.5, 1.5, 90, -90, 8), (0, 3)),
          [(1.8, 3), (4, 0)]],
    "S": [_join(_arc(2, 4.5, 2, 1.5, 20, 270, 10), _arc(2, 1.5, 2, 1.5, 90, -160, 10))],
    "T": [[(0, 6), (4, 6)], [(2, 6), (2, 0)]],
    "U": [_join((0, 6), (0, 2), _arc(2, 2, 2, 2, 180, 360, 10), (4, 6))],
    "V": [[(0, 6), (2, 0), (4, 6)]],
    "W": [[(0, 6), (1, 0), (2, 4), (3, 0), (4, 6)]],
    "X": [[(0, 0), (4, 6)], [(0, 6), (4, 0)]],
    "Y": [[(0, 6), (2, 3), (4, 6)], [(2, 3), (2, 0)]],
    "Z": [[(0, 6), (4, 6), (0, 0), (4, 0)]],
    "0": [_arc(2, 3, 2, 3, 0, 360, 20)],
    "1": [[(0.8, 4.8), (2.2, 6), (2.2, 0)], [(0.8, 0), (3.6, 0)]],
    "2": [_join(_arc(2, 4.3, 2, 1.7, 160, -20, 10), (0, 0), (4, 0))],
    "3": [_join(_arc(2, 4.5, 1.8, 1.5, 150, -90, 9), _arc(2, 1.5, 2, 1.5, 90, -150, 10))],
    "4": [[(3, 0), (3, 6), (0, 2), (4, 2)]],
    "5": [_join((3.8, 6), (0.4, 6), (0.2, 3.4), _arc(2, 2, 2, 2, 135, -150, 12))],
    "6": [_join(_arc(2.2, 3, 2.0, 3, 70, 180, 6), _arc(2, 2, 2, 2, 180, 540, 18))],
    "7": [[(0, 6), (4, 6), (1.5, 0)]],
    "8": [_arc(2, 4.6, 1.7, 1.4, -90, 270, 14), _arc(2, 1.6, 2, 1.6, 90, 450, 16)],
    "9": [_join(_arc(2, 4, 2, 2, 0, 360, 18), _arc(1.8, 3, 2.0, 3, 0, -110, 6))],
    "-": [[(0.5, 3), (3.5, 3)]],
    ".": [[(1.8, 0), (2.2, 0), (2.2, 0.4), (1.8, 0.4), (1.8, 0)]],
}
GLYPH_HEIGHT = 6.0
GLYPH_WIDTH = 4.0


def _densify(polyline, step):
    out = []
    for (x0, y0), (x1, y1) in itertools.pairwise(polyline):
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / step))
        out.extend((x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n) for i in range(n))
    out.append(polyline[-1])
    return out


def farthest_point_sample(candidates: list[tuple[float, float]], count: int) -> list[tuple[float, float]]:
    """Greedy farthest-point sampling starting from the first candidate (deterministic)."""
    if count > len(candidates):
        raise ValueError(f"cannot pick {count} distinct points from {len(candidates)} candidates")
    chosen = [0]
    d2 = [(x - candidates[0][0]) ** 2 + (y - candidates[0][1]) ** 2 for x, y in candidates]
    for _ in range(count - 1):
        nxt = max(range(len(candidates)), key=d2.__getitem__)
        chosen.append(nxt)
        cx, cy = candidates[nxt]
        d2 = [min(d, (x - cx) ** 2 + (y - cy) ** 2) for d, (x, y) in zip(d2, candidates, strict=True)]
    # Order along the strokes, so robot numbers follow the pen.
    return [candidates[i] for i in sorted(chosen)]


def glyph_points(char: str, count: int, height: float) -> list[tuple[float, float, float]]:
    """``count`` points on the strokes of ``char``, scaled to ``height``, centred on (0, 0)."""
    strokes = GLYPHS.get(char.upper())
    if strokes is None:
        raise ValueError(f"no glyph for {char!r}; available: {''.join(sorted(GLYPHS))}")
    if count < 1:
        raise ValueError("a glyph needs at least one robot")
    dense = [p for stroke in strokes for p in _densify(stroke, 0.02)]
    pts = farthest_point_sample(dense, count)
    k = height / GLYPH_HEIGHT
    return [((x - GLYPH_WIDTH / 2) * k, (y - GLYPH_HEIGHT / 2) * k, 0.0) for x, y in pts]


def text_points(text: str, counts: list[int], height: float, spacing: float | None = None
                ) -> list[tuple[float, float, float]]:
    """Points drawing ``text``: counts[c] robots on character c, characters ``spacing`` apart in x.

    With ``spacing = None`` every character is centred on (0, 0), which is what a formation needs
    when each character is moved along the path by its own w1 offset (the paper's construction).
    """
    chars = [c for c in text if c != " "]
    if len(counts) != len(chars):
        raise ValueError(f"{len(chars)} characters in {text!r} but {len(counts)} counts")
    out = []
    for idx, (char, n) in enumerate(zip(chars, counts, strict=True)):
        dx = 0.0 if spacing is None else idx * spacing
        out.extend((x + dx, y, z) for x, y, z in glyph_points(char, n, height))
    return out
