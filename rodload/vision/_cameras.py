"""Calibrated cameras of any number and vergence, and their calibration parameter vector.

A camera is OpenCV's pinhole model with lens distortion and a world pose ``world2cam``
(``p_cam = R p_world + t``, docs/conventions.md). A `CameraSet` holds two or more of them in
one world frame, the calibration's covariance if it has one, and notes (what the calibration
says of itself); the file that holds it is `rodload.vision._calibration_file`
(docs/vision.md, "The calibration file").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt

from rodload.vision._calibration import StereoCalibration

FORMAT = "rodload-calibration"
VERSION = 2
_DIST_SIZES = (4, 5, 8)  # OpenCV's (k1, k2, p1, p2[, k3[, k4, k5, k6]])
DIST_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
# OpenCV's longer models, refused by name: thin prism (12), and a tilted sensor (14)
_DIST_REFUSED = {12: "the thin-prism model (s1, s2, s3, s4)",
                 14: "the thin-prism and tilted-sensor model (s1, ..., s4, tauX, tauY)"}


def _array(value, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected numbers of shape {shape}, got {value!r}") from None
    if a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"{where}: expected finite numbers of shape {shape}, got shape "
                         f"{a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class CameraModel:
    """One calibrated camera: intrinsics, lens distortion and world pose.

    Attributes
    ----------
    name : str
    image_size : tuple of int
        (width, height) [px].
    K : ndarray, shape (3, 3)
        Intrinsic matrix [px].
    dist : ndarray, shape (4,), (5,) or (8,)
        OpenCV's distortion coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
    R, t : ndarray, shape (3, 3) and (3,)
        World-to-camera pose: ``p_cam = R p_world + t`` [m].
    rms : float
        RMS reprojection error of its calibration [px]; NaN if unknown.
    """

    name: str
    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    rms: float = float("nan")

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        try:
            size = tuple(int(v) for v in self.image_size)
        except (TypeError, ValueError):
            size = ()
        if len(size) != 2 or min(size) < 1:
            raise ValueError(f"{where}: expected image_size [width, height] in pixels, got "
                             f"{self.image_size!r}")
        object.__setattr__(self, "image_size", size)
        object.__setattr__(self, "K", _array(self.K, (3, 3), f"{where} K"))
        d = np.asarray(self.dist, dtype=float).ravel()
        if d.size not in _DIST_SIZES:
            refused = (f" ({_DIST_REFUSED[d.size]}, which this projection does not "
                       f"implement)" if d.size in _DIST_REFUSED else "")
            raise ValueError(f"{where} dist: expected 4, 5 or 8 coefficients (OpenCV's "
                             f"k1, k2, p1, p2[, k3[, k4, k5, k6]]), got {d.size}{refused}")
        object.__setattr__(self, "dist", _array(d, d.shape, f"{where} dist"))
        R = _array(self.R, (3, 3), f"{where} R")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"{where} R: expected a rotation matrix (orthonormal, det +1), got "
                             f"det {np.linalg.det(R):.6g}, |R R^T - I| = "
                             f"{np.abs(R @ R.T - np.eye(3)).max():.3g}")
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", _array(self.t, (3,), f"{where} t"))
        object.__setattr__(self, "rms", float("nan") if self.rms is None else float(self.rms))

    @property
    def center(self) -> np.ndarray:
        """Optical centre in the world frame, shape (3,) [m]."""
        return -self.R.T @ self.t

    @property
    def axis(self) -> np.ndarray:
        """Unit optical axis (camera z) in the world frame, shape (3,)."""
        return self.R[2].copy()

    def to_camera(self, points: npt.ArrayLike) -> np.ndarray:
        """World points into this camera's frame, shape (..., 3) [m]."""
        return np.asarray(points, dtype=float) @ self.R.T + self.t

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        """Pixels of world points, shape (..., 2): OpenCV's projectPoints model, vectorised."""
        pc = self.to_camera(points)
        z = pc[..., 2]
        x, y = pc[..., 0] / z, pc[..., 1] / z
        xd, yd = distort(x, y, self.dist)
        K = self.K
        col = K[0, 0] * xd + K[0, 1] * yd + K[0, 2] if K[0, 1] else K[0, 0] * xd + K[0, 2]
        return np.stack([col, K[1, 1] * yd + K[1, 2]], -1)

    def project_jacobian(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pixels of world points and their derivatives by the points.

        Parameters
        ----------
        points : array_like, shape (n, 3)
            World points [m].

        Returns
        -------
        pixels : ndarray, shape (n, 2)
            As `project` [px].
        jacobian : ndarray, shape (n, 2, 3)
            d pixel / d point [px/m], OpenCV's distortion model differentiated.
        """
        pc = self.to_camera(np.asarray(points, dtype=float).reshape(-1, 3))
        inv_z = 1.0 / pc[:, 2]
        x, y = pc[:, 0] * inv_z, pc[:, 1] * inv_z
        (xd, yd), jd = distort_jacobian(x, y, self.dist)
        K = self.K
        pixels = np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], -1)
        # d pixel_i / d p_world = sum over j, k, m of K_ij jd_jk dn_km R[m] (row m): K's block,
        # the distortion's Jacobian jd, d(x, y)/d p_cam = dn (rows (1/z, 0, -x/z) and
        # (0, 1/z, -y/z)), d p_cam / d p_world = R; summed term by term (the zero terms of
        # dn and K left out), a few times faster than the same sum by einsum
        dn = ((0, inv_z), (2, -x * inv_z)), ((1, inv_z), (2, -y * inv_z))
        jac = np.zeros((len(pc), 2, 3))
        for i in range(2):
            acc = None
            for j in range(2):
                if K[i, j] == 0:
                    continue
                for k in range(2):
                    a = K[i, j] * jd[:, j, k]
                    for m, d in dn[k]:
                        term = (a * d)[:, None] * self.R[m]
                        acc = term if acc is None else acc + term
            if acc is not None:
                jac[:, i] = acc
        return pixels, jac

    def to_dict(self) -> dict:
        """The camera's entry of a version-2 calibration file."""
        out = {"name": self.name, "image_size": list(self.image_size), "K": self.K.tolist(),
               "dist": self.dist.tolist(), "R": self.R.tolist(), "t": self.t.tolist()}
        if math.isfinite(self.rms):
            out["rms"] = self.rms
        return out


def distort(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's lens distortion of normalised coordinates (x, y) = (X/Z, Y/Z).

    ``dist``: the coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]), shape (n_coef,), or
    one row per camera, shape (n_cameras, n_coef), with x and y of shape (n_cameras, n).
    """
    dist = np.asarray(dist, dtype=float)
    k = np.zeros(dist.shape[:-1] + (8,))
    k[..., : dist.shape[-1]] = dist
    k1, k2, p1, p2, k3, k4, k5, k6 = k.T[..., None] if dist.ndim > 1 else k
    r2 = x * x + y * y
    # the terms of zero coefficients left out (for finite points, the same numbers)
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3) if np.any(k3) else k1 + r2 * k2)
    if np.any(k4) or np.any(k5) or np.any(k6):
        radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xy = x * y
    xd = x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy
    return xd, yd


def distort_jacobian(x: np.ndarray, y: np.ndarray, dist: np.ndarray):
    """`distort` and its Jacobian d(xd, yd)/d(x, y), shape (n, 2, 2)."""
    k = np.zeros(8)
    k[: len(dist)] = dist
    k1, k2, p1, p2, k3, k4, k5, k6 = k
    r2 = x * x + y * y
    a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    da = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    db = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    radial = a / b
    dradial = (da * b - a * db) / (b * b)  # d radial / d r2
    xy = x * y
    xd = x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy
    jac = np.empty((len(x), 2, 2))
    jac[:, 0, 0] = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    jac[:, 0, 1] = 2 * xy * dradial + 2 * p1 * x + 2 * p2 * y
    jac[:, 1, 0] = 2 * xy * dradial + 2 * p1 * x + 2 * p2 * y
    jac[:, 1, 1] = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    return (xd, yd), jac


@dataclass(frozen=True)
class CameraSet:
    """Two or more calibrated cameras in one world frame (the calibration file, version 2).

    Attributes
    ----------
    cameras : tuple of CameraModel
        In the order the images are given.
    notes : dict
        What the calibration says of itself (JSON values): e.g. ``world`` (``"clamp"``: the
        world frame is docs/conventions.md's; ``"first camera"``: the first camera's, the
        calibration having no world pose), ``rms_world``, ``n_views``, ``pairs``.
    covariance : ndarray, shape (n, n), or None
        Covariance of `calibration_vector` (order `calibration_names`; units [px], [-],
        [rad], [m] and their products); None when unknown (a hand-written calibration).
        Checked to be symmetric and positive semi-definite.
    """

    cameras: tuple[CameraModel, ...]
    notes: dict = field(default_factory=dict)
    covariance: np.ndarray | None = None

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        if len(cams) < 2:
            raise ValueError(f"cameras: expected two or more cameras, got {len(cams)}")
        if not all(isinstance(c, CameraModel) for c in cams):
            raise ValueError("cameras: expected CameraModel entries")
        names = [c.name for c in cams]
        if len(set(names)) != len(names):
            raise ValueError(f"cameras: expected distinct camera names, got {names}")
        object.__setattr__(self, "cameras", cams)
        # the cameras' intrinsics stacked once, for `project`: distortion (n_cameras, 8),
        # K's entries (n_cameras, 1) in the order K00, K01, K02, K11, K12
        object.__setattr__(self, "_dist8", np.array([np.pad(c.dist, (0, 8 - len(c.dist)))
                                                     for c in cams]))
        object.__setattr__(self, "_k", np.array([[c.K[0, 0], c.K[0, 1], c.K[0, 2], c.K[1, 1],
                                                   c.K[1, 2]] for c in cams]).T[:, :, None])
        if self.covariance is not None:
            object.__setattr__(self, "covariance", _checked_covariance(
                self.covariance, self.calibration_names()))

    def calibration_names(self) -> tuple[str, ...]:
        """Names of the calibration parameters, in `calibration_vector`'s order.

        Per camera in order: ``{name}.fx, .fy, .cx, .cy`` [px], its distortion coefficients
        ``.k1, .k2, .p1, .p2[, .k3[, .k4, .k5, .k6]]`` (as many as it has), ``.rx, .ry, .rz``
        (the Rodrigues vector of its world2cam R, ``cv2.Rodrigues``) [rad] and
        ``.tx, .ty, .tz`` (its world2cam t) [m]. The skew ``K[0, 1]`` is not a parameter: it
        stays as the camera has it (0 for OpenCV's calibrations).
        """
        out = []
        for c in self.cameras:
            out += [f"{c.name}.{p}" for p in ("fx", "fy", "cx", "cy",
                                              *DIST_NAMES[: c.dist.size],
                                              "rx", "ry", "rz", "tx", "ty", "tz")]
        return tuple(out)

    def calibration_vector(self) -> np.ndarray:
        """The calibration parameters, shape (n,), in `calibration_names`' order."""
        out = []
        for c in self.cameras:
            out += [c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], *c.dist,
                    *cv2.Rodrigues(c.R)[0].ravel(), *c.t]
        return np.array(out, dtype=float)

    def with_calibration_vector(self, x: npt.ArrayLike) -> CameraSet:
        """A new set with the calibration parameters `x` (same names, notes, covariance).

        Parameters
        ----------
        x : array_like, shape (n,)
            In `calibration_names`' order; ``with_calibration_vector(calibration_vector())``
            gives the same cameras to rounding (R through ``cv2.Rodrigues`` twice).
        """
        names = self.calibration_names()
        x = np.asarray(x, dtype=float)
        if x.shape != (len(names),) or not np.isfinite(x).all():
            raise ValueError(f"calibration vector: expected {len(names)} finite numbers "
                             f"(calibration_names()), got shape {x.shape}")
        cams, i = [], 0
        for c in self.cameras:
            n_dist = c.dist.size
            fx, fy, cx, cy = x[i : i + 4]
            K = np.array([[fx, c.K[0, 1], cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
            dist = x[i + 4 : i + 4 + n_dist]
            rvec, t = x[i + 4 + n_dist : i + 7 + n_dist], x[i + 7 + n_dist : i + 10 + n_dist]
            cams.append(replace(c, K=K, dist=dist, R=cv2.Rodrigues(rvec)[0], t=t))
            i += 10 + n_dist
        return CameraSet(tuple(cams), dict(self.notes), self.covariance)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self):
        return iter(self.cameras)

    def __getitem__(self, i: int) -> CameraModel:
        return self.cameras[i]

    @property
    def names(self) -> list[str]:
        """The cameras' names, in order."""
        return [c.name for c in self.cameras]

    def project(self, points: npt.ArrayLike, depth: bool = False):
        """Pixels of world points in every camera, shape (n_cameras, n, 2).

        The same numbers as each camera's `CameraModel.project` for points in front of it,
        in one pass over the cameras.

        Parameters
        ----------
        points : array_like, shape (n, 3)
            World points [m].
        depth : bool
            Also return each point's depth in each camera's frame (its z), shape
            (n_cameras, n) [m]: positive in front of the camera.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        pc = np.stack([cam.to_camera(pts) for cam in self.cameras])  # (n_cameras, n, 3)
        z = pc[..., 2]
        xd, yd = distort(pc[..., 0] / z, pc[..., 1] / z, self._dist8)
        k00, k01, k02, k11, k12 = self._k
        col = k00 * xd + k01 * yd + k02 if np.any(k01) else k00 * xd + k02
        pixels = np.stack([col, k11 * yd + k12], -1)
        return (pixels, z) if depth else pixels

    def to_dict(self) -> dict:
        """JSON-friendly version-2 calibration; the inverse of `calibration_from_dict`.

        The covariance, if any, under ``"covariance"``: ``{"names": calibration_names(),
        "matrix": the (n, n) matrix as n rows}``.
        """
        out = {"format": FORMAT, "version": VERSION,
               "cameras": [c.to_dict() for c in self.cameras], **self.notes}
        if self.covariance is not None:
            out["covariance"] = {"names": list(self.calibration_names()),
                                 "matrix": self.covariance.tolist()}
        return out

    def stereo_pair(self, i: int = 0, j: int = 1) -> StereoCalibration:
        """Cameras i and j as a `StereoCalibration` (the epipolar pipeline's input).

        Raises
        ------
        ValueError
            The two cameras have different image sizes or distortion models that the
            two-camera calibration cannot hold (it keeps 5 coefficients and one image size).
        """
        a, b = self.cameras[i], self.cameras[j]
        if a.image_size != b.image_size:
            raise ValueError(f"cameras {a.name!r} and {b.name!r}: the epipolar method expects "
                             f"one image size, got {a.image_size} and {b.image_size}")
        for c in (a, b):
            if c.dist.size == 8 and np.any(c.dist[5:]):
                raise ValueError(f"camera {c.name!r}: the epipolar method takes 5 distortion "
                                 f"coefficients, got the rational model (8)")
        R = b.R @ a.R.T
        return StereoCalibration(image_size=a.image_size, K_left=a.K, dist_left=_five(a.dist),
                                 K_right=b.K, dist_right=_five(b.dist), R=R, T=b.t - R @ a.t,
                                 world2left_R=a.R, world2left_t=a.t,
                                 rms_left=a.rms, rms_right=b.rms)


def _checked_covariance(value, names: tuple[str, ...]) -> np.ndarray:
    """The covariance as a read-only (n, n) array; ValueError says what is wrong with it."""
    n = len(names)
    try:
        C = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"covariance: expected an ({n}, {n}) matrix of numbers, got "
                         f"{type(value).__name__}") from None
    if C.shape != (n, n) or not np.isfinite(C).all():
        raise ValueError(f"covariance: expected finite numbers of shape ({n}, {n}) (one row "
                         f"per calibration parameter, {names[0]} ... {names[-1]}), got shape "
                         f"{C.shape}")
    d = np.diag(C)
    if np.any(d < 0):
        k = int(np.argmin(d))
        raise ValueError(f"covariance: expected variances >= 0 on the diagonal, got {d[k]:.3g} "
                         f"for {names[k]}")
    scale = np.sqrt(np.outer(d, d))
    scale[scale == 0] = 1.0
    asym = np.abs(C - C.T) / scale
    if asym.max() > 1e-9:
        i, j = np.unravel_index(np.argmax(asym), asym.shape)
        raise ValueError(f"covariance: expected a symmetric matrix, got entries ({names[i]}, "
                         f"{names[j]}) and ({names[j]}, {names[i]}) differing by "
                         f"{asym[i, j]:.3g} of their scale")
    C = 0.5 * (C + C.T)
    lowest = np.linalg.eigvalsh(C / scale).min()  # of the correlation matrix: scale-free
    if lowest < -1e-8:
        raise ValueError(f"covariance: expected a positive semi-definite matrix, got a "
                         f"correlation matrix with eigenvalue {lowest:.3g}")
    C.setflags(write=False)
    return C


def _five(dist: np.ndarray) -> np.ndarray:
    out = np.zeros(5)
    out[: min(5, dist.size)] = dist[:5]
    return out


def cameras_from_stereo(calib: StereoCalibration) -> CameraSet:
    """A two-camera `StereoCalibration` as a `CameraSet` ("left", "right")."""
    R_r, t_r = calib.world2right
    return CameraSet((
        CameraModel("left", calib.image_size, calib.K_left, calib.dist_left, calib.world2left_R,
                    calib.world2left_t, calib.rms_left),
        CameraModel("right", calib.image_size, calib.K_right, calib.dist_right, R_r, t_r,
                    calib.rms_right),
    ))
