"""Reasons that compare two numbers print them so the comparison reads true ("0.1670 m above 0.1665 m")."""

from __future__ import annotations

import pytest

from estimation.compare_text import compared


@pytest.mark.parametrize(("value", "limit", "decimals", "shown"), [
    (0.167, 0.1665, 2, ("0.1670", "0.1665")),  # once "std 0.167 m above 0.17 m"
    (0.30, 0.15, 2, ("0.30", "0.15")),  # far apart: the precision asked for
    (14.6, 15.0, 0, ("14.6", "15.0")),  # once "battery 15 % below 15 %"
    (9.0, 10.0, 0, ("9", "10")),
])
def test_the_printed_values_keep_the_real_order(value, limit, decimals, shown):
    assert compared(value, limit, decimals) == shown
    printed_value, printed_limit = (float(text) for text in shown)
    assert (printed_value > printed_limit) == (value > limit) and (printed_value < printed_limit) == (value < limit)
