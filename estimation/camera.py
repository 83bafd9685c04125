"""Pinhole camera profiles of SPEC §3 and their mounting on the body (SPEC §1)."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class CameraModel(BaseModel):
    """Intrinsics, distortion and mounting of one camera profile."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    distortion: tuple[float, ...] = Field(
        description="OpenCV distortion coefficients (k1, k2, p1, p2[, k3...]); empty for none"
    )
    offset: tuple[float, float, float] = Field(description="camera position in the body frame, metres")
    rotation_columns: tuple[tuple[float, float, float], ...] = Field(
        description="x_C, y_C, z_C expressed in the body frame (the columns of R_BC)",
    )

    @field_validator("distortion")
    @classmethod
    def _distortion_len(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if len(value) not in (0, 4, 5, 8, 12, 14):
            raise ValueError("distortion needs 0, 4, 5, 8, 12 or 14 coefficients (OpenCV order)")
        return value

    @model_validator(mode="after")
    def _rotation_orthonormal(self) -> "CameraModel":
        if len(self.rotation_columns) != 3:
            raise ValueError("rotation_columns needs three columns")
        r = self.r_bc
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError("rotation_columns must form a right-handed orthonormal basis")
        return self

    @property
    def r_bc(self) -> np.ndarray:
        """R_BC: camera vectors expressed in the body frame."""
        return np.array(self.rotation_columns, dtype=float).T

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        return np.array(self.distortion, dtype=float)

    @property
    def offset_vector(self) -> np.ndarray:
        return np.array(self.offset, dtype=float)
