import json

import numpy as np

from cablekit.cli import main
from cablekit.io import write_sequence
from cablekit.sequence import Frame, SequenceMetadata, in_memory_sequence


def _sequence(tmp_path):
    rgb = np.zeros((8, 10, 3), np.uint8)
    xs = [0, 0, 0.0012, 0.0023, 0.0025, 0.0034, 0, 0, 0]
    acts = [-1, 0, 0, 0, 0, 0, -1, -1, -1]
    frames = [
        Frame(i, rgb, gripper_position=np.array([x, 0, 0.5]), action=a)
        for i, (x, a) in enumerate(zip(xs, acts, strict=True))
    ]
    T = np.eye(4)
    T[2, 3] = 0.5
    meta = SequenceMetadata(
        (10, 8),
        camera_matrix=np.array([[9.0, 0, 5], [0, 9, 4], [0, 0, 1]]),
        robot_base_to_camera_transform=T,
    )
    path = tmp_path / "s1"
    write_sequence(path, in_memory_sequence("s1", frames, meta))
    return path


def test_info_json(tmp_path, capsys):
    path = _sequence(tmp_path)
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 9 and info["target_index"] == 8
    assert info["actions"][0]["images"] == 5 and info["actions"][0]["samples_kept"] == 4
    assert info["gripper_depth_m"] == 1.0
    assert "depth images" in info["missing"] and "camera_matrix" not in info["missing"]


def test_info_text_and_user_error(tmp_path, capsys):
    path = _sequence(tmp_path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "4 samples kept" in out and "1.000 m" in out
    assert main(["info", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a sequence folder" in err[0]
