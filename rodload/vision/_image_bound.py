"""The Cramer-Rao bound of the tip wrench from the rod's images.

The image fit's measurement model (`rodload.vision._image_fit`) at the true rod: each view's
centreline samples lie at the projected centreline plus noise of a standard deviation sigma_v
along their normals, correlated along the rod with the integrated time tau_v
(`variance_inflation`: the bound takes sigma_v^2 tau_v as the variance of independent
samples); the clamp pose has the prior of the fit (or is known); the calibration, when it
carries a covariance, adds its propagation. The Fisher information is J^T J of the rows
divided by their standard deviations, J evaluated at the truth with the images' own samples
(their density, where the rod is seen); its inverse, mapped to the tip by the delta method,
bounds the covariance of any unbiased estimate from these images. Where the noise is not
given it is measured from the samples' residuals at the truth.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D, centreline_from_image
from rodload.vision._image_fit import (
    CLAMP_ANGLE_STD,
    CLAMP_POSITION_STD,
    _calibration_sensitivity,
    _ImageProblem,
    _tip_jacobian,
    _view_noise,
)


@functools.lru_cache(maxsize=16)
def _true_shape(rod: Rod, force: tuple, moment: tuple, gravity: tuple, p0: tuple, d0: tuple,
                extensible: bool):
    """The rod under the true tip wrench (a shooting), kept for the last few.

    A study bounds every seed and calibration of one shape.
    """
    return kirchhoff_shape_from_tip_wrench(rod, force, moment, gravity, clamp_position=p0,
                                           clamp_direction=d0, extensible=extensible)


def image_wrench_bound(images_or_centrelines, cameras: CameraSet, rod: Rod,
                       force: npt.ArrayLike, moment: npt.ArrayLike,
                       gravity: npt.ArrayLike = (0, 0, -9.81), *,
                       clamp_position: npt.ArrayLike = (0, 0, 0),
                       clamp_direction: npt.ArrayLike = (1, 0, 0), fix_clamp: bool = False,
                       clamp_std: tuple[float, float] = (CLAMP_POSITION_STD, CLAMP_ANGLE_STD),
                       pixel_noise: dict | None = None, calibration: bool = True,
                       extensible: bool = True) -> dict:
    """Cramer-Rao bound of the tip wrench estimated from these images of the true rod.

    Parameters
    ----------
    images_or_centrelines : sequence
        One image (array, shape (height, width)) or `Centreline2D` per camera.
    cameras : CameraSet
        The cameras the estimate uses (their covariance, if any, enters with `calibration`).
    rod : Rod
    force, moment : array_like, shape (3,)
        The true tip wrench [N, N m], world frame.
    gravity : array_like, shape (3,)
        [m/s^2].
    clamp_position, clamp_direction : array_like, shape (3,)
        The true clamp pose (world frame [m]; unit tangent).
    fix_clamp : bool
        The clamp pose known exactly (else the prior of `clamp_std`, as the image fit).
    clamp_std : (float, float)
        The prior's standard deviations [m, rad].
    pixel_noise : dict of str to float, optional
        Each view's sample noise [px] (independent samples). None: measured from the
        samples' residuals at the truth, with their variance inflation.
    calibration : bool
        Add the calibration covariance's propagation (when the cameras carry one).
    extensible : bool
        The extensible rod model (as the image fit).

    Returns
    -------
    dict
        "covariance" (6, 6) [SI], "std" (6,), "covariance_pixels", "covariance_calibration"
        (6, 6), "pixel_noise" and "inflation" (per view), "force_error" and
        "moment_error" (square roots of the blocks' traces [N, N m]).
    """
    pb, x = _problem_at_truth(images_or_centrelines, cameras, rod, force, moment, gravity,
                              clamp_position, clamp_direction, fix_clamp, clamp_std,
                              extensible)
    if pixel_noise is None:
        noise, inflation = _noise_at_truth(pb, x)
    else:
        noise = np.array([float(pixel_noise[c.name]) for c in cameras])
        inflation = np.ones(len(cameras))
    pb.sigma = noise * np.sqrt(inflation)
    r, J, sh, _ = pb.evaluate(x)
    info = J.T @ J  # Gaussian rows: no robust weights at the truth
    cov_x = np.linalg.pinv(info, hermitian=True)
    G = _tip_jacobian(pb, sh, x)
    cov_pix = G @ cov_x @ G.T
    cov_cal = np.zeros((6, 6))
    if calibration:
        cal = _calibration_sensitivity(pb, x, pb.nodes(x)[0], np.ones(len(r)))
        if cal is not None:
            D, sigma_c = cal
            S = -cov_x @ (J.T @ D)
            cov_cal = G @ S @ sigma_c @ S.T @ G.T
    cov = cov_pix + cov_cal
    names = cameras.names
    return {"covariance": cov, "std": np.sqrt(np.diagonal(cov)),
            "covariance_pixels": cov_pix, "covariance_calibration": cov_cal,
            "pixel_noise": dict(zip(names, noise.tolist(), strict=True)),
            "inflation": dict(zip(names, inflation.tolist(), strict=True)),
            "force_error": float(np.sqrt(np.trace(cov[:3, :3]))),
            "moment_error": float(np.sqrt(np.trace(cov[3:, 3:])))}


def image_pixel_noise(images_or_centrelines, cameras: CameraSet, rod: Rod,
                      force: npt.ArrayLike, moment: npt.ArrayLike,
                      gravity: npt.ArrayLike = (0, 0, -9.81), *,
                      clamp_position: npt.ArrayLike = (0, 0, 0),
                      clamp_direction: npt.ArrayLike = (1, 0, 0),
                      extensible: bool = True) -> dict:
    """Each view's sample noise at the true rod, as `image_wrench_bound` measures it.

    The same parameters as `image_wrench_bound` (the clamp's prior does not enter the
    residuals at the truth). Returns "pixel_noise" [px] and "inflation" [-] per view (the
    robust standard deviation of the samples' residuals across the rod and their variance
    inflation, `rodload.vision._image_fit._view_noise`), without the bound itself.
    """
    pb, x = _problem_at_truth(images_or_centrelines, cameras, rod, force, moment, gravity,
                              clamp_position, clamp_direction, False,
                              (CLAMP_POSITION_STD, CLAMP_ANGLE_STD), extensible)
    noise, inflation = _noise_at_truth(pb, x)
    names = cameras.names
    return {"pixel_noise": dict(zip(names, noise.tolist(), strict=True)),
            "inflation": dict(zip(names, inflation.tolist(), strict=True))}


def _problem_at_truth(images_or_centrelines, cameras, rod, force, moment, gravity,
                      clamp_position, clamp_direction, fix_clamp, clamp_std, extensible):
    """The image fit's problem on these views and its unknowns x at the true rod."""
    items = list(images_or_centrelines)
    lines = [item if isinstance(item, Centreline2D) else centreline_from_image(item, None,
                                                                               view=cam.name)
             for cam, item in zip(cameras, items, strict=True)]
    g = np.asarray(gravity, dtype=float)
    p0 = np.asarray(clamp_position, dtype=float)
    d0 = np.asarray(clamp_direction, dtype=float)
    d0 = d0 / np.linalg.norm(d0)
    truth = _true_shape(rod, *(tuple(np.asarray(v, dtype=float).tolist())
                               for v in (force, moment, g, p0, d0)), extensible)
    pb = _ImageProblem(cameras, lines, rod, g, p0, d0, fix_clamp=fix_clamp,
                       prior=tuple(clamp_std), extensible=extensible,
                       sigma=np.ones(len(cameras)))
    x = pb.pack(truth.clamp_force, truth.clamp_moment, p0, d0)
    pb.set_tip_offsets(x)
    return pb, x


def _noise_at_truth(pb, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each view's noise [px] and variance inflation from its residuals at x (the truth).

    The views' geometry at the model's nodes, as `_ImageProblem.evaluate` computes it,
    without the Jacobian.
    """
    nodes = pb.nodes(x)[0]
    noise, inflation, _ = _view_noise(pb, [view.geometry(nodes) for view in pb.views])
    return noise, inflation
