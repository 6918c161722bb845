"""export-bag then import-bag without options gives back the same sequence and segmentation;
the two commands' stamps and help."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from tiny_sim import tiny_sequence_dir

from cablekit.cli import main
from cablekit.io import read_sequence
from cablekit.io.bags import INFO_TOPIC, open_bag
from cablekit.io.bags_import import import_bag
from cablekit.io.bags_info import ImportRequest, read_export_info, resolve_import
from cablekit.io.bags_read import IMPORT_REPORT_FILE, BagTopics, ImportConfig
from cablekit.io.bags_write import TOPICS, SequenceBagOptions, write_sequence_bag
from cablekit.io.cmcor import ACTIONS_FILE, GRASPED_SEGMENT_FILE

#: MCor without the model prior: the tiny sequence's 1 px cable is below what the model sees.
PLAIN = ("--prior", "none")


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    """The tiny simulated sequence (64x36, 68 images, two actions, crop 22,5,26,24 x 1.5)."""
    return tiny_sequence_dir(tmp_path_factory)


def _bag(tmp_path: Path, storage: str) -> Path:
    return tmp_path / {"mcap": "b.mcap", "sqlite3": "b", "ros1": "b.bag"}[storage]


def _same_files(a: Path, b: Path, pattern: str) -> list[str]:
    names = sorted(p.name for p in a.glob(pattern))
    assert names and names == sorted(p.name for p in b.glob(pattern))
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    return names


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_export_then_plain_import_restores_the_sequence(source, tmp_path, storage, capsys):
    bag = _bag(tmp_path, storage)
    assert main(["export-bag", str(source), "--out", str(bag), "--storage", storage,
                 "--stamp", "1234.5"]) == 0  # fmt: skip
    again = tmp_path / "again"
    assert main(["import-bag", str(bag), "--out", str(again)]) == 0
    out = capsys.readouterr().out
    assert "68 of 68 colour images kept (dropped: none); actions [0, 1] from /cablekit/action" in out
    assert f"restored the topics, crop and metadata export-bag recorded of sequence {source.name}" in out
    # actions, gripper positions, camera matrix and transform, crop 22,5,26,24 x 1.5: all exact
    original = json.loads((source / ACTIONS_FILE).read_text())
    assert json.loads((again / ACTIONS_FILE).read_text()) == original
    assert original["crop_origin"] == [22, 5] and original["scale_factor"] == 1.5
    for kind in ("rgb", "depth", "arm"):
        assert len(_same_files(source, again, f"{kind}_*.png")) == 68
    assert (again / GRASPED_SEGMENT_FILE).read_bytes() == (source / GRASPED_SEGMENT_FILE).read_bytes()
    stamps = json.loads((again / IMPORT_REPORT_FILE).read_text())["stamps_ns"]
    assert stamps[0] == 1_234_500_000_000 and stamps[1] - stamps[0] == 33_333_333


def test_segmentation_of_the_round_trip_is_byte_identical(source, tmp_path):
    bag = tmp_path / "b.mcap"
    assert main(["export-bag", str(source), "--out", str(bag)]) == 0
    again = tmp_path / "again" / source.name  # the same name: the overlay's title shows it
    assert main(["import-bag", str(bag), "--out", str(again)]) == 0
    a, b = tmp_path / "seg_original", tmp_path / "seg_again"
    assert main(["segment", str(source), "--out", str(a), *PLAIN]) == 0
    assert main(["segment", str(again), "--out", str(b), *PLAIN]) == 0
    pngs = _same_files(a, b, "*.png")
    assert {"mask_action_00.png", "mask_action_01.png", "votes.png", "overlay.png"} <= set(pngs)
    for name in sorted(p.name for p in a.glob("*.npz")):
        za, zb = np.load(a / name), np.load(b / name)
        assert za.files == zb.files
        for key in za.files:
            assert za[key].dtype == zb[key].dtype and za[key].tobytes() == zb[key].tobytes()
    votes = json.loads((b / "result.json").read_text())["votes"]
    assert votes == json.loads((a / "result.json").read_text())["votes"]
    assert votes["union_pixels"] > 0


def test_ignoring_the_export_info_imports_a_plain_recording(source, tmp_path, capsys):
    """Without the export info only the colour topic, camera info and TF are read."""
    bag = tmp_path / "b.mcap"
    assert main(["export-bag", str(source), "--out", str(bag)]) == 0
    code = main(["import-bag", str(bag), "--out", str(tmp_path / "plain"), "--ignore-export-info"])
    assert code == 2
    assert capsys.readouterr().err.strip().endswith(
        f"--color: needed for {bag}, which cablekit export-bag did not record (see --list for its topics)"
    )
    assert main(["import-bag", str(bag), "--out", str(tmp_path / "plain"), "--ignore-export-info",
                 "--color", "/camera/color/image_raw"]) == 0  # fmt: skip
    plain = read_sequence(tmp_path / "plain")
    assert plain[0].arm_mask is None and plain[0].depth is None
    assert plain.metadata.crop is None and plain.grasped_segment is None
    # an option given wins over the export info; the rest is still restored
    assert main(["import-bag", str(bag), "--out", str(tmp_path / "crop"), "--crop", "1,2,30,20"]) == 0
    cropped = read_sequence(tmp_path / "crop")
    assert cropped.metadata.crop.origin == (1, 2) and cropped.metadata.crop.size == (30, 20)
    assert cropped.metadata.crop.scale_factor == 1.0 and cropped[0].arm_mask is not None


def test_list_names_the_export(source, tmp_path, capsys):
    bag = tmp_path / "b.mcap"
    assert main(["export-bag", str(source), "--out", str(bag)]) == 0
    capsys.readouterr()
    assert main(["import-bag", str(bag), "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == (
        f"recorded by cablekit export-bag from sequence {source.name} (68 frames): "
        f"cablekit import-bag {bag} --out DIR restores it"
    )
    assert any(line.split()[0] == "/cablekit/grasped_cable" for line in lines)
    with open_bag(bag) as reader:
        info = read_export_info(reader, bag)
        assert INFO_TOPIC in reader.topics
    assert info.frames == 68 and info.topics.arm_mask == "/cablekit/arm_mask"
    assert info.tf_frames.camera == "camera_color_optical_frame"
    config = resolve_import(bag, ImportRequest(scale_factor=2.0))
    assert config.crop.origin == (22, 5) and config.crop.scale_factor == 2.0
    assert config.topics.depth == "/camera/aligned_depth_to_color/image_raw"


@pytest.fixture(scope="module")
def original_segmentation(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("seg") / "orig"
    assert main(["segment", str(source), "--out", str(out), *PLAIN]) == 0
    return out


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "ros1"])
def test_segment_imported_copy_same_result(source, original_segmentation, tmp_path, storage):
    """Imported with the topics named, the copy segments like the original (to round-off)."""
    sim_sequence = read_sequence(source)
    bag = write_sequence_bag(sim_sequence, _bag(tmp_path, storage), SequenceBagOptions(storage))
    roles = ("colour", "camera_info", "depth", "arm_mask", "actions")
    topics = BagTopics(**{role: TOPICS[role] for role in roles})
    import_bag(bag, tmp_path / "seq", ImportConfig(topics, crop=sim_sequence.metadata.crop))
    assert main(["segment", str(tmp_path / "seq"), "--out", str(tmp_path / "res"), *PLAIN]) == 0
    a, b = original_segmentation, tmp_path / "res"
    for f in ("votes.png", "mask_action_00.png", "mask_action_01.png"):
        assert (a / f).read_bytes() == (b / f).read_bytes()
    for f in ("action_00.npz", "action_01.npz"):
        za, zb = np.load(a / f), np.load(b / f)
        for key in za.files:
            np.testing.assert_allclose(za[key], zb[key], rtol=1e-9, atol=1e-12)  # transform round-off
    votes = json.loads((b / "result.json").read_text())["votes"]
    assert votes == json.loads((a / "result.json").read_text())["votes"]
    assert votes["union_pixels"] > 0


@pytest.mark.parametrize("stamp", ["nan", "inf", "-1", "1e20"])
def test_export_refuses_stamps_outside_ros_time(source, tmp_path, capsys, stamp):
    out = tmp_path / "x.mcap"
    code = main(["export-bag", str(source), "--out", str(out), "--stamp", stamp])
    assert code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"cablekit export-bag: error: --stamp: expected Unix seconds in 0..2147483647, got {float(stamp)!r}"
    ]
    assert not out.exists()


def test_help_names_the_arguments(capsys):
    for command in ("export-bag", "import-bag"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
    lines = [line.strip() for line in capsys.readouterr().out.splitlines()]
    assert "--out FILE" in lines[0] and "RESULT [RESULT ...]" in lines
    assert "--out DIR             sequence folder to write (replaced if a sequence)" in lines
    assert "[--keep-distortion]" in lines and "BAG" in lines  # the usage ends: BAG
    assert any(line.startswith("BAG ") and "rosbag2 folder" in line for line in lines)
