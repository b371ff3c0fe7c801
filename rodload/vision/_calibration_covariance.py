"""The covariance of a calibration: first-order error propagation through its three stages.

`calibrate_cameras` estimates in three stages, each a least-squares fit of corner
reprojections: (1) each camera's intrinsics and distortion with a board pose per view
(``cv2.calibrateCamera``); (2) each pair's relative pose with the intrinsics fixed and a
board pose per shared view (``cv2.stereoCalibrate``); (3) the reference camera's world pose
from the world board, the rest fixed. The calibration vector (`CameraSet.calibration_names`:
each camera's fx, fy, cx, cy, distortion, world2cam Rodrigues vector and t) is a function of
the corners y through these fits. Differentiating each stage's normal equations
``J_p^T r(p, q, y) = 0`` (p its parameters, q the earlier stages' results, Gauss-Newton: the
second derivatives of r left out) gives

    dp = (J_p^T J_p)^-1 J_p^T (dy - J_q dq),

so every estimate is a linear map of the corners, ``dp = A_p dy``, the board poses of each
stage being eliminated with it (the rows of ``(J_p^T J_p)^-1 J_p^T`` that belong to the kept
parameters are the Schur complement's). The covariance is ``A Sigma_y A^T`` with Sigma_y the
corners' error covariance (`calibration_covariance`): by default white errors plus a common
2D offset per (camera, view), the board views' white part of each camera's calibrateCamera
residual variance and their offset variance from the stereo fits' residuals, the world
board's both from the world fit's residuals (`view_offset_variance`).
It is the covariance of the estimator as run, the world frame's uncertainty included; a
joint bundle adjustment of all the stages at once would have a smaller one, which these
estimates do not reach.

References
----------
Hartley, R., Zisserman, A. Multiple View Geometry, 2nd ed., Section 5.2 (covariance of a
least-squares estimate, Result 5.10) and A6.4 (sparse normal equations, Schur complement).
Searle, S. R., Casella, G., McCulloch, C. E. Variance Components, Wiley 1992, Section 5.2
(method-of-moments estimators of variance components).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class CalibrationRecord:
    """What the stages of a calibration used and found, for `calibration_covariance`.

    Attributes
    ----------
    names : list of str
        The cameras, the reference first.
    object_points : ndarray, shape (n_corners, 3)
        The board's inner corners in its own frame [m].
    corners : dict of str to list of (ndarray, shape (n_corners, 2)) or None
        Per camera, the corners found in each board view [px] (None: not found).
    intrinsics : dict of str to (K (3, 3), dist (n_dist,))
    board_poses : dict of str to dict of int to ndarray, shape (6,)
        Per camera, per view it found, board2cam of its own calibration (rvec, tvec) [rad, m].
    pairs : list of (str, str, list of int, ndarray (3, 3), ndarray (3,))
        In the order calibrated: cameras i and j, the shared views, ``p_j = R p_i + T`` [m].
    world_corners : list of (str, ndarray, shape (n_corners, 2))
        The world board's corners in each camera that found it [px].
    world_points : ndarray, shape (n_corners, 3)
        The world board's corners in the world frame [m].
    world2ref : ndarray, shape (6,) or None
        The reference camera's world pose (rvec, t) [rad, m]; None without a world board.
    """

    names: list
    object_points: np.ndarray
    corners: dict
    intrinsics: dict
    board_poses: dict
    pairs: list
    world_corners: list
    world_points: np.ndarray
    world2ref: np.ndarray | None


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.concatenate([cv2.Rodrigues(np.asarray(R, dtype=float))[0].ravel(),
                           np.asarray(t, dtype=float).ravel()])


def compose_poses(poses: list) -> tuple[np.ndarray, list]:
    """The composition of poses applied first to last, and its Jacobian by each of them.

    Parameters
    ----------
    poses : list of array_like, shape (6,)
        (rvec, t) each [rad, m]; the result maps a point through the first, then the second...

    Returns
    -------
    pose : ndarray, shape (6,)
        (rvec, t) of the composition (``cv2.composeRT``).
    jacobians : list of ndarray, shape (6, 6)
        d pose / d poses[i].
    """
    total = np.asarray(poses[0], dtype=float)
    jac = [np.eye(6)]
    for p in poses[1:]:
        p = np.asarray(p, dtype=float)
        r, t, dr_r1, dr_t1, dr_r2, dr_t2, dt_r1, dt_t1, dt_r2, dt_t2 = cv2.composeRT(
            total[:3], total[3:], p[:3], p[3:])
        d_first = np.block([[dr_r1, dr_t1], [dt_r1, dt_t1]])
        d_second = np.block([[dr_r2, dr_t2], [dt_r2, dt_t2]])
        jac = [d_first @ d for d in jac] + [d_second]
        total = np.concatenate([r.ravel(), t.ravel()])
    return total, jac


def project_with_jacobian(object_points: np.ndarray, poses: list, K: np.ndarray,
                          dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
    """Pixels of points through a chain of poses, and their derivatives.

    Parameters
    ----------
    object_points : ndarray, shape (n, 3)
        Points in the frame of the chain's start [m].
    poses : list of array_like, shape (6,)
        The chain (`compose_poses`), ending in the camera's frame.
    K, dist : ndarray
        The camera's intrinsics and distortion (OpenCV's).

    Returns
    -------
    pixels : ndarray, shape (2 n,)
        (x0, y0, x1, y1, ...) [px], ``cv2.projectPoints``.
    d_intrinsics : ndarray, shape (2 n, 4 + n_dist)
        By fx, fy, cx, cy and the distortion coefficients.
    d_poses : list of ndarray, shape (2 n, 6)
        By each pose of the chain.
    """
    pose, jac = compose_poses(poses)
    pixels, J = cv2.projectPoints(np.ascontiguousarray(object_points, dtype=float), pose[:3],
                                  pose[3:], K, dist)
    return pixels.reshape(-1), J[:, 6:], [J[:, :6] @ d for d in jac]


def _refit_board_pose(record: CalibrationRecord, i: str, j: str, view: int,
                      pair: np.ndarray) -> np.ndarray:
    """board2i of one view at the stereo fit's optimum: Gauss-Newton with the pair held."""
    obj = record.object_points
    pose = record.board_poses[i][view].copy()
    y = np.concatenate([record.corners[i][view].ravel(), record.corners[j][view].ravel()])
    for _ in range(10):
        pi, _, (di,) = project_with_jacobian(obj, [pose], *record.intrinsics[i])
        pj, _, (dj, _) = project_with_jacobian(obj, [pose, pair], *record.intrinsics[j])
        J = np.vstack([di, dj])
        step = np.linalg.lstsq(J, y - np.concatenate([pi, pj]), rcond=None)[0]
        pose = pose + step
        if np.abs(step).max() < 1e-12:
            break
    return pose


