"""``cablekit view`` (.rrd read back with rerun) and ``cablekit export-bag`` (read back with rosbags and rerun's MCAP reader)."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest
from rerun.chunk import McapReader, RrdReader
from tiny_sim import tiny_sequence_dir

from cablekit.camera import Camera
from cablekit.cli import main
from cablekit.explore import EXPLORATION_DIR, CableExploration, GraspRecord, ProposalRecord
from cablekit.io import read_mask, read_sequence
from cablekit.io.bags import open_bag
from cablekit.io.multiview import MultiviewCapture, write_multiview
from cablekit.multiview.reconstruction_folder import read_reconstruction_report, read_spline
from cablekit.multiview.trajectory import LinearTrajectory, look_at


def rrd_contents(path: Path) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Rows and component columns per entity path of a saved recording."""
    rows: dict[str, int] = defaultdict(int)
    columns: dict[str, set[str]] = defaultdict(set)
    for chunk in RrdReader(str(path)).store().stream():
        rows[chunk.entity_path] += chunk.num_rows
        columns[chunk.entity_path] |= {
            n for n in chunk.to_record_batch().schema.names if ":" in n
        }
    return dict(rows), dict(columns)


@pytest.fixture(scope="module")
def sim_sequence_dir(tmp_path_factory):
    return tiny_sequence_dir(tmp_path_factory)


@pytest.fixture(scope="module")
def segmentation_dir(sim_sequence_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "seg"
    assert main(["segment", str(sim_sequence_dir), "--out", str(out)]) == 0
    return out


def _tube_capture(n_views: int = 4) -> MultiviewCapture:
    """A red tube along a bent curve seen by a small linear trajectory (320x240)."""
    cam = Camera.from_intrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
    ref = look_at([0, 0, 0.45], [0, 0, 0.15], [0, 1, 0])
    cams = [cam.with_pose(T) for T in LinearTrajectory(ref).poses(n_views)]
    s = np.linspace(-0.08, 0.08, 400)
    truth = np.column_stack([s, 0.015 * np.sin(np.pi * s / 0.08), 0.15 + 0.01 * np.cos(np.pi * s / 0.16)])
    masks, images = [], []
    for c in cams:
        uv, z = c.project(truth)
        m = np.zeros((240, 320), np.uint8)
        for a, b, za in zip(uv[:-1], uv[1:], z[:-1], strict=True):
            r = max(1, round(2 * c.fx * 0.003 / za))
            cv2.line(m, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)), 1, r)
        masks.append(m.astype(bool))
        images.append(np.where(m[..., None] > 0, np.uint8([190, 40, 35]), np.uint8(215)).astype(np.uint8))
    return MultiviewCapture(cams, images, masks, np.zeros(n_views, bool), ground_truth=truth)


@pytest.fixture(scope="module")
def reconstruction_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    write_multiview(root / "input", _tube_capture())
    assert main(["reconstruct", str(root / "input"), "--out", str(root / "rec"), "--no-figures"]) == 0
    return root / "rec"


def test_view_sequence_rrd_entities_and_counts(sim_sequence_dir, tmp_path):
    out = tmp_path / "seq.rrd"
    assert main(["view", str(sim_sequence_dir), "--save", str(out)]) == 0
    rows, cols = rrd_contents(out)
    seq = read_sequence(sim_sequence_dir)
    n = len(seq)
    for entity in ("/world/camera/image", "/world/camera/depth", "/world/camera/arm_mask", "/world/gripper", "/action"):
        assert rows[entity] == n, entity
    assert rows["/world/camera/grasped_segment"] == 1
    assert rows["/events"] == 2 * len(seq.action_ids())  # start and end of each action
    assert {"Pinhole:image_from_camera", "Pinhole:camera_xyz", "Transform3D:mat3x3"} <= cols["/world/camera"]
    assert "LineStrips3D:strips" in cols["/world/gripper_trajectory"]
    assert "DepthImage:meter" in cols["/world/camera/depth"]


def test_view_without_display_saves_by_default(sim_sequence_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(sim_sequence_dir)]) == 0
    name = f"{sim_sequence_dir.name}.rrd"
    assert (tmp_path / name).is_file()
    assert name in capsys.readouterr().out
    assert not list(tmp_path.glob(".*.tmp"))


