"""Cell segmentation: mask, length, centre, axis and the clear errors."""

import numpy as np
import pytest
from scipy.special import erfc

from pipeline.config import MaskSettings
from pipeline.errors import AnalysisError
from pipeline.stages.mask import axial_coordinate, footprint, segment_cell, segment_stack

PIXEL_UM = 0.2


def capsule(shape, centre, angle_deg, length, width, psf=1.5):
    """Blurred capsule (rectangle with round ends) of true length ``length``
    (end to end) and width ``width`` (px): values in [0, 1]."""
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    a = np.radians(angle_deg)
    px, py = xx - centre[0], yy - centre[1]
    s = px * np.cos(a) + py * np.sin(a)
    t = -px * np.sin(a) + py * np.cos(a)
    h, r = (length - width) / 2, width / 2
    dist = np.hypot(s - np.clip(s, -h, h), t) - r
    return 0.5 * erfc(dist / (np.sqrt(2) * psf))


def actin_image(envelope, seed=0, photons=300.0, background=60.0, texture=0.3):
    """Poisson image of a textured cell on a flat background."""
    rng = np.random.default_rng(seed)
    tex = 1 + texture * rng.standard_normal(envelope.shape)
    return rng.poisson(background + photons * envelope * tex.clip(0)).astype(float)


@pytest.mark.parametrize("angle", [0.0, 27.0, 90.0, 133.0])
def test_length_centre_and_axis_of_an_elongated_cell_at_any_angle(angle):
    centre, length, width = (131.3, 97.6), 150.0, 30.0
    img = actin_image(capsule((200, 260), centre, angle, length, width))
    cell = segment_cell(img, pixel_size_um=PIXEL_UM)
    # L within 3% (the requirement); pixelisation and the smoothing of
    # a noisy edge move each end by ~1 px, i.e. ~1.3% of 150 px.
    assert cell.length_px == pytest.approx(length, rel=0.03)
    # Centre within 1.5 px: about one pixel of edge noise at each end.
    assert np.hypot(*(cell.centre_xy - centre)) < 1.5
    # Axis within 1 degree (modulo 180: the axis sign is a convention).
    diff = (cell.angle_deg - angle + 90.0) % 180.0 - 90.0
    assert abs(diff) < 1.0
    # Width (largest extent across the axis) within 15%: it is the maximum
    # over the rough, noisy edges, biased up by ~1-2 px on each side.
    assert cell.width_px == pytest.approx(width, rel=0.15)
    assert cell.mask[int(round(centre[1])), int(round(centre[0]))]


def test_length_is_the_extent_along_the_axis_not_the_ellipse_estimate():
    # A nearly rectangular cell: the ellipse-moment length 4 sqrt(var) is
    # biased (+15% for a rectangle); the extent is not.
    length, width = 200.0, 16.0
    img = actin_image(capsule((120, 260), (130.0, 60.0), 10.0, length, width, psf=1.0))
    cell = segment_cell(img, pixel_size_um=PIXEL_UM, settings=MaskSettings(smoothing_um=0.3))
    yy, xx = np.nonzero(cell.mask)
    s = np.column_stack([xx, yy]) @ cell.axis_xy
    moment_length = 4 * np.std(s)
    assert abs(moment_length / length - 1) > 0.05  # the bias the method avoids
    assert cell.length_px == pytest.approx(length, rel=0.02)  # 2%: ~2 px of 200


def test_centre_is_the_midpoint_of_the_ends_and_x_spans_minus_one_to_one():
    # A tear drop (a wide disc joined to a thin tail) has its centroid near
    # the wide end; the paper's centre is the midpoint of the two ends.
    shape = (160, 300)
    env = np.maximum(capsule(shape, (110.0, 80.0), 0.0, 180.0, 20.0), capsule(shape, (60.0, 80.0), 0.0, 80.0, 80.0))
    cell = segment_cell(actin_image(env), pixel_size_um=PIXEL_UM)
    ends = (20.0, 200.0)  # x of the ends: disc from 20, tail to 110 + 90
    assert cell.length_px == pytest.approx(ends[1] - ends[0], rel=0.03)
    assert cell.centre_xy[0] == pytest.approx(np.mean(ends), abs=2.0)  # 2 px: edge noise
    assert cell.centroid_xy[0] < cell.centre_xy[0] - 10  # centroid pulled to the disc
    x = axial_coordinate(cell.contour_xy, cell)
    assert x.min() == pytest.approx(-1.0, abs=1e-9)  # exact by construction
    assert x.max() == pytest.approx(1.0, abs=1e-9)


