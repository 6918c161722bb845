"""Task-board scene, the paper's interaction and the CMCor writer on tiny scenes (160x120)."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.flow import warp_by_flow
from cablekit.flow.oracle import OracleFlow
from cablekit.io import read_annotation, read_flow_npz, read_mask, read_sequence
from cablekit.sequence import split_actions
from cablekit.sim.interaction import (
    InteractionConfig,
    action_directions,
    action_offsets,
    grasp_at_point,
    make_grasp,
    record_interaction,
)
from cablekit.sim.scene import SceneConfig, build_scene
from cablekit.sim.textures import BACKGROUNDS, background_texture
from cablekit.sim.writer import GroundTruthConfig, recording_sequence, write_recording

TINY = SceneConfig(
    width=160, height=120, cable_count=3, segments=24, zoom=3.0, texture_size=(256, 192)
)
SHORT = InteractionConfig(frames_per_period=8, approach_frames=3, retract_frames=4)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One recorded and written sequence, shared by the tests below."""
    scene = build_scene(TINY, np.random.default_rng(7))
    scene.settle(1.0)
    start = scene.all_vertices()
    grasp = make_grasp(scene, 1, 12)
    recording = record_interaction(scene, grasp, SHORT)
    root = tmp_path_factory.mktemp("cmcor")
    path = write_recording(
        root / "motion_correlation_buffers" / "sim_0000",
        scene,
        recording,
        GroundTruthConfig(),
        annotation=(root, "validation"),
    )
    yield scene, recording, root, path, start
    scene.close()


def test_action_offsets_follow_table_ii():
    offsets = action_offsets(InteractionConfig(frames_per_period=8))
    assert len(offsets) == 25
    # g1 -> g1 + Delta -> g1 -> g1 - Delta -> g1, three times
    np.testing.assert_allclose(offsets[[0, 2, 4, 6, 8, 24]], [0, 0.02, 0, -0.02, 0, 0], atol=1e-12)


def test_action_directions_in_image_plane_and_perpendicular():
    scene = build_scene(TINY, np.random.default_rng(1))
    forward = scene.camera.world_T_camera[:3, 2]
    tangent = np.array([1.0, 0.2, 0.3]) / np.linalg.norm([1.0, 0.2, 0.3])
    d = action_directions(tangent, scene.camera)
    assert abs(d[0] @ forward) < 1e-9 and abs(d[1] @ forward) < 1e-9
    assert abs(d[0] @ d[1]) < 1e-9
    along = tangent - forward * (tangent @ forward)
    assert abs(d[0] @ along / np.linalg.norm(along)) == pytest.approx(1.0)


def test_same_seed_gives_identical_images():
    images = []
    for _ in range(2):
        scene = build_scene(TINY, np.random.default_rng(11))
        scene.settle(0.3)
        images.append(scene.render().rgb)
        scene.close()
    assert np.array_equal(images[0], images[1])
    other = build_scene(TINY, np.random.default_rng(12))
    assert not np.array_equal(images[0], other.render().rgb)
    other.close()


def test_backgrounds_are_deterministic_and_distinct():
    textures = [background_texture(b, np.random.default_rng(0), 64, 48) for b in BACKGROUNDS]
    again = background_texture("bushes", np.random.default_rng(0), 64, 48)
    assert np.array_equal(textures[1], again)
    means = [t.reshape(-1, 3).mean(axis=0) for t in textures]
    assert min(np.abs(a - b).max() for i, a in enumerate(means) for b in means[i + 1 :]) > 5


def test_bad_config_is_rejected():
    with pytest.raises(InputError):
        SceneConfig(background="marble")
    with pytest.raises(InputError):
        SceneConfig(cable_count=9)


def test_grasped_cable_moves_by_delta_and_pinned_ends_stay(written):
    scene, recording, _, _, start = written
    g = recording.grasp
    verts = recording.vertices[g.cable]
    for a in (0, 1):
        idx = np.flatnonzero(recording.actions == a)
        along = (verts[idx, g.vertex] - verts[idx[0], g.vertex]) @ g.directions[a]
        assert along.max() == pytest.approx(0.02, abs=0.003)
        assert along.min() == pytest.approx(-0.02, abs=0.003)
    assert recording.max_constraint_error < 0.003
    for c, binding in enumerate(scene.cables):
        pinned = binding.pinned
        moved = recording.vertices[c][:, pinned] - start[c][None, pinned]
        assert np.abs(moved).max() < 1e-9


def test_no_warnings_or_nans_during_the_action_script(written):
    _, recording, _, _, _ = written
    assert recording.warnings == {}
    assert all(np.all(np.isfinite(s)) for s in recording.states)
    assert all(np.all(np.isfinite(v)) for v in recording.vertices)


