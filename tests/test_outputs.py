"""Output ownership (io/outputs.py), strict JSON values, display helpers, CLI error lines."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from cablekit.cli import main
from cablekit.errors import FormatError, InputError
from cablekit.flow.visualize import flow_picture, wheel_legend
from cablekit.interactive.display import (
    OVERLAY_PALETTE,
    contrasting_colour,
    contrasting_vote_overlay,
    votes_for_viewing,
)
from cablekit.io import output_folder, write_image_rgb, write_json
from cablekit.io.jsonio import json_bool, json_int
from cablekit.io.outputs import (
    OWNER_FILE,
    check_output_path,
    check_output_root,
    foreign_entry,
    is_cablekit_png,
)


def _write_result(path, files=("a.txt", "sub/b.txt")):
    with output_folder(path, "thing") as tmp:
        for name in files:
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(name)


def test_result_folder_lists_its_files_and_is_replaced_only_when_unchanged(tmp_path):
    out = tmp_path / "r"
    _write_result(out)
    owner = json.loads((out / OWNER_FILE).read_text())
    assert owner["kind"] == "thing" and owner["files"] == ["a.txt", "sub/b.txt"]
    _write_result(out, ("c.txt",))  # cablekit's own: replaced
    assert sorted(p.name for p in out.iterdir()) == [OWNER_FILE, "c.txt"]
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds notes\.txt, which cablekit did not write"):
        _write_result(out)
    assert (out / "notes.txt").read_text() == "mine"
    assert foreign_entry(out, "other kind") == "holds a cablekit thing, not a other kind"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_foreign_or_empty_folders(tmp_path):
    (tmp_path / "empty").mkdir()
    assert foreign_entry(tmp_path / "empty", "thing") is None
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "x.png").write_bytes(b"1")
    assert (
        foreign_entry(tmp_path / "user", "thing") == "was not written by cablekit (it holds x.png)"
    )
    (tmp_path / "user" / OWNER_FILE).write_text("not json")
    assert "was not written by cablekit" in foreign_entry(tmp_path / "user", "thing")


def test_check_output_path_problems(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match=r"^--out .*f/out: lies below a file \(.*f\)$"):
        check_output_path(tmp_path / "f" / "out", "thing")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_output_path(tmp_path / "f", "thing")
    os.symlink(tmp_path / "b", tmp_path / "a")
    os.symlink(tmp_path / "a", tmp_path / "b")
    with pytest.raises(InputError, match="symbolic-link loop"):
        check_output_path(tmp_path / "a" / "out", "thing")
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    with pytest.raises(InputError, match="broken symbolic link"):
        check_output_path(tmp_path / "dangling", "thing")
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="is a folder, expected a file name"):
        check_output_path(tmp_path / "d", "preview", folder=False)
    with pytest.raises(InputError, match="not written by cablekit"):
        check_output_path(tmp_path / "f", "preview", folder=False)
    check_output_path(tmp_path / "new" / "deeper", "thing")  # missing: fine
    check_output_root(tmp_path / "d")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_output_root(tmp_path / "f")


def test_pngs_carry_the_cablekit_mark_and_only_those_are_replaced(tmp_path):
    import cv2

    path = tmp_path / "p.png"
    image = np.zeros((4, 5, 3), np.uint8)
    image[1, 2] = (10, 200, 30)
    write_image_rgb(path, image)
    assert is_cablekit_png(path)
    check_output_path(path, "preview", folder=False)  # ours: may be replaced
    back = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, image)  # the text chunk does not change the pixels
    _, buf = cv2.imencode(".png", image)
    (tmp_path / "user.png").write_bytes(buf.tobytes())
    assert not is_cablekit_png(tmp_path / "user.png")


def test_a_file_never_replaces_a_folder(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "keep.txt").write_text("k")
    with pytest.raises(InputError, match="is a folder, refusing to replace it with a file"):
        write_json(tmp_path / "data", {"a": 1})
    assert (tmp_path / "data" / "keep.txt").read_text() == "k"
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("value", ["false", 0, 1, None, "true"])
def test_json_bool_refuses_non_booleans(value):
    with pytest.raises(FormatError, match="expected true or false"):
        json_bool(value, "f: poor_arm_masks")


def test_json_int():
    assert json_int(3, "x") == 3 and json_int(2.0, "x") == 2
    for bad in (0.7, "0", True, float("inf"), float("nan"), [1]):
        with pytest.raises(FormatError, match="expected an integer"):
            json_int(bad, "x")
    with pytest.raises(FormatError, match=r"in -1\.\.10, got 11"):
        json_int(11, "x", -1, 10)


def test_contrasting_colour_avoids_the_cable_colour():
    green = np.zeros((10, 10, 3), np.uint8)
    green[...] = (30, 200, 40)
    region = np.ones((10, 10), bool)
    assert contrasting_colour(green, region) != OVERLAY_PALETTE[0]
    magenta = np.zeros((10, 10, 3), np.uint8)
    magenta[...] = (230, 40, 210)
    assert contrasting_colour(magenta, region) == OVERLAY_PALETTE[0]
    votes = np.zeros((10, 10), int)
    votes[2:5, 2:5] = 2
    out, colour = contrasting_vote_overlay(green, votes, max_votes=2)
    assert colour != OVERLAY_PALETTE[0]
    assert tuple(out[3, 3]) == colour  # full votes: the colour itself
    assert tuple(out[0, 0]) == (18, 120, 24)  # elsewhere the dimmed image


def test_votes_for_viewing_maps_the_maximum_to_white():
    view = votes_for_viewing(np.array([[0, 1, 2]]), max_votes=2)
    assert view.tolist() == [[0, 128, 255]]
    assert votes_for_viewing(np.zeros((1, 2), int)).tolist() == [[0, 0]]


def test_flow_picture_marks_unestimated_pixels_and_has_a_key():
    flow = np.zeros((60, 80, 2), np.float32)
    flow[:, :40, 0] = 2.0
    valid = np.zeros((60, 80), bool)
    valid[:, :60] = True
    pic = flow_picture(flow, valid)
    assert tuple(pic[5, 10]) == (255, 0, 0)  # +u at full scale: red
    assert tuple(pic[5, 50]) == (255, 255, 255)  # estimated, no motion: white
    assert set(np.unique(pic[:30, 60:])) <= {96, 144}  # not estimated: grey checkers
    key = wheel_legend(13)
    assert tuple(key[6, 6]) == (255, 255, 255) and tuple(key[6, 12]) == (255, 0, 0)
    size = 60 // 5  # a fifth of the short side, bottom right, in a 1-px black frame
    assert np.array_equal(pic[60 - size - 1 : 59, 80 - size - 1 : 79], wheel_legend(size))
    assert tuple(pic[59, 79]) == (0, 0, 0)


def test_cli_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["segment", "seq", "--out", "r", "--flow", "foo"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("cablekit segment: error: argument --flow: invalid choice: 'foo'")
    assert err.rstrip().endswith("(see cablekit segment --help)")
    with pytest.raises(SystemExit):
        main(["segment", "--help"])
    assert capsys.readouterr().out.count("\n") > 20  # --help stays full


def _all_parsers(parser):
    import argparse

    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from _all_parsers(sub)


FILE_OUTPUTS = {
    "cablekit simulate preview": "FILE",
    "cablekit train mask": "FILE",
    "cablekit export-bag": "FILE",
}  # the commands whose --out is one file; every other --out is a folder


def test_help_writes_defaults_one_way_and_names_outputs_dir():
    from cablekit.cli import build_parser

    for parser in _all_parsers(build_parser()):
        for action in parser._actions:
            text = action.help if isinstance(action.help, str) else ""
            assert "(default " not in text and "(default=" not in text, (parser.prog, text)
            if "--out" in action.option_strings:
                assert action.metavar == FILE_OUTPUTS.get(parser.prog, "DIR"), parser.prog
    parsers = {p.prog: p for p in _all_parsers(build_parser())}
    info = {a.dest: a for a in parsers["cablekit info"]._actions}
    assert "delta_g" in info and info["sequence"].metavar == "SEQUENCE"


def test_atomic_directory_replaces_only_an_empty_or_cablekit_folder(tmp_path):
    from cablekit.io import atomic_directory
    from cablekit.io.outputs import write_owner

    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="cablekit did not write; refusing"):
        with atomic_directory(user) as tmp:
            (tmp / "a.txt").write_text("new")
    assert (user / "notes.txt").read_text() == "mine" and not (user / "a.txt").exists()
    empty, ours = tmp_path / "empty", tmp_path / "ours"
    empty.mkdir()
    ours.mkdir()
    write_owner(ours, "segmentation")
    for folder in (empty, ours):
        with atomic_directory(folder) as tmp:
            (tmp / "a.txt").write_text("new")
        assert [p.name for p in folder.iterdir()] == ["a.txt"]


def test_atomic_directory_keeps_a_file_added_to_a_cablekit_folder(tmp_path):
    from cablekit.io import atomic_directory
    from cablekit.io.outputs import write_owner

    ours = tmp_path / "ours"
    ours.mkdir()
    write_owner(ours, "segmentation")
    (ours / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds notes\.txt, which cablekit did not write"):
        with atomic_directory(ours) as tmp:
            (tmp / "a.txt").write_text("new")
    assert (ours / "notes.txt").read_text() == "mine" and not (ours / "a.txt").exists()


def test_swapping_a_folder_out_removes_only_the_old_folder(tmp_path):
    """move_into_place swaps the old folder onto a fresh name of its own, so a folder of the
    user's that happens to look like a swap name is left alone."""
    import os

    from cablekit.io.images import move_into_place

    dest, new = tmp_path / "out", tmp_path / "new"
    dest.mkdir()
    (dest / "old.txt").write_text("old")
    new.mkdir()
    (new / "new.txt").write_text("new")
    lookalike = tmp_path / f".out.old-{os.getpid()}"
    lookalike.mkdir()
    move_into_place(new, dest)
    assert (dest / "new.txt").read_text() == "new" and not (dest / "old.txt").exists()
    assert lookalike.is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", lookalike.name])


