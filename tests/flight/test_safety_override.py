"""Safety overrides: one transition per change of rule, however long the condition lasts."""

from __future__ import annotations

from tests.flight.test_core import hovering_core, nav


def test_navdata_loss_logs_one_transition_per_rule_not_per_tick(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((0.0, 0.0, 1.0), t=t)
    last = t - 1 / 30
    before = len(core.transitions)
    reasons = []
    tick_t = last
    while tick_t < last + 5.0:  # 5 s without navdata at 30 Hz: the age in the text changes every tick
        tick_t = round(tick_t + 1 / 30, 6)
        reasons += core.tick(tick_t).reasons
    safety = [tr for tr in core.transitions[before:] if tr.kind == "safety"]
    assert [(tr.from_state, tr.to_state) for tr in safety] == [("OK", "hover: navdata lost"), ("hover: navdata lost", "land: navdata lost")]
    assert "0.5 s" in safety[0].reason and "3.0 s" in safety[1].reason  # the reason still says when it fired
    assert any("navdata lost 4." in r for r in reasons)  # the per-tick reasons keep the live age
    core.on_navdata(nav(tick_t + 0.01), tick_t + 0.01)
    core.tick(tick_t + 0.02)
    cleared = [tr for tr in core.transitions[before:] if tr.kind == "safety"][-1]
    assert (cleared.from_state, cleared.to_state, cleared.reason) == ("land: navdata lost", "OK", "condition cleared")
