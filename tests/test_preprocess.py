"""Hot-pixel map and repair: found from the images alone, repaired before any stage."""

import numpy as np
import pytest
from scipy import ndimage as ndi

from pipeline.stages import preprocess
from pipeline.beads import render_spots
from pipeline.config import PreprocessSettings
from pipeline.io import SequenceData

SHAPE = (96, 128)


def _beads(rng, shift=(0.0, 0.0), n=200, sigma=1.0):
    xy = rng.uniform([4, 4], [SHAPE[1] - 4, SHAPE[0] - 4], (n, 2))
    return xy, lambda s=shift: render_spots(SHAPE, xy + np.asarray(s), 600.0, sigma, 30.0)


def _texture(rng, t, v_px=1.5):
    """Actin-like texture moving by v_px per frame inside a band, on a background."""
    yy, xx = np.mgrid[: SHAPE[0], : SHAPE[1]].astype(float)
    base = ndi.gaussian_filter(np.random.default_rng(7).random((SHAPE[0], SHAPE[1] + 64)), 1.5)
    base = (base - base.mean()) / base.std()
    tex = ndi.shift(base, (0, v_px * t), order=1)[:, 32 : 32 + SHAPE[1]]
    band = (np.abs(yy - SHAPE[0] / 2) < 20).astype(float)
    return 40.0 + band * (200.0 + 60.0 * tex)


def _camera(rng, photons, hot_idx=None, hot_val=None):
    img = rng.poisson(np.clip(photons, 0, None)).astype(np.float32) + 100.0
    if hot_idx is not None:
        img.reshape(-1)[hot_idx] += hot_val
    return img


def _scene(seed, n_hot=40, frames=6):
    rng = np.random.default_rng(seed)
    hot_idx = rng.choice(SHAPE[0] * SHAPE[1], n_hot, replace=False)
    # every hot pixel at least 15 noise SDs (noise ~6-16 ADU here)
    hot_val = rng.uniform(250.0, 3000.0, n_hot)
    _, bead_img = _beads(rng)
    beads = np.stack([_camera(rng, bead_img((0.1 * t, -0.1 * t)), hot_idx, hot_val) for t in range(frames)])
    rest = _camera(rng, bead_img((4.3, -2.7)), hot_idx, hot_val)  # the rest image drifted by pixels
    actin = np.stack([_camera(rng, _texture(rng, t), hot_idx, hot_val) for t in range(frames)])
    blank = _camera(rng, np.full(SHAPE, 40.0), hot_idx, hot_val)
    truth = np.zeros(SHAPE[0] * SHAPE[1], bool)
    truth[hot_idx] = True
    return SequenceData(actin, beads, rest, blank), truth.reshape(SHAPE)


def test_hot_pixels_found_in_both_channels_and_few_beads_mistaken():
    data, truth = _scene(1)
    hot = preprocess.hot_pixel_map({"actin": (data.actin, data.blank), "beads": (data.beads, data.rest)})
    # every hot pixel here is >= 15 noise SDs above its neighbours: all found
    assert (hot.mask & truth).sum() == truth.sum()
    # 200 sharp-ish beads (PSF SD 1 px): at most 2 of their peak pixels mistaken
    assert (hot.mask & ~truth).sum() <= 2
    assert set(hot.per_channel) == {"actin", "beads"}


def test_clean_images_have_no_hot_pixels():
    data, _ = _scene(2, n_hot=0)
    hot = preprocess.hot_pixel_map({"actin": (data.actin, data.blank), "beads": (data.beads, data.rest)})
    assert hot.count <= 2  # of 12 288 pixels, 200 beads and a moving texture


def test_adjacent_hot_pixels_found():
    data, truth = _scene(3, n_hot=0)
    idx = np.ravel_multi_index(([40, 40, 41], [60, 61, 60]), SHAPE)
    actin = data.actin.copy()
    actin.reshape(len(actin), -1)[:, idx] += 2000.0
    blank = data.blank.copy()
    blank.reshape(-1)[idx] += 2000.0
    hot = preprocess.hot_pixel_map({"actin": (actin, blank)})
    assert hot.mask.reshape(-1)[idx].all()


