"""The image fit of a stereo case (method "image") and the Cramer-Rao bound of its images.

The image fit (`rodload.vision.estimate_from_images`) fits the rod model to every view's
centreline samples of the same rendered images and calibrated cameras the two-stage methods
reconstruct their points from; it is given the case's model rod and gravity and the clamp pose
of docs/conventions.md ((0, 0, 0), along +x) as its prior. Its row is scored and carries its
uncertainty as the other estimators' (`scenarios._measure.score`, `uncertainty`), with the
fit's own diagnostics. A fit that does not converge or sees the rod only in part is a row
without an estimate and its reason.

The bound (`rodload.vision._image_bound.image_wrench_bound`) is that of the same images and
cameras (their calibration covariance when they carry one, the clamp prior of the fit), at the
true rod, tip wrench and clamp: the least covariance of any unbiased estimate of the tip
wrench from these images. Its pixel noise is the images' own, measured at the truth through
the rig's true cameras: through the calibrated ones the true rod projects off its image by
the calibration's error, which the residuals at the truth would count as noise (on the paper
rig's calibration about 1.7 times the rendered noise, and the bound as much too loose). Once
per case, beside the estimates.
"""

from __future__ import annotations

import math
import time

import numpy as np

import rodload
from rodload import Rod
from scenarios._scores import score, uncertainty

CLAMP_POSITION = (0.0, 0.0, 0.0)
CLAMP_DIRECTION = (1.0, 0.0, 0.0)
"""The clamp pose of the rig's world frame (docs/conventions.md): the fit's prior, the truth."""


def image_estimate(views, rod: Rod, gravity, clamp=None):
    """The image fit on a stereo case's images, and its row's own entries.

    Parameters
    ----------
    views : scenarios._measure.StereoViews
        The calibrated cameras and the rendered images.
    rod : Rod
        The rod model the estimator is given.
    gravity : array_like, shape (3,)
        [m/s^2], world frame.
    clamp : dict, optional
        ``clamp_position`` and ``clamp_direction`` the fit is given (a `[[model]]` table's
        clamp error); None: the conventions' clamp.

    Returns
    -------
    est : TipWrench or None
        The estimate (method "image"); None when the fit gave none.
    row : dict
        method "image", window None, time [s]; without an estimate ok False and the reason
        ("did not converge: ...", "partial shape: ...", "rejected: ..."); with one
        ``image_fit``: per-view RMS residual and noise [px], the clamp found [m] and its
        distance from the prior [m], chi2, dof, evaluations, notes, and whether the
        covariance has a calibration part.
    """
    from rodload.vision import estimate_from_images

    clamp = clamp or {}
    p0 = clamp.get("clamp_position", CLAMP_POSITION)
    d0 = clamp.get("clamp_direction", CLAMP_DIRECTION)
    start = time.perf_counter()
    row = {"method": "image", "window": None}
    try:
        est = estimate_from_images(views.images, views.cameras, rod, gravity,
                                   clamp_position=p0, clamp_direction=d0)
    except rodload.PartialShapeError as exc:
        reason = f"partial shape: {exc}"
    except rodload.DidNotConverge as exc:
        reason = f"did not converge: {exc}"
    except ValueError as exc:
        reason = f"rejected: {exc}"
    else:
        reason = None
    row["time"] = time.perf_counter() - start
    if reason is not None:
        return None, {**row, "ok": False, "reason": reason}
    fit = est.fit
    clamp_found = np.asarray(fit.clamp_position, dtype=float)
    row["image_fit"] = {
        "view_rms": {k: float(v) for k, v in fit.view_rms.items()},
        "pixel_noise": {k: float(v) for k, v in fit.pixel_noise.items()},
        "clamp_position": clamp_found.tolist(),
        "clamp_shift": float(np.linalg.norm(clamp_found - np.asarray(p0, dtype=float))),
        "chi2": float(fit.chi2), "dof": int(fit.dof), "nfev": int(fit.nfev),
        "notes": list(fit.notes),
        "calibration_covariance": bool(np.any(np.asarray(fit.covariance_calibration) != 0))}
    return est, row


