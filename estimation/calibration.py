"""Chessboard calibration of the bottom camera: corners, view selection, coverage, intrinsics.

SPEC §3 leaves ``ardrone2-bottom`` to be calibrated. The steps are OpenCV's
(``findChessboardCorners`` → ``cornerSubPix`` → ``calibrateCamera``); what
this module adds is what a person holding a board under a drone needs:
near-duplicate frames of a video are skipped (they add no information and
slow the solver), a coarse grid tells which parts of the image still lack
corners (distortion is only observable where corners were seen), and bad
input ends in an error that says what to do next.

Pure functions: images in, numbers out; no I/O and no configuration reads.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import cv2
import numpy as np

GRID_NAMES = (("top-left", "top", "top-right"), ("left", "centre", "right"), ("bottom-left", "bottom", "bottom-right"))


class CalibrationError(ValueError):
    """Calibration cannot proceed; the message says what the user should do."""


class BoardNotFound(CalibrationError):
    """No image showed the whole chessboard."""


class TooFewViews(CalibrationError):
    """Fewer usable views than the solver needs for a trustworthy result."""


@dataclass(frozen=True, slots=True)
class BoardSpec:
    """A chessboard by its *inner* corners (OpenCV's pattern size) and square size in metres."""

    columns: int
    rows: int
    square_size: float

    @staticmethod
    def parse(text: str, square_mm: float) -> "BoardSpec":
        """``"9x6"`` and a square size in millimetres → a board (metres inside)."""
        match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
        if not match:
            raise CalibrationError(f"board {text!r}: write the inner corners as COLUMNSxROWS, e.g. 9x6")
        columns, rows = int(match.group(1)), int(match.group(2))
        if columns < 3 or rows < 3 or columns == rows:
            raise CalibrationError(
                f"board {text!r}: needs at least 3×3 inner corners and different counts along the two sides "
                "(a square pattern is ambiguous under rotation)")
        if not 1.0 <= square_mm <= 500.0:
            raise CalibrationError(f"square size {square_mm} mm: must lie between 1 and 500 mm")
        return BoardSpec(columns, rows, square_mm / 1000.0)

    @property
    def pattern_size(self) -> tuple[int, int]:
        return (self.columns, self.rows)

    @property
    def corner_count(self) -> int:
        return self.columns * self.rows

    def object_points(self) -> np.ndarray:
        """Corner positions on the board plane (N×3, metres), in OpenCV's detection order."""
        grid = np.mgrid[0:self.columns, 0:self.rows].T.reshape(-1, 2)
        return np.hstack([grid * self.square_size, np.zeros((len(grid), 1))]).astype(np.float32)


def find_board(image: np.ndarray, board: BoardSpec) -> np.ndarray | None:
    """Sub-pixel chessboard corners (N×2 float32) in ``image`` (BGR or grey), or None if not all are seen."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
    if not found or corners is None or len(corners) != board.corner_count:
        return None
    corners = corners.reshape(-1, 2)
    # The refinement window must stay inside one square, or it locks onto a neighbour's corner.
    grid = corners.reshape(board.rows, board.columns, 2)
    spacing = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(), np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
    half = int(max(2, min(11, math.floor(spacing / 2.0) - 1)))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    refined = cv2.cornerSubPix(gray, corners.reshape(-1, 1, 2).astype(np.float32), (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float32)


@dataclass
class Coverage:
    """How many detected corners fell in each cell of a 3×3 grid over the image."""

    width: int
    height: int
    counts: np.ndarray = field(default_factory=lambda: np.zeros((3, 3), dtype=int))

    def add(self, corners: np.ndarray) -> None:
        cols = np.clip((corners[:, 0] * 3 // self.width).astype(int), 0, 2)
        rows = np.clip((corners[:, 1] * 3 // self.height).astype(int), 0, 2)
        np.add.at(self.counts, (rows, cols), 1)

    def missing(self, minimum: int = 1) -> list[str]:
        """Names of grid cells with fewer than ``minimum`` corners (e.g. ``["top-left", "bottom"]``)."""
        return [GRID_NAMES[r][c] for r in range(3) for c in range(3) if self.counts[r, c] < minimum]

    def report(self, minimum: int = 1) -> str:
        gaps = self.missing(minimum)
        if not gaps:
            return "every part of the image has corners"
        return "no corners yet in the " + ", ".join(gaps) + " of the image: move the board there"

    def as_grid(self) -> list[list[int]]:
        return self.counts.tolist()


@dataclass
class ViewCollector:
    """Keeps the views worth calibrating on: distinct from those kept, up to ``max_views``.

    A video at 30 fps shows the same pose many times; a new view is kept only
    when its corners moved by at least ``min_motion`` of the image diagonal
    (mean over corners) from every view kept so far.
    """

    board: BoardSpec
    width: int
    height: int
    max_views: int = 40
    min_motion: float = 0.03
    views: list[np.ndarray] = field(default_factory=list)
    coverage: Coverage = field(init=False)

    def __post_init__(self) -> None:
        self.coverage = Coverage(self.width, self.height)

    def offer(self, corners: np.ndarray) -> bool:
        """True when ``corners`` were kept as a new view."""
        if len(self.views) >= self.max_views:
            return False
        diagonal = math.hypot(self.width, self.height)
        for kept in self.views:
            if float(np.linalg.norm(kept - corners, axis=1).mean()) < self.min_motion * diagonal:
                return False
        self.views.append(corners)
        self.coverage.add(corners)
        return True


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    """Intrinsics and distortion of a calibrated camera, with how well they explain the views."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...]  # OpenCV order k1, k2, p1, p2, k3
    rms_px: float  # RMS reprojection error over every corner of every view kept
    std_px: tuple[float, float, float, float]  # 1-sigma of fx, fy, cx, cy from the solver's covariance
    per_view_rms_px: tuple[float, ...]
    views_used: int
    views_rejected: int
    coverage: tuple[tuple[int, ...], ...]


def _solve(board: BoardSpec, views: list[np.ndarray], size: tuple[int, int], flags: int):
    objects = [board.object_points()] * len(views)
    images = [v.reshape(-1, 1, 2).astype(np.float32) for v in views]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    _, k, d, rvecs, tvecs, std_intrinsics, _, _ = cv2.calibrateCameraExtended(
        objects, images, size, None, None, flags=flags, criteria=criteria)
    errors = []
    for obj, img, r, t in zip(objects, images, rvecs, tvecs):
        projected, _ = cv2.projectPoints(obj, r, t, k, d)
        errors.append(float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, axis=1)))))
    all_sq = sum(e * e * board.corner_count for e in errors)
    rms = math.sqrt(all_sq / (board.corner_count * len(views)))
    return k, d.ravel(), rms, errors, std_intrinsics.ravel()


