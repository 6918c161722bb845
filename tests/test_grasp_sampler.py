"""Tests of cablekit.grasp.sampler (Algorithm 1 of the MCor paper) on hand-made vote images."""

import cv2
import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.grasp.sampler import (
    GraspSampler,
    GraspSamplerConfig,
    pixels_by_grasp_distance,
    sample_grasps,
    segment_eccentricity,
)

H, W = 240, 320
Z = 0.7  # table depth, metres: 1 px = 2.33 mm at f = 300 px


@pytest.fixture
def cam():
    return Camera.from_intrinsics(300.0, 300.0, 159.5, 119.5, W, H)


def flat_depth():
    return np.full((H, W), Z, np.float32)


def world_point(cam, u, v, z=Z):
    return cam.backproject(np.array([[u, v]], float), np.array([z]))[0]


def all_proposals(sampler):
    out = []
    while (p := sampler.next_proposal()) is not None:
        out.append(p)
    return out


def test_eccentricity_of_shapes():
    disc = np.zeros((60, 60), np.uint8)
    cv2.circle(disc, (30, 30), 12, 1, -1)
    assert segment_eccentricity(*np.nonzero(disc)) == pytest.approx(1.0, abs=0.05)
    bar = np.zeros((60, 60), bool)
    bar[20:26, 5:41] = True  # 36 x 6 rectangle: ratio of sides
    assert segment_eccentricity(*np.nonzero(bar)) == pytest.approx(6.0, rel=0.03)


def test_refuses_round_blobs(cam):
    votes = np.zeros((H, W), np.uint8)
    cv2.circle(votes, (100, 120), 12, 2, -1)  # 450 px, fits the 40 px window
    cv2.circle(votes, (220, 120), 10, 1, -1)
    sampler = GraspSampler(votes, flat_depth(), cam)
    assert sampler.next_proposal() is None
    assert sampler.stats.not_elongated > 0
    assert sampler.stats.accepted == 0


def test_refuses_tiny_specks(cam):
    votes = np.zeros((H, W), np.uint8)
    votes[50:53, 40:70] = 3  # 90 px elongated speck < 100 px
    votes[150:152, 200:230] = 1  # 60 px
    votes[100:101, 100:101] = 2
    sampler = GraspSampler(votes, flat_depth(), cam)
    assert sampler.next_proposal() is None
    assert sampler.stats.too_small == sampler.stats.tried > 0
    # the same speck at 3 x 40 = 120 px is accepted
    votes[50:53, 40:80] = 3
    assert GraspSampler(votes, flat_depth(), cam).next_proposal() is not None


def tilted_plane_depth(cam, tilt_deg):
    """Depth of a plane through (0, 0, Z) tilted about the camera y axis by tilt_deg."""
    t = np.radians(tilt_deg)
    normal = np.array([-np.sin(t), 0.0, np.cos(t)])
    xy = cam.normalized_coordinates(cam.pixel_grid().reshape(-1, 2))
    rays = np.column_stack([xy, np.ones(len(xy))])
    z = (normal @ np.array([0.0, 0.0, Z])) / (rays @ normal)
    return z.reshape(H, W).astype(np.float32)


@pytest.mark.parametrize(("tilt_deg", "accepted"), [(30.0, True), (60.0, False)])
def test_refuses_segments_too_steep_to_the_image_plane(cam, tilt_deg, accepted):
    votes = np.zeros((H, W), np.uint8)
    votes[117:123, 130:190] = 2  # horizontal strip through the image centre
    sampler = GraspSampler(votes, tilted_plane_depth(cam, tilt_deg), cam)
    proposal = sampler.next_proposal()
    assert (proposal is not None) == accepted
    if accepted:
        assert proposal.axis_angle_deg == pytest.approx(tilt_deg, abs=3.0)
    else:
        assert sampler.stats.too_steep > 0


def test_refuses_segments_without_depth(cam):
    votes = np.zeros((H, W), np.uint8)
    votes[117:123, 130:190] = 1
    depth = flat_depth()
    depth[100:140, :] = 0.0
    sampler = GraspSampler(votes, depth, cam)
    assert sampler.next_proposal() is None
    assert sampler.stats.no_pose > 0


def test_respects_min_distance_and_goes_farthest_first(cam):
    votes = np.zeros((H, W), np.uint8)
    cv2.line(votes, (10, 60), (310, 60), 1, 6)
    cv2.line(votes, (10, 180), (310, 180), 1, 6)
    previous = np.array([world_point(cam, 30, 60), world_point(cam, 300, 180)])
    sampler = GraspSampler(votes, flat_depth(), cam, previous)
    props = all_proposals(sampler)
    assert len(props) >= 10
    for p in props:
        u, v = p.pixel
        for point in (world_point(cam, u, v), p.pose.center):
            assert np.linalg.norm(previous - point, axis=1).min() >= 0.1
        assert p.distance == pytest.approx(
            np.linalg.norm(previous - world_point(cam, u, v), axis=1).min()
        )
    # the first proposal comes from (nearly) the pixel farthest from both grasps
    rows, cols = np.nonzero(votes)
    pts = cam.backproject(np.column_stack([cols, rows]).astype(float), np.full(rows.size, Z))
    farthest = np.linalg.norm(pts[:, None] - previous[None], axis=2).min(axis=1).max()
    assert props[0].distance == pytest.approx(farthest, abs=0.005)
    distances = [p.distance for p in props]
    assert distances == sorted(distances, reverse=True)
    # pixels up to 43 px (0.1 m) from a grasp are never used
    assert min(abs(p.pixel[0] - 30) for p in props if p.pixel[1] < 120) >= 42
    # D_min = 0.3 m leaves only the far halves
    far = GraspSampler(votes, flat_depth(), cam, previous, GraspSamplerConfig(min_distance=0.3))
    assert 0 < len(all_proposals(far)) < len(props)