@pytest.fixture
def terminal_sigint():
    """Python's own Ctrl-C handler, as in a terminal (pytest-xdist workers, and jobs started in
    the background, inherit an ignored SIGINT)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_ctrl_c_during_a_swap_or_a_temporary_folder_is_delivered_after_it(
    tmp_path, monkeypatch, terminal_sigint
):
    """SIGINT raised inside the guarded steps arrives once they are done: the swap is whole,
    and a temporary folder whose creation was interrupted is removed again."""
    import signal
    import tempfile

    from cablekit.io.images import move_into_place, stale_temporaries, temporary_folder
    from cablekit.io.interrupts import interrupts_deferred

    steps = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            signal.raise_signal(signal.SIGINT)
            steps.append("after the signal")
    assert steps == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

    dest, new = tmp_path / "out", tmp_path / "new"
    for folder, name in ((dest, "old.txt"), (new, "new.txt")):
        folder.mkdir()
        (folder / name).write_text(name)
    real_replace = os.replace

    def replace_then_interrupt(src, dst):  # Ctrl-C right after the old folder is moved aside
        real_replace(src, dst)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(os, "replace", replace_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        move_into_place(new, dest)
    monkeypatch.setattr(os, "replace", real_replace)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert [p.name for p in dest.iterdir()] == ["new.txt"]

    real_mkdtemp = tempfile.mkdtemp

    def mkdtemp_then_interrupt(*args, **kwargs):
        made = real_mkdtemp(*args, **kwargs)
        signal.raise_signal(signal.SIGINT)
        return made

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        temporary_folder(dest)
    assert stale_temporaries(dest) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["out"]