def test_axial_coordinate_of_given_points():
    img = actin_image(capsule((200, 260), (130.0, 100.0), 30.0, 150.0, 30.0))
    cell = segment_cell(img, pixel_size_um=PIXEL_UM)
    tip = cell.centre_xy + 0.5 * cell.length_px * cell.axis_xy
    quarter = cell.centre_xy - 0.25 * cell.length_px * cell.axis_xy
    side = cell.centre_xy + 10 * np.array([-cell.axis_xy[1], cell.axis_xy[0]])
    np.testing.assert_allclose(axial_coordinate([tip, quarter, side], cell), [1.0, -0.5, 0.0], atol=1e-12)


def test_blank_image_removes_an_uneven_background():
    shape = (200, 260)
    env = capsule(shape, (130.0, 100.0), 15.0, 150.0, 30.0)
    rng = np.random.default_rng(3)
    ramp = 40 + 400 * (np.arange(shape[1]) / shape[1]) ** 2 * np.ones((shape[0], 1))
    blank = rng.poisson(ramp).astype(float)
    img = rng.poisson(ramp + 250 * env).astype(float)
    with pytest.raises(AnalysisError):
        # Without the blank the bright right side is taken for a cell at the border.
        segment_cell(img, pixel_size_um=PIXEL_UM)
    cell = segment_cell(img, blank=blank, pixel_size_um=PIXEL_UM)
    assert cell.length_px == pytest.approx(150.0, rel=0.03)  # as above


def test_no_cell_is_a_clear_error():
    img = np.random.default_rng(1).poisson(60.0, (200, 260)).astype(float)
    with pytest.raises(AnalysisError, match="no cell"):
        segment_cell(img, pixel_size_um=PIXEL_UM)
    with pytest.raises(AnalysisError, match="no cell"):
        segment_cell(np.zeros((50, 50)), pixel_size_um=PIXEL_UM)


def test_two_separate_cells_of_similar_size_are_a_clear_error():
    shape = (200, 300)
    env = capsule(shape, (150.0, 50.0), 0.0, 150.0, 30.0) + capsule(shape, (150.0, 150.0), 0.0, 130.0, 30.0)
    with pytest.raises(AnalysisError, match="several cells"):
        segment_cell(actin_image(env), pixel_size_um=PIXEL_UM)


def test_a_small_bright_speck_besides_the_cell_is_ignored():
    shape = (200, 300)
    env = capsule(shape, (150.0, 70.0), 0.0, 150.0, 30.0) + capsule(shape, (150.0, 160.0), 0.0, 30.0, 20.0)
    cell = segment_cell(actin_image(env), pixel_size_um=PIXEL_UM)
    assert cell.length_px == pytest.approx(150.0, rel=0.03)


def test_two_touching_cells_are_a_clear_error():
    shape = (160, 360)
    # Two cells end to end on one track, their round tips touching: the
    # smoothing merges them into one component with a neck.
    env = np.maximum(capsule(shape, (105.0, 80.0), 0.0, 140.0, 40.0), capsule(shape, (247.0, 80.0), 0.0, 140.0, 40.0))
    with pytest.raises(AnalysisError, match="touching"):
        segment_cell(actin_image(env), pixel_size_um=PIXEL_UM)
    # The same image passes when the neck test is off.
    cell = segment_cell(actin_image(env), pixel_size_um=PIXEL_UM, settings=MaskSettings(min_neck_ratio=None))
    assert cell.length_px > 250


def test_a_cell_cut_by_the_image_border_is_a_clear_error():
    img = actin_image(capsule((200, 260), (40.0, 100.0), 0.0, 150.0, 30.0))
    with pytest.raises(AnalysisError, match="border"):
        segment_cell(img, pixel_size_um=PIXEL_UM)


def test_segment_stack_names_the_failing_frame():
    good = actin_image(capsule((200, 260), (130.0, 100.0), 0.0, 150.0, 30.0))
    empty = np.random.default_rng(2).poisson(60.0, good.shape).astype(float)
    cells = segment_stack(np.stack([good, good]), pixel_size_um=PIXEL_UM)
    assert len(cells) == 2 and cells[1].length_px == pytest.approx(150.0, rel=0.03)
    with pytest.raises(AnalysisError, match="actin frame 1"):
        segment_stack(np.stack([good, empty]), pixel_size_um=PIXEL_UM)


