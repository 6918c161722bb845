"""``cablekit flow`` end to end on a tiny sequence written with SequenceWriter."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.cli import main
from cablekit.flow.synthetic import textured_background
from cablekit.io import SequenceWriter, read_flo, read_image_rgb, write_flo
from cablekit.sequence import Frame, ImageCrop, SequenceMetadata

WIDTH, HEIGHT, FRAMES = 64, 48, 5


def frames_moving_right() -> list[Frame]:
    """Frames of a texture that moves 1 px to the left per frame; the last is the target.

    Image k shows the texture shifted so that ``image_k(p + (4 - k, 0)) = target(p)``.
    """
    texture = textured_background(np.random.default_rng(0), (WIDTH + 20, HEIGHT))
    texture = np.round(texture * 255).astype(np.uint8)
    frames = []
    for k in range(FRAMES):
        offset = 10 - (FRAMES - 1 - k)
        rgb = np.ascontiguousarray(texture[:, offset : offset + WIDTH])
        frames.append(Frame(k, rgb, gripper_position=np.array([0.001 * k, 0, 0]), action=0))
    return frames


def write_sequence_dir(path, crop=None, ground_truth=False):
    meta = SequenceMetadata(image_size=(WIDTH, HEIGHT), crop=crop)
    with SequenceWriter(path, meta) as writer:
        for frame in frames_moving_right():
            writer.add(frame)
        if ground_truth:
            for k in range(FRAMES):
                flow = np.zeros((HEIGHT, WIDTH, 2), np.float32)
                flow[..., 0] = FRAMES - 1 - k
                write_flo(writer.directory / "ground_truth" / f"flow_{k:08d}.flo", flow)
    return path


@pytest.fixture(scope="module")
def sequence_dir(tmp_path_factory):
    return write_sequence_dir(tmp_path_factory.mktemp("seq") / "tiny", ground_truth=True)


def test_flow_command_writes_side_by_side_pictures_and_flo_files(sequence_dir, tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["flow", str(sequence_dir), "--out", str(out), "--every", "2", "--save-flo"])
    assert status == 0
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == [f"flow_{k:08d}.{ext}" for k in (0, 2, 4) for ext in ("flo", "png")]
    picture = read_image_rgb(out / "flow_00000000.png")
    assert picture.shape == (HEIGHT, 2 * WIDTH, 3)
    frame0 = frames_moving_right()[0].rgb
    np.testing.assert_array_equal(picture[:, :WIDTH], frame0)
    flow, valid = read_flo(out / "flow_00000000.flo")
    assert valid.all()
    # Image 0 is the target shifted by 4 px: the flow points 4 px right.
    np.testing.assert_allclose(np.median(flow[8:-8, 8:-8].reshape(-1, 2), axis=0), [4, 0], atol=0.2)
    target_flow, _ = read_flo(out / "flow_00000004.flo")
    assert np.abs(target_flow).max() < 0.1  # the target against itself
    assert "wrote 3 flow images" in capsys.readouterr().out


def test_flow_command_frames_flow_only_and_fixed_scale(sequence_dir, tmp_path):
    out = tmp_path / "out"
    args = ["flow", str(sequence_dir), "--out", str(out), "--frames", "3,1", "--flow-only"]
    assert main([*args, "--max-magnitude", "8"]) == 0
    assert sorted(p.name for p in out.glob("flow_*")) == ["flow_00000001.png", "flow_00000003.png"]
    coding = read_image_rgb(out / "flow_00000003.png")
    assert coding.shape == (HEIGHT, WIDTH, 3)
    # 1 px to the right of 8 px full scale: pale red (R 255, G and B ~ 224).
    r, g, b = np.median(coding[10:-10, 10:-10].reshape(-1, 3), axis=0)
    assert r == 255 and 210 <= g <= 235 and 210 <= b <= 235


def test_flow_command_oracle_reproduces_the_ground_truth(sequence_dir, tmp_path):
    out = tmp_path / "out"
    args = ["flow", str(sequence_dir), "--out", str(out), "--flow", "oracle", "--frames", "1"]
    assert main([*args, "--save-flo"]) == 0
    flow, _ = read_flo(out / "flow_00000001.flo")
    np.testing.assert_array_equal(flow[..., 0], 3.0)


def test_flow_command_uses_the_sequence_crop(tmp_path):
    crop = ImageCrop(origin=(8, 6), size=(40, 30), scale_factor=1.5)
    seq = write_sequence_dir(tmp_path / "cropped", crop=crop)
    out = tmp_path / "out"
    assert main(["flow", str(seq), "--out", str(out), "--frames", "0", "--save-flo"]) == 0
    flow, valid = read_flo(out / "flow_00000000.flo")
    assert valid.sum() == 40 * 30 and valid[6:36, 8:48].all()
    assert not flow[~valid].any()
    np.testing.assert_allclose(np.median(flow[12:30, 14:42, 0]), 4.0, atol=0.3)
    assert main(["flow", str(seq), "--out", str(out), "--frames", "0", "--no-crop"]) == 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--frames", "0,9"], "--frames: index 9"),
        (["--frames", "a"], "--frames: expected comma-separated integers"),
        (["--every", "0"], "--every"),
        (["--flow", "farneback", "--preset", "fast"], "--preset: does not apply"),
        (["--max-magnitude", "-1"], "--max-magnitude"),
        (["--flow", "raft", "--weights", "missing.pth"], "missing.pth"),
    ],
)
def test_flow_command_user_mistakes_exit_2_with_one_line(
    sequence_dir, tmp_path, capsys, extra, message
):
    status = main(["flow", str(sequence_dir), "--out", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_flow_command_missing_sequence_folder_exits_2(tmp_path, capsys):
    missing = tmp_path / "no_such_sequence"
    assert main(["flow", str(missing), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "no_such_sequence" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