def image_row(views, rod: Rod, gravity, truth, clamp) -> dict:
    """The row of method "image" of a stereo case: `image_estimate`, scored.

    `truth` is (force [N], moment [N m], the moment the relative error is taken against
    [N m]) as for `scenarios._scores.score`; the row has the `score` and `uncertainty`
    entries of the other estimators' rows and the fit's ``image_fit`` diagnostics, or ok
    False and the reason.
    """
    est, row = image_estimate(views, rod, gravity, clamp)
    if est is None:
        return row
    force_true, moment_true, moment_ref = truth
    cond = float(est.condition)
    row.update(ok=True, reason=None, force=np.asarray(est.force).tolist(),
               moment=np.asarray(est.moment).tolist(),
               condition=cond if math.isfinite(cond) else None,
               **score(est.force, est.moment, force_true, moment_true, moment_ref))
    row.update(uncertainty(est))
    return row


def image_bound(case: dict, views, rod: Rod) -> dict | None:
    """The Cramer-Rao bound of a stereo case's tip wrench from its images.

    For a case whose truth the model describes (no imperfection of the load, no `[[model]]`
    table): `image_wrench_bound` with the case's images and cameras (calibration included),
    the true rod, tip wrench and clamp, and the image fit's clamp prior; each view's sample
    noise is measured at the truth through the rig's true cameras (its standard deviation
    times the square root of its variance inflation, as independent samples).

    Returns
    -------
    dict or None
        force_error [N] and moment_error [N m] (square roots of the traces of the bound's
        force and moment blocks), std (6,) [N, N m], relative_force_error and
        relative_moment_error [-] (None for a zero force or moment), pixel_noise and
        inflation (per view, measured at the truth through the true cameras [px, -]),
        calibration (the cameras carry a covariance), time [s]; or ``{"reason": ...}``
        when it cannot be computed; None when the model does not describe the truth.
    """
    from rodload.vision import centreline_from_image
    from rodload.vision._image_bound import image_pixel_noise, image_wrench_bound

    load = case["load"]
    if case.get("models") or any(k in load for k in ("natural_curvature", "mid_force",
                                                     "clamp_stiffness")):
        return None
    start = time.perf_counter()
    args = (rod, load["force"], load["moment"], case["gravity"])
    clamp = {"clamp_position": CLAMP_POSITION, "clamp_direction": CLAMP_DIRECTION}
    try:
        lines = [centreline_from_image(image, None, view=cam.name)
                 for cam, image in zip(views.cameras, views.images, strict=True)]
        noise = image_pixel_noise(lines, views.rig.camera_set(), *args, **clamp)
        sigma = {k: v * math.sqrt(noise["inflation"][k])
                 for k, v in noise["pixel_noise"].items()}
        b = image_wrench_bound(lines, views.cameras, *args, **clamp, pixel_noise=sigma)
    except (ValueError, rodload.DidNotConverge, np.linalg.LinAlgError) as exc:
        return {"reason": f"{type(exc).__name__}: {exc}", "time": time.perf_counter() - start}
    f, m = float(b["force_error"]), float(b["moment_error"])
    if not (math.isfinite(f) and math.isfinite(m)):
        return {"reason": "the bound is not finite", "time": time.perf_counter() - start}
    f_norm, m_norm = float(np.linalg.norm(load["force"])), float(np.linalg.norm(load["moment"]))
    return {"force_error": f, "moment_error": m, "std": np.asarray(b["std"]).tolist(),
            "relative_force_error": f / f_norm if f_norm > 0 else None,
            "relative_moment_error": m / m_norm if m_norm > 0 else None,
            "pixel_noise": {k: float(v) for k, v in noise["pixel_noise"].items()},
            "inflation": {k: float(v) for k, v in noise["inflation"].items()},
            "calibration": getattr(views.cameras, "covariance", None) is not None,
            "time": time.perf_counter() - start}
