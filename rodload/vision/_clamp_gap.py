"""Where a view does not show the rod next to its clamp: the clamp on the rod's continuation.

A view may show no rod over the first millimetres from the clamp: the clamp's mount hides
them (a block of about the backdrop's brightness, which the centreline finds no blob in), or
a thin rod of low contrast is not detected there. The clamp given then projects some pixels
from the nearest centreline sample, as it would if the calibration put it wrong. The two
differ in where it lies: a clamp the rod runs back to lies on the line the rod's first seen
samples run along, behind them; a clamp put wrong lies anywhere. `clamp_gap` measures the
clamp's offset across that line, which is what tells a calibration mismatch, and which
nodes of a curve starting at the clamp lie in the gap (the view shows nothing there: the
other views and the clamp fix them, as where the clamp's block hides the rod).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GAP_FIT_PX = 20.0  # [px] of the rod's first seen samples whose line the clamp is tested on
GAP_MAX_PX = 100.0  # [px] a gap longer than this is no rod hidden at its clamp (the
#   mismatch's CLAMP_NOWHERE_PX: beyond it the rod is nowhere near the clamp)


@dataclass(frozen=True)
class ClampGap:
    """The clamp's place against the rod in one view (pixels, x right, y down).

    Attributes
    ----------
    offset : float
        Distance [px] from the clamp's projection to the nearest centreline sample.
    across : float
        Distance [px] of the clamp from the line of the rod's first seen samples, where it
        lies behind them along that line within GAP_MAX_PX; else `offset`.
    start : ndarray, shape (2,)
        The first seen sample (nearest the clamp) [px].
    direction : ndarray, shape (2,)
        Unit direction of the rod's first seen samples, away from the clamp.
    behind : bool
        Whether the clamp lies behind the first seen samples on their line (a gap).
    """

    offset: float
    across: float
    start: np.ndarray
    direction: np.ndarray
    behind: bool

    def in_gap(self, u: np.ndarray, cover: float) -> np.ndarray:
        """Which of a curve's nodes (projections `u`, (n, 2) [px], from the clamp on) lie in it.

        The first run of nodes behind the first seen sample by more than `cover` [px]; all
        False when there is no gap.
        """
        out = np.zeros(len(u), dtype=bool)
        if not self.behind:
            return out
        with np.errstate(invalid="ignore"):
            back = (u - self.start) @ self.direction < -cover
        n = int(np.argmin(back)) if not back.all() else len(back)
        out[:n] = True
        return out


def clamp_gap(points: np.ndarray, q: np.ndarray) -> ClampGap | None:
    """The clamp's projection `q` (2,) [px] against a view's centreline samples (n, 2).

    The samples within GAP_FIT_PX of the one nearest the clamp give a line (their principal
    direction); the clamp lies behind them when its distance along that line, away from the
    samples, is positive and at most GAP_MAX_PX. None without samples or a finite `q`.
    """
    points = np.asarray(points, float)
    if not len(points) or not np.all(np.isfinite(q)):
        return None
    d = np.linalg.norm(points - q, axis=1)
    k = int(np.argmin(d))
    start = points[k]
    near = points[np.linalg.norm(points - start, axis=1) <= GAP_FIT_PX]
    if len(near) < 3:
        return ClampGap(float(d[k]), float(d[k]), start, np.zeros(2), False)
    centred = near - near.mean(axis=0)
    direction = np.linalg.svd(centred, full_matrices=False)[2][0]
    if (near.mean(axis=0) - start) @ direction < 0:
        direction = -direction
    rel = q - start
    along = -float(rel @ direction)  # how far behind the first seen sample
    across = float(abs(rel[0] * direction[1] - rel[1] * direction[0]))
    behind = 0.0 < along <= GAP_MAX_PX
    return ClampGap(float(d[k]), across if behind else float(d[k]), start, direction, behind)
