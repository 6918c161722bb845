"""2D cable model: mask clean-up, MaskSLIC superpixels, adjacency graph, walk, 2D spline."""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from cablekit.detect.mask import ColorThreshold, clean_mask, threshold_mask
from cablekit.detect.model import cable_model_2d, cross_section_midpoints
from cablekit.detect.spline import BSplineCurve, fit_bspline
from cablekit.detect.superpixels import mask_superpixels, region_adjacency_graph
from cablekit.detect.walk import ordered_walk, terminals
from cablekit.errors import InputError
from cablekit.multiview.reprojection import distance_to_polyline

H, W = 240, 320


def drawn(points: np.ndarray, thickness: int = 7) -> np.ndarray:
    mask = np.zeros((H, W), np.uint8)
    pts = np.round(points * 16).astype(np.int32)
    cv2.polylines(mask, [pts], False, 1, thickness=thickness, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def wavy(n: int = 2000, shift: float = 0.0) -> np.ndarray:
    t = np.linspace(0, 1, n)
    return np.column_stack([30 + 260 * t - shift, 120 + 40 * np.sin(2 * np.pi * 1.2 * t)])


@pytest.fixture(scope="module")
def wavy_model():
    return cable_model_2d(drawn(wavy()))


def test_region_adjacency_graph_of_a_chain_of_labels():
    labels = np.zeros((5, 12), dtype=int)
    labels[1:4, 0:4] = 1
    labels[1:4, 4:8] = 5  # labels need not be consecutive
    labels[1:4, 8:12] = 2
    g = region_adjacency_graph(labels)
    assert g.n_nodes == 3
    # relabelled in raster order: 1 -> node 0, 5 -> node 1, 2 -> node 2
    np.testing.assert_allclose(g.centroids, [[1.5, 2.0], [5.5, 2.0], [9.5, 2.0]])
    np.testing.assert_array_equal(g.edges, [[0, 1], [1, 2]])
    np.testing.assert_array_equal(g.areas, [12, 12, 12])
    np.testing.assert_array_equal(terminals(g), [0, 2])
    walk = ordered_walk(g)
    assert walk.tolist() in ([0, 1, 2], [2, 1, 0])


def test_a_superpixel_in_two_pieces_gives_two_nodes():
    labels = np.zeros((5, 12), dtype=int)
    labels[1:4, 0:4] = 7
    labels[1:4, 4:8] = 3
    labels[1:4, 8:12] = 7  # the same label again, not touching the first piece
    g = region_adjacency_graph(labels)
    assert g.n_nodes == 3  # a single node would have its centroid at (5.5, 2), off the label
    np.testing.assert_allclose(g.centroids[[0, 2]], [[1.5, 2.0], [9.5, 2.0]])


def test_walk_skips_a_side_branch():
    # a chain 0-1-2-3-4 with a short spur 2-5
    labels = np.zeros((9, 25), dtype=int)
    for k in range(5):
        labels[3:6, 5 * k : 5 * k + 5] = k + 1
    labels[6:8, 11:14] = 6
    g = region_adjacency_graph(labels)
    assert sorted(terminals(g).tolist()) == [0, 4, 5]
    assert ordered_walk(g).tolist() in ([0, 1, 2, 3, 4], [4, 3, 2, 1, 0])


def test_superpixels_stay_inside_the_mask_and_chain_along_the_cable():
    mask = drawn(wavy())
    labels = mask_superpixels(mask)
    assert (labels[~mask] == 0).all()
    assert (labels[mask] > 0).all()
    g = region_adjacency_graph(labels)
    # superpixels about 1.5 cable widths long along a ~330 px cable
    assert 15 <= g.n_nodes <= 60
    assert len(terminals(g)) >= 2


def test_model_of_drawn_curve_has_ordered_endpoints(wavy_model):
    start, end = wavy_model.curve(0.0)[0], wavy_model.curve(1.0)[0]
    ends = sorted([start, end], key=lambda p: p[0])
    # the tips lie at the drawn ends (30, 120) and (290, ~96), the round cap adds <= 3.5 px
    assert np.linalg.norm(ends[0] - [30, 120]) < 4.5
    assert np.linalg.norm(ends[1] - wavy()[-1]) < 4.5
    # the walk runs monotonically along the cable
    x = wavy_model.graph.centroids[wavy_model.walk, 0]
    assert np.all(np.diff(x) > 0) or np.all(np.diff(x) < 0)


def test_model_of_drawn_curve_within_one_pixel(wavy_model):
    truth = wavy()
    curve = wavy_model.curve.sample(600)
    assert distance_to_polyline(truth, curve).max() < 1.0
    # away from the round caps the spline lies on the centre line
    inner = curve[(curve[:, 0] > 32) & (curve[:, 0] < 288)]
    assert distance_to_polyline(inner, truth).max() < 1.0
    assert distance_to_polyline(inner, truth).mean() < 0.25
    assert 6.5 < wavy_model.width < 10


def test_ragged_mask():
    rng = np.random.default_rng(0)
    mask = drawn(wavy())
    noise = rng.random(mask.shape)
    ring_out = ndimage.binary_dilation(mask) & ~mask
    ring_in = mask & ~ndimage.binary_erosion(mask)
    ragged = mask.copy()
    ragged[ring_out & (noise < 0.3)] = True
    ragged[ring_in & (noise < 0.3)] = False
    curve = cable_model_2d(ragged).curve.sample(600)
    assert distance_to_polyline(wavy(), curve).max() < 1.5
    assert np.median(distance_to_polyline(curve, wavy())) < 0.3


def test_cable_leaving_the_image_ends_at_the_border():
    truth = wavy(shift=80)
    model = cable_model_2d(drawn(truth))
    xs = sorted([model.curve(0.0)[0, 0], model.curve(1.0)[0, 0]])
    assert xs[0] < 1.0  # reaches the left border
    visible = truth[truth[:, 0] >= 0]
    assert distance_to_polyline(visible, model.curve.sample(600)).max() < 1.0


def test_small_blobs_are_ignored():
    mask = drawn(wavy())
    for x, y in [(20, 20), (300, 220), (160, 30), (100, 200)]:
        cv2.circle(mask.view(np.uint8), (x, y), 5, 1, -1)
    model = cable_model_2d(mask)
    assert not model.mask[20, 20] and not model.mask[220, 300]
    assert distance_to_polyline(wavy(), model.curve.sample(600)).max() < 1.0


def test_clean_mask_fills_holes_and_keeps_largest_component():
    mask = np.zeros((40, 40), dtype=bool)
    mask[5:25, 5:25] = True
    mask[10:12, 10:12] = False  # hole
    mask[30:33, 30:33] = True  # blob
    out = clean_mask(mask)
    assert out[10, 10] and out.sum() == 400


def test_threshold_mask_by_hue_keeps_shaded_cable():
    img = np.full((4, 4, 3), 230, np.uint8)
    img[1, 2] = (190, 50, 45)  # lit red
    img[2, 2] = (70, 12, 10)  # shaded red
    img[3, 3] = (40, 40, 40)  # dark grey: no hue
    img[0, 0] = (40, 160, 40)  # green
    mask = threshold_mask(img, ColorThreshold(color=(200, 40, 40)))
    assert mask.sum() == 2 and mask[1, 2] and mask[2, 2]


def test_threshold_mask_of_a_grey_cable_by_rgb_distance():
    img = np.full((4, 4, 3), 230, np.uint8)
    img[1, 1] = (30, 32, 35)
    mask = threshold_mask(img, ColorThreshold(color=(20, 20, 20), tolerance=30))
    assert mask.sum() == 1 and mask[1, 1]


def test_empty_mask_is_a_clear_error():
    with pytest.raises(InputError, match="no cable pixel"):
        cable_model_2d(np.zeros((20, 20), dtype=bool))


def test_cross_section_midpoint_of_a_band():
    mask = np.zeros((30, 30))
    mask[10:17, :] = 1.0  # rows 10..16: centre row 13
    mid, width = cross_section_midpoints(mask, np.array([[15.0, 11.0]]), np.array([[0.0, 1.0]]), 8)
    np.testing.assert_allclose(mid, [[15.0, 13.0]], atol=1e-9)
    assert width[0] == pytest.approx(7.0)


def test_bspline_curve_reversal_and_dict_round_trip():
    curve = fit_bspline(wavy(50), n_control=6)
    rev = curve.reversed()
    np.testing.assert_allclose(rev(np.linspace(0, 1, 9)), curve(np.linspace(1, 0, 9)), atol=1e-9)
    again = BSplineCurve.from_dict(curve.to_dict())
    np.testing.assert_allclose(again.sample(7), curve.sample(7))
