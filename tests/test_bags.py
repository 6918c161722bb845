"""ROS bags: a simulated sequence written with rosbags (ROS 2 sqlite3, ROS 2 MCAP, ROS 1), imported back."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("rosbags")

from tiny_sim import tiny_sequence_dir

from cablekit.action_detection import ActionDetectionConfig, detect_actions
from cablekit.cli import main
from cablekit.errors import FormatError, InputError
from cablekit.io import read_sequence
from cablekit.io.bags import list_topics
from cablekit.io.bags_import import import_bag
from cablekit.io.bags_read import IMPORT_REPORT_FILE, BagTopics, ImportConfig, TfFrames
from cablekit.io.bags_sync import TfTree, match_nearest
from cablekit.io.bags_write import (
    TOPICS,
    FrameStamps,
    SequenceBagOptions,
    default_stamps,
    write_sequence_bag,
)
from cablekit.sequence import Frame, SequenceMetadata, in_memory_sequence

ALL_TOPICS = BagTopics(
    colour=TOPICS["colour"],
    camera_info=TOPICS["camera_info"],
    depth=TOPICS["depth"],
    arm_mask=TOPICS["arm_mask"],
    actions=TOPICS["actions"],
)


@pytest.fixture(scope="session")
def sim_sequence(tmp_path_factory):
    """A tiny simulated sequence (64x36, 4 frames per period), made once per process."""
    return read_sequence(tiny_sequence_dir(tmp_path_factory))


def _bag_name(storage: str) -> str:
    return "rec.bag" if storage == "ros1" else "rec"


def assert_same_sequence(original, imported, frames=None) -> None:
    """Images identical, gripper positions within 1e-6 m, actions identical."""
    frames = list(range(len(original))) if frames is None else frames
    assert len(imported) == len(frames)
    np.testing.assert_array_equal(imported.actions, original.actions[frames])
    np.testing.assert_allclose(
        imported.gripper_positions, original.gripper_positions[frames], atol=1e-6, rtol=0
    )
    for j, i in enumerate(frames):
        a, b = original[i], imported[j]
        np.testing.assert_array_equal(b.rgb, a.rgb)
        np.testing.assert_array_equal(b.depth, a.depth)
        np.testing.assert_array_equal(b.arm_mask, a.arm_mask)
    np.testing.assert_allclose(imported.metadata.camera_matrix, original.metadata.camera_matrix)
    np.testing.assert_allclose(
        imported.metadata.robot_base_to_camera_transform,
        original.metadata.robot_base_to_camera_transform,
        atol=1e-9,
    )


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "ros1"])
def test_round_trip_every_storage(sim_sequence, tmp_path, storage):
    bag = write_sequence_bag(sim_sequence, tmp_path / _bag_name(storage), SequenceBagOptions(storage))
    counts = {t.name: t.count for t in list_topics(bag)}
    n = len(sim_sequence)
    assert counts[TOPICS["colour"]] == n and counts[TOPICS["depth"]] == n
    assert counts[TOPICS["actions"]] == 4  # -1, 0, 1, -1
    report = import_bag(bag, tmp_path / "seq", ImportConfig(ALL_TOPICS))
    imported = read_sequence(tmp_path / "seq")
    assert_same_sequence(sim_sequence, imported)
    assert report.frames == n and sum(report.dropped.values()) == 0
    assert report.action_ids == [0, 1]
    saved = json.loads((tmp_path / "seq" / IMPORT_REPORT_FILE).read_text())
    assert saved["frames"] == n and len(saved["stamps_ns"]) == n


def test_actions_detected_from_trajectory(sim_sequence, tmp_path):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    topics = replace(ALL_TOPICS, actions=None)
    report = import_bag(bag, tmp_path / "seq", ImportConfig(topics))
    assert report.actions_source == "the gripper trajectory"
    np.testing.assert_array_equal(read_sequence(tmp_path / "seq").actions, sim_sequence.actions)


def test_jitter_and_a_dropped_depth_message(sim_sequence, tmp_path):
    """Depth stamps jittered by up to 8 ms, depth message 20 lost: frame 20 is dropped and reported."""
    n = len(sim_sequence)
    options = SequenceBagOptions(
        "sqlite3", compressed_colour=True, depth_encoding="32FC1", gripper="pose"
    )
    stamps = default_stamps(n, options)
    rng = np.random.default_rng(3)
    depth = stamps.colour_ns + rng.integers(-8_000_000, 8_000_000, n)
    depth[20] = -1
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", options, FrameStamps(stamps.colour_ns, depth))
    topics = replace(ALL_TOPICS, gripper_pose=TOPICS["gripper_pose"])
    report = import_bag(bag, tmp_path / "seq", ImportConfig(topics, tolerance=0.01))
    assert report.dropped["without depth within 10 ms"] == 1
    assert report.frames == n - 1 and report.colour_messages == n
    kept = [i for i in range(n) if i != 20]
    assert_same_sequence(sim_sequence, read_sequence(tmp_path / "seq"), kept)
    # a tolerance below the jitter drops more frames, and says so
    strict = import_bag(bag, tmp_path / "strict", ImportConfig(topics, tolerance=0.001))
    assert strict.dropped["without depth within 1 ms"] == int(np.sum(np.abs(depth - stamps.colour_ns)[depth >= 0] > 1_000_000)) + 1


def test_target_time_and_arm_free_target(sim_sequence, tmp_path):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    t_50 = 50 / 30.0
    report = import_bag(bag, tmp_path / "seq", ImportConfig(ALL_TOPICS, target_time=t_50))
    assert report.frames == 51 and report.dropped["after the target image"] == len(sim_sequence) - 51
    assert_same_sequence(sim_sequence, read_sequence(tmp_path / "seq"), list(range(51)))
    with pytest.raises(InputError, match="inside action 0"):
        import_bag(bag, tmp_path / "bad", ImportConfig(ALL_TOPICS, target_time=20 / 30.0))


def test_uncalibrated_camera_is_refused(sim_sequence, tmp_path):
    frames = [sim_sequence[i] for i in range(6)]
    meta = SequenceMetadata(image_size=(64, 36), camera_matrix=np.zeros((3, 3)))
    seq = in_memory_sequence("uncal", frames, meta)
    bag = write_sequence_bag(seq, tmp_path / "rec", SequenceBagOptions("mcap"))
    with pytest.raises(FormatError, match=r"camera_info: camera is uncalibrated \(K\[0\] == 0\)"):
        import_bag(bag, tmp_path / "seq", ImportConfig(ALL_TOPICS))
    assert not (tmp_path / "seq").exists()


def test_bad_inputs_name_the_topic(sim_sequence, tmp_path):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec.bag", SequenceBagOptions("ros1"))
    with pytest.raises(FormatError, match="topic /nope \\(depth\\): not in the bag"):
        import_bag(bag, tmp_path / "a", ImportConfig(replace(ALL_TOPICS, depth="/nope")))
    with pytest.raises(FormatError, match="topic /cablekit/arm_mask: depth encoding 'mono8'"):
        topics = replace(ALL_TOPICS, depth=TOPICS["arm_mask"], arm_mask=None)
        import_bag(bag, tmp_path / "a", ImportConfig(topics))
    with pytest.raises(InputError, match="given for both depth and arm_mask"):
        import_bag(bag, tmp_path / "a", ImportConfig(replace(ALL_TOPICS, depth=TOPICS["arm_mask"])))
    with pytest.raises(FormatError, match="topic /tf: TF frame 'wrist'"):
        import_bag(bag, tmp_path / "a", ImportConfig(ALL_TOPICS, frames=TfFrames(tool="wrist")))
    corrupt = tmp_path / "corrupt.bag"
    corrupt.write_bytes(bag.read_bytes()[: 40_000])
    with pytest.raises(FormatError, match=r"corrupt\.bag"):
        import_bag(corrupt, tmp_path / "a", ImportConfig(ALL_TOPICS))
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(InputError, match="was not written by cablekit"):
        import_bag(bag, tmp_path / "mine", ImportConfig(ALL_TOPICS))
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    assert not (tmp_path / "a").exists()


def test_corrupt_mcap_is_one_line_error(sim_sequence, tmp_path):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match=r"cut\.mcap"):
        import_bag(cut, tmp_path / "seq", ImportConfig(ALL_TOPICS))


def test_cli_list_and_import(sim_sequence, tmp_path, capsys):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    assert main(["import-bag", str(bag), "--list"]) == 0
    out = capsys.readouterr().out
    assert f"{TOPICS['colour']}" in out and "sensor_msgs/msg/Image" in out
    line = next(x for x in out.splitlines() if x.startswith("/tf_static"))
    assert line.split()[-1] == "1"
    code = main(
        ["import-bag", str(bag), "--out", str(tmp_path / "seq"), "--color", TOPICS["colour"],
         "--depth", TOPICS["depth"], "--arm-mask", TOPICS["arm_mask"]]
    )  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert f"{len(sim_sequence)} of {len(sim_sequence)} colour images kept" in out
    np.testing.assert_array_equal(read_sequence(tmp_path / "seq").actions, sim_sequence.actions)
    code = main(["import-bag", str(bag), "--out", str(tmp_path / "x"), "--color", "/missing"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "cablekit import-bag: error: topic /missing (colour): not in the bag (see --list)"


# --- units ----------------------------------------------------------------------------------


def test_match_nearest_pairs_each_partner_once():
    master = np.array([0, 100, 200, 300, 400])
    other = np.array([5, 98, 290, 310, 1000])
    np.testing.assert_array_equal(match_nearest(master, other, 20), [0, 1, -1, 2, -1])
    np.testing.assert_array_equal(match_nearest(master, other, 0), [-1, -1, -1, -1, -1])
    np.testing.assert_array_equal(match_nearest(master, np.array([], np.int64), 5), [-1] * 5)


def test_tf_chain_with_inverted_and_interpolated_edges():
    tree = TfTree()
    q_id = np.array([0.0, 0.0, 0.0, 1.0])
    q_z90 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    tree.add("base", "shoulder", 0, np.array([0.0, 0.0, 1.0]), q_z90, static=True)
    tree.add("shoulder", "tool", 0, np.array([1.0, 0.0, 0.0]), q_id, static=False)
    tree.add("shoulder", "tool", 100, np.array([3.0, 0.0, 0.0]), q_id, static=False)
    tree.add("camera", "base", 0, np.array([0.0, 0.0, -2.0]), q_id, static=True)
    T = tree.lookup("base", "tool", np.array([0, 50, 100, 200]), 10)
    np.testing.assert_allclose(T[0, :3, 3], [0.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(T[1, :3, 3], [0.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(T[2, :3, 3], [0.0, 3.0, 1.0], atol=1e-12)
    assert np.isnan(T[3]).all()  # 100 ns past the last sample, tolerance 10
    T = tree.lookup("camera", "tool", np.array([100]), 0)
    np.testing.assert_allclose(T[0, :3, 3], [0.0, 3.0, -1.0], atol=1e-12)
    with pytest.raises(InputError, match="'elbow' is not in the bag"):
        tree.lookup("base", "elbow", np.array([0]), 0)


def test_detect_actions_with_pauses_at_turning_points():
    """Approach, two back-and-forth actions (pausing at each turn) along other axes, retreat."""
    t = np.arange(400) / 50.0
    p = np.zeros((400, 3))
    p[:60, 2] = np.linspace(0.3, 0.0, 60)  # approach, one-way
    u = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    v = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    phase = np.linspace(0, 3 * 2 * np.pi, 100)
    stroke = 0.02 * np.clip(1.3 * np.sin(phase), -1, 1)  # flat tops: the arm stops
    p[80:180] = stroke[:, None] * u
    p[220:320] = stroke[:, None] * v
    p[340:] = np.linspace(0, 0.3, 60)[:, None] * np.array([0, 0, 1.0])  # retreat
    actions = detect_actions(p, t, ActionDetectionConfig())
    assert set(np.unique(actions)) == {-1, 0, 1}
    first0, last0 = np.flatnonzero(actions == 0)[[0, -1]]
    first1, last1 = np.flatnonzero(actions == 1)[[0, -1]]
    assert 79 <= first0 <= 81 and 177 <= last0 <= 180
    assert 219 <= first1 <= 221 and 317 <= last1 <= 320
    assert (actions[:70] == -1).all() and (actions[330:] == -1).all()
    # without merging across the pauses each turn-to-turn stroke is one-way: nothing is found
    none = detect_actions(p, t, ActionDetectionConfig(max_pause=0.0, min_reversals=1))
    assert (none == -1).all()


def _dot_sequence(K: np.ndarray, D: tuple, ideal: np.ndarray, size=(96, 64)):
    """Frames showing bright blobs where a lens with ``D`` (OpenCV's model) images the ideal pixels."""
    import cv2

    rays = np.column_stack([(ideal - K[:2, 2]) / np.diag(K)[:2], np.ones(len(ideal))])
    uv = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, np.asarray(D))[0].reshape(-1, 2)
    vv, uu = np.mgrid[0 : size[1], 0 : size[0]]
    glow = sum(np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / (2 * 1.2**2)) for u, v in uv)
    rgb = np.repeat((np.clip(glow, 0, 1) * 255).astype(np.uint8)[:, :, None], 3, axis=2)
    frames = [Frame(i, rgb, None, None, np.zeros(3), -1) for i in range(3)]
    return in_memory_sequence("dots", frames, SequenceMetadata(size, K)), uv


