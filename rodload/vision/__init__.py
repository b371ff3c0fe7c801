"""Vision of the rod: calibration, its 3D centreline from two or more views, the tip wrench.

What a lab runs on real images: calibration from checkerboard views; the curve method
(`reconstruct_curve`, the default of `reconstruct`): one inextensible curve fitted to the
rod's sub-pixel centreline in every view at once; the image fit (`estimate_from_images`):
the rod model itself fitted to every view, the tip wrench in one fit; the same frame after
frame, warm-started (`Tracker`); and the paper's pipeline (Section II, `reconstruct_rod`,
``method="epipolar"``): rectification (Section II-A3), ZNCC matching along the epipolar
lines (Eq. (3)), triangulation by SVD (Section II-B).
"""

from rodload.vision._calibration import (
    Checkerboard,
    StereoCalibration,
    calibrate_stereo,
    find_board_corners,
    world_pose_from_board,
    world_pose_of_reference,
)
from rodload.vision._calibration_file import (
    calibration_from_dict,
    load_calibration,
    save_calibration,
)
from rodload.vision._camera_calibration import calibrate_cameras, calibrate_cameras_from_corners
from rodload.vision._cameras import CameraModel, CameraSet, cameras_from_stereo
from rodload.vision._centreline import Centreline2D, RodTooThin, centreline_from_image
from rodload.vision._curve import CurveReconstruction, CurveState
from rodload.vision._estimate_images import estimate_from_images
from rodload.vision._image_fit import ImageFit, ImageFitState, fit_rod_to_centrelines
from rodload.vision._matching import (
    Crossings,
    find_crossings,
    link_crossings,
    match_rows,
    rod_polarity_and_threshold,
    subpixel_peak,
    symmetric_centres,
    zncc_scores,
)
from rodload.vision._multiview import METHODS, CalibrationMismatch, reconstruct, reconstruct_curve
from rodload.vision._reconstruct import Reconstruction, reconstruct_rod, rectifier_for
from rodload.vision._rectify import Rectifier
from rodload.vision._tracker import FailedFrame, TrackedFrame, Tracker
from rodload.vision._triangulation import projection_matrix, triangulate_points

__all__ = [
    "CalibrationMismatch",
    "METHODS",
    "Centreline2D",
    "RodTooThin",
    "CurveReconstruction",
    "CurveState",
    "ImageFit",
    "ImageFitState",
    "FailedFrame",
    "TrackedFrame",
    "Tracker",
    "estimate_from_images",
    "fit_rod_to_centrelines",
    "centreline_from_image",
    "reconstruct",
    "reconstruct_curve",
    "CameraModel",
    "CameraSet",
    "calibration_from_dict",
    "cameras_from_stereo",
    "load_calibration",
    "save_calibration",
    "Checkerboard",
    "Crossings",
    "Reconstruction",
    "Rectifier",
    "StereoCalibration",
    "calibrate_cameras",
    "calibrate_cameras_from_corners",
    "calibrate_stereo",
    "find_board_corners",
    "find_crossings",
    "link_crossings",
    "match_rows",
    "projection_matrix",
    "reconstruct_rod",
    "rectifier_for",
    "rod_polarity_and_threshold",
    "subpixel_peak",
    "symmetric_centres",
    "triangulate_points",
    "world_pose_from_board",
    "world_pose_of_reference",
    "zncc_scores",
]
