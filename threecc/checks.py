"""Checking numbers given by a user, with a message that names the field.

Every package of the project checks its inputs' numbers through these two (the bottom layer
holds them so that none imports another's private helpers). A bool is not a number here, NaN
and infinities are refused, and NumPy scalars count as numbers.

Examples
--------
>>> positive(0.3, "Segment.length")
0.3
>>> in_range(1.2, "switch_time", 0.2, 10.0, "s")
1.2
>>> in_range(True, "switch_time", 0.2, 10.0, "s")
Traceback (most recent call last):
    ...
ValueError: switch_time: must be a number (s), got True
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["in_range", "positive"]


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def positive(value: Any, name: str) -> float:
    """``value`` as a float if it is a finite number > 0.

    Raises
    ------
    ValueError
        ``"<name> must be a number, got ..."`` or ``"<name> must be positive and finite, got
        ..."``.
    """
    if not _is_number(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x


def in_range(value: Any, name: str, low: float, high: float, unit: str) -> float:
    """``value`` as a float if it is a finite number in ``[low, high]`` (in ``unit``).

    Raises
    ------
    ValueError
        ``"<name>: must be a number (<unit>), got ..."`` or ``"<name>: must be <low> to <high>
        <unit>, got ..."`` (the form of a field of a layout or population file).
    """
    if not _is_number(value):
        raise ValueError(f"{name}: must be a number ({unit}), got {value!r}")
    x = float(value)
    if not (math.isfinite(x) and low <= x <= high):
        raise ValueError(f"{name}: must be {low:g} to {high:g} {unit}, got {value!r}")
    return x
