import json
import tracemalloc

import cv2
import numpy as np
import pytest

from cablekit.errors import FormatError, InputError
from cablekit.io import (
    CMCorDataset,
    SequenceWriter,
    read_annotation,
    read_flo,
    read_multigrasp,
    read_sequence,
    write_annotation,
    write_flo,
    write_multigrasp,
    write_sequence,
)
from cablekit.sequence import Frame, ImageCrop, SequenceMetadata, in_memory_sequence

W, H = 32, 24


def _metadata():
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 1.0]
    return SequenceMetadata(
        image_size=(W, H),
        camera_matrix=np.array([[30.0, 0, 16], [0, 31.0, 12], [0, 0, 1]]),
        robot_base_to_camera_transform=T,
        gripper_depth=0.95,
        focal_length=30.5,
        crop=ImageCrop((4, 2), (20, 16), 1.5),
        poor_arm_masks=True,
    )


def _frames(n, rng):
    frames = []
    for i in range(n):
        depth = rng.uniform(0.5, 2.0, (H, W)).astype(np.float32)
        depth[0, 0] = 0.0
        frames.append(
            Frame(
                i,
                rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
                depth=depth,
                arm_mask=rng.random((H, W)) > 0.5,
                gripper_position=rng.normal(size=3),
                action=[-1, 0, 0, 1, 1, -1][i % 6],
            )
        )
    return frames


def _write(tmp_path, n=6, seed=0):
    rng = np.random.default_rng(seed)
    frames = _frames(n, rng)
    grasped = np.zeros((H, W), bool)
    grasped[10:14, 5:20] = True
    seq = in_memory_sequence("seq_a", frames, _metadata(), grasped)
    path = tmp_path / "motion_correlation_buffers" / "seq_a"
    write_sequence(path, seq)
    return path, frames, grasped


def test_round_trip_with_every_optional_field(tmp_path):
    path, frames, grasped = _write(tmp_path)
    seq = read_sequence(path)
    assert len(seq) == 6 and seq.name == "seq_a"
    meta = seq.metadata
    assert meta.image_size == (W, H)
    np.testing.assert_allclose(meta.camera_matrix, _metadata().camera_matrix)
    assert meta.gripper_depth == 0.95 and meta.focal_length == 30.5 and meta.poor_arm_masks is True
    assert meta.crop == ImageCrop((4, 2), (20, 16), 1.5)
    np.testing.assert_array_equal(seq.grasped_segment, grasped)
    for f, g in zip(frames, seq, strict=True):
        np.testing.assert_array_equal(g.rgb, f.rgb)
        np.testing.assert_allclose(g.depth, np.round(f.depth * 1000) / 1000, atol=1e-6)
        assert g.depth[0, 0] == 0.0
        np.testing.assert_array_equal(g.arm_mask, f.arm_mask)
        np.testing.assert_allclose(g.gripper_position, f.gripper_position)
        assert g.action == f.action
    # colour order on disk is BGR as OpenCV writes it
    on_disk = cv2.imread(str(path / "rgb_00000000.png"))
    np.testing.assert_array_equal(on_disk[..., ::-1], frames[0].rgb)
    assert seq.camera.world_T_camera[2, 3] == -1.0


def _corrupt(tmp_path, edit):
    path, _, _ = _write(tmp_path)
    edit(path)
    return path


def test_missing_actions_file(tmp_path):
    path = _corrupt(tmp_path, lambda p: (p / "actions_gripper.json").unlink())
    with pytest.raises(FormatError, match=r"actions_gripper\.json: missing"):
        read_sequence(path)


def _edit_json(key, value=None, delete=False):
    def edit(p):
        data = json.loads((p / "actions_gripper.json").read_text())
        if delete:
            del data[key]
        else:
            data[key] = value
        (p / "actions_gripper.json").write_text(json.dumps(data))

    return edit


def test_missing_key(tmp_path):
    path = _corrupt(tmp_path, _edit_json("ee_point_buffer", delete=True))
    with pytest.raises(FormatError, match="missing key 'ee_point_buffer'"):
        read_sequence(path)