class _Stage:
    """One least-squares stage's normal equations, accumulated block by block.

    ``add(rows_y, [(cols, J_p), ...], [(key, A_q, J_q), ...])`` adds residuals
    ``r = f(p, q) - y[rows_y]`` with Jacobians J_p by blocks of this stage's parameters and
    J_q by earlier estimates q (named by `key`, whose sensitivity to the corners is A_q);
    `sensitivity` solves for ``dp = A_p dy``.
    """

    def __init__(self, n_params: int, n_y: int) -> None:
        self.H = np.zeros((n_params, n_params))
        self.rhs = np.zeros((n_params, n_y))
        self.coupling = {}  # key -> [A_q, sum of J_p^T J_q (n_params, dim q)]

    def add(self, rows: slice, blocks: list, earlier=()) -> None:
        for ca, Ja in blocks:
            for cb, Jb in blocks:
                self.H[ca, cb] += Ja.T @ Jb
            self.rhs[ca, rows] += Ja.T
            for key, A_q, J_q in earlier:
                entry = self.coupling.setdefault(key, [A_q, np.zeros((len(self.H),
                                                                      J_q.shape[1]))])
                entry[1][ca] += Ja.T @ J_q

    def sensitivity(self, keep: slice) -> np.ndarray:
        inverse = np.linalg.inv(self.H)[keep]  # the kept rows: the board poses eliminated
        out = inverse @ self.rhs
        for A_q, coupling in self.coupling.values():
            out -= (inverse @ coupling) @ A_q
        return out


ERROR_MODELS = ("view offset", "white")