@pytest.mark.parametrize("method", ["otsu", "li", "triangle"])
def test_length_does_not_depend_on_the_threshold_method(method):
    img = actin_image(capsule((200, 260), (131.3, 97.6), 27.0, 150.0, 30.0))
    raw = MaskSettings(threshold=method, half_level=False, local_level=False)
    cut = segment_cell(img, pixel_size_um=PIXEL_UM, settings=raw)
    cell = segment_cell(img, pixel_size_um=PIXEL_UM, settings=MaskSettings(threshold=method))
    local = segment_cell(img, pixel_size_um=PIXEL_UM, settings=MaskSettings(threshold=method, half_level=False))
    # Re-cut at the half level between interior and surroundings (global,
    # then local, or local alone): within 1.5% for every method (measured
    # -0.7 to +0.5%), while the raw cut moves the blurred edge by +0.5%
    # (Otsu), +6.5% (Li), +16% (triangle).
    assert cell.length_px == pytest.approx(150.0, rel=0.015)
    assert local.length_px == pytest.approx(150.0, rel=0.015)
    if method != "otsu":
        assert abs(cut.length_px / 150.0 - 1) > 0.03


def test_a_dim_tapered_tail_is_inside_the_length():
    # A wide body (50 px) with a narrow (16 px) tail to the rear, and an
    # out-of-focus glow of the body (blur 20 px, 0.6 of the cell's own
    # brightness, hardly over the tail's tip): true extent 150 px from the
    # tail's tip to the front.
    from scipy import ndimage as ndi

    shape, centre = (200, 300), (150.0, 100.0)
    body = capsule(shape, (centre[0] + 25.0, centre[1]), 0.0, 100.0, 50.0)
    tail = capsule(shape, (centre[0] - 35.0, centre[1]), 0.0, 80.0, 16.0)
    env = np.maximum(body, tail) + 0.6 * ndi.gaussian_filter(body, 20.0)
    img = actin_image(env, seed=3)
    local = segment_cell(img, pixel_size_um=PIXEL_UM)
    one_level = segment_cell(img, pixel_size_um=PIXEL_UM, settings=MaskSettings(local_level=False))
    # one level for the whole cell (half of the glowing body's) cuts the tail
    # short: measured -4.0 % (seeds 3, 4); the local level reads it within
    # 1.5 % (measured 0.0 and -0.7 %)
    assert one_level.length_px < 0.97 * 150.0
    assert local.length_px == pytest.approx(150.0, rel=0.015)


# --- realistic scenes: distractors, irregular outlines, one axis per sequence ---


def _disc(shape, centre, radius, psf=1.5):
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    return 0.5 * erfc((np.hypot(xx - centre[0], yy - centre[1]) - radius) / (np.sqrt(2) * psf))


def test_the_cell_on_the_track_is_chosen_over_a_larger_round_neighbour():
    # a 150 x 30 px cell on a 30 px (6 um) track and a round neighbour off
    # it with a larger area (pi 50^2 = 7850 px^2 > 4300)
    shape = (240, 360)
    env = np.clip(capsule(shape, (180.0, 60.0), 5.0, 150.0, 30.0) + _disc(shape, (180.0, 170.0), 50.0), 0, 1)
    img = actin_image(env)
    with pytest.raises(AnalysisError, match="several cells"):
        segment_cell(img, pixel_size_um=PIXEL_UM)  # area alone: ambiguous
    cell = segment_cell(img, pixel_size_um=PIXEL_UM, track_width_um=30 * PIXEL_UM)
    assert cell.length_px == pytest.approx(150.0, rel=0.03)
    assert np.hypot(*(cell.centre_xy - (180.0, 60.0))) < 2.0
    # the neighbour is reported as a distractor (kept out of the far field)
    assert cell.distractors is not None and cell.distractors[170, 180] and not cell.distractors[60, 180]


@pytest.mark.parametrize("brightness", [3.0, 8.0])
def test_a_cell_dimmer_than_a_neighbour_off_the_track_is_still_the_cell(brightness):
    # Otsu's threshold on the whole frame then splits the bright neighbour from
    # the rest and the cell falls below it: the cell is looked for again below
    shape = (240, 360)
    cell_env = capsule(shape, (180.0, 60.0), 5.0, 150.0, 30.0)
    img = actin_image(np.clip(cell_env + brightness * _disc(shape, (180.0, 175.0), 40.0), 0, None))
    # without the second look: the neighbour, or a part of the cell
    first = segment_cell(img, pixel_size_um=PIXEL_UM, track_width_um=6.0, settings=MaskSettings(dim_cells=False))
    assert abs(first.length_px / 150.0 - 1) > 0.03 or np.hypot(*(first.centre_xy - (180.0, 60.0))) > 2.0
    cell = segment_cell(img, pixel_size_um=PIXEL_UM, track_width_um=6.0)
    # L within 3 %, centre within 2 px: as for a cell alone
    assert cell.length_px == pytest.approx(150.0, rel=0.03)
    assert np.hypot(*(cell.centre_xy - (180.0, 60.0))) < 2.0
    assert cell.distractors is not None and cell.distractors[175, 180]