def calibrate(
    board: BoardSpec,
    views: list[np.ndarray],
    image_size: tuple[int, int],
    *,
    min_views: int = 8,
    outlier_factor: float = 3.0,
    coverage: Coverage | None = None,
) -> CalibrationResult:
    """Solve for K and (k1, k2, p1, p2, k3) from corner views; one pass drops views far worse than the rest.

    ``image_size`` is (width, height). A view whose own RMS exceeds
    ``outlier_factor`` × the median (and 0.5 px) is a mis-detection or a
    blurred frame; it is dropped and the solve repeated once.
    """
    width, height = image_size
    if not views:
        raise BoardNotFound(
            f"the {board.columns}x{board.rows} chessboard was not found in any image: check --board counts the "
            "INNER corners (squares minus one along each side), that the whole board is in view, sharp and evenly lit")
    if len(views) < min_views:
        where = coverage.report() if coverage is not None else ""
        raise TooFewViews(
            f"only {len(views)} usable view(s) of the board, need at least {min_views}: add images with the board "
            f"at other positions and tilted 20-45° towards each side" + (f"; {where}" if where else ""))
    flags = 0
    k, d, rms, errors, std = _solve(board, views, (width, height), flags)
    rejected = 0
    median = float(np.median(errors))
    keep = [v for v, e in zip(views, errors) if e <= max(outlier_factor * median, 0.5)]
    if len(keep) < len(views) and len(keep) >= min_views:
        rejected = len(views) - len(keep)
        k, d, rms, errors, std = _solve(board, keep, (width, height), flags)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise CalibrationError("the solver diverged: the views are too similar; tilt the board more between views")
    final_coverage = coverage.as_grid() if coverage is not None else [[0] * 3] * 3
    return CalibrationResult(
        width=width, height=height,
        fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]), cy=float(k[1, 2]),
        distortion=tuple(float(c) for c in d[:5]),
        rms_px=float(rms), std_px=tuple(float(v) for v in std[:4]), per_view_rms_px=tuple(errors),
        views_used=len(views) - rejected, views_rejected=rejected,
        coverage=tuple(tuple(row) for row in final_coverage),
    )
