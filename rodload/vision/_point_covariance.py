"""The covariance of the curve reconstruction's points: the curve fit's posterior.

`point_covariance` is the covariance of the points `reconstruct` writes (a points file's
covariance, docs/vision.md): the curve fit's parameters' posterior covariance, with each
view's pixel noise and the correlation of its samples along the rod, the smoothness prior as
a belief of stated strength (`PRIOR_STD`), the calibration's covariance where the cameras
carry one, mapped to the points; `slide_covariance` adds the slide of a curve of known
length along the rod that its two image ends leave, and `smooth_rows` says which of the
fit's rows are the smoothness prior's.
"""

from __future__ import annotations

import numpy as np

from rodload.vision._curve import PRIOR_STD, SMOOTH_WEIGHT, metres_per_pixel
from rodload.vision._sample_correlation import variance_inflation
from rodload.vision._view_residuals import LOSS_SCALE, calibration_jacobian


def smooth_rows(result, model) -> np.ndarray:
    """Which rows of the fit's residuals are the smoothness prior's (bool, shape (rows,))."""
    n = len(result.fun)
    n_reg = model.n_smooth_rows() + model.n_coef  # smoothness, then gauge rows, at the end
    smooth = np.zeros(n, dtype=bool)
    smooth[n - n_reg:n - n_reg + model.n_smooth_rows()] = True
    return smooth


def slide_covariance(cameras, lines, points: np.ndarray):
    """The points' covariance from the curve's slide along the rod, without the clamp.

    A curve of known length whose ends are both found in the images is placed along the rod
    by where the rod's rounded image ends stop, which the samples fix to about the rod's
    half-width (the allowance at each end, `ViewResiduals`): a slide uniform within a
    half-width of the view that sees it finest, every point moving along its tangent
    together, of variance (half-width [m])^2 / 3.

    Returns
    -------
    covariance : ndarray, shape (n_points, 3, n_points, 3) [m^2]
    std : float
        The slide's standard deviation [m].
    view : str
        The view that sees the rod's ends finest.
    """
    half, view = min((line.half_width * metres_per_pixel(cameras.cameras[i:i + 1], points[0]),
                      cameras.cameras[i].name)
                     for i, line in enumerate(lines) if np.isfinite(line.half_width))
    t = np.gradient(points, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    return half**2 / 3.0 * np.einsum("ia,jb->iajb", t, t), half / np.sqrt(3.0), view


def point_covariance(result, dnodes, s_nodes, s_out, views=None, nodes=None, cameras=None,
                     smooth_rows=None) -> np.ndarray:
    """Covariance of the output points: the curve fit's posterior, calibration included.

    The fit's parameters have the posterior covariance (J^T Lambda J)^+ (J the residuals'
    Jacobian at the optimum, with the robust loss's weights; Lambda the rows' inverse
    variances): a view's sample rows have the variance sigma_v^2 tau_v, its samples' robust
    noise times their variance inflation (`variance_inflation`: samples closer than the
    blur are not independent); the smoothness prior is a belief of stated strength: each
    third difference of the tangent coefficients (`SMOOTH_WEIGHT`'s rows, divided by it)
    has the standard deviation `PRIOR_STD`, so where the views leave the shape open (a
    stretch in an epipolar plane, or running along itself in a view) the points' deviation
    is the prior's, not the fit's pixel noise times its weight; the other rows sigma^2 (the
    median absolute residual of all rows). Where the cameras carry a calibration covariance
    C, the fit's sensitivity to the calibration, S = -(J^T J)^+ J^T D (D the rows'
    derivative by the calibration, `calibration_jacobian`), adds S C S^T. The points,
    linear interpolations of the nodes, have the Jacobian d = d points / d parameters, and
    their covariance is d cov d^T. The errors it describes are smooth along the rod (the
    curve's few parameters, its smoothness prior, the calibration), not independent.
    Without `views` (and `nodes`, the fitted nodes) the views' rows have the variance
    sigma^2 and the calibration is left out; without `smooth_rows` the prior's rows too.

    Parameters
    ----------
    result : scipy.optimize.OptimizeResult
        The curve fit (`jac`, `fun`, `cost` at the optimum).
    dnodes : ndarray, shape (n_nodes + 1, 3, n_par)
        Derivative of the nodes by the parameters [m per parameter unit].
    s_nodes : ndarray, shape (n_nodes + 1,)
        Arc length of the nodes [m].
    s_out : ndarray, shape (n_points,)
        Arc length of the output points [m].
    views : list of ViewResiduals, optional
        The fit's views, in the order of its rows.
    nodes : ndarray, shape (n_nodes + 1, 3), optional
        The fitted nodes [m].
    cameras : CameraSet, optional
        The fit's cameras (their covariance, if any).
    smooth_rows : ndarray of bool, shape (rows,), optional
        Which of the fit's rows are the smoothness prior's (`smooth_rows`).

    Returns
    -------
    ndarray, shape (n_points, 3, n_points, 3)
        Covariance of point i's coordinate a with point j's coordinate b [m^2], world frame.
    """
    J = result.jac
    r = result.fun
    n_par = J.shape[1]
    dof = max(len(r) - n_par, 1)
    # scale from the residuals of the samples (robust: MAD of the non-zero ones)
    nz = r[np.abs(r) > 0]
    sigma = 1.4826 * np.median(np.abs(nz)) if len(nz) else np.sqrt(2 * result.cost / dof)
    variance = np.full(len(r), sigma**2)
    start = 0
    for view in views or ():
        g = view.geometry(nodes)
        rows = view.n_rows + len(nodes)
        rn = g["r_n"]
        keep = rn != 0
        sigma_v = 1.4826 * float(np.median(np.abs(rn[keep]))) if keep.any() else 0.0
        if sigma_v > 0:
            inlier = keep & (np.abs(rn) < 3.0 * sigma_v)
            where = ((g["seg"] + g["alpha"]) / g["m"])[inlier]
            tau = variance_inflation(rn[inlier], where)
            variance[start:start + rows] = sigma_v**2 * tau
        start += rows
    if smooth_rows is not None:
        variance[smooth_rows] = (SMOOTH_WEIGHT * PRIOR_STD) ** 2
    info = J.T @ (J / variance[:, None])
    cov = np.linalg.pinv(info, rcond=1e-12, hermitian=True)
    calibration = None if views is None else calibration_jacobian(cameras, views, nodes)
    if calibration is not None:
        D, cov_c = calibration
        # the rows' robust weights as in J: least_squares scales J by the square root of
        # rho'(z) + 2 z rho''(z), (1 + z)^(-3/2) for soft-L1 (z the squared residual over
        # the loss scale)
        weight = (1.0 + (r[:len(D)] / LOSS_SCALE) ** 2) ** -0.75
        S = -np.linalg.pinv(J.T @ J, rcond=1e-12, hermitian=True) @ (
            J[:len(D)].T @ (D * weight[:, None]))
        cov = cov + S @ cov_c @ S.T
    idx = np.clip(np.searchsorted(s_nodes, s_out) - 1, 0, len(s_nodes) - 2)
    a = ((s_out - s_nodes[idx]) / (s_nodes[idx + 1] - s_nodes[idx]))[:, None, None]
    d = (1 - a) * dnodes[idx] + a * dnodes[idx + 1]  # (n, 3, n_par)
    out = np.einsum("iap,pq,jbq->iajb", d, cov, d)
    return 0.5 * (out + out.transpose(2, 3, 0, 1))  # exactly symmetric