def calibration_covariance(record: CalibrationRecord, errors: str = "view offset",
                           world_offset_std: float | None = None,
                           ) -> tuple[np.ndarray, dict, dict | None]:
    """The covariance of the calibration vector, propagated through the calibration's stages.

    Parameters
    ----------
    record : CalibrationRecord
        The stages' data and results (`calibrate_cameras_from_corners` makes it).
    errors : {"view offset", "white"}
        The corners' error model. ``"white"``: independent errors of each camera's
        calibrateCamera residual variance s_c^2 on all its corners, the world board's
        included: ``C = A diag(s^2) A^T``. ``"view offset"`` (default): every (camera,
        view) v a cluster whose corners share a 2D offset, ``e = w + B_v delta_v``. The
        board views: w of each camera's s_c^2, delta of variance tau_b^2 per coordinate
        estimated from the stereoCalibrate fits' residuals (`stereo_residuals`; a board pose
        shared by two cameras cannot absorb an offset of one), their moment equations summed
        over the pairs (`view_offset_variance`). The world board, a single view per camera:
        w of the world fit's own residual variance s_w^2 and delta of tau_w^2, both from the
        world fit's residuals. Then ``C = A diag(s^2) A^T + sum_v tau_v^2 (A B_v)(A B_v)^T``,
        B_v (n_y, 2) the offset's derivative (ones on view v's x, respectively y,
        coordinates).
    world_offset_std : float, optional
        tau_w [px] as known from elsewhere (the world board's offset in other placements of
        it, or a study of the detector on such a view), in place of its estimate from the
        world fit's residuals, which cannot see the part of the offset the world pose
        absorbs; s_w is estimated as without it. Only with ``"view offset"``.

    Returns
    -------
    covariance : ndarray, shape (n, n)
        Of `CameraSet.calibration_vector`, in `CameraSet.calibration_names`' order (per
        camera fx, fy, cx, cy [px], distortion, world2cam rvec [rad], t [m]), A of
        `calibration_sensitivity`.
    residual_std : dict of str to float
        Per camera, the corners' residual standard deviation per coordinate [px] of its
        calibrateCamera fit (s_c).
    error_std : dict or None
        With ``"view offset"``: ``"board offset"`` (tau_b, with a stereo pair), ``"world"``
        (s_w) and ``"world offset"`` (tau_w, with a world board) [px]; None with
        ``"white"``.

    Raises
    ------
    ValueError
        `errors` not one of `ERROR_MODELS`; `world_offset_std` negative, or given with
        ``"white"``.

    Notes
    -----
    Measured on rendered boards (docs/vision.md, "The calibration parameters and their
    covariance"): the board views' errors are close to white (their common offset is
    within 0.002 px of what white noise gives), the world board's are not: seen obliquely,
    its corners err by 0.037 px per coordinate against 0.024 px on the board views, and share
    an offset of up to 0.02 px, the same for the same pose. The world fit's 6 parameters
    absorb most of such an offset and pass it to every camera's world pose, which white
    errors of the board views' variance understate.

    A variance-components model is used rather than the cluster-robust (sandwich)
    covariance ``A (sum_v r_v r_v^T) A^T`` of Liang and Zeger: with 16 to 32 views for 30 or
    more parameters the sandwich has about as many clusters as parameters, so it is nearly
    singular and too noisy to invert (a Mahalanobis distance under it is meaningless); and
    its residuals, like these moments, cannot show the offsets the fit absorbs, while the
    world board, one cluster per camera, gives it nothing to average. Two variances per
    group of views are estimated well from a few views.

    References
    ----------
    Searle, S. R., Casella, G., McCulloch, C. E. Variance Components, Wiley 1992, Section 5.2
    (the method of moments for a one-way random-effects model, ANOVA estimators).
    Liang, K.-Y., Zeger, S. L. Longitudinal data analysis using generalized linear models,
    Biometrika 73 (1986) 13-22 (errors correlated within clusters).
    """
    if errors not in ERROR_MODELS:
        raise ValueError(f"expected errors one of {ERROR_MODELS}, got {errors!r}")
    if world_offset_std is not None and (errors != "view offset" or not world_offset_std >= 0):
        raise ValueError(f"expected world_offset_std >= 0 [px] with errors 'view offset', got "
                         f"{world_offset_std!r} with {errors!r}")
    A, sigma2, residual_std = calibration_sensitivity(record)
    extra = np.zeros((A.shape[0], A.shape[0]))
    offsets = {}
    if errors == "view offset" and record.pairs:
        moments = [_offset_moments(*fit) for fit in stereo_residuals(record)]
        _, tau2_boards = _solve_moments(sum(m[0] for m in moments), sum(m[1] for m in moments))
        n_boards = sum(2 * len(obj) for c in record.names for obj in record.corners[c]
                       if obj is not None)
        for start in range(0, n_boards, 2 * len(record.object_points)):
            g = A[:, start:start + 2 * len(record.object_points)]
            AB = np.stack([g[:, 0::2].sum(1), g[:, 1::2].sum(1)], 1)
            extra += tau2_boards * AB @ AB.T
        offsets["board offset"] = float(np.sqrt(tau2_boards))
    if errors == "view offset" and record.world2ref is not None:
        rows, r, J, groups = world_board_residuals(record)
        s2_world, tau2 = view_offset_variance(r, J, groups)
        if world_offset_std is not None:  # s_w^2 kept as estimated
            tau2 = world_offset_std**2
        sigma2 = sigma2.copy()
        sigma2[rows] = s2_world
        A_world = A[:, rows]
        for g in groups:
            AB = np.stack([A_world[:, g][:, 0::2].sum(1), A_world[:, g][:, 1::2].sum(1)], 1)
            extra += tau2 * AB @ AB.T
        offsets.update({"world": float(np.sqrt(s2_world)),
                        "world offset": float(np.sqrt(tau2))})
    covariance = (A * sigma2) @ A.T + extra
    return 0.5 * (covariance + covariance.T), residual_std, offsets or None


