"""Shared numerics: robust SD, the normalised median test, mutual nearest neighbours, Gauss-Legendre,
the Gaussian filter."""

import numpy as np
import pytest

from pipeline.numerics import (
    bounding_box,
    coarse_gaussian_filter,
    gauss_legendre,
    gaussian_filter,
    gaussian_reach,
    mutual_nearest,
    normalised_median_residuals,
    robust_sd,
)


def test_robust_sd_is_the_sd_of_a_normal_sample_and_ignores_a_few_outliers():
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 2.0, 20000)
    x[:200] = 1e6  # 1 % wild values
    # SE of a MAD-based SD at n = 2e4 is ~1.1 % (1.65 / sqrt(n) relative); the
    # outliers shift the median by ~1 %: 4 % covers both
    assert robust_sd(x) == pytest.approx(2.0, rel=0.04)
    cols = np.column_stack([x, 3 * x])
    assert robust_sd(cols, axis=0) == pytest.approx([robust_sd(x), 3 * robust_sd(x)])


def test_the_median_test_flags_an_isolated_wrong_vector_and_not_a_smooth_gradient():
    yy, xx = np.mgrid[:7, :9]
    field = np.stack([0.5 * xx, -0.2 * yy], axis=-1).astype(float)  # a linear field: no outliers
    r, um = normalised_median_residuals(field, eps=0.1)
    interior = r[1:-1, 1:-1]
    assert np.all(interior < 2.0)  # residual of a linear field from its 8-neighbour median is 0
    field[3, 4] = [10.0, 10.0]
    r, um = normalised_median_residuals(field, eps=0.1)
    assert np.all(r[3, 4] > 10) and np.argmax(r[..., 0]) == np.ravel_multi_index((3, 4), r.shape[:2])
    assert um[3, 4] == pytest.approx([0.5 * 4, -0.2 * 3])  # replacement value: the neighbours' median


def test_the_median_test_ignores_missing_neighbours():
    field = np.zeros((3, 3, 2))
    field[0, :] = np.nan
    r, um = normalised_median_residuals(field, eps=0.1)
    assert np.isnan(r[0]).all() and np.all(r[1:] == 0)


@pytest.mark.parametrize("shape", [(5, 7), (1, 40), (64, 48), (33, 200)])
@pytest.mark.parametrize("sigma", [0.4, 1.0, 3.5, 15.0, 40.0])
def test_gaussian_filter_is_scipys_reflect_mode_filter(shape, sigma):
    from scipy import ndimage

    image = np.random.default_rng(3).normal(10.0, 3.0, shape)
    # Same kernel taps and border, another summation order: rounding only. 1e-13 absolute on values of
    # ~10 is ~1000 ulps, far below any difference of kernel or border (>= 1e-4 here, images smaller
    # than the kernel included: those reflect several times).
    assert np.abs(gaussian_filter(image, sigma) - ndimage.gaussian_filter(image, sigma)).max() < 1e-13
    assert gaussian_filter(image.astype(np.float32), sigma).dtype == np.float64
    assert np.array_equal(gaussian_filter(image, 0.0), image)


@pytest.mark.parametrize("shape", [(121, 200), (120, 198), (150, 301)])
@pytest.mark.parametrize(("sigma", "factor"), [(15.0, 3), (10.0, 2), (20.0, 4)])
def test_coarse_gaussian_filter_is_the_full_resolution_filter_on_a_cell_shaped_step(shape, sigma, factor):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    step = ((yy - shape[0] / 2) ** 2 / 0.3**2 + (xx - shape[1] / 3) ** 2 < (shape[0] / 2) ** 2).astype(float)
    step[:5] = step[:, -7:] = 1.0  # bright at two borders too
    coarse = coarse_gaussian_filter(step, sigma, factor)
    assert coarse.shape == shape and coarse.dtype == np.float64
    # The bilinear upsampling of a smoothed unit step errs by at most factor^2 / 8 times its largest
    # curvature, 0.24 / sigma^2: 0.0012 at sigma = 5 blocks; the binning's approximation of the
    # Gaussian is of the same order: twice that. Within the filter's reach of a border that does not
    # end on a whole block the border is reflected elsewhere (docstring): not compared.
    reach = gaussian_reach(sigma)
    ny = shape[0] if shape[0] % factor == 0 else shape[0] - reach
    nx = shape[1] if shape[1] % factor == 0 else shape[1] - reach
    assert np.abs(coarse - gaussian_filter(step, sigma))[:ny, :nx].max() < 0.0025
    assert np.array_equal(coarse_gaussian_filter(step, sigma, 1), gaussian_filter(step, sigma))


def test_coarse_gaussian_filter_refuses_a_smoothing_narrower_than_its_blocks():
    with pytest.raises(ValueError, match="below the binning"):
        coarse_gaussian_filter(np.zeros((30, 30)), 2.0, 3)


@pytest.mark.parametrize("margin", [0, 1, 3, 50])
def test_bounding_box_is_the_crop_of_every_true_pixel_grown_by_the_margin_inside_the_image(margin):
    rng = np.random.default_rng(margin)
    mask = np.zeros((40, 30), bool)
    mask[rng.integers(0, 40, 12), rng.integers(0, 30, 12)] = True
    box = bounding_box(mask, margin)
    # the crop keeps every True pixel
    assert mask[box].sum() == mask.sum()
    # and reaches exactly `margin` beyond the outermost ones, unless the image ends first
    yy, xx = np.nonzero(mask)
    assert (box[0].start, box[0].stop) == (max(yy.min() - margin, 0), min(yy.max() + 1 + margin, 40))
    assert (box[1].start, box[1].stop) == (max(xx.min() - margin, 0), min(xx.max() + 1 + margin, 30))


def test_bounding_box_of_an_empty_mask_is_none():
    assert bounding_box(np.zeros((4, 4), bool), 2) is None


def test_mutual_nearest_pairs_only_points_that_choose_each_other():
    src = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]])
    dst = np.array([[0.1, 0.0], [0.45, 0.0], [20.0, 0.0]])
    i, j = mutual_nearest(src, dst, radius=1.0)
    # src 0 <-> dst 0; src 1's nearest is dst 1 (0.55), but dst 1's nearest is src 0: unmatched
    assert i.tolist() == [0] and j.tolist() == [0]
    assert [a.size for a in mutual_nearest(src, np.empty((0, 2)), 1.0)] == [0, 0]


def test_mutual_nearest_matches_a_shifted_copy_exactly():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 100, (300, 2))
    perm = rng.permutation(300)
    i, j = mutual_nearest(pts, pts[perm] + 0.05, radius=1.0)
    assert len(i) >= 295 and np.all(perm[j] == i)


@pytest.mark.parametrize("n", [1, 4, 12])
def test_gauss_legendre_integrates_polynomials_of_degree_2n_minus_1_exactly(n):
    x, w = gauss_legendre(n, -0.5, 2.0)
    deg = 2 * n - 1
    exact = (2.0 ** (deg + 1) - (-0.5) ** (deg + 1)) / (deg + 1)
    assert np.sum(w * x**deg) == pytest.approx(exact, rel=1e-13)
    assert np.sum(w) == pytest.approx(2.5, rel=1e-14)
