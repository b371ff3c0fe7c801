import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, gaussian_filter1d

from rodload.vision import (
    find_crossings,
    match_rows,
    rod_polarity_and_threshold,
    subpixel_peak,
    symmetric_centres,
    zncc_scores,
)


def _profile(centre, radius, n=64, blur=1.0, amp=150.0, bg=30.0, ss=16):
    """Row profile of a shaded tube (light along the view): bg + amp sqrt(1 - (x/r)^2)."""
    x = (np.arange(n * ss) + 0.5) / ss - 0.5
    v = bg + amp * np.sqrt(np.clip(1 - ((x - centre) / radius) ** 2, 0, None))
    return gaussian_filter1d(v, blur * ss).reshape(n, ss).mean(axis=1)


def _shift_errors(noise, radius, method, rng, n=300):
    """Errors of the ZNCC shift and of upsampled registration (Guizar-Sicairos, ref. [22])."""
    from skimage.registration import phase_cross_correlation

    ours, reference = [], []
    for _ in range(n):
        c = 32 + rng.uniform(-0.5, 0.5)
        shift = rng.uniform(-2, 2)
        a = _profile(c, radius) + rng.normal(0, noise, 64)
        b = _profile(c + shift, radius * 1.03) + rng.normal(0, noise, 64)
        h, m = int(radius * 1.5) + 3, 4
        x = round(c)
        offset, _ = subpixel_peak(
            zncc_scores(a[None, x - h : x + h + 1], b[None, x - h - m : x + h + m + 1]), method
        )
        ours.append(offset[0] - shift)
        aa, bb = a[x - h - m : x + h + m + 1], b[x - h - m : x + h + m + 1]
        registered, _, _ = phase_cross_correlation(
            bb - bb.mean(), aa - aa.mean(), upsample_factor=100, normalization=None
        )
        reference.append(registered[0] - shift)
    return np.sqrt(np.mean(np.square(ours))), np.sqrt(np.mean(np.square(reference)))


@pytest.mark.parametrize("method", ["parabola", "gaussian"])
@pytest.mark.parametrize("radius", [3.0, 6.0])
def test_subpixel_shift_noise_free(method, radius):
    rms, _ = _shift_errors(0.0, radius, method, np.random.default_rng(3), n=100)
    assert rms < 0.01


@pytest.mark.parametrize("radius", [3.0, 6.0])
def test_parabola_as_accurate_as_upsampled_registration(radius):
    # sensor noise of 2 grey levels on a 150-level profile (seeded)
    rms, rms_reference = _shift_errors(2.0, radius, "parabola", np.random.default_rng(4))
    assert rms < 0.05
    assert rms < 1.15 * rms_reference


def test_zncc_is_the_correlation_coefficient():
    rng = np.random.default_rng(5)
    template = rng.normal(size=(4, 9))
    search = rng.normal(size=(4, 15))
    scores = zncc_scores(template, search)
    assert scores.shape == (4, 7)
    for i in range(4):
        for j in range(7):
            expected = np.corrcoef(template[i], search[i, j : j + 9])[0, 1]
            assert scores[i, j] == pytest.approx(expected, abs=1e-12)
    # gain and offset do not change the score: alpha in paper Eq. (3)
    np.testing.assert_allclose(zncc_scores(3 * template + 7, search), scores, atol=1e-12)


def test_peak_at_the_border_is_nan():
    scores = np.array([[0.9, 0.5, 0.1], [0.1, 0.5, 0.4]])
    offset, peak = subpixel_peak(scores)
    assert np.isnan(offset[0])
    assert -0.5 < offset[1] < 0.5
    np.testing.assert_allclose(peak, [0.9, 0.5])


def _tube_image(curve_x, height=200, width=200, radius=4.0, amp=150.0, bg=30.0):
    """Image of a thick curve x = curve_x(y), shaded like a tube, blurred."""
    from scipy.spatial import cKDTree

    yy, xx = np.mgrid[0:height, 0:width].astype(float)
    pixels = np.column_stack([xx.ravel(), yy.ravel()])
    image = np.full((height, width), bg)
    for fx in curve_x:
        ys = np.linspace(0, height - 1, 50 * height)
        dist = cKDTree(np.column_stack([fx(ys), ys])).query(pixels)[0].reshape(height, width)
        image = np.maximum(image, bg + amp * np.sqrt(np.clip(1 - (dist / radius) ** 2, 0, None)))
    return gaussian_filter(image, 0.8)


