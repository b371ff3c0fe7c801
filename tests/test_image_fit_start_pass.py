"""The image fit's start pass (`_image_fit._start_pass`): robust, or plain where that fails.

Known answers on a stand-in problem whose passes return set optima: the robust pass is kept
where it leaves the bulk of the samples within the loss's scale (plain squares not run: a
textured backdrop's ridges pull them off); where it leaves them beyond, plain squares run
from the same start and the fit's own robust objective picks the better of the two.
"""

from types import SimpleNamespace

import numpy as np

from rodload.vision._image_fit import LOSS_SIGMAS, _start_pass


class _Stand:
    """Two optima, robust and plain, with each one's sample residuals [px] (one view)."""

    def __init__(self, robust_res, plain_res, sigma=0.05):
        self.sigma = np.array([sigma])
        self.res = {1.0: np.asarray(robust_res, float), 2.0: np.asarray(plain_res, float)}
        self.calls = []

    def fit(self, x, hold_clamp, method, robust=True):
        self.calls.append(robust)
        return SimpleNamespace(x=np.array([1.0 if robust else 2.0]), status=2)

    def beyond_bound(self, x):
        return False

    def robust_rows(self):
        return np.ones(len(self.res[1.0]), dtype=bool)

    def evaluate(self, x, jacobian=True):
        r = self.res[float(x[0])]
        return r / self.sigma[0], None, None, [{"r_n": r}]


def test_a_robust_pass_within_the_loss_scale_is_kept_and_plain_squares_not_run():
    rng = np.random.default_rng(1)
    within = np.concatenate([rng.normal(0, 0.05, 400), np.full(30, 30.0)])  # ridges 30 px
    pb = _Stand(within, np.zeros(430))
    assert _start_pass(pb, np.zeros(1)).x[0] == 1.0 and pb.calls == [True]


def test_a_robust_pass_that_leaves_the_rod_gives_way_to_plain_squares_that_fit():
    rng = np.random.default_rng(2)
    off = rng.normal(0, 3.0, 430)  # 3 px median misfit at 0.05 px of noise
    pb = _Stand(off, rng.normal(0, 0.05, 430))
    assert 1.4826 * np.median(np.abs(off)) > LOSS_SIGMAS * 0.05
    assert _start_pass(pb, np.zeros(1)).x[0] == 2.0 and pb.calls == [True, False]


def test_plain_squares_that_fit_worse_under_the_loss_are_not_taken():
    rng = np.random.default_rng(3)
    pb = _Stand(rng.normal(0, 3.0, 430), rng.normal(0, 6.0, 430))
    assert _start_pass(pb, np.zeros(1)).x[0] == 1.0 and pb.calls == [True, False]