def test_goes_from_high_votes_to_low(cam):
    votes = np.zeros((H, W), np.uint8)
    cv2.line(votes, (10, 40), (310, 40), 1, 6)
    cv2.line(votes, (10, 120), (310, 120), 3, 6)
    cv2.line(votes, (10, 200), (310, 200), 2, 6)
    previous = np.array([world_point(cam, 160, 120)])
    props = all_proposals(GraspSampler(votes, flat_depth(), cam, previous))
    levels = [p.vote_level for p in props]
    assert levels == sorted(levels, reverse=True)
    assert set(levels) == {1, 2, 3}
    # each level's proposals lie on its own line (row 120 for 3 votes, 200 for 2, 40 for 1)
    assert all(abs(p.pixel[1] - {3: 120, 2: 200, 1: 40}[p.vote_level]) <= 4 for p in props)
    # the highest level starts with the pixels farthest from the grasp at (160, 120)
    assert props[0].vote_level == 3 and abs(props[0].pixel[0] - 160) >= 140


def test_never_proposes_a_segment_twice_and_ends_with_none(cam):
    votes = np.zeros((H, W), np.uint8)
    pts = np.array([[20, 200], [80, 60], [160, 180], [240, 40], [300, 150]], np.int32)
    cv2.polylines(votes, [pts], False, 1, 7)
    shifted = pts + np.array([0, 15], np.int32)
    cv2.polylines(votes, [shifted], False, 2, 5)  # an overlapping higher vote level
    sampler = GraspSampler(votes, flat_depth(), cam)
    props = all_proposals(sampler)
    assert len(props) >= 8
    covered = np.zeros((H, W), np.int32)
    for p in props:
        m = p.full_mask((H, W))
        assert m[p.pixel[1], p.pixel[0]]
        assert p.area >= 100 and p.eccentricity >= 2.0
        assert np.all(votes[m] >= p.vote_level)
        covered += m
    assert covered.max() == 1  # segments are disjoint
    assert np.array_equal(sampler.blacklist, covered > 0)
    assert sampler.next_proposal() is None
    assert sampler.next_proposal() is None
    with pytest.raises(StopIteration):
        next(sampler)


def test_initial_blacklist_and_generator_form(cam):
    votes = np.zeros((H, W), np.uint8)
    votes[100:106, 20:300] = 1
    first = list(sample_grasps(votes, flat_depth(), cam))
    assert len(first) >= 5
    blocked = first[0].full_mask((H, W))
    again = GraspSampler(votes, flat_depth(), cam, blacklist=blocked)
    rest = all_proposals(again)
    assert all(not (p.full_mask((H, W)) & blocked).any() for p in rest)


def test_literal_loop_gives_the_same_kind_of_proposals(cam):
    votes = np.zeros((H, W), np.uint8)
    cv2.line(votes, (10, 60), (310, 180), 2, 6)
    cv2.circle(votes, (60, 180), 14, 2, -1)
    fast_sampler = GraspSampler(votes, flat_depth(), cam)
    fast = all_proposals(fast_sampler)
    literal_sampler = GraspSampler(
        votes, flat_depth(), cam, config=GraspSamplerConfig(retry_spacing_px=0)
    )
    literal = all_proposals(literal_sampler)
    assert len(fast) >= 5
    assert abs(len(fast) - len(literal)) <= 1
    assert fast[0].pixel == literal[0].pixel
    # the disc's pixels are each tried by the literal loop, a few of them by the default
    assert literal_sampler.stats.not_elongated > 3 * fast_sampler.stats.not_elongated > 0


def test_pixels_by_grasp_distance_orders_and_filters():
    points = np.array([[0.0, 0, 0], [0.5, 0, 0], [0.05, 0, 0], [0.3, 0, 0], [np.nan, 0, 0]])
    grasps = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    order, dist = pixels_by_grasp_distance(points, grasps, 0.1)
    assert order.tolist() == [1, 3]
    assert np.allclose(dist, [0.5, 0.3])
    order, dist = pixels_by_grasp_distance(points, np.zeros((0, 3)), 0.1)
    assert order.tolist() == [0, 1, 2, 3, 4] and np.all(np.isinf(dist))


def test_rejects_bad_input(cam):
    votes = np.zeros((H, W), np.uint8)
    with pytest.raises(InputError, match="depth"):
        GraspSampler(votes, np.zeros((10, 10)), cam)
    with pytest.raises(InputError, match="camera"):
        GraspSampler(votes[:100], np.zeros((100, W)), cam)
    with pytest.raises(InputError, match="previous_grasps"):
        GraspSampler(votes, flat_depth(), cam, np.zeros((2, 2)))