def _centroids(gray: np.ndarray, points: np.ndarray, radius: int = 4) -> np.ndarray:
    out = []
    for u, v in points:
        u0, v0 = round(u), round(v)
        patch = gray[v0 - radius : v0 + radius + 1, u0 - radius : u0 + radius + 1].astype(float)
        vv, uu = np.mgrid[v0 - radius : v0 + radius + 1, u0 - radius : u0 + radius + 1]
        out.append([(patch * uu).sum() / patch.sum(), (patch * vv).sum() / patch.sum()])
    return np.array(out)


@pytest.mark.parametrize("D", [(-0.28, 0.07, 0.001, -0.002, 0.0), (-0.2, 0.03, 0.0, 0.0, 0.0, 0.05, 0.01, 0.0)])
def test_distorted_images_are_undistorted(tmp_path, D):
    """Blobs recorded through a lens (plumb_bob, rational_polynomial) land on their ideal pixels."""
    K = np.array([[70.0, 0.0, 47.5], [0.0, 70.0, 31.5], [0.0, 0.0, 1.0]])
    ideal = np.array([[12.0, 9.0], [84.0, 10.0], [15.0, 55.0], [80.0, 54.0], [48.0, 32.0]])
    seq, distorted = _dot_sequence(K, D, ideal)
    assert np.abs(distorted - ideal).max() > 3  # the lens moves the corners by pixels
    bag = write_sequence_bag(seq, tmp_path / "rec", SequenceBagOptions("mcap", distortion=tuple(D)))
    topics = BagTopics(TOPICS["colour"], TOPICS["camera_info"])
    report = import_bag(bag, tmp_path / "seq", ImportConfig(topics))
    model = "rational_polynomial" if len(D) == 8 else "plumb_bob"
    assert report.undistorted.startswith(model)
    out = read_sequence(tmp_path / "seq")[0].rgb[:, :, 0]
    np.testing.assert_allclose(_centroids(out, ideal), ideal, atol=0.25)
    kept = import_bag(bag, tmp_path / "raw", ImportConfig(topics, undistort=False))
    assert kept.undistorted is None
    np.testing.assert_array_equal(read_sequence(tmp_path / "raw")[0].rgb, seq[0].rgb)


