"""cmsoc.thesis: the tolerance rule and the corrections are what its docstring says."""

import math

import pytest

from cmsoc import thesis as th


@pytest.mark.parametrize("text, digits, tol", [("0.0630", 3, 5e-5), ("45.0e3", 3, 50.0), ("393", 3, 0.5),
                                               ("70", 2, 0.5), ("-0.564e-2", 3, 5e-6), ("2e9", 1, 5e8)])
def test_digits_and_half_unit(text, digits, tol):
    v = th.V(text, "test")
    assert v.digits == digits and v.tolerance == pytest.approx(tol)
    assert v.agrees(v.printed + 0.99 * tol) and not v.agrees(v.printed + 1.01 * tol)


def test_corrections_are_used_and_documented():
    """Every corrected value carries its reason; case 3's α order is corrected once, in Table 5-2."""
    a = th.TABLE_5_2["case3"].alpha
    assert [v.printed for v in a] == [10.7, 46.1, 45.6] and [v.expected for v in a] == [10.7, 45.6, 46.1]
    values = [v for name in dir(th) if name.isupper() for v in _values(getattr(th, name))]
    assert len(values) > 250
    for v in values:
        assert v.source
        if v.corrected is not None or v.rel_tol is not None or v.abs_tol is not None:
            assert v.note, v
    assert th.TABLE_5_1["case6"].kappa.expected == math.inf and not th.TABLE_5_1["case6"].kappa.agrees(None)


def _values(x):
    if isinstance(x, th.Value):
        yield x
    elif isinstance(x, (tuple, list)):
        for y in x:
            yield from _values(y)
    elif hasattr(x, "items") and not isinstance(x, type):
        for y in x.values():
            yield from _values(y)
    elif hasattr(x, "__dataclass_fields__") and not isinstance(x, type):
        for f in x.__dataclass_fields__:
            yield from _values(getattr(x, f))
