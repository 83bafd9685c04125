"""Two numbers printed so that the comparison a message states reads true.

A reason such as "std 0.167 m above 0.17 m" is what two fixed precisions
give when the limit is 0.1665: each number is rounded on its own. Here both
get the same number of decimals, the fewest (from ``decimals`` up) at which
the printed values still compare as the real ones do.
"""

from __future__ import annotations

MAX_DECIMALS = 6


def compared(value: float, limit: float, decimals: int = 2) -> tuple[str, str]:
    """``value`` and ``limit`` as text with one precision at which their order (<, =, >) survives the rounding."""
    order = (value > limit) - (value < limit)
    for places in range(decimals, MAX_DECIMALS + 1):
        shown_value, shown_limit = round(value, places), round(limit, places)
        if (shown_value > shown_limit) - (shown_value < shown_limit) == order:
            break
    return f"{value:.{places}f}", f"{limit:.{places}f}"
