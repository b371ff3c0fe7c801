"""The image fit's result and its covariance, from the problem at the optimum.

Each view's pixel noise is estimated from its residuals (robust scale), and the samples are
not independent: the ridge filter smooths over the rod's width, so neighbouring samples'
errors are correlated. The variance of a smooth function of the samples (what the wrench is)
grows by the factor 1 + 2 sum_k rho_k of the residuals' autocorrelation along the rod
(`variance_inflation`), which enters each view's weight. The parameters' covariance is the
inverse of the weighted Gauss-Newton information J^T W J, W the soft-L1 loss's weights at the
optimum, or, where larger, the cluster-robust (jackknife) sandwich over blocks of samples
along the rod (`_with_block_sandwich`: the detector's errors vary smoothly along the rod, and
the fit absorbs part of them, which the residuals alone do not show); a calibration with a
covariance adds its propagation, S Sigma_c S^T with S = -(J^T W J)^-1 J^T W dr/dc (dr/dc by
central differences of each camera's parameters), and a calibration without one is taken as
exact (said in `notes`). The tip wrench's covariance follows by the delta method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rodload._kirchhoff_model import KirchhoffShape
from rodload.vision._image_checks import (
    CLUTTER_STRENGTH,
    clutter,
    view_flags,
    within_rod_image,
)
from rodload.vision._image_fit_problem import (
    LOSS_SIGMAS,
    TIP_STD_PX,
    _ImageProblem,
    _soft_l1_weights,
)
from rodload.vision._multiview import missing_in_view
from rodload.vision._sample_correlation import variance_inflation
from rodload.vision._view_residuals import calibration_jacobian

BLOCK_SAMPLES = 41
"""Consecutive samples along the rod in one block of the cluster-robust covariance
(`_with_block_sandwich`): 82 px of rod at FIT_STRIDE 2, as the systematic-misfit test's
window."""

@dataclass(frozen=True)
class ImageFitState:
    """What warm-starts the next frame's fit: the clamp wrench and pose, the views' noise.

    Attributes
    ----------
    clamp_force, clamp_moment : ndarray, shape (3,)
        n(0) [N], m(0) about p(0) [N m], world frame.
    clamp_position, clamp_direction : ndarray, shape (3,)
        p(0) [m] and the unit tangent d(0).
    sigma : dict of str to float
        Each view's effective pixel noise [px] (noise times the square root of its variance
        inflation).
    measured : bool
        Whether `sigma` are the weights an image fit measured and held (a fit's own state):
        a fit started from it holds them from its first pass (the same views, the same
        weights: refits on moved cameras or a scaled rod differ by their cause alone);
        False (a two-stage start): measured anew (`_image_fit._held_weights`).
    """

    clamp_force: np.ndarray
    clamp_moment: np.ndarray
    clamp_position: np.ndarray
    clamp_direction: np.ndarray
    sigma: dict
    measured: bool = False


@dataclass(frozen=True)
class ImageFit:
    """The rod model fitted to the images, with everything needed to trust it.

    Attributes
    ----------
    tip_force, tip_moment : ndarray, shape (3,)
        f(L) [N], m(L) about p(L) [N m], world frame.
    covariance : ndarray, shape (6, 6)
        Of (tip_force, tip_moment): pixel noise and, where the calibration has one, its
        covariance [SI units squared].
    covariance_pixels, covariance_calibration : ndarray, shape (6, 6)
        The two parts of `covariance` (the second zero without a calibration covariance).
        The first is the cluster-robust one (`_with_block_sandwich`).
    covariance_independent : ndarray, shape (6, 6)
        The pixel part as if the samples' errors were independent with each view's noise
        and variance inflation (the Gauss-Newton covariance; `image_wrench_bound` is this at
        the truth).
    clamp_force, clamp_moment, clamp_position, clamp_direction : ndarray, shape (3,)
        The fitted clamp wrench [N, N m] and pose [m, unit].
    parameters : tuple of str
        The fitted parameters' names.
    parameter_covariance : ndarray, shape (k, k)
        Their covariance [SI units squared; the tilts in rad^2].
    points : ndarray, shape (n_points, 3)
        The fitted centreline at `s`, world frame [m].
    s : ndarray, shape (n_points,)
        Arc lengths of `points` [m], 0 to L.
    view_residuals : dict of str to ndarray
        Each view's sample residuals at the optimum [px] (distance to the projected model
        curve along the sample's normal; 0 at the ends and where the curve overlaps itself).
    view_rms : dict of str to float
        RMS of each view's nonzero sample residuals [px].
    pixel_noise : dict of str to float
        Each view's noise estimated from its residuals (robust scale) [px].
    inflation : dict of str to float
        Each view's variance inflation from the residuals' correlation along the rod.
    chi2 : float
        Sum of the squared weighted residuals (samples, nodes, priors).
    dof : int
        Residual rows minus fitted parameters.
    nfev : int
        Model evaluations.
    status, message : int, str
        `scipy.optimize.least_squares`'s.
    flags : tuple of str
        Why the fit is doubtful (empty: reliable as a fit).
    notes : tuple of str
        What the estimate assumed (a calibration taken as exact).
    complete : bool
        Whether every view shows the rod along the whole model curve (the curve
        reconstruction's checks: `missing_in_view`).
    missing : tuple of str
        What is missing and where, one sentence each.
    shape : KirchhoffShape
        The fitted model.
    state : ImageFitState
        To warm-start the next frame.
    """

    tip_force: np.ndarray
    tip_moment: np.ndarray
    covariance: np.ndarray
    covariance_pixels: np.ndarray
    covariance_calibration: np.ndarray
    covariance_independent: np.ndarray
    clamp_force: np.ndarray
    clamp_moment: np.ndarray
    clamp_position: np.ndarray
    clamp_direction: np.ndarray
    parameters: tuple
    parameter_covariance: np.ndarray
    points: np.ndarray
    s: np.ndarray
    view_residuals: dict
    view_rms: dict
    pixel_noise: dict
    inflation: dict
    chi2: float
    dof: int
    nfev: int
    status: int
    message: str
    flags: tuple
    notes: tuple
    complete: bool
    missing: tuple
    shape: KirchhoffShape
    state: ImageFitState

    @property
    def wrench(self) -> np.ndarray:
        """(fx, fy, fz, mx, my, mz) at the tip, shape (6,)."""
        return np.concatenate([self.tip_force, self.tip_moment])

    def report(self) -> str:
        """The fit in a few readable lines."""
        std = np.sqrt(np.diagonal(self.covariance))
        lines = [f"image fit: {len(self.view_rms)} views, {self.nfev} evaluations, "
                 f"{self.message}",
                 "tip force  [N]  : " + "  ".join(f"{v:+.5f} +/- {e:.5f}" for v, e in
                                                  zip(self.tip_force, std[:3], strict=True)),
                 "tip moment [N m]: " + "  ".join(f"{v:+.6f} +/- {e:.6f}" for v, e in
                                                  zip(self.tip_moment, std[3:], strict=True)),
                 "clamp at (" + ", ".join(f"{1e3 * v:.3f}" for v in self.clamp_position)
                 + ") mm, direction (" + ", ".join(f"{v:.5f}" for v in self.clamp_direction)
                 + ")"]
        for name in self.view_rms:
            lines.append(f"view {name!r}: RMS {self.view_rms[name]:.3f} px, noise "
                         f"{self.pixel_noise[name]:.3f} px, variance inflation "
                         f"{self.inflation[name]:.2f}")
        lines += [f"flag: {f}" for f in self.flags] + [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _view_noise(pb: _ImageProblem, geometry: list[dict]):
    """Each view's robust noise [px], variance inflation, nonzero residuals and their feet."""
    noise, inflation, resid = [], [], []
    for g in geometry:
        r = g["r_n"]
        nz = r != 0
        rr = r[nz]
        where = ((g["seg"] + g["alpha"]) / g["m"])[nz]
        sigma = 1.4826 * float(np.median(np.abs(rr))) if len(rr) else float("nan")
        noise.append(sigma)
        # the correlation is that of the inliers (the robust loss leaves the rest out)
        keep = np.abs(rr) < LOSS_SIGMAS * sigma
        inflation.append(variance_inflation(rr[keep], where[keep]))
        resid.append(r)
    return np.array(noise), np.array(inflation), resid


def _calibration_sensitivity(pb: _ImageProblem, x: np.ndarray, nodes: np.ndarray,
                             weights: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """d(weighted residuals)/d(calibration vector) at x, and the calibration's covariance.

    None when the cameras carry no covariance. The views' rows by
    `_view_residuals.calibration_jacobian` (as the curve fit's points' covariance has them),
    scaled as the fit's.
    """
    calibration = calibration_jacobian(pb.cameras, pb.views, nodes, rows=pb.view_rows)
    if calibration is None:
        return None
    D_views, cov = calibration
    D = np.zeros((pb.n_rows(), D_views.shape[1]))  # the prior's rows do not move
    offsets = np.cumsum([0] + [v.n_rows + len(nodes) for v in pb.views])
    for v, view in enumerate(pb.views):
        part = slice(offsets[v], offsets[v + 1])
        D[part] = D_views[part] * pb.row_scale(view, pb.sigma[v])[:, None]
    return D * np.sqrt(weights)[:, None], cov


def _tip_jacobian(pb: _ImageProblem, sh: KirchhoffShape, x: np.ndarray) -> np.ndarray:
    """d(f(L), m(L))/d x, shape (6, k) [SI per dimensionless unit]."""
    tj = sh.tip_wrench_jacobian()
    G = np.zeros((6, pb.k))
    G[:, 0:6] = tj[:, 0:6] * pb.units[0:6]
    if not pb.fix_clamp:
        _, _, tilt = pb.pose(x)
        G[:, 9:11] = tj[:, 6:8] @ tilt.T
    return G


def _with_block_sandwich(pb: _ImageProblem, geometry: list[dict], rw: np.ndarray,
                         Jw: np.ndarray, cov_x: np.ndarray,
                         bread: np.ndarray | None = None) -> np.ndarray:
    """The parameters' covariance that also holds for errors correlated along the rod.

    The model-based covariance (J^T W J)^-1 takes the samples' errors as independent with
    each view's noise. The centreline's errors are not quite that: a sub-pixel detector's
    bias varies smoothly along the rod, and some stretches (near crossings, the ends) err
    more than others. The cluster-robust sandwich A (sum_b g_b g_b^T) A, A = (J^T W J)^-1,
    g_b = J_b^T W r_b the score of block b of BLOCK_SAMPLES consecutive samples along the
    rod in one view (the tip's and the nodes' rows blocks of their own; the prior's rows
    enter by their stated variance), holds for both; each block's residuals are taken as
    if the block had been left out of the fit, (I - H_bb)^-1 r_b with H_bb its block of the
    hat matrix, and the sum scaled by (G - 1) / G for G blocks (the jackknife's form, CR3,
    which gives back what the fit absorbed of a block's error). The result is the larger
    of the two covariances
    in every direction (the sandwich's eigenvalues relative to the model's, clipped at 1),
    so that a few blocks that happen to fit well do not narrow the interval. `bread` is
    A, (J^T W J)^-1 of the fit's own weights, where `cov_x` is not it (the model-based
    covariance with each view's noise measured apart from the weights it was fitted with,
    `_summarise`); default `cov_x`.

    References
    ----------
    Liang and Zeger, Biometrika 73 (1986) 13-22; Bell and McCaffrey, Survey Methodology 28
    (2002) 169-181 and Cameron and Miller, J. Human Resources 50 (2015) 317-372 (the
    leverage-corrected forms).
    """
    blocks, start = [], 0
    for view, g in zip(pb.views, geometry, strict=True):
        n_samples = len(view.q)
        order = np.argsort((g["seg"] + g["alpha"]) / g["m"], kind="stable")
        blocks += [start + order[b:b + BLOCK_SAMPLES]
                   for b in range(0, n_samples, BLOCK_SAMPLES)]
        blocks.append(np.arange(start + n_samples, start + view.n_rows + len(pb.s_nodes)))
        start += view.n_rows + len(pb.s_nodes)
    prior = np.arange(start, len(rw))
    bread = cov_x if bread is None else bread
    n_blocks, k = len(blocks), Jw.shape[1]
    if n_blocks <= k + 1:
        return cov_x
    # each block's residuals as if it had been left out of the fit (the jackknife's
    # (I - H_bb)^-1 r_b, H_bb its block of the hat matrix): what the fit absorbed of the
    # block's error is given back; the blocks of one size at once, (B, n, k) stacked
    scores = np.empty((n_blocks, k))
    by_size: dict[int, list[int]] = {}
    for b, rows in enumerate(blocks):
        by_size.setdefault(len(rows), []).append(b)
    for n, members in by_size.items():
        rows = np.array([blocks[b] for b in members])  # (B, n)
        jb = Jw[rows]  # (B, n, k)
        h = jb @ bread @ jb.transpose(0, 2, 1)
        rb = np.linalg.solve(np.eye(n) - h, rw[rows][:, :, None])[:, :, 0]
        for i, b in enumerate(members):
            scores[b] = jb[i].T @ rb[i]
    meat = scores.T @ scores * ((n_blocks - 1) / n_blocks)
    meat += Jw[prior].T @ Jw[prior]
    sandwich = bread @ meat @ bread
    # the larger of the two in every direction: the sandwich whitened by the model's
    # covariance, its eigenvalues clipped at 1, coloured back
    vals, vecs = np.linalg.eigh(cov_x)
    keep = vals > vals.max() * 1e-14
    half = vecs[:, keep] * np.sqrt(vals[keep])
    inv_half = vecs[:, keep] / np.sqrt(vals[keep])
    ratio_vals, ratio_vecs = np.linalg.eigh(inv_half.T @ sandwich @ inv_half)
    ratio = (ratio_vecs * np.maximum(ratio_vals, 1.0)) @ ratio_vecs.T
    return half @ ratio @ half.T


def _measured_noise_covariance(pb: _ImageProblem, Jw: np.ndarray, bread: np.ndarray,
                               sigma: np.ndarray) -> np.ndarray:
    """The parameters' model-based covariance with each view's noise as measured at the optimum.

    The fit weighs view v's sample and node rows by 1 / pb.sigma[v] (held from the first
    stage, `_image_fit._held_weights`); their errors have the effective noise `sigma[v]`
    (n_views,) [px] measured at the optimum. The covariance of the weighted fit is then the
    sandwich A (sum_v lambda_v J_v^T W J_v + the tip's and the prior's rows) A, A = `bread`
    = (J^T W J)^-1, lambda_v = (sigma[v] / pb.sigma[v])^2: (J^T W J)^-1 itself where the
    held weights are the measured noise. `Jw` (n_rows, k) the weighted Jacobian.
    """
    scale = np.ones(len(Jw))
    start = 0
    for v, view in enumerate(pb.views):
        rows = view.n_rows + len(pb.s_nodes)
        scale[start:start + rows - 1] = sigma[v] / pb.sigma[v]  # not the tip's, its last
        start += rows
    Js = Jw * scale[:, None]
    return bread @ (Js.T @ Js) @ bread


def _summarise(pb: _ImageProblem, x: np.ndarray, result, n_points: int,
               solve_flags: tuple = ()) -> ImageFit:
    """The `ImageFit` at the optimum x; `solve_flags` are the solve's own doubts."""
    r, J, sh, geometry = pb.evaluate(x)
    noise, inflation, resid = _view_noise(pb, geometry)
    w = _soft_l1_weights(r, pb.robust_rows())
    Jw = J * np.sqrt(w)[:, None]
    bread = np.linalg.pinv(Jw.T @ Jw, hermitian=True)
    cov_x_independent = _measured_noise_covariance(pb, Jw, bread, noise * np.sqrt(inflation))
    cov_x = _with_block_sandwich(pb, geometry, r * np.sqrt(w), Jw, cov_x_independent, bread)
    G = _tip_jacobian(pb, sh, x)
    cov_pix = G @ cov_x @ G.T
    notes, flags = [], []
    nodes = pb.nodes(x)[0]
    cal = _calibration_sensitivity(pb, x, nodes, w)
    cov_cal = np.zeros((6, 6))
    cov_x_total = cov_x
    if cal is None:
        notes.append("the calibration carries no covariance: taken as exact (the interval "
                     "covers the pixel noise only)")
    else:
        D, sigma_c = cal
        S = -bread @ (Jw.T @ D)  # d x / d c = -(J^T W J)^-1 J^T W dr/dc
        cov_xc = S @ sigma_c @ S.T
        cov_cal = G @ cov_xc @ G.T
        cov_x_total = cov_x + cov_xc
    binary = [v.camera.name for v in pb.views if v.c.binary]
    if binary:
        notes.append(f"silhouette views ({', '.join(binary)}): the interval takes their edge "
                     f"quantisation as noise (docs/image_fit.md, 'Uncertainty', has how "
                     f"often it holds)")
    flags += list(solve_flags)
    names = pb.cameras.names
    clutters = [clutter(view, g) for view, g in zip(pb.views, geometry, strict=True)]
    kept = [rv[:len(junk)][~junk] for rv, junk in zip(resid, clutters, strict=True)]
    view_rms = {n: float(np.sqrt(np.mean(rv[rv != 0] ** 2))) if np.any(rv != 0)
                else float("nan") for n, rv in zip(names, kept, strict=True)}
    flags += view_flags(pb.views, geometry, names, view_rms, clutters, tip_std=TIP_STD_PX)
    for name, junk in zip(names, clutters, strict=True):
        if np.any(junk):
            notes.append(f"view {name!r}: {int(junk.sum())} weak centreline samples far off the "
                         f"rod model taken as the background's (ridge strength below "
                         f"{CLUTTER_STRENGTH} of the view's median)")
    missing = []
    for cam, view, g, junk in zip(pb.cameras, pb.views, geometry, clutters, strict=True):
        # the samples off the model that are not a stretch of rod it misses: the
        # background's clutter, and those within the model rod's image (a hairpin's blob)
        seen = junk | within_rod_image(view, g)
        missing += missing_in_view(cam, view.c, view, nodes, g["u"],
                                   np.where(seen, 0.0, g["r_n"]), pb.s_nodes,
                                   what="the rod model")[0]
    s_out = np.linspace(0.0, pb.L, n_points)
    p0, d0, _ = pb.pose(x)
    units = pb.units
    state = ImageFitState(sh.clamp_force.copy(), sh.clamp_moment.copy(), p0.copy(), d0.copy(),
                          dict(zip(names, pb.sigma.tolist(), strict=True)), measured=True)
    return ImageFit(
        tip_force=sh.tip_force, tip_moment=sh.tip_moment, covariance=cov_pix + cov_cal,
        covariance_pixels=cov_pix, covariance_calibration=cov_cal,
        covariance_independent=G @ cov_x_independent @ G.T,
        clamp_force=sh.clamp_force, clamp_moment=sh.clamp_moment, clamp_position=p0,
        clamp_direction=d0, parameters=pb.names,
        parameter_covariance=cov_x_total * np.outer(units, units),
        points=sh.positions(s_out), s=s_out,
        view_residuals=dict(zip(names, resid, strict=True)), view_rms=view_rms,
        pixel_noise=dict(zip(names, noise.tolist(), strict=True)),
        inflation=dict(zip(names, inflation.tolist(), strict=True)),
        chi2=float(r @ r), dof=int(len(r) - pb.k), nfev=pb.nfev, status=int(result.status),
        message=str(result.message), flags=tuple(flags), notes=tuple(notes),
        complete=not missing, missing=tuple(missing), shape=sh, state=state)
