import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.sequence import (
    Frame,
    SequenceMetadata,
    action_direction,
    gripper_depth_in_camera,
    gripper_displacement,
    in_memory_sequence,
    split_actions,
    subsample_by_displacement,
)


def test_subsampling_keeps_hand_counted_indices():
    # along-axis positions in mm: steps smaller than 1 mm are skipped until the sum reaches 1 mm
    d = np.array([0.0, 0.4, 0.9, 1.0, 1.5, 2.2, 2.0, 1.1, 0.0]) / 1000
    np.testing.assert_array_equal(subsample_by_displacement(d, 0.001), [0, 3, 5, 7, 8])


def test_subsampling_uses_motion_along_the_action_direction_only():
    # sideways jitter of 5 mm does not count; progress along x does
    pos = np.array(
        [[0, 0, 0], [0.0005, 0.005, 0], [0.0011, -0.005, 0], [0.0015, 0.005, 0], [0.0025, 0, 0]]
    )
    d = gripper_displacement(pos, np.array([1.0, 0, 0]))
    np.testing.assert_allclose(d, [0, 0.0005, 0.0011, 0.0015, 0.0025])
    np.testing.assert_array_equal(subsample_by_displacement(d, 0.001), [0, 2, 4])


def test_subsampling_empty_input():
    assert subsample_by_displacement(np.zeros(0)).size == 0


def test_action_direction_is_principal_axis_with_positive_first_swing():
    t = np.linspace(0, 2 * np.pi, 40)
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    pos = np.array([0.3, 0.1, 0.8]) + 0.02 * np.sin(t)[:, None] * axis
    np.testing.assert_allclose(action_direction(pos), axis, atol=1e-9)
    # the same path run backwards swings negative first: the axis flips
    np.testing.assert_allclose(action_direction(pos[::-1]), -axis, atol=1e-9)
    np.testing.assert_allclose(action_direction(np.zeros((5, 3))), [1, 0, 0])


def _frames(actions, positions):
    rgb = np.zeros((4, 6, 3), np.uint8)
    return [
        Frame(i, rgb, gripper_position=p, action=a)
        for i, (a, p) in enumerate(zip(actions, positions, strict=True))
    ]


def test_split_actions_indices_and_eq2_displacement():
    actions = [-1, 0, 0, 0, 0, 1, 1, 1, -1]
    pos = [
        [0, 0, 0],
        [0, 0, 0],
        [0.002, 0, 0],
        [0.0025, 0, 0],
        [0.004, 0, 0],
        [0, 0, 0],
        [0, 0.003, 0],
        [0, -0.001, 0],
        [0, 0, 0],
    ]
    seq = in_memory_sequence("s", _frames(actions, np.array(pos, float)))
    parts = split_actions(seq)
    assert [p.action for p in parts] == [0, 1]
    np.testing.assert_array_equal(parts[0].indices, [1, 2, 4])
    np.testing.assert_allclose(parts[0].gripper_displacement, [0, 0.002, 0.004])
    np.testing.assert_allclose(parts[0].direction, [1, 0, 0])
    np.testing.assert_array_equal(parts[1].indices, [5, 6, 7])
    np.testing.assert_allclose(np.abs(parts[1].direction), [0, 1, 0])
    # a known Delta_a overrides the principal axis
    known = split_actions(seq, directions={1: np.array([0, -2.0, 0])})
    np.testing.assert_allclose(known[1].gripper_displacement, [0, -0.003, 0.001])


def test_gripper_depth_from_transform_or_given():
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 1.0]
    meta = SequenceMetadata(image_size=(6, 4), robot_base_to_camera_transform=T)
    actions = np.array([-1, 0, 0])
    pos = np.array([[9, 9, 9], [0.0, 0.0, 0.25], [0, 0, 0.3]])
    assert gripper_depth_in_camera(meta, actions, pos) == pytest.approx(1.25)
    meta.gripper_depth = 0.9
    assert gripper_depth_in_camera(meta, actions, pos) == 0.9
    assert gripper_depth_in_camera(SequenceMetadata((6, 4)), actions, pos) is None


def test_sequence_errors_and_indexing():
    seq = in_memory_sequence("s", _frames([0, 0, -1], np.zeros((3, 3))))
    assert len(seq) == 3 and seq.target_index == 2 and seq[-1].index == 2
    with pytest.raises(IndexError):
        seq[3]
    with pytest.raises(InputError, match="no frames"):
        in_memory_sequence("empty", [])
    with pytest.raises(InputError, match="non-zero"):
        gripper_displacement(np.zeros((2, 3)), np.zeros(3))