def test_a_cell_half_above_the_threshold_is_taken_whole():
    # its front half as bright as a neighbour, its rear half a third of it:
    # the first threshold cuts the cell in two parts of different brightness
    shape = (240, 360)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    front = 1 + 2 * (xx > 180)
    env = capsule(shape, (180.0, 60.0), 0.0, 150.0, 30.0) * front + 3 * _disc(shape, (180.0, 175.0), 40.0)
    cell = segment_cell(actin_image(env), pixel_size_um=PIXEL_UM, track_width_um=6.0)
    assert cell.length_px == pytest.approx(150.0, rel=0.03)


def test_two_cells_on_parallel_tracks_stay_ambiguous():
    shape = (200, 300)
    env = capsule(shape, (150.0, 50.0), 0.0, 150.0, 30.0) + capsule(shape, (150.0, 150.0), 0.0, 130.0, 30.0)
    with pytest.raises(AnalysisError, match="several cells"):
        segment_cell(actin_image(env), pixel_size_um=PIXEL_UM, track_width_um=30 * PIXEL_UM)


def _wavy_cell(shape, centre, angle_deg, length, width, rng, fan=0.0):
    """A capsule whose sides carry random bumps (different in every frame)
    and, optionally, a lamellipodium on one side of the front (fan px wide)."""
    env = capsule(shape, centre, angle_deg, length, width)
    a = np.radians(angle_deg)
    e, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    for _ in range(6):
        s = rng.uniform(-0.4, 0.4) * length
        side = rng.choice([-1, 1])
        c = np.asarray(centre) + s * e + side * (width / 2) * n
        env = np.maximum(env, _disc(shape, c, rng.uniform(3, 7)))
    if fan:
        c = np.asarray(centre) + 0.38 * length * e + (width / 2) * n
        env = np.maximum(env, capsule(shape, tuple(c), angle_deg + 90, 2 * fan, 0.2 * length))
    return env


def test_one_track_axis_for_the_sequence_despite_irregular_outlines():
    rng = np.random.default_rng(3)
    shape, angle, width = (240, 320), 17.0, 30.0
    stack = np.stack(
        [actin_image(_wavy_cell(shape, (160.0, 120.0), angle, 200.0, width, rng, fan=12.0), seed=k) for k in range(6)]
    )
    per_frame = segment_stack(stack, pixel_size_um=PIXEL_UM)
    cells = segment_stack(stack, pixel_size_um=PIXEL_UM, track_width_um=width * PIXEL_UM)
    angles = np.array([c.angle_deg for c in cells])
    # one axis for all frames, within 0.6 degree of the track despite the
    # lamellipodium on one side of the front (0.42 measured) ...
    assert np.ptp(angles) == 0.0
    assert abs(angles[0] - angle) < 0.6
    # ... which tilts each frame's own principal axis by 1.4-1.6 degrees
    own = np.array([c.angle_deg for c in per_frame])
    assert np.min(np.abs(own - angle)) > 1.0
    # the centre lies on the track's centre line (lateral offset < 1 px)
    n = np.array([-np.sin(np.radians(angle)), np.cos(np.radians(angle))])
    assert all(abs((c.centre_xy - (160.0, 120.0)) @ n) < 1.0 for c in cells)


def test_a_given_track_angle_is_used_as_is():
    img = actin_image(capsule((200, 260), (130.0, 100.0), 30.0, 150.0, 30.0))
    cells = segment_stack(np.stack([img, img]), pixel_size_um=PIXEL_UM, track_width_um=6.0, track_angle_deg=31.5)
    assert all(c.angle_deg == pytest.approx(31.5) for c in cells)
    # L is the extent along that axis
    assert cells[0].length_px == pytest.approx(150.0, rel=0.03)