def test_written_folder_reads_back(written):
    scene, recording, _, path, _ = written
    seq = read_sequence(path)
    assert len(seq) == len(recording) == 3 + 3 + 2 * 25 + 3 + 4 + 1
    assert seq.action_ids() == [0, 1]
    np.testing.assert_allclose(seq.gripper_positions, recording.gripper_positions)
    np.testing.assert_allclose(seq.camera.K, scene.camera.K)
    np.testing.assert_allclose(seq.camera.world_T_camera, scene.camera.world_T_camera, atol=1e-9)
    assert seq.metadata.crop is not None and seq.metadata.crop.scale_factor == 1.5
    # the gripper depth is about a metre, as in the paper
    assert 0.8 < seq.gripper_depth() < 1.3
    # delta_g sub-sampling of the written positions recovers the action directions
    for samples, direction in zip(split_actions(seq), recording.grasp.directions, strict=True):
        assert abs(samples.direction @ direction) == pytest.approx(1.0, abs=1e-3)
    first, target = seq[0], seq.target_frame()
    assert first.arm_mask.sum() > 0
    assert target.arm_mask.sum() == 0
    assert seq.grasped_segment is not None and seq.grasped_segment.sum() > 0


def test_annotation_equals_rendered_segmentation(written):
    scene, recording, root, path, _ = written
    ann = read_annotation(root, path.name)
    assert ann.split == "validation" and ann.index == recording.target_index
    scene.set_state(recording.states[-1])
    ids = scene.render().cable_ids
    assert np.array_equal(ann.mask, ids == recording.grasp.cable)
    assert ann.mask.sum() > 30
    instance = read_mask(path / "ground_truth" / f"instance_mask_{recording.grasp.cable:02d}.png")
    assert np.array_equal(instance, ann.mask)


def test_ground_truth_reports(written):
    import json

    _, recording, _, path, _ = written
    report = json.loads((path / "ground_truth" / "cables.json").read_text())
    grasped = [c for c in report["cables"] if c["grasped"]]
    assert len(grasped) == 1 and grasped[0]["id"] == recording.grasp.cable
    assert grasped[0]["moved"] and grasped[0]["max_displacement"] >= 0.018
    lines = json.loads((path / "ground_truth" / "centerlines.json").read_text())
    assert len(lines["cables"]) == 3
    assert np.asarray(lines["cables"][0]["target"]).shape == (25, 3)


def test_oracle_flow_warps_images_onto_target(written):
    _, recording, root, path, _ = written
    seq = read_sequence(path)
    target = seq.target_frame().rgb.astype(np.float32)
    cable = read_annotation(root, path.name).mask
    oracle = OracleFlow(path)
    peak = int(np.flatnonzero(recording.actions == 0)[2])  # g1 + Delta
    for i in (peak, int(np.flatnonzero(recording.actions == 1)[6])):
        image = seq[i].rgb
        flow = oracle(seq.target_frame().rgb, image, index=i)
        valid = oracle.valid_mask(*flow.shape[:2]) & cable
        assert valid.sum() > 0.6 * cable.sum()
        assert np.abs(flow[valid]).max() > 1.0
        warped = np.abs(warp_by_flow(image.astype(np.float32), flow) - target).mean(axis=2)
        identity = np.abs(image.astype(np.float32) - target).mean(axis=2)
        assert warped[valid].mean() < 0.5 * identity[valid].mean()
    flow, valid = read_flow_npz(path / "ground_truth" / f"flow_{peak:08d}.npz")
    assert np.all(np.isfinite(flow)) and np.all(flow[~valid] == 0)
    flow, valid = read_flow_npz(path / "ground_truth" / f"flow_{recording.target_index:08d}.npz")
    assert np.all(flow[valid] == 0)


def test_multi_grasp_continues_on_the_same_scene(written):
    scene, recording, _, _, _ = written
    final = [v[-1] for v in recording.vertices]
    for c in range(len(scene.cables)):
        np.testing.assert_allclose(scene.vertices(c), final[c])
    point = scene.vertices(0)[8] + np.array([0.0, 0.0, 0.002])
    grasp = grasp_at_point(scene, point)
    assert (grasp.cable, grasp.vertex) == (0, 8)
    with pytest.raises(InputError):
        grasp_at_point(scene, point + np.array([0.0, -0.2, 0.0]))
    quick = InteractionConfig(
        periods=1, frames_per_period=8, approach_frames=2, grasp_frames=1, retract_frames=2
    )
    second = record_interaction(scene, grasp, quick)
    np.testing.assert_allclose(second.vertices[0][0], final[0], atol=0.01)
    moved = second.vertices[0][:, 8] - second.vertices[0][0, 8]
    idx = np.flatnonzero(second.actions == 0)
    assert (moved[idx] @ grasp.directions[0]).max() == pytest.approx(0.02, abs=0.003)
    assert second.warnings == {}


def test_recording_sequence_in_memory():
    scene = build_scene(TINY, np.random.default_rng(3))
    scene.settle(0.5)
    config = InteractionConfig(
        periods=1, frames_per_period=4, approach_frames=2, grasp_frames=1, retract_frames=2
    )
    recording = record_interaction(scene, make_grasp(scene, 0, 10), config)
    seq = recording_sequence(scene, recording)
    assert len(seq) == len(recording) == 2 + 1 + 2 * 5 + 3 + 2 + 1
    assert seq.target_frame().arm_mask.sum() == 0
    assert seq.grasped_segment.shape == (120, 160)
    scene.close()
