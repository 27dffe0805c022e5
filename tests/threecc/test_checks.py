"""The shared number checks: what they accept, and messages that name the field."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from threecc.checks import in_range, positive


@pytest.mark.parametrize("value", [1, 0.5, np.float32(2.0), np.int64(3)])
def test_positive_accepts_positive_numbers_as_floats(value):
    out = positive(value, "x")
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (True, "x must be a number, got True"),
        ("1", "x must be a number, got '1'"),
        (0.0, "x must be positive and finite, got 0.0"),
        (-1, "x must be positive and finite, got -1"),
        (math.inf, "x must be positive and finite, got inf"),
        (math.nan, "x must be positive and finite, got nan"),
    ],
)
def test_positive_refuses_with_the_field_named(value, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        positive(value, "x")


def test_in_range_includes_both_ends_and_names_the_unit():
    assert in_range(0.2, "switch_time", 0.2, 10.0, "s") == 0.2
    assert in_range(10, "switch_time", 0.2, 10.0, "s") == 10.0
    with pytest.raises(ValueError, match=r"^switch_time: must be 0.2 to 10 s, got 10.5$"):
        in_range(10.5, "switch_time", 0.2, 10.0, "s")
    with pytest.raises(ValueError, match=r"^width: must be a number \(m\), got None$"):
        in_range(None, "width", 0.01, 0.5, "m")
    with pytest.raises(ValueError, match=re.escape("must be 0.01 to 0.5 m, got nan")):
        in_range(math.nan, "width", 0.01, 0.5, "m")