def view_offset_variance(r: np.ndarray, J: np.ndarray, groups: list) -> tuple[float, float]:
    """Variances of white corner errors and of a common 2D offset per view, from residuals.

    The corners' errors e = w + B delta: w white of variance s^2 per coordinate, delta a 2D
    offset per view (group) of variance tau^2 per coordinate; the fit's residuals are
    ``r = M e``, ``M = I - J J^+``. With P = B B^T, the moments ``r^T r`` and ``r^T P r``
    have expectations ``s^2 tr(M) + tau^2 tr(M P)`` and ``s^2 tr(P M) + tau^2 tr(P M P M)``;
    solved for (s^2, tau^2), tau^2 clipped at 0 (then s^2 = r^T r / tr(M)). The offsets a
    fit's parameters absorb (a board pose shifts a view as a whole) leave no trace in r and
    so none in the estimate's expectation; they make it noisier.

    Parameters
    ----------
    r : ndarray, shape (m,)
        Residuals (x0, y0, x1, y1, ...) [px].
    J : ndarray, shape (m, p)
        Their Jacobian by the fit's parameters.
    groups : list of slice
        The rows of each view, consecutive (x, y) pairs.

    Returns
    -------
    s2, tau2 : float
        [px^2].

    References
    ----------
    Searle, S. R., Casella, G., McCulloch, C. E. Variance Components, Wiley 1992, Section
    5.2 (ANOVA estimators of variance components).
    """
    return _solve_moments(*_offset_moments(r, J, groups))


