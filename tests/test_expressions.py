"""User expressions: allowed parts only, exact derivatives, a cache that is checked like input."""

import json
import math

import pytest

from dgvf.core import expressions as ex
from dgvf.core.backend import SCALAR


@pytest.mark.parametrize("text, fragment", [
    ('__import__("os").system("true")', "__import__(\"os\").system' is not an allowed function"),
    ("s.__class__", "is not allowed"),
    ("(lambda: 1)()", "is not an allowed function"),
    ("[s for s in range(9)]", "is not allowed"),
    ("abs(s)", "'abs' is not an allowed function"),
    ("sin(s, 2)", "takes exactly one argument"),
    ("q * s", "unknown name 'q'"),
    ("s // 2", "operator not allowed"),
    ("s if s else 1", "is not allowed"),
    ("'text'", "is not a number"),
    ("sin(", "invalid syntax"),
    ("", "empty expression"),
])
def test_disallowed_expressions_name_the_offending_part(text, fragment):
    with pytest.raises(ex.ExpressionError, match=None) as info:
        ex.check(text, ("s",))
    assert fragment in str(info.value)


def test_huge_integer_powers_overflow_as_floats_instead_of_hanging():
    fn = ex.compile_function("9**9**9", ("s",), SCALAR)
    with pytest.raises(OverflowError):
        fn(0.0)


def test_derivatives_are_exact_and_parameters_work():
    e = ex.Expression1D("R*(cos(s) + 0.1*sin(3*s))", parameters=(("R", 20.0),))
    v, d1, d2 = e.jet(SCALAR)(0.7)
    assert v == pytest.approx(20 * (math.cos(0.7) + 0.1 * math.sin(2.1)))
    assert d1 == pytest.approx(20 * (-math.sin(0.7) + 0.3 * math.cos(2.1)))
    assert d2 == pytest.approx(20 * (-math.cos(0.7) - 0.9 * math.sin(2.1)))


def test_a_tampered_cache_entry_is_checked_like_user_input(tmp_path, monkeypatch):
    monkeypatch.setenv("DGVF_CACHE_DIR", str(tmp_path))
    d1, d2 = ex.derivative_texts("s**3", "s")
    assert (d1, d2) == ("3*s**2", "6*s")
    (entry,) = (tmp_path / "expressions").iterdir()
    data = json.loads(entry.read_text())
    data["d1"] = '__import__("os").system("echo pwned")'
    entry.write_text(json.dumps(data))
    e = ex.Expression1D("s**3")
    with pytest.raises(ex.ExpressionError, match="not an allowed function"):
        e.jet(SCALAR)


def test_offsets_evaluate_in_the_robot_index():
    assert ex.evaluate("2*pi*(i + 1)/10", {"i": 4}) == pytest.approx(math.pi)
