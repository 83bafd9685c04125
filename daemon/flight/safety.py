"""The safety rules that override every mode, judged by timestamps alone: navdata silent → hover, then land;
battery low while flying → land (and no take-off on it)."""

from __future__ import annotations

from dataclasses import dataclass

from daemon.flight.log import TransitionLog
from daemon.interface import CommandRejected
from daemon.control.settings import SafetySettings
from estimation.compare_text import compared


@dataclass(frozen=True, slots=True)
class SafetyOverride:
    """A rule in force this tick: ``rule`` names it (no figures, so it compares equal tick after tick), ``text``
    is what is shown now (it may carry a growing age)."""

    rule: str
    text: str

    @property
    def lands(self) -> bool:
        return self.rule.startswith("land")


class SafetyMonitor:
    """Decides which rule is in force each tick and logs only a change of rule as a transition."""

    def __init__(self, settings: SafetySettings, log: TransitionLog) -> None:
        self.settings = settings
        self._log = log
        self._active: str | None = None  # the rule in force, e.g. "hover: navdata lost"

    def check_takeoff(self, battery: float | None) -> None:
        """Refuse a take-off on a battery that would land again at once."""
        limit = self.settings.battery_land_percent
        if battery is not None and battery < limit:
            shown, shown_limit = compared(battery, limit, 0)
            raise CommandRejected(f"battery {shown} % is below {shown_limit} %: no take-off")

    def check(self, t: float, navdata_age: float | None, battery: float | None, flying: bool) -> SafetyOverride | None:
        s = self.settings
        override: SafetyOverride | None = None
        if navdata_age is not None and navdata_age >= s.navdata_land_s:
            override = SafetyOverride("land: navdata lost", f"land: navdata lost {navdata_age:.1f} s")
        elif navdata_age is not None and navdata_age >= s.navdata_hover_s:
            override = SafetyOverride("hover: navdata lost", f"hover: navdata lost {navdata_age:.1f} s")
        elif battery is not None and battery < s.battery_land_percent and flying:
            shown, limit = compared(battery, s.battery_land_percent, 0)
            override = SafetyOverride("land: battery low", f"land: battery {shown} % below {limit} %")
        rule = None if override is None else override.rule
        if rule != self._active:
            self._log.add(t, "safety", self._active or "OK", rule or "OK", "condition cleared" if override is None else override.text)
            self._active = rule
        return override