def _offset_moments(r: np.ndarray, J: np.ndarray, groups: list) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """`view_offset_variance`'s moment equations (lhs (2, 2), rhs (2,)), to be summed."""
    H = J.T @ J
    H_inv = np.linalg.pinv(H, hermitian=True)
    JtB = np.concatenate([np.stack([J[g][0::2].sum(0), J[g][1::2].sum(0)], 1)
                          for g in groups], 1)  # (p, 2 n_groups)
    n = np.repeat([(g.stop - g.start) // 2 for g in groups], 2)
    K = np.diag(n.astype(float)) - JtB.T @ H_inv @ JtB  # B^T M B
    b = np.concatenate([[r[g][0::2].sum(), r[g][1::2].sum()] for g in groups])  # B^T r
    rank = np.linalg.matrix_rank(H, hermitian=True)
    lhs = np.array([[len(r) - rank, np.trace(K)], [np.trace(K), np.sum(K * K)]])
    return lhs, np.array([r @ r, b @ b])


def _solve_moments(lhs: np.ndarray, rhs: np.ndarray) -> tuple[float, float]:
    """(s^2, tau^2) of the moment equations; tau^2 = 0 where negative or not identified."""
    white = float(rhs[0] / lhs[0, 0]), 0.0
    if np.linalg.cond(lhs) > 1e10:  # every offset absorbed by the fit: tau not identified
        return white
    s2, tau2 = np.linalg.solve(lhs, rhs)
    return white if tau2 < 0 else (float(s2), float(tau2))


def stereo_residuals(record: CalibrationRecord) -> list:
    """Each stereoCalibrate fit's residuals and Jacobian at its optimum.

    Parameters
    ----------
    record : CalibrationRecord

    Returns
    -------
    list of (r (m,), J (m, 6 + 6 n_shared), groups)
        Per pair in ``record.pairs``: the corners of the shared views, camera i then j per
        view, minus their projection [px]; the Jacobian by the pair's pose and each view's
        board pose; the rows of each (camera, view) (list of slice).
    """
    obj = record.object_points
    out = []
    for i, j, shared, R, T in record.pairs:
        pair = _pose(R, T)
        rs, Js, groups, m = [], [], [], 0
        p = 6 + 6 * len(shared)
        for v, k in enumerate(shared):
            board = _refit_board_pose(record, i, j, k, pair)
            cols = slice(6 + 6 * v, 12 + 6 * v)
            pi, _, (di,) = project_with_jacobian(obj, [board], *record.intrinsics[i])
            pj, _, (dj_board, dj_pair) = project_with_jacobian(obj, [board, pair],
                                                               *record.intrinsics[j])
            for px, corners, blocks in ((pi, record.corners[i][k], [(cols, di)]),
                                        (pj, record.corners[j][k],
                                         [(cols, dj_board), (slice(0, 6), dj_pair)])):
                Jv = np.zeros((len(px), p))
                for c, d in blocks:
                    Jv[:, c] = d
                rs.append(corners.ravel() - px)
                Js.append(Jv)
                groups.append(slice(m, m + len(px)))
                m += len(px)
        out.append((np.concatenate(rs), np.vstack(Js), groups))
    return out


def world_board_residuals(record: CalibrationRecord) -> tuple[slice, np.ndarray, np.ndarray,
                                                               list]:
    """The world fit's residuals and their Jacobian by the reference's world pose.

    Parameters
    ----------
    record : CalibrationRecord
        With a world board (``world2ref`` not None).

    Returns
    -------
    rows : slice
        The world board's coordinates in `calibration_sensitivity`'s y.
    r : ndarray, shape (m,)
        Corners minus their projection at the calibration's values [px], camera by camera
        in ``record.world_corners``' order.
    J : ndarray, shape (m, 6)
        d projection / d world2ref (rvec, t).
    groups : list of slice
        Each camera's rows in r.
    """
    relative = {record.names[0]: None}
    for i, j, _, R, T in record.pairs:
        pair = _pose(R, T)
        relative[j] = pair if relative[i] is None else compose_poses([relative[i], pair])[0]
    rs, Js, groups = [], [], []
    for c, corners in record.world_corners:
        chain = [record.world2ref] + ([] if relative[c] is None else [relative[c]])
        px, _, d_poses = project_with_jacobian(record.world_points, chain,
                                               *record.intrinsics[c])
        groups.append(slice(sum(len(x) for x in rs), sum(len(x) for x in rs) + len(px)))
        rs.append(np.asarray(corners, dtype=float).ravel() - px)
        Js.append(d_poses[0])
    r = np.concatenate(rs)
    n_y = sum(2 * len(obj) for c in record.names for obj in record.corners[c]
              if obj is not None)
    return slice(n_y, n_y + len(r)), r, np.vstack(Js), groups


def calibration_sensitivity(record: CalibrationRecord) -> tuple[np.ndarray, np.ndarray, dict]:
    """The calibration vector's derivative by the corners, through the three stages.

    Parameters
    ----------
    record : CalibrationRecord

    Returns
    -------
    A : ndarray, shape (n, n_y)
        d calibration_vector / d y (Gauss-Newton: exact where the residuals are zero). y is
        the corners stacked as (x0, y0, x1, y1, ...) [px]: per camera in order, its board
        views in order (those it found), then the world board in each camera of
        ``record.world_corners``.
    variance : ndarray, shape (n_y,)
        Each coordinate's residual variance, its camera's ``residual_std ** 2`` [px^2].
    residual_std : dict of str to float
        As `calibration_covariance`.
    """
    obj, names = record.object_points, record.names
    n_c = len(obj)
    # the corners y, one slice of 2 n_c per (camera, view) and per (camera, "world")
    index, n_y = {}, 0
    for c in names:
        for k, corners in enumerate(record.corners[c]):
            if corners is not None:
                index[c, k] = slice(n_y, n_y + 2 * n_c)
                n_y += 2 * n_c
    for c, _ in record.world_corners:
        index[c, "world"] = slice(n_y, n_y + 2 * n_c)
        n_y += 2 * n_c
    sigma2 = np.zeros(n_y)
    A_intr, residual_std = {}, {}
    # stage 1: each camera's intrinsics with a board pose per view (calibrateCamera)
    for c in names:
        K, dist = record.intrinsics[c]
        n_i = 4 + len(dist)
        views = sorted(record.board_poses[c])
        stage = _Stage(n_i + 6 * len(views), n_y)
        sum_sq = 0.0
        for v, k in enumerate(views):
            px, d_intr, (d_pose,) = project_with_jacobian(obj, [record.board_poses[c][k]], K,
                                                          dist)
            sum_sq += float(np.sum((px - record.corners[c][k].ravel()) ** 2))
            cols = slice(n_i + 6 * v, n_i + 6 * v + 6)
            stage.add(index[c, k], [(slice(0, n_i), d_intr), (cols, d_pose)])
        A_intr[c] = stage.sensitivity(slice(0, n_i))
        dof = 2 * n_c * len(views) - stage.H.shape[0]
        residual_std[c] = float(np.sqrt(sum_sq / dof))
        for key, rows in index.items():
            if key[0] == c:
                sigma2[rows] = residual_std[c] ** 2
    # stage 2: each pair's pose with the intrinsics fixed, a board pose per shared view
    relative = {names[0]: None}  # reference to camera: (pose (6,), A (6, n_y))
    for i, j, shared, R, T in record.pairs:
        pair = _pose(R, T)
        stage = _Stage(6 + 6 * len(shared), n_y)
        for v, k in enumerate(shared):
            board = _refit_board_pose(record, i, j, k, pair)
            cols = slice(6 + 6 * v, 12 + 6 * v)
            _, di_intr, (di_pose,) = project_with_jacobian(obj, [board], *record.intrinsics[i])
            stage.add(index[i, k], [(cols, di_pose)], [(i, A_intr[i], di_intr)])
            _, dj_intr, (dj_board, dj_pair) = project_with_jacobian(
                obj, [board, pair], *record.intrinsics[j])
            stage.add(index[j, k], [(cols, dj_board), (slice(0, 6), dj_pair)],
                      [(j, A_intr[j], dj_intr)])
        A_pair = stage.sensitivity(slice(0, 6))
        if relative[i] is None:
            relative[j] = (pair, A_pair)
        else:  # chained: reference -> i -> j
            pose_i, A_i = relative[i]
            pose_j, (d_i, d_pair) = compose_poses([pose_i, pair])
            relative[j] = (pose_j, d_i @ A_i + d_pair @ A_pair)
    # stage 3: the reference's world pose from the world board, the rest fixed
    if record.world2ref is None:
        world, A_world = np.zeros(6), np.zeros((6, n_y))
    else:
        world = record.world2ref
        stage = _Stage(6, n_y)
        for c, _ in record.world_corners:
            K, dist = record.intrinsics[c]
            chain = [world] + ([] if relative[c] is None else [relative[c][0]])
            _, d_intr, d_poses = project_with_jacobian(record.world_points, chain, K, dist)
            earlier = [(c, A_intr[c], d_intr)]
            if relative[c] is not None:
                earlier.append(((c, "relative"), relative[c][1], d_poses[1]))
            stage.add(index[c, "world"], [(slice(0, 6), d_poses[0])], earlier)
        A_world = stage.sensitivity(slice(0, 6))
    # the calibration vector: per camera intrinsics, then world2cam = relative o world2ref
    rows = []
    for c in names:
        rows.append(A_intr[c])
        if relative[c] is None:
            rows.append(A_world)
        else:
            pose_c, A_c = relative[c]
            _, (d_world, d_rel) = compose_poses([world, pose_c])
            rows.append(d_world @ A_world + d_rel @ A_c)
    return np.vstack(rows), sigma2, residual_std
