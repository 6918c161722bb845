"""``cablekit mask``: outputs at the input's size, folders, bad input, foreign files."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablekit.cli import main
from cablekit.io import write_mask
from cablekit.io.mask_outputs import RECORD_FILE, RECORD_KIND
from cablekit.io.outputs import is_cablekit_png


def _image(path, h=48, w=64, seed=0):
    rgb = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    cv2.imwrite(str(path), rgb)
    return path


def test_single_image_with_probability_and_overlay(tmp_path, capsys):
    src = _image(tmp_path / "photo.jpg", 50, 70)
    out = tmp_path / "out"
    assert main(["mask", str(src), "--out", str(out), "--probability", "--overlay"]) == 0
    mask = cv2.imread(str(out / "photo.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (50, 70) and mask.dtype == np.uint8
    assert set(np.unique(mask)) <= {0, 255}
    prob = cv2.imread(str(out / "photo_probability.png"), cv2.IMREAD_UNCHANGED)
    assert prob.shape == (50, 70)
    assert np.array_equal(mask == 255, prob > 127) or np.mean((mask == 255) != (prob > 127)) < 0.01
    assert cv2.imread(str(out / "photo_overlay.png")).shape == (50, 70, 3)
    assert not (out / RECORD_FILE).exists()  # ownership is the PNGs' cablekit chunk
    assert all(is_cablekit_png(p) for p in out.iterdir())
    assert "wrote 1 mask" in capsys.readouterr().out


def test_folder_keeps_foreign_files_and_reruns(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    _image(src / "a.png", seed=1)
    _image(src / "b.JPG", seed=2)
    (src / "notes.txt").write_text("not an image")
    grey = np.full((30, 40), 90, np.uint8)
    cv2.imwrite(str(src / "grey.png"), grey)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["mask", str(src), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["a.png", "b.png", "grey.png", "keep.txt"]
    )
    assert cv2.imread(str(out / "grey.png"), cv2.IMREAD_UNCHANGED).shape == (30, 40)
    # a second run replaces only its own outputs
    assert main(["mask", str(src), "--out", str(out)]) == 0
    assert (out / "keep.txt").read_text() == "mine"


def test_foreign_file_of_the_same_name_is_not_overwritten(tmp_path, capsys):
    src = _image(tmp_path / "a.png")
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.png").write_bytes(b"someone else's")
    assert main(["mask", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "refusing to overwrite" in err[0]
    assert (out / "a.png").read_bytes() == b"someone else's"
    # writing into the input folder never overwrites the input
    assert main(["mask", str(src), "--out", str(tmp_path)]) == 2


def test_outputs_are_checked_before_any_work_and_cablekit_pngs_are_replaced(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    _image(src / "a.png", seed=1)
    _image(src / "b.png", seed=2)
    out = tmp_path / "out"
    out.mkdir()
    (out / "b_overlay.png").write_bytes(b"not ours")
    assert main(["mask", str(src), "--out", str(out), "--overlay"]) == 2
    assert "b_overlay.png: exists and was not written by cablekit mask" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["b_overlay.png"]  # a.png not written either
    # a PNG another cablekit command wrote is cablekit's own: replaced
    (out / "b_overlay.png").unlink()
    write_mask(out / "a.png", np.ones((4, 4), bool))
    assert main(["mask", str(src), "--out", str(out)]) == 0
    assert cv2.imread(str(out / "a.png"), cv2.IMREAD_UNCHANGED).shape == (48, 64)


def test_folder_of_an_earlier_version_with_its_record(tmp_path):
    src = _image(tmp_path / "a.png")
    out = tmp_path / "out"
    out.mkdir()
    cv2.imwrite(str(out / "a_probability.png"), np.zeros((4, 4), np.uint8))  # no cablekit chunk
    record = {"kind": RECORD_KIND, "files": ["a.png", "a_probability.png"]}
    (out / RECORD_FILE).write_text(json.dumps(record))
    assert main(["mask", str(src), "--out", str(out), "--probability"]) == 0
    assert cv2.imread(str(out / "a_probability.png"), cv2.IMREAD_UNCHANGED).shape == (48, 64)
    (out / RECORD_FILE).write_text("[1, 2]")
    assert main(["mask", str(src), "--out", str(out)]) == 2


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("broken.png", b"\x89PNG\r\n\x1a\n garbage", "broken.png: unreadable or corrupt"),
        ("photo.bmp", b"BM", "unsupported image type"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, name, content, message):
    bad = tmp_path / name
    bad.write_bytes(content)
    assert main(["mask", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_missing_input_and_bad_threshold(tmp_path, capsys):
    assert main(["mask", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    _image(tmp_path / "a.png")
    assert (
        main(["mask", str(tmp_path / "a.png"), "--out", str(tmp_path / "o"), "--threshold", "1.5"])
        == 2
    )
    assert "--threshold" in capsys.readouterr().err
    bad_width = ["--working-width", "8"]
    assert main(["mask", str(tmp_path / "a.png"), "--out", str(tmp_path / "o"), *bad_width]) == 2
    assert "--working-width" in capsys.readouterr().err
    full = ["--working-width", "0"]
    assert main(["mask", str(tmp_path / "a.png"), "--out", str(tmp_path / "o"), *full]) == 0
    assert (tmp_path / "o" / "a.png").is_file()


def test_out_naming_a_png_file_writes_that_file(tmp_path, capsys):
    src = _image(tmp_path / "board.png", 40, 60)
    out = tmp_path / "board_mask.png"
    assert main(["mask", str(src), "--out", str(out), "--overlay"]) == 0
    assert out.is_file() and is_cablekit_png(out)
    assert cv2.imread(str(out), cv2.IMREAD_UNCHANGED).shape == (40, 60)
    assert (tmp_path / "board_mask_overlay.png").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "board.png", "board_mask.png", "board_mask_overlay.png"
    ]  # fmt: skip
    assert main(["mask", str(src), "--out", str(out)]) == 0  # its own file: replaced
    capsys.readouterr()
    user = tmp_path / "user.png"
    user.write_bytes(src.read_bytes())
    assert main(["mask", str(src), "--out", str(user)]) == 2
    assert "was not written by cablekit mask; refusing to overwrite it" in capsys.readouterr().err
    assert user.read_bytes() == src.read_bytes()


@pytest.mark.parametrize(
    ("name", "message"),
    [("m.jpg", "masks are PNG files; name a .png file or a folder"),
     ("many.png", "names one file, but INPUT holds 2 images; name a folder")],
)  # fmt: skip
def test_out_file_name_that_cannot_be_written(tmp_path, capsys, name, message):
    folder = tmp_path / "in"
    folder.mkdir()
    _image(folder / "a.png", 20, 20)
    _image(folder / "b.png", 20, 20)
    src = folder if name == "many.png" else folder / "a.png"
    assert main(["mask", str(src), "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / name).exists()
