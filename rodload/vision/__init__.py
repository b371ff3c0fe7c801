"""Stereo vision of the rod (paper Section II): calibration, rectification, matching, 3D points.

What a lab runs on real images: calibration from checkerboard views, rectification
(Section II-A3), ZNCC matching along the epipolar lines (Eq. (3)), triangulation by SVD of the
stacked projection equations (Section II-B), and the rod's ordered, resampled centreline.
"""

from rodload.vision._matching import (
    Crossings,
    find_crossings,
    match_rows,
    rod_polarity_and_threshold,
    subpixel_peak,
    zncc_scores,
)
from rodload.vision._triangulation import projection_matrix, triangulate_points

__all__ = [
    "Crossings",
    "find_crossings",
    "match_rows",
    "projection_matrix",
    "rod_polarity_and_threshold",
    "subpixel_peak",
    "triangulate_points",
    "zncc_scores",
]