def test_unaligned_depth_is_registered_to_colour(tmp_path):
    """A tilted plane seen by a colour camera and an offset, lower-resolution depth camera."""
    from scipy.spatial.transform import Rotation

    from cablekit.io.bags import IMAGE_TYPE, TF_TYPE
    from cablekit.io.bags_write import (
        camera_info_message,
        image_message,
        open_bag_writer,
        transform_message,
    )

    Kc = np.array([[90.0, 0.0, 63.5], [0.0, 90.0, 47.5], [0.0, 0.0, 1.0]])  # 128 x 96
    Kd = np.array([[60.0, 0.0, 40.5], [0.0, 61.0, 29.5], [0.0, 0.0, 1.0]])  # 80 x 60
    colour_T_depth = np.eye(4)
    colour_T_depth[:3, :3] = Rotation.from_euler("xyz", [1.0, -2.0, 0.5], degrees=True).as_matrix()
    colour_T_depth[:3, 3] = [0.025, -0.004, 0.002]
    normal, offset = np.array([0.15, -0.1, 1.0]), 0.6  # plane n . x = offset, colour frame

    def plane_depth(K, size, T):
        """z-depth of the plane in a camera at colour_T_camera = T, by ray casting."""
        vv, uu = np.mgrid[0 : size[1], 0 : size[0]]
        rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones(uu.shape)], -1)
        n_cam = T[:3, :3].T @ normal
        d_cam = offset - normal @ T[:3, 3]
        return (d_cam / (rays @ n_cam)).astype(np.float32)

    truth = plane_depth(Kc, (128, 96), np.eye(4))
    depth_d = plane_depth(Kd, (80, 60), colour_T_depth)
    with open_bag_writer(tmp_path / "rec", "mcap") as w:
        for topic, msgtype in (("/color", IMAGE_TYPE), ("/color/info", "sensor_msgs/msg/CameraInfo"),
                               ("/depth", IMAGE_TYPE), ("/depth/info", "sensor_msgs/msg/CameraInfo"),
                               ("/tf_static", TF_TYPE), ("/tf", TF_TYPE)):  # fmt: skip
            w.add(topic, msgtype)
        hc = w.header(1_000, "color_optical")
        w.write("/tf_static", 1_000, transform_message(w, w.header(1_000, "color_optical"), "depth_optical", colour_T_depth))
        base_T_colour = np.eye(4)
        w.write("/tf_static", 1_000, transform_message(w, w.header(1_000, "base_link"), "color_optical", base_T_colour))
        for i in range(3):
            t = 1_000 + i * 33_000_000
            hc, hd = w.header(t, "color_optical"), w.header(t + 2_000_000, "depth_optical")
            w.write("/color", t, image_message(w, hc, np.full((96, 128, 3), 90, np.uint8), "rgb8"))
            w.write("/color/info", t, camera_info_message(w, hc, Kc, (128, 96)))
            mm = np.round(depth_d * 1000).astype(np.uint16)
            w.write("/depth", t + 2_000_000, image_message(w, hd, mm, "16UC1"))
            w.write("/depth/info", t + 2_000_000, camera_info_message(w, hd, Kd, (80, 60)))
            w.write("/tf", t, transform_message(w, w.header(t, "base_link"), "tool0", np.eye(4)))
    topics = BagTopics("/color", "/color/info", depth="/depth", depth_info="/depth/info")
    with pytest.raises(FormatError, match="is 80x60, expected 128x96"):
        import_bag(tmp_path / "rec", tmp_path / "a", ImportConfig(topics))
    import_bag(tmp_path / "rec", tmp_path / "seq", ImportConfig(topics, depth_aligned=False))
    got = read_sequence(tmp_path / "seq")[1].depth
    valid = got > 0
    assert valid.mean() > 0.8  # the depth camera sees a little less than the colour one
    inner = np.zeros_like(valid)
    inner[10:-10, 10:-10] = True
    err = np.abs(got - truth)[valid]
    assert np.median(err) < 0.002 and err.max() < 0.01  # mm quantisation and the pixel grid
    assert valid[inner].mean() > 0.99  # hairline gaps where neighbours differ in depth