def test_view_segmentation(segmentation_dir, sim_sequence_dir, tmp_path):
    out = tmp_path / "seg.rrd"
    assert main(["view", str(segmentation_dir), "--sequence", str(sim_sequence_dir), "--save", str(out)]) == 0
    rows, cols = rrd_contents(out)
    doc = json.loads((segmentation_dir / "result.json").read_text())
    for a in doc["actions"]:
        base = f"/segmentation/action_{a['action']:02d}"
        for name in ("mask", "c0", "r2", "flow_std", "mseg_count"):
            assert rows[f"{base}/{name}"] == 1
    for entity in ("/segmentation/votes", "/segmentation/overlay", "/segmentation/target", "/segmentation/summary"):
        assert rows[entity] == 1, entity
    assert "SegmentationImage:buffer" in cols["/segmentation/votes"]


def test_view_reconstruction(reconstruction_dir, tmp_path):
    out = tmp_path / "rec.rrd"
    assert main(["view", str(reconstruction_dir), "--save", str(out)]) == 0
    rows, cols = rrd_contents(out)
    for i in range(4):
        base = f"/world/views/view_{i:02d}"
        assert {"Pinhole:image_from_camera", "Transform3D:translation"} <= cols[base]
        assert rows[f"{base}/image"] == 1 and rows[f"{base}/reprojection"] == 1
    for entity in ("/world/spline", "/world/spline/control_points", "/world/grasp", "/world/grasp/axes", "/world/rays", "/summary"):
        assert rows[entity] == 1, entity


def _exploration(root: Path, sequence_dir: Path) -> None:
    """An exploration folder: one cable, two grasps of the simulated sequence, three proposals."""
    import shutil

    buffers = root / "motion_correlation_buffers"
    for name in ("cable00_g0", "cable00_g1"):
        shutil.copytree(sequence_dir, buffers / name)
    seq = read_sequence(sequence_dir)
    p = seq.gripper_positions[20].tolist()
    record = CableExploration(
        name="cable00", index=0, kind="rope", target_cable=0, scene={"cables": 2},
        grasps=[GraspRecord("cable00_g0", "initial", 0, 10, p, p, [30.0, 18.0]),
                GraspRecord("cable00_g1", "proposal", 0, 20, p, p, [40.0, 12.0])],
        proposals=[ProposalRecord(1, [40, 12], [35, 8, 10, 8], 2, p, [1.0, 0.0, 0.0], True, "reachable", "same_cable", True, "m0.png"),
                   ProposalRecord(2, [20, 20], [15, 15, 10, 10], 1, p, [0.0, 1.0, 0.0], False, "collision", "other_cable", False, "m1.png"),
                   ProposalRecord(2, [10, 30], [5, 25, 10, 10], 1, p, [0.0, 1.0, 0.0], True, "reachable", "background", False, "m2.png")],
        stop_reason="max_grasps",
    )  # fmt: skip
    folder = root / EXPLORATION_DIR / "cable00"
    folder.mkdir(parents=True)
    (root / EXPLORATION_DIR / "cable00.json").write_text(json.dumps(record.to_dict()))
    mask = np.zeros((36, 64), np.uint8)
    mask[10:14, 30:40] = 255
    for name in ("cable00_g0_mcor_action0.png", "cable00_g1_mcor_action1.png"):
        cv2.imwrite(str(folder / name), mask)


def test_view_exploration(sim_sequence_dir, tmp_path):
    _exploration(tmp_path / "explore", sim_sequence_dir)
    out = tmp_path / "exp.rrd"
    assert main(["view", str(tmp_path / "explore"), "--save", str(out)]) == 0
    rows, cols = rrd_contents(out)
    assert rows["/world/cable00/grasps"] == 2  # after grasp 1 and grasp 2
    assert rows["/world/cable00/camera/votes"] == 2
    assert rows["/world/cable00/proposals"] == 2  # step 1 (one proposal), step 2 (three)
    assert "Arrows3D:vectors" in cols["/world/cable00/proposal_axes"]
    assert "Boxes2D:half_sizes" in cols["/world/cable00/camera/proposals"]
    assert "Pinhole:image_from_camera" in cols["/world/cable00/camera"]