def test_repair_restores_the_surroundings_and_leaves_input_untouched():
    data, truth = _scene(4)
    before = data.actin.copy()
    fixed, hot = preprocess.repair_sequence(data, PreprocessSettings())
    np.testing.assert_array_equal(data.actin, before)  # inputs never modified
    # at the hot pixels the repaired blank is back at the background (40 + 100
    # offset, Poisson SD ~6): within 5 SDs of it
    assert np.all(np.abs(fixed.blank[truth] - 140.0) < 30.0)
    # and the rest of the image is untouched
    np.testing.assert_array_equal(fixed.blank[~hot.mask], data.blank[~hot.mask])
    assert fixed.actin.shape == data.actin.shape and fixed.rest.shape == data.rest.shape


def test_switched_off_returns_the_data_as_is():
    data, _ = _scene(5)
    same, hot = preprocess.repair_sequence(data, PreprocessSettings(hot_pixels=False))
    assert same is data and hot.count == 0


def test_without_blank_the_frames_alone_decide():
    data, truth = _scene(6)
    hot = preprocess.hot_pixel_map({"actin": (data.actin, None)})
    assert (hot.mask & truth).sum() == truth.sum()


def test_images_of_different_sizes_are_an_input_error():
    from pipeline.errors import InputError

    with pytest.raises(InputError, match="same size"):
        preprocess.hot_pixel_map({"actin": ([np.zeros((8, 8))], np.zeros((9, 8)))})


def test_a_sharp_bead_in_one_channel_is_not_a_hot_pixel():
    # an undersampled static bead (PSF SD 0.35 px) at the same place in the
    # frames and, by chance, in the rest image: sharp in the bead channel,
    # absent from the actin channel
    rng = np.random.default_rng(8)
    bead = render_spots(SHAPE, np.array([[60.0, 40.0]]), 3000.0, 0.35, 30.0)
    beads = np.stack([rng.poisson(bead).astype(float) + 100 for _ in range(5)])
    rest = rng.poisson(bead).astype(float) + 100
    actin = np.stack([rng.poisson(np.full(SHAPE, 50.0)).astype(float) + 100 for _ in range(5)])
    channels = {"actin": (actin, None), "beads": (beads, rest)}
    assert not preprocess.hot_pixel_map(channels).mask[40, 60]
    # with two cameras nothing confirms it: it is taken as hot
    assert preprocess.hot_pixel_map(channels, PreprocessSettings(same_camera=False)).mask[40, 60]


def _sparse_scene(seed, frames=6):
    rng = np.random.default_rng(seed)
    _, bead_img = _beads(rng, n=40)
    beads = np.stack([_camera(rng, bead_img((0.1 * t, -0.1 * t))) for t in range(frames)])
    rest = _camera(rng, bead_img((4.3, -2.7)))
    actin = np.stack([_camera(rng, _texture(rng, t)) for t in range(frames)])
    return SequenceData(actin, beads, rest, _camera(rng, np.full(SHAPE, 40.0)))


def test_column_and_row_offsets_are_found_and_removed():
    data = _sparse_scene(9)
    rng = np.random.default_rng(9)
    col = np.round(rng.normal(0.0, 3.0, SHAPE[1]))
    row = np.round(rng.normal(0.0, 2.0, SHAPE[0]))
    pattern = (row[:, None] + col[None, :]).astype(np.float32)
    striped = SequenceData(data.actin + pattern, data.beads + pattern, data.rest + pattern, data.blank + pattern)
    fixed, _ = preprocess.repair_sequence(striped)
    # what is left of the pattern (SD 3.7 ADU) in the blank and in an actin
    # frame: 42 % of it measured (each offset from 6 small bead frames and
    # one blank, pixel noise 6-16 ADU); below half
    for got, clean in ((fixed.blank, data.blank), (fixed.actin[2], data.actin[2])):
        assert np.std(got - clean) < 0.5 * np.std(pattern)


def test_static_beads_are_not_taken_for_stripes():
    # a crowded static bead field (0.016 beads/px^2) biases the per-column
    # estimate from the frames; the rest and blank images do not share that
    # bias, so nothing is subtracted
    data, _ = _scene(4, n_hot=0)
    fixed, _ = preprocess.repair_sequence(data)
    np.testing.assert_array_equal(fixed.blank, data.blank)