def test_gripper_from_a_tf_chain_at_its_own_rate(tmp_path):
    """base_link -> arm (static, rotated) -> tool0 (100 Hz, linear motion); images at 30 Hz in between."""
    from scipy.spatial.transform import Rotation

    from cablekit.io.bags import IMAGE_TYPE, TF_TYPE
    from cablekit.io.bags_write import image_message, open_bag_writer, transform_message

    base_T_arm = np.eye(4)
    base_T_arm[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    base_T_arm[:3, 3] = [0.1, 0.0, 0.5]
    velocity = np.array([0.02, -0.01, 0.005])  # m/s in the arm frame
    t0 = 5_000_000_000
    with open_bag_writer(tmp_path / "rec.bag", "ros1") as w:
        w.add("/image", IMAGE_TYPE)
        w.add("/tf", TF_TYPE)
        w.add("/tf_static", TF_TYPE)
        w.write("/tf_static", t0, transform_message(w, w.header(t0, "base_link"), "arm", base_T_arm))
        for k in range(101):  # 1 s of TF at 100 Hz
            t = t0 + k * 10_000_000
            T = np.eye(4)
            T[:3, 3] = velocity * (k / 100)
            w.write("/tf", t, transform_message(w, w.header(t, "arm"), "tool0", T))
        image = np.zeros((8, 8, 3), np.uint8)
        stamps = [t0 + 3_000_000 + i * 33_333_333 for i in range(30)]
        for t in stamps:
            w.write("/image", t, image_message(w, w.header(t, "cam"), image, "rgb8"))
    report = import_bag(tmp_path / "rec.bag", tmp_path / "seq", ImportConfig(BagTopics("/image")))
    assert report.frames == 30 and report.camera_frame == "cam"
    seq = read_sequence(tmp_path / "seq")
    times = (np.array(stamps) - t0) / 1e9
    arm = velocity[None, :] * times[:, None]
    expected = arm @ base_T_arm[:3, :3].T + base_T_arm[:3, 3]
    np.testing.assert_allclose(seq.gripper_positions, expected, atol=1e-9)
    assert seq.metadata.robot_base_to_camera_transform is None  # no TF to the camera frame
    assert (seq.actions == -1).all()  # a one-way motion is no action


def test_cli_unaligned_depth_needs_its_camera_info(sim_sequence, tmp_path, capsys):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    code = main(["import-bag", str(bag), "--out", str(tmp_path / "seq"), "--color", TOPICS["colour"],
                 "--depth", TOPICS["depth"], "--depth-unaligned"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cablekit import-bag: error: --depth-unaligned: needs --depth and --depth-info (its CameraInfo)"]


def test_bag_writer_never_replaces_a_user_file(tmp_path):
    from cablekit.io.bags_write import open_bag_writer

    user = tmp_path / "notes.mcap"
    user.write_text("mine")
    with pytest.raises(InputError, match="exists and is not a cablekit export"):
        with open_bag_writer(user, "mcap"):
            pass
    assert user.read_text() == "mine"
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="lies below a file"):
        with open_bag_writer(tmp_path / "afile" / "b.mcap", "mcap"):
            pass


def test_a_cablekit_bag_folder_holding_a_user_file_is_not_replaced(sim_sequence, tmp_path):
    from cablekit.io.bags_write import check_bag_target, foreign_bag_files

    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    assert bag.is_dir() and foreign_bag_files(bag) == []
    check_bag_target(bag)  # cablekit's own bag, nothing else: may be replaced
    (bag / "notes.txt").write_text("mine")
    assert foreign_bag_files(bag) == ["notes.txt"]
    with pytest.raises(InputError, match=r"holds notes\.txt, which cablekit did not write"):
        write_sequence_bag(sim_sequence, bag, SequenceBagOptions("mcap"))
    assert (bag / "notes.txt").read_text() == "mine"


# --- recordings of robot drivers ------------------------------------------------------------


def test_target_time_counts_from_the_first_colour_image(sim_sequence, tmp_path):
    """The first colour image has no depth partner: 50/30 s after it is still image 50."""
    options = SequenceBagOptions("mcap")
    stamps = default_stamps(len(sim_sequence), options)
    depth = stamps.depth_ns.copy()
    depth[0] = -1
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", options, FrameStamps(stamps.colour_ns, depth))
    report = import_bag(bag, tmp_path / "seq", ImportConfig(ALL_TOPICS, target_time=50 / 30.0))
    assert report.dropped["without depth within 20 ms"] == 1
    assert report.frames == 50 and report.stamps_ns[-1] == stamps.colour_ns[50]
    assert_same_sequence(sim_sequence, read_sequence(tmp_path / "seq"), list(range(1, 51)))


def test_actions_are_detected_on_the_whole_gripper_stream(tmp_path):
    """Two actions with a one-frame rest between them; that frame's depth message is lost."""
    k = np.arange(1, 17)
    stroke, zero = 0.02 * np.sin(2 * np.pi * k / 8), np.zeros(16)
    rest = np.zeros((5, 3))
    positions = np.vstack([rest, np.column_stack([stroke, zero, zero]), np.zeros((1, 3)),
                           np.column_stack([zero, stroke, zero]), rest]) + np.array([0.4, 0.0, 0.3])  # fmt: skip
    expected = np.array([-1] * 4 + [0] * 17 + [1] * 17 + [-1] * 5)  # the rest frame 21 starts action 1
    image, depth_m = np.zeros((8, 8, 3), np.uint8), np.ones((8, 8), np.float32)
    frames = [Frame(i, image, depth_m, None, p, -1) for i, p in enumerate(positions)]
    seq = in_memory_sequence("rest", frames, SequenceMetadata((8, 8)))
    options = SequenceBagOptions("mcap")
    stamps = default_stamps(len(seq), options)
    depth = stamps.depth_ns.copy()
    depth[21] = -1
    bag = write_sequence_bag(seq, tmp_path / "rec", options, FrameStamps(stamps.colour_ns, depth))
    topics = BagTopics(TOPICS["colour"], depth=TOPICS["depth"])
    report = import_bag(bag, tmp_path / "seq", ImportConfig(topics))
    assert report.frames == 42 and report.action_ids == [0, 1]
    np.testing.assert_array_equal(read_sequence(tmp_path / "seq").actions, np.delete(expected, 21))
    # the kept frames alone show one merged run, which is no back-and-forth
    kept = np.delete(positions, 21, axis=0)
    assert (detect_actions(kept, np.delete(np.arange(43) / 30.0, 21)) == -1).all()


# --- robustness -----------------------------------------------------------------------------


@pytest.mark.parametrize("content", ["empty", "text"])
@pytest.mark.parametrize("mode", ["list", "import"])
def test_a_folder_that_is_no_bag(tmp_path, capsys, content, mode):
    folder = tmp_path / "D"
    folder.mkdir()
    if content == "text":
        (folder / "notes.txt").write_text("not a bag")
    rest = ["--list"] if mode == "list" else ["--out", str(tmp_path / "o"), "--color", TOPICS["colour"]]
    assert main(["import-bag", str(folder), *rest]) == 2
    held = "it is empty" if content == "empty" else "it holds notes.txt"
    assert capsys.readouterr().err.strip().splitlines() == [
        f"cablekit import-bag: error: {folder}: not a bag (a rosbag2 folder holds metadata.yaml "
        f"and a .mcap or .db3 file; {held})"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


@pytest.mark.parametrize(
    ("target", "why"),
    [("-5", "before the first"), ("1e8", "before the first"), ("3", "after the last"),
     ("1e12", "after the last"), ("nan", None)],
)  # fmt: skip
def test_target_times_outside_the_recording_are_refused(sim_sequence, tmp_path, capsys, target, why):
    bag = write_sequence_bag(sim_sequence, tmp_path / "rec", SequenceBagOptions("mcap"))
    code = main(["import-bag", str(bag), "--out", str(tmp_path / "o"), "--color", TOPICS["colour"],
                 "--target-time", target])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    if why is None:
        assert err == "cablekit import-bag: error: --target-time: expected seconds, got nan"
    else:
        assert err.startswith(f"cablekit import-bag: error: --target-time {float(target):g}: {why} colour image")
    assert not (tmp_path / "o").exists()