def test_crossings_of_two_stretches_in_one_row():
    # two stretches of a C: x = 60 + 0.2 y and x = 140 - 0.1 y, both met by every row
    image = _tube_image([lambda y: 60 + 0.2 * y, lambda y: 140 - 0.1 * y])
    background, sign, threshold, _ = rod_polarity_and_threshold(image)
    assert sign == 1.0
    crossings, n_wide = find_crossings(image, background, sign, threshold)
    assert n_wide == 0
    inner = (crossings.row > 10) & (crossings.row < 190)
    tracks = np.unique(crossings.track[inner])
    assert len(tracks) == 2
    for label, fx in zip(tracks, [lambda y: 60 + 0.2 * y, lambda y: 140 - 0.1 * y], strict=True):
        on = inner & (crossings.track == label)
        assert np.count_nonzero(on) > 170
        np.testing.assert_allclose(crossings.x[on], fx(crossings.row[on]), atol=0.15)


def test_dark_rod_on_bright_background():
    image = 255.0 - _tube_image([lambda y: 80 + 0.3 * y])
    background, sign, threshold, _ = rod_polarity_and_threshold(image)
    assert sign == -1.0
    crossings, _ = find_crossings(image, background, sign, threshold)
    inner = (crossings.row > 10) & (crossings.row < 190)
    np.testing.assert_allclose(crossings.x[inner], 80 + 0.3 * crossings.row[inner], atol=0.15)


def test_wide_runs_are_dropped_and_split_the_tracks():
    # a stretch nearly along the rows (slope 10 px per row) between two steep ones: a Z
    def z_shape(y):
        return np.interp(y, [0, 90, 110, 199], [40, 45, 245, 250])

    image = _tube_image([z_shape], width=300)
    background, sign, threshold, _ = rod_polarity_and_threshold(image)
    crossings, n_wide = find_crossings(image, background, sign, threshold, max_width=20)
    assert 10 < n_wide < 30
    assert len(np.unique(crossings.track)) == 2
    assert np.all(crossings.width <= 20)


def test_match_rows_recovers_a_known_disparity():
    rng = np.random.default_rng(6)
    rows = np.arange(40)
    disparity = rng.uniform(20, 30, size=40)
    x_left = rng.uniform(40, 60, size=40)
    left = np.stack([_profile(x, 4.0, n=128) for x in x_left]) + rng.normal(0, 1.0, (40, 128))
    right = np.stack([_profile(x - d, 4.1, n=128) for x, d in zip(x_left, disparity,
                                                                  strict=True)])
    found, score = match_rows(left, right, rows, x_left, x_left - disparity + 0.4,
                              half_width=9)
    assert np.all(score > 0.95)
    np.testing.assert_allclose(found, disparity, atol=0.06)


def test_bad_input_says_what_came():
    with pytest.raises(ValueError, match=r"expected method in \('parabola', 'gaussian'\)"):
        subpixel_peak(np.zeros((1, 3)), "cubic")
    with pytest.raises(ValueError, match=r"longer than the template by an even number, got 10"):
        zncc_scores(np.zeros((1, 5)), np.zeros((1, 10)))
    with pytest.raises(ValueError, match=r"shape \(height, width\), got \(4,\)"):
        find_crossings(np.zeros(4), 0.0, 1.0, 1.0)


def test_symmetric_centres_have_no_pixel_locking():
    # profiles at every sub-pixel phase: the mirror-ZNCC centre has no phase-dependent bias,
    # unlike the centroid above half the contrast
    rng = np.random.default_rng(8)
    centres = 40 + np.linspace(-0.5, 0.5, 41)
    image = np.stack([_profile(c, 2.5, n=80) for c in centres])
    found, score = symmetric_centres(image, np.arange(41), np.rint(centres), half_width=7)
    assert np.all(score > 0.95)
    assert np.max(np.abs(found - centres)) < 0.01
    background, sign, threshold, _ = rod_polarity_and_threshold(image)
    crossings, _ = find_crossings(image, background, sign, threshold)
    assert np.max(np.abs(crossings.x - centres)) > 0.02  # the centroid's pixel locking
    # with sensor noise (1 grey level), still unbiased and precise
    noisy = image + rng.normal(0, 1.0, image.shape)
    found, _ = symmetric_centres(noisy, np.arange(41), np.rint(centres), half_width=7)
    assert abs(np.mean(found - centres)) < 0.01
    assert np.std(found - centres) < 0.03
