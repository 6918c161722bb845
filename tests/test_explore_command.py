"""`cablekit explore`: the output folder is checked before any simulation (issue 14)."""

from __future__ import annotations

import os

import pytest

from cablekit.cli import main

TINY = ["--cables", "1", "--grasps", "1", "--width", "64", "--height", "36"]


def _run(args, capsys) -> tuple[int, list[str]]:
    status = main(["explore", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err)
    return status, err


def test_foreign_folder_is_refused_and_kept(tmp_path, capsys):
    out = tmp_path / "data"
    (out / "motion_correlation_buffers" / "cable000_g0").mkdir(parents=True)
    (out / "motion_correlation_buffers" / "cable000_g0" / "mine.txt").write_text("keep")
    status, err = _run(["--out", str(out), *TINY], capsys)
    assert status == 2 and len(err) == 1
    assert "holds files cablekit did not write, not a cablekit exploration output" in err[0]
    assert (out / "motion_correlation_buffers" / "cable000_g0" / "mine.txt").read_text() == "keep"
    assert sorted(os.listdir(out)) == ["motion_correlation_buffers"]


def test_out_is_a_file_or_below_one(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("keep")
    status, err = _run(["--out", str(f), *TINY], capsys)
    assert status == 2 and len(err) == 1 and "exists and is not a folder" in err[0]
    status, err = _run(["--out", str(f / "x"), *TINY], capsys)
    assert status == 2 and len(err) == 1 and f"--out {f / 'x'}: lies below a file" in err[0]
    assert f.read_text() == "keep"


def test_report_folder_that_is_a_file_or_foreign(tmp_path, capsys):
    out = tmp_path / "ex"
    (out / "exploration").mkdir(parents=True)
    (out / "report").write_text("keep")
    status, err = _run(["--out", str(out), "--report-only"], capsys)
    assert status == 2 and len(err) == 1 and "report exists and is not a folder" in err[0]
    (out / "report").unlink()
    (out / "report").mkdir()
    (out / "report" / "notes.md").write_text("keep")
    status, err = _run(["--out", str(out), *TINY], capsys)
    assert status == 2 and "is not a cablekit exploration report" in err[0]
    assert (out / "report" / "notes.md").read_text() == "keep"


def test_report_only_on_a_folder_without_exploration(tmp_path, capsys):
    status, err = _run(["--out", str(tmp_path), "--report-only"], capsys)
    assert status == 2 and len(err) == 1 and "no exploration/ folder" in err[0]


def test_help_uses_the_conventions(capsys):
    with pytest.raises(SystemExit):
        main(["explore", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--out DIR" in text and "(default: 16)" in text and "(default: dis)" in text
    assert "(default: 20)" in text and "(16)" not in text


def test_cable_outputs_are_deleted_only_inside_an_exploration(tmp_path):
    from cablekit.errors import InputError
    from cablekit.explore.records import CablePaths, remove_cable_outputs
    from cablekit.io.outputs import claim_output_folder

    user = tmp_path / "motion_correlation_buffers" / "cable000_g0"
    user.mkdir(parents=True)
    with pytest.raises(InputError, match="not a cablekit exploration output; refusing to delete"):
        remove_cable_outputs(CablePaths(tmp_path, "cable000"))
    assert user.is_dir()
    mine = tmp_path / "mine"
    (mine / "motion_correlation_buffers" / "cable000_g0").mkdir(parents=True)
    (mine / "motion_correlation_buffers" / "cable000_good").mkdir()  # not a grasp's name
    (mine / "motion_correlation_buffers" / "cable000_g1_notes").mkdir()  # nor is this
    claim_output_folder(mine, "exploration", recognised=lambda p: True)
    remove_cable_outputs(CablePaths(mine, "cable000"))
    assert not (mine / "motion_correlation_buffers" / "cable000_g0").exists()
    assert (mine / "motion_correlation_buffers" / "cable000_good").is_dir()
    assert (mine / "motion_correlation_buffers" / "cable000_g1_notes").is_dir()


def test_cable_outputs_keep_what_cablekit_did_not_write(tmp_path):
    """Only cablekit's PNGs leave a cable's mask and annotation folders, and a grasp's
    sequence holding a user's file is refused before anything is deleted."""
    import numpy as np

    from cablekit.errors import InputError
    from cablekit.explore.names import EXPLORE_SPLIT
    from cablekit.explore.records import CablePaths, remove_cable_outputs
    from cablekit.io import write_mask
    from cablekit.io.cmcor import ANNOTATIONS_DIR, SEQUENCE_KIND
    from cablekit.io.outputs import claim_output_folder, write_owner

    claim_output_folder(tmp_path, "exploration", recognised=lambda p: True)
    paths = CablePaths(tmp_path, "cable000")
    mask = np.zeros((4, 6), bool)
    masks, notes = paths.folder, tmp_path / ANNOTATIONS_DIR / EXPLORE_SPLIT / "cable000_g0"
    for folder in (masks, notes):
        folder.mkdir(parents=True)
        write_mask(folder / "a.png", mask)
    (notes / "mine.txt").write_text("mine")
    sequence = paths.buffers / "cable000_g0"
    sequence.mkdir(parents=True)
    (sequence / "actions_gripper.json").write_text("{}")
    write_owner(sequence, SEQUENCE_KIND)
    (sequence / "extra.txt").write_text("mine")
    with pytest.raises(InputError, match=r"extra\.txt, which cablekit did not write; refusing"):
        remove_cable_outputs(paths)
    assert (masks / "a.png").is_file() and (notes / "a.png").is_file()
    (sequence / "extra.txt").unlink()
    remove_cable_outputs(paths)
    assert not sequence.exists() and not masks.exists()
    assert sorted(p.name for p in notes.iterdir()) == ["mine.txt"]
