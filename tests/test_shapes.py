import math

import pytest

from dgvf.core.shapes import GLYPHS, glyph_points, text_points


def test_icra25_counts_and_distinct_points():
    counts = [13, 7, 18, 10, 17, 17]
    pts = text_points("ICRA25", counts, height=8.0, spacing=10.0)
    assert len(pts) == 82
    for c, start in zip(counts, [0, 13, 20, 38, 48, 65], strict=True):
        letter = pts[start:start + c]
        d = min(math.dist(a, b) for i, a in enumerate(letter) for b in letter[i + 1:])
        assert d > 0.3  # no two robots on one spot


@pytest.mark.parametrize("char", sorted(GLYPHS))
def test_every_glyph_fits_its_box(char):
    pts = glyph_points(char, 12, height=6.0)
    assert all(-2.6 <= x <= 2.6 and -3.5 <= y <= 3.5 for x, y, _ in pts)


def test_unknown_characters_are_refused():
    with pytest.raises(ValueError, match="no glyph"):
        glyph_points("@", 5, 1.0)