def test_list_length_differs_from_image_count(tmp_path):
    path = _corrupt(tmp_path, _edit_json("action_buffer", [0, 0, 0, 1, 1]))
    with pytest.raises(FormatError, match="action_buffer has 5 entries but ee_point_buffer has 6"):
        read_sequence(path)
    data = json.loads((path / "actions_gripper.json").read_text())
    data["action_buffer"] = [0] * 7
    data["ee_point_buffer"] = data["ee_point_buffer"] + [[0, 0, 0]]
    (path / "actions_gripper.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"rgb_00000006\.png is missing"):
        read_sequence(path)


def test_gap_in_numbering(tmp_path):
    path = _corrupt(tmp_path, lambda p: (p / "depth_00000003.png").unlink())
    with pytest.raises(FormatError, match=r"depth_00000003\.png is missing"):
        read_sequence(path)


def test_unreadable_image(tmp_path):
    path = _corrupt(tmp_path, lambda p: (p / "rgb_00000002.png").write_bytes(b"not an image"))
    with pytest.raises(FormatError, match=r"rgb_00000002\.png: not a PNG"):
        read_sequence(path)


def test_truncated_image_fails_when_loaded(tmp_path):
    def truncate(p):
        data = (p / "rgb_00000004.png").read_bytes()
        (p / "rgb_00000004.png").write_bytes(data[:40])

    seq = read_sequence(_corrupt(tmp_path, truncate))
    with pytest.raises(FormatError, match=r"rgb_00000004\.png: unreadable or corrupt"):
        seq[4]


def test_wrongly_sized_image(tmp_path):
    path = _corrupt(
        tmp_path, lambda p: cv2.imwrite(str(p / "arm_00000001.png"), np.zeros((H, W + 1), np.uint8))
    )
    with pytest.raises(
        FormatError, match=rf"arm_00000001\.png: image is {W + 1}x{H}, expected {W}x{H}"
    ):
        read_sequence(path)


def test_depth_not_16_bit(tmp_path):
    path = _corrupt(
        tmp_path, lambda p: cv2.imwrite(str(p / "depth_00000005.png"), np.zeros((H, W), np.uint8))
    )
    with pytest.raises(FormatError, match=r"depth_00000005\.png: depth must be 16-bit"):
        read_sequence(path)


def test_not_a_folder(tmp_path):
    with pytest.raises(FormatError, match="not a sequence folder"):
        read_sequence(tmp_path / "nope")


def test_lazy_loading_memory_does_not_grow_with_length(tmp_path):
    rng = np.random.default_rng(3)
    h, w = 120, 160
    meta = SequenceMetadata(image_size=(w, h))
    path = tmp_path / "long"
    with SequenceWriter(path, meta) as writer:
        for i in range(60):
            writer.add(Frame(i, rng.integers(0, 256, (h, w, 3), dtype=np.uint8), action=0))
    seq = read_sequence(path)
    frame_bytes = h * w * 3

    def peak_over(n):
        tracemalloc.start()
        for i, frame in enumerate(seq):
            if i == n:
                break
            del frame
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return peak

    short, long_ = peak_over(5), peak_over(60)
    assert long_ < 10 * frame_bytes  # holding all 60 frames would take 60 frame sizes
    assert long_ < short + 3 * frame_bytes


def test_writer_failure_leaves_nothing_behind(tmp_path):
    meta = SequenceMetadata(image_size=(W, H))
    path = tmp_path / "half"
    with pytest.raises(RuntimeError), SequenceWriter(path, meta) as writer:
        writer.add(Frame(0, np.zeros((H, W, 3), np.uint8)))
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_annotations_dataset_and_multigrasp(tmp_path):
    _write(tmp_path)
    mask = np.zeros((H, W), bool)
    mask[3:9, 2:30] = True
    write_annotation(tmp_path, "test", "seq_a", 5, mask)
    ann = read_annotation(tmp_path, "seq_a")
    assert ann.split == "test" and ann.index == 5
    np.testing.assert_array_equal(ann.mask, mask)
    ds = CMCorDataset(tmp_path)
    (ds.buffers / ".seq_b.xyz.tmp").mkdir()  # an unfinished write is not listed
    assert ds.sequence_names() == ["seq_a"]
    assert ds.split_names("test") == ["seq_a"] and ds.split_names("validation") == []
    assert ds.multigrasp_groups() == []
    write_multigrasp(tmp_path / "multigrasp_sequences.json", [["seq_a", "seq_c"]])
    assert read_multigrasp(tmp_path / "multigrasp_sequences.json") == [["seq_a", "seq_c"]]
    (tmp_path / "bad.json").write_text('{"a": 1}')
    with pytest.raises(FormatError, match="list of lists"):
        read_multigrasp(tmp_path / "bad.json")
    with pytest.raises(FormatError, match="not a CMCor dataset"):
        CMCorDataset(tmp_path / "motion_correlation_buffers")


def test_flo_round_trip_and_unknown_values(tmp_path):
    rng = np.random.default_rng(4)
    flow = rng.normal(size=(5, 7, 2)).astype(np.float32)
    valid = rng.random((5, 7)) > 0.3
    write_flo(tmp_path / "f.flo", flow, valid)
    back, v = read_flo(tmp_path / "f.flo")
    np.testing.assert_array_equal(v, valid)
    np.testing.assert_array_equal(back[valid], flow[valid])
    assert np.all(back[~valid] == 0)
    (tmp_path / "g.flo").write_bytes(b"PIEH" + np.array([7, 5], "<i4").tobytes() + b"\0" * 8)
    with pytest.raises(FormatError, match="header says 7x5"):
        read_flo(tmp_path / "g.flo")


def test_compressed_flow_error_bound_validity_and_bad_files(tmp_path):
    from cablekit.io import read_flow_file, read_flow_npz, write_flow_npz
    from cablekit.io.flo import flow_step

    rng = np.random.default_rng(4)
    for scale, width in ((0.3, 13), (40.0, 64), (900.0, 9)):
        flow = (rng.normal(size=(7, width, 2)) * scale).astype(np.float32)
        valid = rng.random((7, width)) > 0.2
        flow[0, 0] = np.nan  # not finite: stored as unknown
        step = write_flow_npz(tmp_path / "f.npz", flow, valid)
        assert step == flow_step(float(np.abs(flow[valid & np.isfinite(flow).all(2)]).max()))
        back, v = read_flow_file(tmp_path / "f.npz")
        assert back.dtype == np.float32 and back.shape == flow.shape
        np.testing.assert_array_equal(v, valid & np.isfinite(flow).all(axis=2))
        assert np.abs(back[v] - flow[v]).max() <= step / 2 + 1e-6 * scale
        assert np.all(back[~v] == 0)
    assert flow_step(40.0) == 2.0**-9 and flow_step(100.0) == 2.0**-8 and flow_step(5.0) == 2.0**-12
    assert flow_step(0.0) == 2.0**-12 and flow_step(1000.0) == 2.0**-5
    # mostly static flow compresses far below the 8 bytes per pixel of .flo
    flow = np.zeros((360, 640, 2), np.float32)
    flow[100:140, 200:400] = rng.normal(size=(40, 200, 2)) * 5
    write_flow_npz(tmp_path / "s.npz", flow)
    write_flo(tmp_path / "s.flo", flow)
    assert (tmp_path / "s.npz").stat().st_size < 0.05 * (tmp_path / "s.flo").stat().st_size
    # bad files: one-line FormatError naming the file
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(FormatError, match=r"bad\.npz: not a cablekit compressed flow file"):
        read_flow_npz(tmp_path / "bad.npz")
    np.savez_compressed(tmp_path / "other.npz", flow=np.zeros((2, 2, 2)))
    with pytest.raises(FormatError, match=r"other\.npz"):
        read_flow_npz(tmp_path / "other.npz")
    with pytest.raises(InputError, match="expected \\(H, W, 2\\)"):
        write_flow_npz(tmp_path / "x.npz", np.zeros((3, 3)))
