"""The helipad of SPEC §2: one typed description shared by vision, simulator and print.

Every dimension is in metres in the pad frame L (x along the arrow, y left, z up).
The values themselves live in ``config.toml`` under ``[pad]``; this module only
gives them a type, checks they are consistent and derives the feature points.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


class HsvColour(BaseModel):
    """A colour in the SPEC's HSV convention: H 0–360°, S and V 0–100 %."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    h: float = Field(ge=0, le=360)
    s: float = Field(ge=0, le=100)
    v: float = Field(ge=0, le=100)

    def to_bgr(self) -> tuple[int, int, int]:
        """8-bit BGR (OpenCV order) of this colour."""
        import colorsys

        r, g, b = colorsys.hsv_to_rgb((self.h % 360.0) / 360.0, self.s / 100.0, self.v / 100.0)
        return (round(b * 255), round(g * 255), round(r * 255))


class PadColours(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    green: HsvColour
    orange: HsvColour
    white: HsvColour


class PadGeometry(BaseModel):
    """Dimensions of the landing platform (metres, pad frame)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    disc_radius: float = Field(gt=0, description="green disc radius R")
    ring_radius: float = Field(gt=0, description="orange ring centre-line radius")
    ring_width: float = Field(gt=0)
    arrow_apex: tuple[float, float]
    arrow_base_left: tuple[float, float]
    arrow_base_right: tuple[float, float]
    h_bar_length_y: float = Field(gt=0, description="cross-bar extent along y")
    h_bar_width_x: float = Field(gt=0, description="cross-bar extent along x")
    h_leg_width_y: float = Field(gt=0)
    h_leg_length_x: float = Field(gt=0)
    h_leg_offset_y: float = Field(gt=0, description="|y| of each leg's centre line")
    colours: PadColours

    @model_validator(mode="after")
    def _consistent(self) -> "PadGeometry":
        if self.ring_radius + self.ring_width / 2 >= self.disc_radius:
            raise ValueError("ring_radius + ring_width/2 must lie inside disc_radius")
        if not self.ring_radius - self.ring_width / 2 < self.arrow_apex[0] < self.disc_radius:
            raise ValueError("arrow_apex must lie between the ring and the disc edge")
        if self.h_leg_length_x / 2 >= self.ring_radius - self.ring_width / 2:
            raise ValueError("the H must fit inside the ring")
        return self

    @property
    def arrow_distance(self) -> float:
        """D_ARROW: centre → arrow tip."""
        return float(np.hypot(*self.arrow_apex))

    @property
    def h_inner_corners(self) -> np.ndarray:
        """The four inner corners of the H (where the bar meets the legs), (4, 2) in L.

        Their spacing is D_LONG along y and D_SHORT along x (SPEC §2). Order:
        (+x,+y), (+x,-y), (-x,-y), (-x,+y).
        """
        x = self.h_bar_width_x / 2
        y = self.h_leg_offset_y - self.h_leg_width_y / 2
        return np.array([[x, y], [x, -y], [-x, -y], [-x, y]], dtype=float)

    @property
    def h_outer_corners(self) -> np.ndarray:
        """The eight outer corners of the H's legs, (8, 2) in L."""
        xs = self.h_leg_length_x / 2
        yo = self.h_leg_offset_y + self.h_leg_width_y / 2
        yi = self.h_leg_offset_y - self.h_leg_width_y / 2
        return np.array(
            [[xs, yo], [xs, yi], [xs, -yi], [xs, -yo], [-xs, -yo], [-xs, -yi], [-xs, yi], [-xs, yo]],
            dtype=float,
        )

    @property
    def arrow_triangle(self) -> np.ndarray:
        return np.array([self.arrow_apex, self.arrow_base_left, self.arrow_base_right], dtype=float)