def test_footprint_covers_the_cell_and_its_neighbour_in_every_frame_to_within_a_binned_pixel():
    # a cell moving along the track and a round neighbour off it, 3 frames
    shape = (200, 300)
    frames = [
        actin_image(
            capsule(shape, (110.0 + 12 * k, 90.0), 5.0, 120.0, 24.0) + _disc(shape, (240.0, 150.0), 30.0), seed=k
        )
        for k in range(3)
    ]
    stack = np.stack(frames)
    union = np.zeros(shape, bool)
    for frame in stack:
        cell = segment_cell(frame, pixel_size_um=PIXEL_UM, track_width_um=6.0)
        union |= cell.mask | cell.distractors
    coarse = footprint(stack, pixel_size_um=PIXEL_UM, track_width_um=6.0)
    # the binned segmentation moves the outline by at most one binned pixel (2 px) ...
    from scipy import ndimage as ndi

    assert not (coarse & ~ndi.binary_dilation(union, iterations=2)).any()
    assert not (union & ~ndi.binary_dilation(coarse, iterations=2)).any()
    # ... and without binning it is the union itself
    assert np.array_equal(footprint(stack, pixel_size_um=PIXEL_UM, track_width_um=6.0, factor=1), union)


def test_an_oversampled_frame_is_segmented_at_the_working_resolution_as_the_frame_itself():
    # The same frame on a 4x finer grid (each pixel a 4 x 4 block, pixel size / 4): every length of the
    # segmentation is in um, so at full resolution its filters would span 4x more pixels of a 16x larger
    # frame (the 2048^2 scaling scene took ~60 s per frame). It is segmented binned back to the working
    # pixel (MaskSettings.working_pixel_um) -- here exactly the original frame -- and its mask unbinned.
    px = 0.15  # at most the working pixel: segmented as it is
    centre, length, width = (131.3, 97.6), 150.0, 30.0
    img = actin_image(capsule((200, 260), centre, 27.0, length, width))
    coarse = segment_cell(img, pixel_size_um=px, track_width_um=8.0)
    fine = segment_cell(np.kron(img, np.ones((4, 4))), pixel_size_um=px / 4, track_width_um=8.0)
    assert np.array_equal(fine.mask, np.kron(coarse.mask, np.ones((4, 4), bool)))
    # L and the centre in the fine grid's px: 4x the coarse ones, to within the contour's half-pixel
    # steps (the contour of a 4 x 4 block mask runs 1.5 fine px outside the coarse pixel centres).
    assert fine.length_px == pytest.approx(4 * coarse.length_px, abs=4.0)
    assert np.allclose(fine.centre_xy, 4 * coarse.centre_xy + 1.5, atol=2.0)


def test_the_working_binning_follows_the_pixel_size():
    from pipeline.stages.mask import working_binning

    assert working_binning(0.3) == working_binning(0.15) == 1  # the usual samplings: full resolution
    assert working_binning(0.05) == 3 and working_binning(0.0375) == 4
    assert working_binning(0.0375, MaskSettings(working_pixel_um=None)) == 1


def _random_masks(n=60, seed=4):
    """Blobs of every scale, from speckle to one smooth region, on frames of various shapes."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    for _ in range(n):
        shape = tuple(int(v) for v in rng.integers(3, 300, 2))
        field = ndimage.gaussian_filter(rng.normal(size=shape), rng.uniform(0.5, 25.0))
        yield field > np.quantile(field, rng.uniform(0.05, 0.95))


def test_the_fast_distance_and_hole_filling_are_scipys_exactly():
    from scipy import ndimage

    from pipeline.stages.mask import _distance, _fill_holes

    # exact equality: the segmentation thresholds these distances and masks, so any difference
    # could move an edge pixel
    for mask in _random_masks():
        for m in (mask, ~mask):
            assert np.array_equal(_distance(m), ndimage.distance_transform_edt(m))
            assert np.array_equal(_fill_holes(m), ndimage.binary_fill_holes(m))
    square = np.zeros((9, 9), bool)
    square[2:7, 2:7] = True
    ring = square.copy()
    ring[4, 4] = False  # a one-pixel hole is filled, the background around it is not
    assert np.array_equal(_fill_holes(ring), square)
    full = np.ones((4, 5), bool)  # no background: OpenCV would measure to its own constant
    assert np.array_equal(_distance(full), ndimage.distance_transform_edt(full))


def test_the_midline_is_the_median_of_every_slice():
    from pipeline.stages.mask import _midline

    rng = np.random.default_rng(5)
    s, t = rng.uniform(0, 40, 500), rng.normal(0, 3, 500)
    sm, tm = _midline(s, t)
    k = np.floor((s - s.min()) / 2.0).astype(int)
    want = [(np.mean(s[k == j]), np.median(t[k == j])) for j in np.unique(k)]
    # the medians are picked, so exact; the means are sums in another order: rounding (1e-12 px)
    assert np.array_equal(tm, [w[1] for w in want])
    assert np.allclose(sm, [w[0] for w in want], rtol=0, atol=1e-12)
