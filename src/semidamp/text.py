"""Numbers written for people: one format, the same significant digits, everywhere.

The report, its statements and the command line print numbers through :func:`number`,
so a peak force reads ``16330 N`` and a work per cycle ``436.0 J`` wherever it appears
(CSV files keep full precision).
"""

from __future__ import annotations

import math

#: Significant digits of every number shown to a reader.
DIGITS = 4


def number(value: float, digits: int = DIGITS) -> str:
    """``value`` to ``digits`` significant digits, in plain notation for 1e-3 <= |value| < 1e9.

    Outside that range (and only there) it uses powers of ten, ``1.305e-11``. Zero is ``0``,
    and a value that is not finite is written as Python writes it (``nan``, ``inf``).
    """
    value = float(value)
    if not math.isfinite(value):
        return str(value)
    if value == 0.0:
        return "0"
    magnitude = abs(value)
    if not 1e-3 <= magnitude < 1e9:
        return f"{value:.{digits - 1}e}"
    # Round first: 9999.6 at 4 digits is 10000, which has one digit more before the point.
    exponent = math.floor(math.log10(float(f"{magnitude:.{digits - 1}e}")))
    decimals = digits - 1 - exponent
    if decimals < 0:  # 15924 at 4 digits is 15920: round the digits left of the point
        return f"{round(value, decimals):.0f}"
    return f"{value:.{decimals}f}"


def quantity(value: float, unit: str = "", digits: int = DIGITS) -> str:
    """:func:`number` followed by its unit: ``16330 N``."""
    text = number(value, digits)
    return f"{text} {unit}" if unit else text


def quantities(values, unit: str = "", digits: int = DIGITS) -> str:
    """Several quantities in one format, comma separated: ``15920 N, 13800 N, 7594 N``."""
    return ", ".join(quantity(v, unit, digits) for v in values)


def counted(count: int, noun: str) -> str:
    """``count`` and ``noun``, plural unless the count is one: ``1 Newton iteration``,
    ``3 Newton iterations``."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"
