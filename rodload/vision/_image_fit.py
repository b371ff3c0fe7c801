"""The rod model fitted to every view's centreline samples: the tip wrench in one fit.

The bundle adjustment of a rod. The unknowns are the clamp wrench (n(0), m(0)) and the clamp
pose (position p(0), direction d(0): two tilts; the roll does not move an isotropic rod's
centreline). The model centreline p(s) is the forward model of `rodload._kirchhoff_model`
(the extensible, shearable rod by default, as `fit_rod_model`), evaluated at nodes a few
pixels apart; its residuals against each view's sub-pixel centreline samples are those of
the curve reconstruction (`rodload.vision._view_residuals`: distances along the samples'
normals to the projected model curve, the rod's ends, the nodes that leave the rod), in
pixels, divided by each view's noise; where a sample's weight ramps at an end of the curve
its distance is bounded at the robust loss's scale (`bounded_ends`). The given clamp pose
enters as a prior of a stated tolerance (a laboratory knows its clamp to about 0.5 mm and
1 degree), or is held fixed.
The Jacobian is analytic: the forward model's variational equations
(`KirchhoffShape.position_jacobian`) through `CameraModel.project_jacobian`.
`scipy.optimize.least_squares` minimises the sum: a plain Levenberg-Marquardt pass, then
trust-region-reflective passes with the soft-L1 loss.

Uncertainty. Each view's pixel noise is estimated from its residuals (robust scale), and
the samples are not independent: the ridge filter smooths over the rod's width, so
neighbouring samples' errors are correlated. The variance of a smooth function of the
samples (what the wrench is) grows by the factor 1 + 2 sum_k rho_k of the residuals'
autocorrelation along the rod (`variance_inflation`), which enters each view's weight. The
parameters' covariance is the inverse of the weighted Gauss-Newton information J^T W J,
W the soft-L1 loss's weights at the optimum, or, where larger, the cluster-robust
(jackknife) sandwich over blocks of samples along the rod (`_with_block_sandwich`: the
detector's errors vary smoothly along the rod, and the fit absorbs part of them, which the
residuals alone do not show); a calibration with a covariance adds its
propagation, S Sigma_c S^T with S = -(J^T W J)^-1 J^T W dr/dc (dr/dc by central
differences of each camera's parameters), and a calibration without one is taken as exact
(said in `notes`). The tip wrench's covariance follows by the delta method.

References
----------
Triggs, McLauchlan, Hartley and Fitzgibbon, Bundle adjustment - a modern synthesis (2000);
paper Eq. (4) (the balance the forward model integrates); Kay, Fundamentals of Statistical
Signal Processing I (1993), ch. 3 (the Cramer-Rao bound, `image_wrench_bound`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from rodload._errors import DidNotConverge
from rodload._kirchhoff_model import KirchhoffShape, kirchhoff_shape, perpendicular_axes
from rodload._kirchhoff_shooting import MAX_LOAD
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D
from rodload.vision._curve import FIT_STRIDE, NODE_PIXELS, node_count
from rodload.vision._image_checks import view_flags
from rodload.vision._multiview import missing_in_view
from rodload.vision._sample_correlation import variance_inflation
from rodload.vision._view_residuals import ViewResiduals, calibration_jacobian

CLAMP_POSITION_STD = 0.5e-3
"""[m] default standard deviation of the given clamp position per coordinate (the prior)."""
CLAMP_ANGLE_STD = math.radians(1.0)
"""[rad] default standard deviation of the given clamp direction per tilt axis (the prior)."""
LOSS_SIGMAS = 3.0
"""Soft-L1 scale in units of a view's noise: residuals beyond are down-weighted (crossings,
the rod's ends, a stray sample)."""
MAX_NFEV = 60
"""Model evaluations of one fit before it counts as not converged."""
FIT_TOL = 1e-6
"""xtol, ftol and gtol of the fit: a relative change of 1e-6 in the dimensionless clamp wrench
is a hundredth of its standard deviation (about 1e-4 of it on the paper's rigs)."""
FIT_RTOL = 1e-7
"""DOP853 tolerance of the forward model inside the fit (as `rodload._model_fit`)."""
MAX_ROBUST_PASSES = 5
"""Robust passes of the fit at most (each from the last's optimum, the noise re-measured)."""
PASS_MOVE = 0.1
"""A robust pass that moves every unknown by less than this many standard deviations ends
the fit."""
BLOCK_SAMPLES = 41
"""Consecutive samples along the rod in one block of the cluster-robust covariance
(`_with_block_sandwich`): 82 px of rod at FIT_STRIDE 2, as the systematic-misfit test's
window."""
TIP_STD_PX = 0.5
"""[px] standard deviation of the tip's residual (the samples' run past the tip less
`TIP_OFFSET_LOCAL_HALF_WIDTHS` local half-widths: 0.37 px RMS where measured)."""
TIP_OFFSET_LOCAL_HALF_WIDTHS = 0.71
TIP_WIDTH_REACH_PX = 12.0
"""The samples run past the rod's projected tip by this many of the rod's local half-widths
there (the median of the samples' `local_half_width` within TIP_WIDTH_REACH_PX of the
projected tip): the rounded end's image is as wide as the rod is where it ends, which a tip
nearer the camera than the rest of the rod makes wider than the view's one half-width.
Measured at the truth through the true cameras on 28 views (the Fig. 5/6 and Fig. 12
shapes, paper rig): the run over the local half-width 0.71 +/- 0.12 (RMS of the tip's
residual 0.37 px), over the view's half-width 1.16 +/- 0.25 (0.49 px; Fig. 6's 3d-2 tip
1.07 px off in both views, which moved its tip moment 5 to 7 standard deviations)."""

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
    """

    clamp_force: np.ndarray
    clamp_moment: np.ndarray
    clamp_position: np.ndarray
    clamp_direction: np.ndarray
    sigma: dict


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


class _ImageProblem:
    """Weighted residuals and Jacobian of the image fit in dimensionless unknowns (internal).

    x = (n(0) L^2 / EI, m(0) L / EI, (p(0) - p_ref) / L, a, b) with the direction
    d(0) = (d_ref + a e_a + b e_b) / |...|, (e_a, e_b) = `perpendicular_axes(d_ref)`; the
    position and tilts are left out (fixed) with ``fix_clamp``. Rows: each view's sample
    and node residuals [px] over its sigma, then the prior's (position over its standard
    deviation, the tilts over theirs).
    """

    def __init__(self, cameras: CameraSet, lines: list[Centreline2D], rod: Rod,
                 gravity: np.ndarray, p_ref: np.ndarray, d_ref: np.ndarray, *,
                 fix_clamp: bool, prior: tuple[float, float], extensible: bool,
                 sigma: np.ndarray):
        self.cameras, self.rod, self.g = cameras, rod, gravity
        self.L = rod.length
        self.force_unit = rod.mean_bending_stiffness / self.L**2
        self.moment_unit = rod.mean_bending_stiffness / self.L
        self.p_ref, self.d_ref = p_ref, d_ref
        self.axes = perpendicular_axes(d_ref)
        self.fix_clamp, self.prior, self.extensible = fix_clamp, prior, extensible
        self.k = 6 if fix_clamp else 11
        self.units = np.array([self.force_unit] * 3 + [self.moment_unit] * 3
                              + ([] if fix_clamp else [self.L] * 3 + [1.0, 1.0]))
        self.names = ("force0_x", "force0_y", "force0_z", "moment0_x", "moment0_y",
                      "moment0_z") + (() if fix_clamp else (
                          "position0_x", "position0_y", "position0_z", "direction_a",
                          "direction_b"))
        n_nodes = node_count(cameras, self.L, p_ref, NODE_PIXELS)
        self.s_nodes = np.linspace(0.0, self.L, n_nodes + 1)
        self.views = [ViewResiduals(cam, line, True, FIT_STRIDE, ends="taper")
                      for cam, line in zip(cameras, lines, strict=True)]
        self.sigma = np.asarray(sigma, dtype=float)  # (n_views,) [px]
        self.nfev = 0
        self._key = None
        self._value = None
        self._nodes = None  # (x's bytes, the last `nodes`)

    def set_tip_offsets(self, x: np.ndarray) -> None:
        """Each view's tip offset from the rod's local half-width near x's projected tip.

        `TIP_OFFSET_LOCAL_HALF_WIDTHS` times the median `local_half_width` of the samples
        within TIP_WIDTH_REACH_PX of the tip's projection (at the start, held through the
        fit: the residual stays continuous); the view's own where no width is near.
        """
        tip = self.nodes(x)[0][-1]
        for view in self.views:
            line = view.c
            if line.local_half_width is None or len(line.local_half_width) != len(line.points):
                continue
            u = view.camera.project(tip[None, :])[0]
            near = np.linalg.norm(line.points - u, axis=1) < TIP_WIDTH_REACH_PX
            if np.any(near):
                view.tip_offset = TIP_OFFSET_LOCAL_HALF_WIDTHS * float(
                    np.median(line.local_half_width[near]))
                view._last = None
        self._key = None

    def pose(self, x: np.ndarray):
        """(p(0), d(0), d d(0)/d(a, b) in the shape's tilt axes, shape (2, 2))."""
        if self.fix_clamp:
            return self.p_ref, self.d_ref, np.eye(2)
        p0 = self.p_ref + self.L * x[6:9]
        v = self.d_ref + x[9] * self.axes[0] + x[10] * self.axes[1]
        norm = float(np.linalg.norm(v))
        d0 = v / norm
        dd = (self.axes - np.outer(self.axes @ d0, d0)) / norm
        return p0, d0, dd @ perpendicular_axes(d0).T

    def beyond_bound(self, x: np.ndarray) -> bool:
        """Whether x's clamp wrench is beyond the shooting's `MAX_LOAD` (not integrated)."""
        return float(np.linalg.norm(x[0:3]) + np.linalg.norm(x[3:6])) > MAX_LOAD

    def shape(self, x: np.ndarray, sensitivities: bool = True) -> KirchhoffShape:
        """The forward model at x."""
        p0, d0, _ = self.pose(x)
        self.nfev += 1
        return kirchhoff_shape(self.rod, x[0:3] * self.force_unit, x[3:6] * self.moment_unit,
                               self.g, clamp_position=p0, clamp_direction=d0,
                               sensitivities=("wrench+direction" if sensitivities else None),
                               rtol=FIT_RTOL, extensible=self.extensible)

    def nodes(self, x: np.ndarray):
        """Model nodes (N, 3) [m], their Jacobian by x (N, 3, k) [m], and the shape.

        The last result is kept: the covariance and the checks ask again at the optimum.
        """
        key = x.tobytes()
        if self._nodes is not None and self._nodes[0] == key:
            return self._nodes[1]
        self._nodes = (key, self._integrated_nodes(x))
        return self._nodes[1]

    def _integrated_nodes(self, x: np.ndarray):
        """`nodes`, computed: the forward model and its sensitivities at x."""
        sh = self.shape(x)
        nodes, dp = sh.positions_and_jacobian(self.s_nodes)  # (N, 3), (N, 3, 8) [m, m/SI]
        jac = np.empty((len(nodes), 3, self.k))
        jac[:, :, 0:6] = dp[:, :, 0:6] * self.units[0:6]
        if not self.fix_clamp:
            _, _, tilt = self.pose(x)
            jac[:, :, 6:9] = self.L * np.eye(3)
            jac[:, :, 9:11] = dp[:, :, 6:8] @ tilt.T
        return nodes, jac, sh

    def row_scale(self, view: ViewResiduals, sigma: float) -> np.ndarray:
        """1 / standard deviation of each of a view's rows: samples and nodes, the tip [1/px]."""
        scale = np.full(view.n_rows + len(self.s_nodes), 1.0 / sigma)
        scale[-1] = 1.0 / TIP_STD_PX
        return scale

    def n_rows(self) -> int:
        """Residual rows of all views and the prior."""
        return sum(v.n_rows + len(self.s_nodes) for v in self.views) + (
            0 if self.fix_clamp else 5)

    def prior_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The clamp prior's residuals (5,) and Jacobian (5, k); empty with ``fix_clamp``."""
        if self.fix_clamp:
            return np.zeros(0), np.zeros((0, self.k))
        sp, sa = self.prior
        w = np.array([self.L / sp] * 3 + [1.0 / sa] * 2)
        jac = np.zeros((5, self.k))
        jac[np.arange(5), 6 + np.arange(5)] = w
        return w * x[6:11], jac

    def evaluate(self, x: np.ndarray):
        """Weighted residuals and Jacobian at x, and the views' geometry.

        The samples where the weight ramps at the curve's ends by `bounded_ends`; the
        views' geometry as `ViewResiduals.geometry` has it (the checks' and the noise's).
        The forward model is kept for the last x: a new sigma costs no integration.
        """
        key = x.tobytes() + self.sigma.tobytes()  # the ends' samples are bounded in sigmas
        if key != self._key:
            raw = None
            if not self.beyond_bound(x):
                nodes, dnodes, sh = self.nodes(x)
                res, jac, geometry = [], [], []
                for view, sigma in zip(self.views, self.sigma, strict=True):
                    g = view.geometry(nodes)
                    geometry.append(g)
                    bounded = bounded_ends(g, LOSS_SIGMAS * sigma)
                    res.append(bounded["res"])
                    jac.append(view.jacobian(bounded, nodes, dnodes))
                raw = (res, jac, sh, geometry)
            self._key, self._value = key, raw
        if self._value is None:
            n = self.n_rows()
            return np.full(n, 1e8), np.zeros((n, self.k)), None, None
        res, jac, sh, geometry = self._value
        scales = [self.row_scale(view, sig)
                  for view, sig in zip(self.views, self.sigma, strict=True)]
        r_p, j_p = self.prior_rows(x)
        r = np.concatenate([v * c for v, c in zip(res, scales, strict=True)] + [r_p])
        J = np.vstack([v * c[:, None] for v, c in zip(jac, scales, strict=True)] + [j_p])
        return r, J, sh, geometry

    def fit(self, x0: np.ndarray, max_nfev: int = MAX_NFEV, robust: bool = True,
            hold_clamp: bool = False):
        """Least squares from x0, robust or plain.

        Trust-region reflective with the soft-L1 loss over every unknown (`robust`), or
        Levenberg-Marquardt on the plain squares (fewer steps from a distant start), over
        every unknown or, with `hold_clamp`, the clamp wrench alone, the pose held at x0's
        (no pose wandering off with the wrench while the start is far).
        """
        if robust:
            return least_squares(lambda x: self.evaluate(x)[0], x0,
                                 jac=lambda x: self.evaluate(x)[1], max_nfev=max_nfev,
                                 xtol=FIT_TOL, ftol=FIT_TOL, gtol=FIT_TOL,
                                 method="trf", loss="soft_l1", f_scale=LOSS_SIGMAS,
                                 x_scale="jac")

        free = slice(0, self.k) if not hold_clamp else slice(0, 6)

        def full(w):
            return np.concatenate([w, x0[free.stop:]])

        result = least_squares(lambda w: self.evaluate(full(w))[0], x0[free],
                               jac=lambda w: self.evaluate(full(w))[1][:, free],
                               max_nfev=max_nfev, xtol=FIT_TOL, ftol=FIT_TOL, gtol=FIT_TOL,
                               method="lm")
        result.x = full(result.x)
        return result

    def pack(self, clamp_force, clamp_moment, clamp_position, clamp_direction) -> np.ndarray:
        """The unknowns of a clamp wrench and pose (the direction as tilts about d_ref)."""
        x = np.zeros(self.k)
        x[0:3] = np.asarray(clamp_force, float) / self.force_unit
        x[3:6] = np.asarray(clamp_moment, float) / self.moment_unit
        if not self.fix_clamp:
            x[6:9] = (np.asarray(clamp_position, float) - self.p_ref) / self.L
            d = np.asarray(clamp_direction, float)
            d = d / np.linalg.norm(d)
            c = float(d @ self.d_ref)
            x[9:11] = (self.axes @ d) / max(c, 1e-6)  # d ~ d_ref + a e_a + b e_b
        return x


def bounded_ends(g: dict, scale: float) -> dict:
    """A view's geometry with the distances of the samples where the weight ramps bounded.

    At the curve's ends a sample's residual is w d, its weight w falling from 1 to 0 over
    the taper (`_view_residuals`, ends "taper") and d its distance across the rod [px]. The
    robust loss sees w d, not d: a stray sample a pixel off (the rounded end's samples,
    whose normals turn), entering the taper, has a small residual but the slope d dw of a
    sample at full weight 70 noise standard deviations off, and held where the tip ends
    (on Fig. 6's 3d-2 one such sample carried half the information on the tip moment). Here
    d becomes scale tanh(d / scale) (scale: the loss's, in px): the inliers' as they are,
    a stray one's bounded; the Jacobian's terms alike (w tanh' on the distance's, the
    bounded d on the weight's slope). The samples at full weight are the loss's.
    """
    free = g["free"]
    ramp = (free > 0) & (free < 1)
    if not np.any(ramp):
        return g
    d = g["r_n"][ramp] / free[ramp]
    t = np.tanh(d / scale)
    bounded = scale * t
    out = dict(g)
    out["r_n"] = g["r_n"].copy()
    out["r_n"][ramp] = free[ramp] * bounded
    out["free"] = free.copy()
    out["free"][ramp] = free[ramp] * (1.0 - t**2)
    out["ramp_slope"] = g["ramp_slope"].copy()
    ratio = np.divide(bounded, d, out=np.ones_like(d), where=np.abs(d) > 1e-12)
    out["ramp_slope"][ramp] = g["ramp_slope"][ramp] * ratio
    out["res"] = g["res"].copy()
    out["res"][:len(free)] = out["r_n"]
    return out


def _soft_l1_weights(r: np.ndarray) -> np.ndarray:
    """The soft-L1 loss's Gauss-Newton weights rho'(z) of residuals r (in sigmas)."""
    return 1.0 / np.sqrt(1.0 + (r / LOSS_SIGMAS) ** 2)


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
    calibration = calibration_jacobian(pb.cameras, pb.views, nodes, rows=lambda v, g:
                                       bounded_ends(g, LOSS_SIGMAS * pb.sigma[v])["res"])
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


def fit_rod_to_centrelines(cameras: CameraSet, lines: list[Centreline2D], rod: Rod, *,
                           start: ImageFitState, gravity: npt.ArrayLike = (0, 0, -9.81),
                           clamp_position: npt.ArrayLike = (0, 0, 0),
                           clamp_direction: npt.ArrayLike = (1, 0, 0),
                           fix_clamp: bool = False,
                           clamp_std: tuple[float, float] = (CLAMP_POSITION_STD,
                                                             CLAMP_ANGLE_STD),
                           extensible: bool = True, n_points: int = 50) -> ImageFit:
    """Fit the rod model to the views' centreline samples (module docstring).

    Parameters
    ----------
    cameras : CameraSet
    lines : list of Centreline2D
        One per camera, in `cameras`' order (`centreline_from_image`).
    rod : Rod
    start : ImageFitState
        Where the fit starts (the two-stage estimate, or the previous frame's fit); its
        `sigma` are the views' first weights [px].
    gravity : array_like, shape (3,)
        [m/s^2], world frame.
    clamp_position, clamp_direction : array_like, shape (3,)
        The given clamp pose (world frame [m]; unit tangent): the prior's centre, or the
        pose itself with ``fix_clamp``.
    fix_clamp : bool
        Hold the clamp pose at the given one.
    clamp_std : (float, float)
        The prior's standard deviations: position per coordinate [m], direction per tilt
        axis [rad].
    extensible : bool
        The extensible, shearable rod (as `fit_rod_model`).
    n_points : int
        Points of `ImageFit.points`.

    Returns
    -------
    ImageFit

    Raises
    ------
    DidNotConverge
        When the fit stops without converging or ends beyond the load bound.
    """
    g = np.asarray(gravity, dtype=float)
    p_ref = np.asarray(clamp_position, dtype=float)
    d_ref = np.asarray(clamp_direction, dtype=float)
    d_ref = d_ref / np.linalg.norm(d_ref)
    sigma0 = np.array([start.sigma.get(c.name, 0.1) for c in cameras], dtype=float)
    pb = _ImageProblem(cameras, lines, rod, g, p_ref, d_ref, fix_clamp=fix_clamp,
                       prior=tuple(clamp_std), extensible=extensible, sigma=sigma0)
    x = pb.pack(start.clamp_force, start.clamp_moment, start.clamp_position,
                start.clamp_direction)
    pb.set_tip_offsets(x)
    # plain least squares converge in a few steps where the robust loss's re-weighting
    # takes many: a first pass of them over the wrench alone, the clamp held at the
    # start's pose (the rod's slide along itself is weakly fixed and the pose would wander
    # with the wrench); then the robust passes over every unknown, each with the views'
    # noise and correlation measured at the last optimum
    passes = [(False, True)] + [(True, False)] * MAX_ROBUST_PASSES
    result = None
    for robust, hold in passes:
        x_before = x
        try:
            result = pb.fit(x, robust=robust, hold_clamp=hold)
        except ValueError as exc:  # the forward model failed at a trial point
            raise DidNotConverge(f"image fit: {exc}") from exc
        if result.status <= 0 or pb.beyond_bound(result.x):
            raise DidNotConverge(f"image fit did not converge after {pb.nfev} evaluations "
                                 f"({result.message})")
        x = result.x
        _, _, _, geometry = pb.evaluate(x)
        noise, inflation, _ = _view_noise(pb, geometry)
        sigma = noise * np.sqrt(inflation)
        if not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise DidNotConverge("image fit: a view has no residuals to estimate its noise "
                                 "from (the model curve lies off the rod in it)")
        # done when a robust pass moved no unknown by more than PASS_MOVE of its standard
        # deviation (a trust-region pass can stop early in the valley of the rod's slide
        # along itself; the next starts from where it stopped) and the views' relative
        # weights held (a common scale leaves the optimum where it is)
        ratio = sigma / pb.sigma
        pb.sigma = sigma
        if not robust:
            continue
        moved = np.abs(x - x_before) / np.sqrt(np.maximum(np.diagonal(
            np.linalg.pinv(result.jac.T @ result.jac, hermitian=True)), 1e-300))
        if np.ptp(ratio) <= 0.1 * np.mean(ratio) and moved.max() < PASS_MOVE:
            settled = True
            break
    else:
        settled = False
    return _summarise(pb, x, result, n_points, settled)


def _with_block_sandwich(pb: _ImageProblem, geometry: list[dict], rw: np.ndarray,
                         Jw: np.ndarray, cov_x: np.ndarray) -> np.ndarray:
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
    so that a few blocks that happen to fit well do not narrow the interval.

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
    n_blocks, k = len(blocks), Jw.shape[1]
    if n_blocks <= k + 1:
        return cov_x
    scores = []
    for rows in blocks:
        # each block's residuals as if it had been left out of the fit (the jackknife's
        # (I - H_bb)^-1 r_b, H_bb its block of the hat matrix): what the fit absorbed of
        # the block's error is given back
        jb = Jw[rows]
        h = jb @ cov_x @ jb.T
        rb = np.linalg.solve(np.eye(len(rows)) - h, rw[rows])
        scores.append(jb.T @ rb)
    scores = np.array(scores)
    meat = scores.T @ scores * ((n_blocks - 1) / n_blocks)
    meat += Jw[prior].T @ Jw[prior]
    sandwich = cov_x @ meat @ cov_x
    # the larger of the two in every direction: the sandwich whitened by the model's
    # covariance, its eigenvalues clipped at 1, coloured back
    vals, vecs = np.linalg.eigh(cov_x)
    keep = vals > vals.max() * 1e-14
    half = vecs[:, keep] * np.sqrt(vals[keep])
    inv_half = vecs[:, keep] / np.sqrt(vals[keep])
    ratio_vals, ratio_vecs = np.linalg.eigh(inv_half.T @ sandwich @ inv_half)
    ratio = (ratio_vecs * np.maximum(ratio_vals, 1.0)) @ ratio_vecs.T
    return half @ ratio @ half.T


def _summarise(pb: _ImageProblem, x: np.ndarray, result, n_points: int,
               settled: bool = True) -> ImageFit:
    r, J, sh, geometry = pb.evaluate(x)
    noise, inflation, resid = _view_noise(pb, geometry)
    w = _soft_l1_weights(r)
    Jw = J * np.sqrt(w)[:, None]
    info = Jw.T @ Jw
    cov_x_independent = np.linalg.pinv(info, hermitian=True)
    cov_x = _with_block_sandwich(pb, geometry, r * np.sqrt(w), Jw, cov_x_independent)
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
        S = -cov_x_independent @ (Jw.T @ D)  # d x / d c = -(J^T W J)^-1 J^T W dr/dc
        cov_xc = S @ sigma_c @ S.T
        cov_cal = G @ cov_xc @ G.T
        cov_x_total = cov_x + cov_xc
    binary = [v.camera.name for v in pb.views if v.c.binary]
    if binary:
        notes.append(f"silhouette views ({', '.join(binary)}): the interval takes their edge "
                     f"quantisation as noise (docs/image_fit.md, 'Uncertainty', has how "
                     f"often it holds)")
    if not settled:
        flags.append(f"the image fit did not settle: its last robust pass (of "
                     f"{MAX_ROBUST_PASSES}) still moved an unknown by {PASS_MOVE} of its "
                     f"standard deviation or more, or the views' weights by a tenth")
    names = pb.cameras.names
    view_rms = {n: float(np.sqrt(np.mean(rv[rv != 0] ** 2))) if np.any(rv != 0)
                else float("nan") for n, rv in zip(names, resid, strict=True)}
    flags += view_flags(pb.views, geometry, names, view_rms)
    missing = []
    for cam, line, view, g in zip(pb.cameras, [v.c for v in pb.views], pb.views, geometry,
                                  strict=True):
        missing += missing_in_view(cam, line, view, nodes, g["u"], g["r_n"], pb.s_nodes,
                                   what="the rod model")[0]
    s_out = np.linspace(0.0, pb.L, n_points)
    p0, d0, _ = pb.pose(x)
    units = pb.units
    state = ImageFitState(sh.clamp_force.copy(), sh.clamp_moment.copy(), p0.copy(), d0.copy(),
                          dict(zip(names, pb.sigma.tolist(), strict=True)))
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