def test_view_refuses_unknown_folder(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    assert main(["view", str(tmp_path / "x"), "--save", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a sequence" in err[0]


def test_export_bag_results(segmentation_dir, reconstruction_dir, sim_sequence_dir, tmp_path):
    out = tmp_path / "results.mcap"
    args = ["export-bag", str(segmentation_dir), str(reconstruction_dir), str(sim_sequence_dir), "--out", str(out), "--stamp", "1700000000.5"]
    assert main(args) == 0
    assert out.is_file()
    spline = read_spline(reconstruction_dir)
    report = read_reconstruction_report(reconstruction_dir)
    doc = json.loads((segmentation_dir / "result.json").read_text())
    masks = [read_mask(segmentation_dir / a["mask"]) for a in doc["actions"]]
    with open_bag(out) as reader:
        msgs = {}
        for conn, t, raw in reader.messages():
            msgs[conn.topic] = reader.deserialize(raw, conn.msgtype)
            assert t == 1_700_000_000_500_000_000
    path = msgs["/cablekit/reconstruction/path"]
    pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    np.testing.assert_allclose(pts, spline(np.linspace(0, 1, 100)), atol=1e-12)
    q = path.poses[50].pose.orientation
    from scipy.spatial.transform import Rotation

    x_axis = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()[:, 0]
    np.testing.assert_allclose(x_axis, spline.tangent(50 / 99)[0], atol=1e-9)
    marker = msgs["/cablekit/reconstruction/marker"]
    assert marker.type == 4 and marker.action == 0 and len(marker.points) == 100
    assert marker.header.frame_id == "base_link"
    g = msgs["/cablekit/reconstruction/grasp"].pose
    T = np.asarray(report["grasp"]["world_T_gripper"])
    np.testing.assert_allclose([g.position.x, g.position.y, g.position.z], T[:3, 3], atol=1e-12)
    assert len(msgs["/cablekit/reconstruction/cameras"].poses) == 4
    votes = msgs["/cablekit/segmentation/votes"]
    v = np.asarray(votes.data).reshape(votes.height, votes.width)
    np.testing.assert_array_equal(v, np.sum(masks, axis=0))
    for a, m in zip(doc["actions"], masks, strict=True):
        img = msgs[f"/cablekit/segmentation/action_{a['action']:02d}/mask"]
        np.testing.assert_array_equal(np.asarray(img.data).reshape(img.height, img.width) > 0, m)
    target = msgs["/camera/color/image_raw"]
    rgb = np.asarray(target.data).reshape(target.height, target.width, 3)
    np.testing.assert_array_equal(rgb, read_sequence(sim_sequence_dir).target_frame().rgb)
    # an independent decoder (Rerun's MCAP / ROS 2 reader) opens the file and every topic
    info = McapReader(str(out)).info()
    assert info.profile == "ros2"
    assert {c.topic for c in info.channels} == set(msgs)
    decoded = {chunk.entity_path for chunk in McapReader(str(out)).stream()}
    assert {"/cablekit/reconstruction/path", "/cablekit/segmentation/votes"} <= decoded
    # a second export replaces the first; a foreign file is refused
    assert main(args) == 0
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"not mine")
    assert main(["export-bag", str(reconstruction_dir), "--out", str(foreign)]) == 2
    assert foreign.read_bytes() == b"not mine"


def test_export_sequence_recording_round_trips(sim_sequence_dir, tmp_path):
    out = tmp_path / "rec.mcap"
    assert main(["export-bag", str(sim_sequence_dir), "--out", str(out)]) == 0
    code = main(["import-bag", str(out), "--out", str(tmp_path / "seq"), "--color", "/camera/color/image_raw",
                 "--depth", "/camera/aligned_depth_to_color/image_raw", "--actions", "/cablekit/action"])  # fmt: skip
    assert code == 0
    a, b = read_sequence(sim_sequence_dir), read_sequence(tmp_path / "seq")
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a[10].rgb, b[10].rgb)
    np.testing.assert_array_equal(a[10].depth, b[10].depth)