def _patterned_actin(seed, pattern_sd, frames=8, shape=(160, 200)):
    """Actin frames (moving texture in a band = the cell, a static speck of
    debris and a static glow outside it) and a blank, with a white per-pixel
    camera pattern."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    cell = np.abs(yy - shape[0] / 2) < 25
    speck = 800.0 * np.exp(-((xx - 30) ** 2 + (yy - 20) ** 2) / 4.0)
    speck += 150.0 * np.exp(-((xx - 150) ** 2 + (yy - 25) ** 2) / 50.0)  # glow, SD 5 px
    base = ndi.gaussian_filter(np.random.default_rng(seed + 1).standard_normal((shape[0], shape[1] + 64)), 1.5)
    base /= base.std()
    pattern = rng.normal(0.0, pattern_sd, shape) if pattern_sd else np.zeros(shape)
    light = 100.0 * (1.0 + 0.3 * xx / shape[1])  # uneven illumination: smooth, common to all images
    actin = []
    for t in range(frames):
        tex = ndi.shift(base, (0, 1.5 * t), order=1)[:, 32 : 32 + shape[1]]
        actin.append(rng.poisson(light + speck + cell * (200.0 + 60.0 * tex)) + 100.0 + pattern)
    blank = rng.poisson(light).astype(float) + 100.0 + pattern
    return np.stack(actin), blank, cell


@pytest.mark.parametrize("with_blank", [True, False])
def test_fixed_pattern_variance_is_the_pattern_s_and_zero_without_one(with_blank):
    for sd in (3.0, 0.0):
        actin, blank, cell = _patterned_actin(5, sd)
        var, se = preprocess.fixed_pattern_variance(actin, blank if with_blank else None, cell)
        # se from the scatter over the 8 (4) pairs: ~0.4 ADU^2 here (noise
        # ~11-13 ADU per pixel, 10^4 background pixels)
        assert se < 1.0
        # the speck of debris and the glow (static, absent from the blank)
        # would add ~100 ADU^2 to a plain mean over the frame pairs (measured)
        assert var == pytest.approx(sd**2, abs=max(4 * se, 0.05 * sd**2))


def test_stripes_found_from_the_actin_frames_when_the_bead_field_is_dense():
    # 0.1 beads/px^2 in bead frames that barely move: their per-column
    # estimate disagrees with the blank's (correlation 0.33), the actin
    # frames' agrees (0.94)
    data, _ = _scene(4, n_hot=0)
    rng = np.random.default_rng(3)
    _, dense = _beads(rng, n=1200)
    beads = np.stack([_camera(rng, dense((0.1 * t, 0.0))) for t in range(len(data.beads))])
    col = np.round(rng.normal(0.0, 3.0, SHAPE[1]))
    pattern = np.broadcast_to(col[None, :], SHAPE).astype(np.float32)
    clean = SequenceData(data.actin, beads, data.rest, data.blank)
    striped = SequenceData(data.actin + pattern, beads + pattern, data.rest + pattern, data.blank + pattern)
    assert preprocess._stripes([beads + pattern], [data.blank + pattern], PreprocessSettings()) is None
    fixed, _ = preprocess.repair_sequence(striped)
    # what is left of the pattern: below half of it (each offset from 6 actin
    # frames and one blank, pixel noise 6-16 ADU)
    for got, want in ((fixed.blank, clean.blank), (fixed.actin[2], clean.actin[2])):
        assert np.std(got - want) < 0.5 * np.std(pattern)


@pytest.mark.parametrize("width", [1, 2, 3, 8, 9])
def test_running_median_is_scipys_median_filter_value_for_value(width):
    from pipeline.stages.preprocess import running_median

    rng = np.random.default_rng(width)
    # camera-like integers (many ties) and one extreme value near a border
    image = rng.poisson(20.0, (37, 41)).astype(np.float32)
    image[1, 2] = 1e9
    for axis, size in ((1, (1, width)), (0, (width, 1))):
        want = ndi.median_filter(image, size=size, mode="reflect")
        np.testing.assert_array_equal(running_median(image, width, axis), want)
