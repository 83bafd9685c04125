"""The colour profiles the vision worker may run: the configured ones plus those saved since start.

The settings object is frozen (loaded and validated once), yet a profile
tuned in the console's Tuning tab must be selectable in flight at once. So
the runtime keeps its own copy of ``[vision]`` and a save replaces it with a
copy holding the new profile — validated by the same schema as the file, so
nothing gets in at run time that the file would refuse.
"""

from __future__ import annotations

from pydantic import ValidationError

from daemon.errors import format_validation_error
from daemon.interface import CommandRejected
from estimation.hsv import HsvProfile
from estimation.vision_settings import VisionSettings


class ProfileRegistry:
    """``vision`` is the current ``[vision]`` with every known profile; ``save`` adds or replaces one."""

    def __init__(self, vision: VisionSettings) -> None:
        self.vision = vision

    def names(self) -> list[str]:
        return sorted(self.vision.hsv_profiles)

    def __contains__(self, name: str) -> bool:
        return name in self.vision.hsv_profiles

    def get(self, name: str) -> HsvProfile:
        return self.vision.hsv_profiles[name]

    def save(self, name: str, profile: HsvProfile) -> None:
        """Add or replace ``[vision.hsv_profiles.NAME]``; :class:`CommandRejected` names what the schema refuses."""
        data = self.vision.model_dump()
        data["hsv_profiles"][name] = profile.model_dump()
        try:
            self.vision = VisionSettings.model_validate(data)
        except ValidationError as error:
            raise CommandRejected(format_validation_error(error, f"colour profile {name!r}")) from None
